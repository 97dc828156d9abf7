"""Training on a cluster (issue 16, part 5): the C/gamma search on a Dask
LocalCluster of processes on loopback gives the same model as a local run."""

import json
import subprocess
import sys

import numpy as np
import pytest

from conftest import SAMPLES

distributed = pytest.importorskip("distributed")


def run(*args):
    return subprocess.run([sys.executable, "-m", "exertion", *map(str, args)],
                          capture_output=True, text=True, timeout=600)


def test_the_search_on_a_dask_cluster_gives_the_local_model(tmp_path):
    tables = tmp_path / "t.parquet"
    r = run("export", SAMPLES / "cardio", SAMPLES / "strength", "--rate", "1", "-o", tables)
    assert r.returncode == 0, r.stderr
    r = run("train", tables, "-o", tmp_path / "local", "--channels", "mouth_open")
    assert r.returncode == 0, r.stderr
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:
        r = run("train", tables, "-o", tmp_path / "dask", "--channels", "mouth_open",
                "--scheduler", cluster.scheduler_address)
        assert r.returncode == 0, r.stderr
        assert "search Dask cluster tcp://127.0.0.1:" in r.stdout
    a = np.load(tmp_path / "local" / "arrays.npz")
    b = np.load(tmp_path / "dask" / "arrays.npz")
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        assert a[k].shape == b[k].shape and np.allclose(a[k], b[k], rtol=0, atol=1e-9), k
    man = json.loads((tmp_path / "dask" / "manifest.json").read_text())
    search = man["provenance"]["search"]
    assert search["where"].startswith("Dask cluster") and "2 workers" in search["where"]
    assert search["seconds"]["search and fit mouth_open"] > 0
    report = (tmp_path / "dask" / "report.html").read_text()
    assert "the C/gamma search ran Dask cluster" in report
    local = json.loads((tmp_path / "local" / "manifest.json").read_text())
    assert local["provenance"]["search"]["where"] == "here, 1 process"


def test_an_unreachable_scheduler_is_one_line(tmp_path):
    import socket

    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    tables = tmp_path / "t.parquet"
    assert run("export", SAMPLES / "cardio", "--rate", "1", "-o", tables).returncode == 0
    r = run("train", tables, "-o", tmp_path / "m", "--scheduler", f"tcp://127.0.0.1:{port}")
    assert r.returncode == 2 and "cannot reach a Dask scheduler" in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "m" / "manifest.json").exists()
