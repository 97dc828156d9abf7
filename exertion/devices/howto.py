"""What to do when a device is not working: one paragraph per device, from
its status line (Devices > Status in the window, ``exertion devices``)."""

from __future__ import annotations

KEYS_WORK = ("Until then everything works from the keyboard and the on-screen sliders "
             "(F1 lists the keys).")


def midi_howto(status: str) -> str | None:
    """How to get the MIDI surface working, or None when it is."""
    if status.startswith("MIDI:"):
        return None
    if status.startswith("no MIDI support"):
        return ("MIDI: the MIDI packages are missing: pip install mido python-rtmidi "
                "(exertion's own set-up installs them).")
    if status.startswith("no MIDI system"):
        return ("MIDI: this computer has no MIDI system the surface can be reached through. "
                "On Linux that is the ALSA sequencer: load it with 'sudo modprobe snd-seq' "
                "(add snd-seq to /etc/modules to keep it). Or run a JACK server (for example "
                "'jackd -d alsa', or 'jackd -d dummy' without a sound card) and start "
                "exertion with MIDO_BACKEND=mido.backends.rtmidi/UNIX_JACK. Then plug the "
                "surface in: it is found within a second.")
    if "unplugged" in status:
        return "MIDI: the surface was unplugged; plug it in again and keying goes on."
    if status.startswith("cannot open MIDI port"):
        return (f"MIDI: {status}. Another program may hold the port: close it, or choose "
                "another with 'exertion devices --port NAME'.")
    return ("MIDI: no nanoKONTROL-style surface was found. Plug it in by USB; "
            "'exertion devices' lists every MIDI port it sees, and 'exertion devices "
            "--monitor' prints each message a fader sends. A surface of another kind: "
            "Devices > MIDI learn... binds its faders.")


def mouse_howto(status: str) -> str | None:
    """How to get the 3D mouse working, or None when it is."""
    if status.startswith("3D mouse:"):
        return None
    if status.startswith("no HID support"):
        return "3D mouse: the HID package is missing: pip install hidapi."
    if status.startswith("cannot open"):
        return f"3D mouse: {status}."
    if "unplugged" in status:
        return "3D mouse: unplugged; plug it in again."
    return ("3D mouse (jog and shuttle): none found. Plug in a 3Dconnexion SpaceMouse; "
            "'exertion devices' says whether it is seen.")


def howto(midi_status: str, mouse_status: str) -> str:
    """The status of both devices and what to do about each that is not working."""
    lines = [f"{midi_status} · {mouse_status}"]
    tips = [t for t in (midi_howto(midi_status), mouse_howto(mouse_status)) if t]
    lines += tips
    if tips:
        lines.append(KEYS_WORK)
    return "\n\n".join(lines)
