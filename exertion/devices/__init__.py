"""Input devices: a MIDI fader surface and a 3D mouse used as jog/shuttle.

Each yields plain events (no Qt) into a queue that the annotator drains on
its UI thread and applies through the same edit path as its own controls.
Reading happens on the devices' own threads. Hardware is optional: no MIDI
system, no port, no device and unplugging are states shown to the user,
never errors; ports and devices are polled and reopen when plugged back.
"""
