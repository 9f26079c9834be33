"""The Dask cluster tmpgen runs its tasks on (``tmpgen sweep``, ``tmpgen simulate --workers``).

:func:`dask_client` yields a ``dask.distributed.Client``: on an existing scheduler
(``tcp://HOST:PORT``), or on an embedded ``LocalCluster`` of single-threaded workers -- processes
talking TCP on 127.0.0.1 on a free port, or threads of this process on the in-process transport
(no socket) -- with the scheduler's HTTP server on 127.0.0.1 on a free port and Dask's logs below
ERROR silenced.  The cluster is closed on the way out, also on KeyboardInterrupt, so no worker
outlives the command.

A ``--scheduler`` address is checked by :func:`check_scheduler` (both commands' one home for it)
before Dask sees it: the address must parse, and a ``tcp://`` service must answer like a Dask
scheduler within the connect timeout.  Dask's own client trusts the first 8 bytes it reads as a
message length, so any other TCP service (a web server, an echo) would make it try to allocate
exabytes; the probe reads at most a bounded handshake and never quotes what it read.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import socket
import struct
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from ..errors import TmpgenError

__all__ = ["ClusterError", "check_scheduler", "dask_client", "default_workers"]

#: ``tcp://HOST:PORT`` (host: a name, an IPv4 address or a bracketed IPv6 address), ``tls://``
#: likewise, or ``inproc://...`` (a scheduler in this process).  With ``fullmatch``.
_ADDRESS = re.compile(r"(?P<scheme>tcp|tls)://(?P<host>[A-Za-z0-9._-]+|\[[0-9A-Fa-f:.]+\]):(?P<port>[0-9]{1,5})"
                      r"|inproc://[A-Za-z0-9._/:-]+")
#: The largest handshake message a Dask scheduler plausibly sends first (it is ~200 bytes).
_HANDSHAKE_MAX = 1 << 16
#: The most frames a handshake message has (one msgpack header and the message).
_FRAMES_MAX = 16


class ClusterError(TmpgenError, ValueError):
    """A scheduler address or cluster size is invalid, or the cluster cannot be reached or started."""


def default_workers() -> int:
    """One worker per core this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def check_scheduler(address: str, timeout: float = 10.0) -> str:
    """``address`` if it names a reachable Dask scheduler, else a one-line :class:`ClusterError`.

    ``tcp://HOST:PORT``: a connection within ``timeout`` seconds, then the scheduler's opening
    handshake (Dask's framing: an 8-byte little-endian length, then that many bytes whose first
    8 bytes count the frames), read within the same time and bounded in size.  ``tls://`` and
    ``inproc://`` addresses are only parsed (the TLS handshake is Dask's own business).
    """
    what = f"--scheduler {address}" if address.isprintable() and len(address) <= 200 else "--scheduler"
    m = _ADDRESS.fullmatch(address)
    if m is None or (m["port"] is not None and not 1 <= int(m["port"]) <= 65535):
        shown = repr(address) if len(address) <= 200 else repr(address[:200]) + "..."
        raise ClusterError(f"--scheduler: must be an address like tcp://HOST:PORT (PORT 1-65535), got {shown}")
    if m["scheme"] != "tcp":
        return address
    host, port = m["host"].strip("[]"), int(m["port"])
    deadline = time.monotonic() + timeout
    try:
        sock = socket.create_connection((host, port), timeout=timeout)
    except socket.gaierror as exc:
        raise ClusterError(f"{what}: cannot connect: unknown host ({exc.strerror})") from None
    except TimeoutError:
        raise ClusterError(f"{what}: cannot connect: no answer within {timeout:g} s") from None
    except OSError as exc:
        raise ClusterError(f"{what}: cannot connect: {exc.strerror or type(exc).__name__}") from None
    with sock:
        try:
            reason = _handshake_problem(sock, deadline)
        except TimeoutError:
            reason = f"no handshake within {timeout:g} s"
        except OSError as exc:
            reason = f"the connection failed during the handshake: {exc.strerror or type(exc).__name__}"
    if reason is not None:
        raise ClusterError(f"{what}: not a Dask scheduler ({reason})")
    return address


