import json

import numpy as np
import pytest

from exertion.trainer.expression import fit_channel, search, _folds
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
    folds, how = _folds(groups, len(y))
    assert how == "leave one participant out" and len(folds) == 4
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
    fit = fit_channel(X, y, groups, "mouth_open")
    save_model(tmp_path / "m", [fit], ["a", "b", "c"], {"generated": True})
    m = load_model(tmp_path / "m")
    ours = m.predict(X)["mouth_open"]
    ref = np.clip(fit.svr.predict(fit.scaler.transform(X)), 0, 1)
    assert np.max(np.abs(ours - ref)) < 1e-9
    assert np.all((ours >= 0) & (ours <= 1))


def test_tampered_or_truncated_model_files_are_refused(tmp_path):
    X, y, groups = _data(120)
    save_model(tmp_path / "m", [fit_channel(X, y, groups, "brows")], ["a", "b", "c"], {})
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
