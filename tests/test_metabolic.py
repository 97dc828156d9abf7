import numpy as np
import pytest

from exertion.trainer.metabolic import (MetabolicConstants, TrendModel, evaluate,
                                        fit_participant, fit_trend, simulate_rcn)


def _session(tl, seed, steps=900):
    """Work alternating bouts around the threshold, rcn from the published
    formula, with measurement noise."""
    rng = np.random.default_rng(seed)
    k = MetabolicConstants.published(tl)
    w = np.repeat(k.s + rng.choice([-20.0, -8.0, 6.0, 14.0], steps // 30), 30)
    w = w + rng.normal(0, 1.5, len(w))
    rcn = simulate_rcn(w, k, rcn0=0.2)
    rcn = np.concatenate([[0.2], rcn])[:-1] + rng.normal(0, 0.0005, len(w))
    return w, rcn


def test_the_published_formula_rises_and_recovers():
    k = MetabolicConstants.published(5)
    up = simulate_rcn(np.full(120, k.s + 10), k)
    assert np.all(np.diff(up) >= 0) and up[-1] > 0.5
    down = simulate_rcn(np.full(120, k.s - 10), k, rcn0=up[-1])
    assert np.all(np.diff(down) <= 0) and down[-1] < up[-1] / 2
    assert np.all((simulate_rcn(np.full(3600, 500.0), k) <= 1.0))  # kept in range


def test_refit_recovers_the_published_constants():
    fits = [fit_participant(*_session(tl, seed=tl), training_level=tl) for tl in range(11)]
    for f in fits:
        want = MetabolicConstants.published(f.training_level)
        assert f.constants.s == pytest.approx(want.s, abs=1.0)
        assert f.constants.c_up == pytest.approx(want.c_up, rel=0.15)
        assert f.constants.c_down == pytest.approx(want.c_down, rel=0.15)
    trend = fit_trend(fits)
    pub = TrendModel.published()
    assert trend.s[0] == pytest.approx(pub.s[0], abs=1.0)
    assert trend.s[1] == pytest.approx(pub.s[1], abs=0.1)
    assert trend.c_up[0] == pytest.approx(pub.c_up[0], rel=0.1)
    assert trend.c_up[1] == pytest.approx(pub.c_up[1], abs=0.0001)
    assert trend.c_down[0] == pytest.approx(pub.c_down[0], abs=0.0003)
    assert trend.c_down[1] == pytest.approx(pub.c_down[1], abs=0.00005)


def test_evaluation_on_a_contiguous_third():
    w, rcn = _session(6, seed=42)
    good = evaluate(w, rcn, MetabolicConstants.published(6))
    bad = evaluate(w, rcn, MetabolicConstants(60.0, 0.0005, 0.0005))
    assert good["r"] > 0.95 and good["rmse_pct"] < 3
    assert bad["rmse_pct"] > good["rmse_pct"]


def test_outputs_stay_in_range_over_an_hour_of_any_input():
    from exertion.session import Participant
    from exertion.trainer.metabolic import metabolic_outputs

    rng = np.random.default_rng(0)
    p = Participant("P", "female", 30, 168, 60, 5)
    k = MetabolicConstants.published(5)
    w = np.repeat(rng.uniform(0, 400, 120), 30)  # 60 min of erratic work
    out = metabolic_outputs(simulate_rcn(w, k), p)
    assert np.all((out["rcn"] >= 0) & (out["rcn"] <= 1))
    assert 40 < out["hr"].min() and out["hr"].max() <= 208 - 0.7 * 30 + 1e-9
    assert out["vo2"].max() < 60 and out["respiration"].max() <= 45
    assert out["epoc"].max() < 0.9 * 0.65 ** 2 * 600 + 1e-6  # bounded by its balance
    assert np.all(np.isfinite(out["energy"])) and out["energy"].max() < 25


def _power_of(path, minutes):
    from exertion.io.bvh import read_bvh
    from exertion.trainer.biomech import energies, work
    from exertion.trainer.metabolic import WORK_METHOD

    m = read_bvh(path)
    e = energies(m, 1.78, 75, "male")
    _, w, p, _ = work(e, 1.0, WORK_METHOD)
    return np.resize(p, minutes * 60)  # the take, looped


def test_the_default_behaves_like_physiology_on_real_motion():
    from conftest import shared
    from exertion.trainer.metabolic import rcn_from_power

    k = MetabolicConstants.published(5)
    walk = rcn_from_power(_power_of(shared("motion/cmu-12_01-walk.bvh"), 20), k, rcn0=0.15)
    assert walk.max() < 0.4 and walk[-1] < 0.4            # a walk settles low
    jumps = rcn_from_power(_power_of(shared("motion/cmu-01_01-jumps.bvh"), 10), k, rcn0=0.15)
    assert jumps[29] < 0.4                                 # not within seconds...
    assert jumps[-1] > 0.7                                 # ...but within minutes
    rest = rcn_from_power(np.zeros(20 * 60), k, rcn0=jumps[-1])
    assert rest[59] > 0.5 * jumps[-1]                      # recovery takes over a minute
    assert rest[-1] < 0.2                                  # and is done in 20 min


def test_generated_mocap_session_has_motion_and_a_heart_rate_that_follows_it(tmp_path):
    from exertion.io.bvh import read_bvh
    from exertion.io.hr import read_hr_log
    from exertion.io.inspect import check_session
    from exertion.samples.mocap import generate

    d = generate(tmp_path / "mocap")
    session, problems, _ = check_session(d)
    assert problems == [] and "generated" in session.title
    assert {e.name for e in session.exercises} == {"run", "squat", "curl"}
    log = read_hr_log(session.hr_log)
    assert log.header.get("GENERATED_BY") == "exertion.samples.mocap"
    run = next(e for e in session.exercises if e.name == "run")
    hr = lambda a, b: log.hr.values[(log.hr.times >= a) & (log.hr.times < b)].mean()  # noqa
    assert hr(run.end_s - 20, run.end_s) > hr(0, 20) + 15        # effort raises the HR
    peak = log.hr.values.max()
    end = log.hr.times[-1]
    assert hr(end - 20, end + 1) < peak - 8     # the closing rest brings it down
    m = read_bvh(session.motion)
    assert len(m.joints) == 20 and abs(m.rate - 30) < 0.01


def test_model_comparison_the_thesis_reports():
    from exertion.trainer.metabolic import compare_models

    data = [(*_session(tl, seed=100 + tl), tl) for tl in (1, 4, 7, 10)]
    table = compare_models(data)
    assert set(table) == {"per participant", "pooled", "generic", "10-fold"}
    assert table["per participant"]["r"] > 0.9 and table["generic"]["r"] > 0.9
    # one set of constants for everyone fits individuals worse (the thesis: r .21)
    assert table["pooled"]["rmse_pct"] > table["per participant"]["rmse_pct"]
    assert table["10-fold"]["rmse_pct"] < 10
