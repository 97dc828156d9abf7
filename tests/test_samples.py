import subprocess
import sys

import numpy as np
import pytest

from exertion.io.hr import read_hr_log
from exertion.io.inspect import check_session
from exertion.samples import SCENARIOS, generate
from conftest import SAMPLES


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_bundled_samples_pass_check(name):
    session, problems = check_session(SAMPLES / name)
    assert problems == []
    assert session.participant.id == SCENARIOS[name].participant.id


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_generator_is_deterministic_and_matches_the_bundled_files(tmp_path, name):
    folder = generate(SCENARIOS[name], tmp_path, video=False)
    for f in ("hr.sdf", "truth.json"):
        assert (folder / f).read_bytes() == (SAMPLES / name / f).read_bytes(), f


def test_cardio_heart_rate_rises_then_recovers():
    log = read_hr_log(SAMPLES / "cardio" / "hr.sdf")
    t, hr = log.hr.times, log.hr.values
    beep = SCENARIOS["cardio"].beep_s
    rest = hr[t + beep < 10].mean()
    peak = hr[(t + beep > 110) & (t + beep < 125)].mean()
    end = hr[t + beep > 170].mean()
    assert peak > rest + 50
    assert rest < end < peak - 20
    assert len(log.rr_ms) > 300
    assert abs(log.rr_ms.sum() / 1000 - log.duration_s) < 3


def test_samples_module_runs(tmp_path):
    r = subprocess.run([sys.executable, "-c",
                        "from exertion.samples import generate_all; import sys; "
                        "print(generate_all(sys.argv[1], video=False))", str(tmp_path)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "strength" / "session.toml").exists()
