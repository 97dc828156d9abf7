import json

import numpy as np
import pytest

from exertion.trainer.baselines import GameRule
from exertion.trainer.expression import (block_folds, fit_channel, participant_folds,
                                         search)
from exertion.trainer.modelfile import ModelError, load_model, save_model


def _data(n=240, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(0, 1, (n, 3))
    y = np.clip(0.6 * X[:, 0] + 0.3 * np.sin(3 * X[:, 1]) + rng.normal(0, 0.02, n), 0, 1)
    groups = np.repeat(np.arange(4), n // 4)
    return X, y, groups


def test_search_finds_the_known_best_of_a_synthetic_problem():
    from sklearn.preprocessing import StandardScaler

    X, y, groups = _data()
    Xs = StandardScaler().fit_transform(X)
    folds = participant_folds(groups)
    assert len(folds) == 4
    C, gamma, err, tried = search(Xs, y, folds)
    assert err == min(e for _, e in tried)
    # the exhaustive grid over the same span at 0.25 steps finds nothing much better
    from exertion.trainer.expression import _cv_rmse

    best = min(_cv_rmse(Xs, y, folds, 10 ** c, 10 ** g)
               for c in np.arange(-1, 3.01, 0.25) for g in np.arange(-4, 0.01, 0.25))
    assert err <= best * 1.02
    assert err < 0.05


def test_model_file_round_trip_gives_identical_predictions(tmp_path):
    X, y, groups = _data()
    fit = fit_channel(X, y, participant_folds(groups), "mouth_open")
    save_model(tmp_path / "m", [fit], ["a", "b", "c"], {"generated": True})
    m = load_model(tmp_path / "m")
    ours = m.predict(X)["mouth_open"]
    ref = np.clip(fit.svr.predict(fit.scaler.transform(X)), 0, 1)
    assert np.max(np.abs(ours - ref)) < 1e-9
    assert np.all((ours >= 0) & (ours <= 1))


def test_tampered_or_truncated_model_files_are_refused(tmp_path):
    X, y, groups = _data(120)
    save_model(tmp_path / "m", [fit_channel(X, y, participant_folds(groups), "brows")],
               ["a", "b", "c"], {})
    arr = tmp_path / "m" / "arrays.npz"
    data = arr.read_bytes()
    arr.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelError, match="tampered or truncated"):
        load_model(tmp_path / "m")
    arr.write_bytes(data[:100] + bytes([data[100] ^ 1]) + data[101:])
    with pytest.raises(ModelError, match="tampered or truncated"):
        load_model(tmp_path / "m")
    arr.write_bytes(data)
    man = json.loads((tmp_path / "m" / "manifest.json").read_text())
    man["version"] = 99
    (tmp_path / "m" / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(ModelError, match="newer than this exertion"):
        load_model(tmp_path / "m")


def test_pickled_arrays_are_refused_even_with_a_matching_checksum(tmp_path):
    import hashlib
    import io

    X, y, groups = _data(120)
    save_model(tmp_path / "m", [fit_channel(X, y, participant_folds(groups), "brows")],
               ["a", "b", "c"], {})
    buf = io.BytesIO()
    np.savez(buf, **{"brows.support": np.array([{"x": 1}], dtype=object)})
    data = buf.getvalue()
    (tmp_path / "m" / "arrays.npz").write_bytes(data)
    man = json.loads((tmp_path / "m" / "manifest.json").read_text())
    man["arrays"]["sha256"] = hashlib.sha256(data).hexdigest()
    (tmp_path / "m" / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(ModelError, match="not plain arrays"):
        load_model(tmp_path / "m")


def test_block_folds_test_every_session_in_contiguous_pieces():
    sessions = np.array(["a"] * 50 + ["b"] * 30)
    folds = block_folds(sessions, 5)
    assert len(folds) == 5
    tested = np.concatenate([te for _, te in folds])
    assert sorted(tested) == list(range(80))
    for tr, te in folds:
        assert set(sessions[te]) == {"a", "b"}
        for s in ("a", "b"):
            idx = te[sessions[te] == s]
            assert np.all(np.diff(idx) == 1)          # one contiguous piece per session
        assert not set(tr) & set(te)
    assert participant_folds(np.array(["p"] * 10)) is None


def test_predictions_scale_with_expressivity_stay_in_range_and_hold_inputs_at_the_edge(tmp_path):
    X, y, groups = _data()
    fit = fit_channel(X, y, participant_folds(groups), "mouth_open")
    ranges = {k: [float(X[:, i].min()), float(X[:, i].max())] for i, k in enumerate("abc")}
    save_model(tmp_path / "m", [fit], ["a", "b", "c"], {}, ranges=ranges)
    m = load_model(tmp_path / "m")
    base = m.predict(X)["mouth_open"]
    assert np.allclose(base, np.clip(_raw(m, X), 0, 1))
    for gain in (0.5, 0.72, 1.16, 3.0):
        got = m.predict(X, {"mouth_open": gain})["mouth_open"]
        assert np.allclose(got, np.clip(gain * _raw(m, X), 0, 1))
        assert np.all((got >= 0) & (got <= 1))
    assert np.allclose(m.predict(X, [0.5])["mouth_open"], np.clip(0.5 * _raw(m, X), 0, 1))
    with pytest.raises(ValueError, match="1 channels"):
        m.predict(X, [1, 1])
    far = np.array([[50.0, -40.0, 9.0]])
    edge = np.array([[X[:, 0].max(), X[:, 1].min(), X[:, 2].max()]])
    assert m.outside(far).all() and not m.outside(edge).any()
    assert m.predict(far)["mouth_open"] == pytest.approx(m.predict(edge)["mouth_open"])
    assert base.max() > 0.5


def _raw(model, X):
    """The model's unclipped output, from scikit-learn-free arrays."""
    from exertion.trainer.expression import rbf_predict

    a = model._a
    c = model.manifest["channels"]["mouth_open"]
    Xc = np.clip(X, model.lo, model.hi)
    return rbf_predict(Xc, a["mouth_open.mean"], a["mouth_open.scale"], a["mouth_open.support"],
                       a["mouth_open.dual"], c["intercept"], c["gamma"])


def test_the_game_rule_recovers_a_threshold_ramp():
    rng = np.random.default_rng(3)
    rcn = rng.uniform(0, 1, 400)
    y = np.clip(0.1 + 1.5 * np.maximum(rcn - 0.4, 0), 0, 1) + rng.normal(0, 0.01, 400)
    g = GameRule(0).fit(rcn[:, None], y)
    assert g.threshold_ == pytest.approx(0.4, abs=0.03)
    assert g.slope_ == pytest.approx(1.5, rel=0.1)
    assert np.all((g.predict(rcn[:, None]) >= 0) & (g.predict(rcn[:, None]) <= 1))


def test_the_baselines_keep_scikit_learns_estimator_contract():
    """check_estimator on both: get_params/set_params/clone, fitted state with
    a trailing underscore, NotFittedError before fit, input validation; the
    game rule is tagged poor_score (a clipped ramp on one column cannot fit
    arbitrary targets, by design)."""
    from sklearn.utils.estimator_checks import check_estimator

    from exertion.trainer.baselines import MultiOutput

    for est in (GameRule(), MultiOutput()):
        failed = check_estimator(est, on_fail=None)
        bad = [r for r in failed if r["status"] == "failed"]
        assert not bad, [(r["check_name"], str(r["exception"])[:200]) for r in bad]
