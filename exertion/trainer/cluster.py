"""Where the C/gamma search runs: here (``jobs`` processes), or on a Dask
cluster through joblib's dask backend (``--scheduler tcp://HOST:PORT``).

The search's grid points are independent cross-validations; joblib sends
each to a worker, and the best point is chosen here as it would be locally,
so the model is the same to floating-point noise (a test holds it to 1e-9).
"""

from __future__ import annotations

import contextlib
import time

from exertion.io.cluster import check_scheduler, client_for, workers_of

__all__ = ["SearchPlace", "check_scheduler", "search_on"]


class SearchPlace:
    """What ``train`` reports: where the search ran and how long each part took."""

    def __init__(self, where: str):
        self.where = where
        self.seconds: dict[str, float] = {}

    @contextlib.contextmanager
    def timed(self, part: str):
        t = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[part] = self.seconds.get(part, 0.0) + time.perf_counter() - t

    def to_dict(self) -> dict:
        return {"where": self.where, "seconds": {k: round(v, 3) for k, v in self.seconds.items()}}


@contextlib.contextmanager
def search_on(scheduler: str | None, jobs: int):
    """(joblib n_jobs to use, SearchPlace) with the backend set up."""
    if not scheduler:
        yield jobs, SearchPlace(f"here, {jobs} process{'es' if jobs > 1 else ''}")
        return
    from joblib import parallel_config

    client = client_for(scheduler)
    try:
        workers = workers_of(client, scheduler)
        with client.as_current(), parallel_config(backend="dask"):
            yield -1, SearchPlace(f"Dask cluster {scheduler} ({workers} workers)")
    finally:
        client.close()
