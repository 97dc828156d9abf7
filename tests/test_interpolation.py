import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import PchipInterpolator

from exertion.interpolation import Interpolation, sample


def test_linear_step_and_ends_hold():
    kt = np.array([1.0, 2.0, 4.0])
    kv = np.array([0.0, 1.0, 0.5])
    q = np.array([0.0, 1.0, 1.5, 2.0, 3.0, 4.0, 9.0])
    assert np.allclose(sample(kt, kv, q, Interpolation.LINEAR),
                       [0, 0, 0.5, 1, 0.75, 0.5, 0.5])
    assert np.allclose(sample(kt, kv, q, Interpolation.STEP), [0, 0, 0, 1, 1, 0.5, 0.5])
    mono = sample(kt, kv, q, Interpolation.MONOTONE)
    assert mono[0] == 0 and mono[-1] == 0.5 and mono[3] == 1.0


def test_empty_and_single_key():
    assert np.all(np.isnan(sample(np.array([]), np.array([]), [0.0, 1.0])))
    assert np.all(sample(np.array([]), np.array([]), [0.0], empty=0.0) == 0)
    assert np.all(sample(np.array([3.0]), np.array([0.4]), [0, 3, 9],
                         Interpolation.MONOTONE) == 0.4)


def test_monotone_matches_scipy_pchip():
    rng = np.random.default_rng(1)
    kt = np.cumsum(rng.uniform(0.05, 1.0, 40))
    kv = rng.uniform(0, 1, 40)
    q = np.linspace(kt[0], kt[-1], 5001)
    ours = sample(kt, kv, q, Interpolation.MONOTONE)
    ref = PchipInterpolator(kt, kv)(q)
    assert np.max(np.abs(ours - ref)) < 1e-12


def test_parse_names_the_choices():
    with pytest.raises(ValueError, match="linear, step, monotone"):
        Interpolation.parse("cubic")


keys = st.lists(st.tuples(st.floats(0, 1000, allow_nan=False),
                          st.floats(0, 1, allow_nan=False)),
                min_size=2, max_size=60, unique_by=lambda k: round(k[0], 3))


@settings(max_examples=300, deadline=None)
@given(keys, st.lists(st.floats(-10, 1010, allow_nan=False), min_size=1, max_size=50))
def test_monotone_never_overshoots_neighbours(ks, queries):
    ks = sorted((round(t, 3), v) for t, v in ks)
    kt = np.array([k[0] for k in ks])
    kv = np.array([k[1] for k in ks])
    q = np.array(queries)
    y = sample(kt, kv, q, Interpolation.MONOTONE)
    i = np.clip(np.searchsorted(kt, q, side="right") - 1, 0, len(kt) - 2)
    inside = (q >= kt[0]) & (q <= kt[-1])
    lo = np.minimum(kv[i], kv[i + 1])
    hi = np.maximum(kv[i], kv[i + 1])
    eps = 1e-9
    assert np.all(y[inside] >= lo[inside] - eps)
    assert np.all(y[inside] <= hi[inside] + eps)
    assert np.all(y[q < kt[0]] == kv[0])
    assert np.all(y[q > kt[-1]] == kv[-1])
