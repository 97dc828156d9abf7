import numpy as np
from hypothesis import given, settings, strategies as st

from exertion import Annotation
from exertion.editor import Editor
from exertion.interpolation import Interpolation, sample
from exertion.thinning import thin, thin_mask


def _fader(seed, n):
    """A fader moved by hand: smooth random walk, clipped, quantised to 1/127."""
    rng = np.random.default_rng(seed)
    v = np.cumsum(rng.normal(0, 0.02, n))
    v = np.convolve(np.pad(v, 4, mode="edge"), np.ones(9) / 9, mode="valid")
    v = np.clip(v - v.min(), 0, 1)
    return np.round(v * 127) / 127


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 600),
       st.sampled_from(list(Interpolation)), st.sampled_from([0.002, 0.01, 0.05]))
def test_thinned_curve_stays_within_tolerance(seed, n, mode, tol):
    t = np.arange(n) / 30.0
    v = _fader(seed, n)
    kt, kv = thin(t, v, tol, mode)
    assert kt[0] == t[0] and kt[-1] == t[-1]
    err = np.abs(sample(kt, kv, t, mode) - v)
    assert err.max() <= tol + 1e-12
    if mode is Interpolation.MONOTONE:
        mids = 0.5 * (t[1:] + t[:-1])
        err_mid = np.abs(sample(kt, kv, mids, mode) - sample(t, v, mids, mode))
        assert err_mid.max() <= tol + 1e-12


def test_thinning_removes_most_keys_of_a_smooth_gesture():
    t = np.arange(0, 10, 1 / 60)
    v = 0.5 + 0.45 * np.sin(t)
    kt, _ = thin(t, v, 0.01)
    assert len(kt) < len(t) / 10


def test_constant_run_keeps_its_ends_only():
    t = np.arange(100) / 30
    kt, kv = thin(t, np.full(100, 0.3))
    assert list(kt) == [t[0], t[-1]]


def test_thin_mask_keeps_keys_outside_the_run():
    t = np.arange(50.0)
    v = np.linspace(0, 1, 50)
    keep = thin_mask(t, v, 0.01, lo=10, hi=30)
    assert keep[:11].all() and keep[30:].all()
    assert not keep[11:30].any()  # a straight line needs no inner keys


def test_editor_thin_is_one_undo_step_with_the_run():
    a = Annotation("a", frame_rate=30)
    e = Editor(a)
    e.set_key("brows", 0.0, 0.2)
    t = np.arange(30, 300) / 30
    e.write_run("brows", t, 0.5 + 0.3 * np.sin(t), gesture="g1")
    e.thin("brows", t[0], t[-1], gesture="g1")
    assert 2 < len(a.tracks["brows"]) < 60
    e.undo()
    assert len(a.tracks["brows"]) == 1
