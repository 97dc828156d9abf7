"""A process that keys continuously, for the SIGKILL test.

Usage: python keying_child.py SESSION_DIR SEED
Prints ``applied N`` (flushed) after the N-th edit has been applied.
``apply_edit(editor, seed, n)`` is also used by the test to compute the
state after any prefix of the same deterministic sequence.
"""

import sys

import numpy as np

CHANNELS = ["mouth_stretch", "mouth_open", "eye_squint", "brows"]


def apply_edit(editor, seed: int, n: int) -> None:
    rng = np.random.default_rng([seed, n])
    kind = rng.integers(0, 10)
    ch = CHANNELS[int(rng.integers(0, 4))]
    t = int(rng.integers(0, 300)) / 30
    if kind <= 5:
        editor.set_key(ch, t, float(rng.uniform(0, 1)), gesture=f"g{n // 7}")
    elif kind == 6:
        editor.write_run(ch, t + np.arange(12) / 30, rng.uniform(0, 1, 12))
    elif kind == 7:
        editor.delete_keys(t, t + 0.3, [ch])
    elif kind == 8:
        editor.undo()
    else:
        editor.redo()


def main():
    from exertion.io.session_file import load_session
    from exertion.io.store import AnnotationStore

    folder, seed = sys.argv[1], int(sys.argv[2])
    session = load_session(folder)
    store = AnnotationStore.open(session, "killer", frame_rate=30.0, autosave_s=0.02)
    n = 0
    while True:
        apply_edit(store.editor, seed, n)
        sys.stdout.write(f"applied {n}\n")
        sys.stdout.flush()
        n += 1


if __name__ == "__main__":
    main()