def _recv_exactly(sock: socket.socket, n: int, deadline: float) -> bytes | None:
    """``n`` bytes from ``sock`` before ``deadline`` (TimeoutError after it); None at end of stream."""
    buf = bytearray()
    while len(buf) < n:
        sock.settimeout(max(0.001, deadline - time.monotonic()))
        chunk = sock.recv(n - len(buf))
        if not chunk:
            return None
        buf += chunk
    return bytes(buf)


def _handshake_problem(sock: socket.socket, deadline: float) -> str | None:
    """Why what ``sock`` sends first is not a Dask handshake (None: it is one).  Never quotes it."""
    head = _recv_exactly(sock, 8, deadline)
    if head is None:
        return "it closed the connection without a handshake"
    (nbytes,) = struct.unpack("<Q", head)
    if not 8 <= nbytes <= _HANDSHAKE_MAX:
        return f"its first message does not have Dask's framing: a length of {nbytes} bytes"
    body = _recv_exactly(sock, nbytes, deadline)
    if body is None:
        return "it closed the connection in the middle of its first message"
    (frames,) = struct.unpack("<Q", body[:8])
    if not 1 <= frames <= _FRAMES_MAX or 8 + 8 * frames > nbytes:
        return f"its first message does not have Dask's framing: {frames} frames"
    return None


#: The signals a terminal sends to its whole foreground process group (Ctrl-C; a hang-up).  The
#: client's threads and the LocalCluster's worker processes are started with them blocked, so
#: that only the client's main thread takes them: a worker that took a Ctrl-C would print its own
#: KeyboardInterrupt traceback, one that took a hang-up would die under the running client.  The
#: client stops in order and closes the cluster; SIGTERM stays deliverable (Dask's nanny stops
#: its workers with it).
_CLIENT_ONLY = (signal.SIGINT, signal.SIGHUP)


@contextmanager
def _held_for_children() -> Iterator[None]:
    """Within the block, :data:`_CLIENT_ONLY` blocked in the main thread, so that every thread
    started in it (Dask's event loop, and from it the threads that spawn the workers) and every
    process those start inherit the block; a signal that arrives meanwhile stays pending and is
    handled by the main thread when the block ends, so none is lost."""
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    # multiprocessing's resource tracker, started on first use, unblocks SIGINT in the thread
    # that starts it (it blocks it around its own spawn): start it before the block
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _CLIENT_ONLY)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


@contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None, *, processes: bool = True,
                connect_timeout: float = 10.0, local_directory: str | None = None) -> Iterator[Any]:
    """A Client on ``scheduler`` (checked by :func:`check_scheduler`, given up after
    ``connect_timeout`` seconds) or on an embedded LocalCluster of ``workers`` (default: one per
    core) whose scratch space -- the scheduler's and the workers' -- is below ``local_directory``
    (default: Dask's ``dask-scratch-space`` in the temp directory)."""
    if scheduler is not None:
        check_scheduler(scheduler, connect_timeout)
    n = default_workers() if workers is None else workers
    if n < 1:
        raise ClusterError(f"--workers: must be >= 1, got {n}")
    import dask
    from dask.distributed import Client, LocalCluster

    cluster = None
    scratch = {"temporary-directory": local_directory} if local_directory is not None else {}
    try:
        if scheduler is None:
            # processes: TCP on 127.0.0.1, a free port; threads: in-process transport, no socket at all
            net = {"host": "127.0.0.1", "scheduler_port": 0} if processes else {}
            try:
                # the scheduler's HTTP server (health, metrics; the dashboard when bokeh is installed)
                # always starts: keep it on loopback too, on a free port (None would mean :8787, all interfaces)
                with dask.config.set(scratch), _held_for_children():
                    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=processes,
                                           dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
                                           local_directory=local_directory, **net)
            except (RuntimeError, OSError) as exc:
                raise ClusterError(f"LocalCluster of {n} workers: failed to start: {exc}") from None
            with _held_for_children():
                client = Client(cluster)
        else:
            try:
                with _held_for_children():
                    client = Client(scheduler, timeout=connect_timeout)
            except (OSError, TimeoutError) as exc:
                raise ClusterError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
            except Exception as exc:  # noqa: BLE001 -- a service that passed the probe, yet not Dask's
                raise ClusterError(f"--scheduler {scheduler}: not a Dask scheduler ({type(exc).__name__})") from None
        with client:
            yield client
    finally:
        if cluster is not None:
            cluster.close()
