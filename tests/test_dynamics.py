"""Continuous synthesis (issue 34): power on every frame whose per-second
means are the per-second values, and the face's rise and fall dynamics,
fitted, stored, and the same wherever the face is computed."""

import numpy as np
import pytest

from exertion.io.worklog import WorkLog, block_power
from exertion.trainer.dynamics import GRID_S, FaceDynamics, fit_dynamics, lag
from conftest import shared


def test_power_on_every_frame_keeps_each_seconds_work():
    rng = np.random.default_rng(3)
    work = rng.uniform(20, 400, 30)                 # J in each 1 s block, never still
    fps = 120
    t = np.arange(30 * fps) / fps + 0.5 / fps       # frame centres
    p = block_power(np.arange(30.0), work, t, 1.0)
    means = p.reshape(30, fps).mean(axis=1)
    err = np.abs(means - work)
    assert np.median(err) < 0.001 * work.max()          # each second's mean: its work ...
    assert err.max() < 0.05 * work.max()                # ... a little off beside a far larger
    steps = np.abs(np.diff(p))
    assert steps.max() < 0.05 * np.ptp(work)        # no jump from one frame to the next
    held = np.repeat(work, fps)
    assert np.abs(np.diff(held)).max() > 10 * steps.max()      # where the held blocks jump


def test_power_stays_at_or_above_zero_beside_a_still_second():
    work = np.array([0, 0, 300, 0, 0, 250, 250, 0.0])
    t = (np.arange(800) + 0.5) / 100
    p = block_power(np.arange(8.0), work, t, 1.0)
    assert p.min() >= 0 and p[t < 1].max() < 60
    means = p.reshape(8, 100).mean(axis=1)
    assert np.abs(means - work)[work > 0].max() < 1.0      # the working seconds keep theirs
    assert means[work == 0].max() < 0.12 * work.max()      # a still one gets a little
    log = WorkLog(np.arange(8.0), work, work)
    assert np.isnan(log.smooth_power_at([-1, 9])).all()
    assert log.smooth_power_at([2.5])[0] > 200


def test_a_lag_rises_and_falls_by_its_own_constants():
    dt = 0.01
    coarse_u = np.r_[np.zeros(20), np.ones(60), np.zeros(81)]
    u = coarse_u[np.ceil(np.arange(801) / 5).astype(int)]   # held over each coarse step
    y = lag(u, dt, 0.2, 0.8)
    rise = np.argmax(y[96:] >= 1 - np.exp(-1)) * dt           # one time constant: 63 %
    fall = np.argmax(y[396:] <= np.exp(-1) * y[395]) * dt
    assert rise == pytest.approx(0.2, abs=0.02) and fall == pytest.approx(0.8, abs=0.02)
    # a frame of any length lands on the same curve (the step is exact for a held drive)
    coarse = lag(coarse_u, 5 * dt, 0.2, 0.8)
    assert np.abs(coarse - y[::5]).max() < 1e-12
    assert np.array_equal(lag(u, dt, 0, 0), u)


def test_the_constants_are_found_again_from_keys():
    rng = np.random.default_rng(0)
    dt = 0.1
    blocks = rng.uniform(0, 1, 60).repeat(20)        # a drive that steps every 2 s
    keyed = lag(blocks, dt, 0.3, 1.0) + rng.normal(0, 0.02, len(blocks))
    runs = np.repeat(["a", "b"], len(blocks) // 2)
    times = np.r_[np.arange(len(blocks) // 2), np.arange(len(blocks) // 2)] * dt
    dyn = fit_dynamics({"brows": blocks}, {"brows": keyed}, times, runs)
    assert (dyn.rise_s["brows"], dyn.fall_s["brows"]) == (0.3, 1.0)
    err = dyn.fit["error"]["brows"]
    assert err["rmse_0_100"] < err["instant_rmse_0_100"]
    assert set(dyn.fit["grid_s"]) == set(GRID_S)
    back = FaceDynamics.from_manifest({"channels": {"brows": {}}, "dynamics": dyn.to_manifest()})
    assert back.rise_s == dyn.rise_s and back.fall_s == dyn.fall_s


def test_the_bundled_model_carries_fitted_dynamics_and_predict_uses_them():
    from exertion.io.bvh import read_bvh
    from exertion.session import Participant
    from exertion.trainer.predict import load_default_model, predict_motion

    m = load_default_model()
    dyn = m.dynamics
    assert m.manifest["dynamics"]["fitted_on"] and any(dyn.fall_s.values())
    motion = read_bvh(shared("motion/cmu-01_01-jumps.bvh"))
    p = Participant("j", "female", 30, 170, 60, 5)
    res = predict_motion(m, motion, p)
    dt = res.time_s[1] - res.time_s[0]
    k = int(round(1 / 30 / dt))
    for ch, v in res.curves.items():
        assert np.abs(v[k:] - v[:-k]).max() < 0.10, ch       # no step within 1/30 s
    for ch in ("mouth_stretch", "eye_squint", "brows"):
        assert np.ptp(res.curves[ch]) >= 0.15, ch            # and still moves with the jumps
    # the curves are the drive through the dynamics
    m.manifest = {**m.manifest, "dynamics": {}}
    instant = predict_motion(m, motion, p)
    for ch in res.curves:
        want = lag(instant.curves[ch], dt, dyn.rise_s[ch], dyn.fall_s[ch])
        assert np.abs(res.curves[ch] - want).max() < 1e-12, ch


@pytest.mark.parametrize("bad", [-1, "slow", 1e9, None])
def test_a_model_file_with_a_bad_time_constant_is_refused_by_name(tmp_path, bad):
    import json
    import shutil

    from exertion.trainer.modelfile import ModelError, load_model
    from exertion.trainer.predict import default_model_path

    folder = tmp_path / "m"
    shutil.copytree(default_model_path(), folder)
    man = json.loads((folder / "manifest.json").read_text())
    man["dynamics"]["channels"]["brows"]["fall_s"] = bad
    (folder / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(ModelError, match="dynamics.channels.brows.fall_s"):
        load_model(folder)
