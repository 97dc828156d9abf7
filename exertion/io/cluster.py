"""Reaching a Dask cluster (``--scheduler tcp://HOST:PORT``): one line when
it cannot be used, before any work starts. ``train`` runs its search there,
``assist --study`` its chunks of video."""

from __future__ import annotations

from exertion.errors import ExertionError, InputError


def client_for(scheduler: str):
    """A ``distributed.Client`` of the scheduler (the caller closes it)."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs Dask: pip install 'exertion[cluster]'") from None
    try:
        return Client(scheduler, timeout="5s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise InputError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there "
                         f"({type(e).__name__}: {str(e)[:80]})") from None


def workers_of(client, scheduler: str) -> int:
    """The cluster's worker count; ExertionError when it has none."""
    workers = len(client.scheduler_info().get("workers", {}))
    if workers == 0:
        raise ExertionError(f"--scheduler {scheduler}: the cluster has no workers")
    return workers


def check_scheduler(scheduler: str) -> int:
    """The cluster's worker count, or one line saying why it cannot be used."""
    client = client_for(scheduler)
    try:
        return workers_of(client, scheduler)
    finally:
        client.close()
