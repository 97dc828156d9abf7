"""Natural variation (issue 17, part 2): seeded noise, blinks whose rate
follows effort, breath events from respiration and fatigue."""

import numpy as np

from exertion.trainer import variation as V
from exertion.trainer.variation import vary


def _run(minutes=30, rcn=None, seed=1, amount=1.0):
    t = np.arange(0, minutes * 60, 1 / 30)
    rcn = np.zeros(len(t)) if rcn is None else np.full(len(t), rcn)
    resp = 14 + 31 * rcn
    curves = {"mouth_open": np.full(len(t), 0.4), "brows": np.zeros(len(t))}
    return t, curves, vary(t, curves, rcn, resp, amount, seed)


def test_amount_zero_is_the_plain_prediction():
    t, curves, (out, added, events) = _run(1, amount=0)
    assert added == {} and events == []
    assert all(np.array_equal(out[k], curves[k]) for k in curves)


def test_a_seed_gives_the_same_face_and_another_seed_another():
    a = _run(2, seed=5)[2]
    b = _run(2, seed=5)[2]
    c = _run(2, seed=6)[2]
    assert np.array_equal(a[0]["mouth_open"], b[0]["mouth_open"]) and a[2] == b[2]
    assert not np.array_equal(a[0]["mouth_open"], c[0]["mouth_open"])


def test_noise_is_small_shared_between_channels_and_still_at_rest():
    t, curves, (out, _, _) = _run(30)
    d_open = out["mouth_open"] - curves["mouth_open"]
    d_brow = out["brows"] - curves["brows"]
    assert 0.01 < d_open.std() < 0.05                       # NOISE_SD x (0.3 + 0.4)
    assert d_brow.max() < 0.1 and d_brow.min() >= 0         # a channel at 0 barely moves
    assert np.corrcoef(d_open, d_brow)[0, 1] > 0.2          # the face moves together
    # slow: neighbouring frames nearly equal
    assert np.abs(np.diff(d_open)).mean() < 0.3 * d_open.std()    # white noise: ~1.1


def test_blinks_follow_the_published_rest_rate_and_rise_with_effort():
    rest = [k for _, k in _run(30, rcn=0.0)[2][2]].count("blink") / 30
    hard = [k for _, k in _run(30, rcn=1.0)[2][2]].count("blink") / 30
    assert abs(rest - V.BLINK_REST_PER_MIN) < 2.5            # 17/min, Poisson +- ~1.5
    assert abs(hard - V.BLINK_TALK_PER_MIN) < 3.0
    t, _, (_, added, events) = _run(1, rcn=0.0)
    blink = added["blink"]
    first = next(s for s, k in events if k == "blink")
    closed = t[(blink > 0.99)]
    assert closed.size and first <= closed[0] < first + 0.1   # shut within 100 ms
    assert blink.max() == 1.0 and blink.min() == 0.0


def test_deep_expirations_follow_respiration_and_fatigue():
    per_min = []
    for rcn in (0.0, 1.0):
        ev = _run(30, rcn=rcn)[2][2]
        per_min.append([k for _, k in ev].count("deep expiration") / 30)
    rest_expected = 14 * V.DEEP_SHARE_REST                  # breaths/min x share
    hard_expected = 45 * V.DEEP_SHARE_EXHAUSTED
    assert abs(per_min[0] - rest_expected) < 0.3
    assert abs(per_min[1] - hard_expected) < 1.5
    _, _, (_, added, _) = _run(2, rcn=1.0)
    assert 0.6 <= added["mouth_expiration"].max() <= 1.0
    swallows = [k for _, k in _run(60, rcn=0.0)[2][2]].count("swallow") / 60
    assert abs(swallows - V.SWALLOW_REST_PER_MIN) < 0.2


def test_predict_adds_the_varied_curves_and_events_only_when_asked(tmp_path):
    import json
    import subprocess
    import sys

    from conftest import shared

    walk = shared("motion/cmu-12_01-walk.bvh")
    body = ["--age", "30", "--sex", "m", "--height", "1.78", "--weight", "75",
            "--training-level", "5"]

    def predict(name, *extra):
        out = tmp_path / name
        r = subprocess.run([sys.executable, "-m", "exertion", "predict", str(walk), *body,
                            *extra, "-o", str(out)], capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stderr
        return json.loads(out.read_text())
    plain = predict("plain.json")
    varied = predict("varied.json", "--variation", "0.5", "--seed", "3")
    assert "blink" not in plain["frames"] and plain["events"] == []
    assert {"blink", "mouth_expiration", "swallow"} <= set(varied["frames"])
    assert varied["character"]["variation"] == {"amount": 0.5, "seed": 3}
    assert all(e["kind"] in ("blink", "deep expiration", "swallow") for e in varied["events"])
    a = np.array(plain["frames"]["mouth_open"])
    b = np.array(varied["frames"]["mouth_open"])
    assert 0 < np.abs(a - b).max() < 0.2
