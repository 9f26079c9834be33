"""The Dask cluster tmpgen runs its tasks on (``tmpgen sweep``, ``tmpgen simulate --workers``).

:func:`dask_client` yields a ``dask.distributed.Client``: on an existing scheduler
(``tcp://HOST:PORT``), or on an embedded ``LocalCluster`` of single-threaded workers -- processes
talking TCP on 127.0.0.1 on a free port, or threads of this process on the in-process transport
(no socket) -- with the scheduler's HTTP server on 127.0.0.1 on a free port and Dask's logs below
ERROR silenced.  The cluster is closed on
the way out, also on KeyboardInterrupt, so no worker outlives the command.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from .errors import TmpgenError

__all__ = ["ClusterError", "dask_client", "default_workers"]


class ClusterError(TmpgenError, ValueError):
    """A scheduler address or cluster size is invalid, or the cluster cannot be reached or started."""


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, *, processes: bool = True,
                connect_timeout: float = 10.0) -> Iterator[Any]:
    """A Client on ``scheduler`` (given up after ``connect_timeout`` seconds) or on an embedded
    LocalCluster of ``workers`` (default: one per core)."""
    from dask.distributed import Client, LocalCluster

    if scheduler is not None and not scheduler.startswith(("tcp://", "tls://", "inproc://")):
        raise ClusterError(f"--scheduler: must be an address like tcp://HOST:PORT, got {scheduler!r}")
    n = default_workers() if workers is None else workers
    if n < 1:
        raise ClusterError(f"--workers: must be >= 1, got {n}")
    cluster = None
    try:
        if scheduler is None:
            # processes: TCP on 127.0.0.1, a free port; threads: in-process transport, no socket at all
            net = {"host": "127.0.0.1", "scheduler_port": 0} if processes else {}
            try:
                # the scheduler's HTTP server (health, metrics; the dashboard when bokeh is installed)
                # always starts: keep it on loopback too, on a free port (None would mean :8787, all interfaces)
                cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                                       dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR, **net)
            except (RuntimeError, OSError) as exc:
                raise ClusterError(f"LocalCluster of {n} workers: failed to start: {exc}") from None
            client = Client(cluster)
        else:
            try:
                client = Client(scheduler, timeout=connect_timeout)
            except (OSError, TimeoutError) as exc:
                raise ClusterError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
        with client:
            yield client
    finally:
        if cluster is not None:
            cluster.close()
