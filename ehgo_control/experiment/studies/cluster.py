"""Where the studies (Monte-Carlo, tuning) run their chunks: in this process, on a local Dask
cluster, or on any Dask scheduler; one way to connect and to close."""

from __future__ import annotations

import importlib
import logging
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

PRELOAD = "ehgo_control.experiment.studies.monte_carlo"  # what a worker imports before its first twin


def local_cluster(workers: int) -> Any:
    """A LocalCluster of single-threaded worker processes (no dashboard; its shutdown chatter silenced)."""
    from dask.distributed import LocalCluster  # Dask: loaded only when a study runs on it

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                        silence_logs=logging.CRITICAL)


def layout(workers: int, scheduler: str | None) -> str:
    """The layout's name in reports."""
    return (f"Dask scheduler {scheduler}" if scheduler else
            f"LocalCluster, {workers} workers" if workers > 0 else "one process")


@contextmanager
def dask_client(workers: int, scheduler: str | None) -> Iterator[Any]:
    """None (in this process, workers <= 0 and no scheduler), a client of a LocalCluster of `workers`,
    or a client of the scheduler at `scheduler`; closed, with its cluster, when the block ends.

    Each worker imports the package before the first twin (as this process already has).
    """
    if not scheduler and workers <= 0:
        yield None
        return
    from dask.distributed import Client  # Dask: loaded only when a study runs on it

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = local_cluster(workers)
        client = Client(cluster)
    try:
        if cluster is not None:
            client.wait_for_workers(workers)
        client.run(importlib.import_module, PRELOAD)
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
