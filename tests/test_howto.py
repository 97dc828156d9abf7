"""Devices > Status says how to get each device working (Qt-free)."""

from exertion.devices.howto import howto, midi_howto, mouse_howto


def test_no_midi_system_says_how_to_get_one():
    text = howto("no MIDI system (MidiInAlsa::initialize: error creating ALSA sequencer client)",
                 "no 3D mouse")
    assert "sudo modprobe snd-seq" in text and "MIDO_BACKEND=mido.backends.rtmidi/UNIX_JACK" \
        in text
    assert "SpaceMouse" in text and "keyboard and the on-screen sliders" in text


def test_working_devices_need_no_advice():
    assert midi_howto("MIDI: nanoKONTROL2 (nanoKONTROL2:nanoKONTROL2 _ CTRL 20:0)") is None
    assert mouse_howto("3D mouse: SpaceMouse Compact") is None
    assert howto("MIDI: nanoKONTROL2 (x)", "3D mouse: SpaceMouse Compact") == \
        "MIDI: nanoKONTROL2 (x) · 3D mouse: SpaceMouse Compact"


def test_no_surface_points_at_the_device_commands():
    t = midi_howto("no MIDI surface among 2 ports")
    assert "exertion devices" in t and "--monitor" in t and "MIDI learn" in t
