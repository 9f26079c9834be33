"""The keeper: a small process between tmpgen and the planner, so that nothing the planner
starts outlives the run (:func:`tmpgen.planners.runner.run_planner` runs it).

Why: the runner kills the planner's process group, but a process that calls ``setsid`` (a
``setsid sleep 1000 &`` in a wrapper script, a daemonising helper) leaves the group and the
session, and on the planner's exit it is re-parented to init, out of reach.  The keeper makes
itself a child subreaper (Linux ``prctl(PR_SET_CHILD_SUBREAPER)``): every orphan among the
planner's descendants is re-parented to the keeper instead, so the keeper can see it (its
children in ``/proc``) and kill it.  Tracking descendants by polling ``/proc`` while they run
would miss a short-lived parent; a subreaper misses nothing.  A cgroup would too, but needs
privileges or systemd.

Protocol (``python -I -S keeper.py STATUS_FD CLEANUP CWD CMD...``; it imports nothing of tmpgen):

* It starts ``CMD`` in a new session (the planner's pid is its process-group id) in ``CWD``,
  stdin ``/dev/null``, with ``PR_SET_PDEATHSIG = SIGKILL`` (the planner dies with the keeper),
  its stdout and stderr the keeper's own (tmpgen's pipes; the keeper then points its own at
  ``/dev/null``, so the pipes close when the planner's processes are gone).
* On the status pipe ``STATUS_FD`` it writes ``pid N`` (or ``error REASON`` when ``CMD`` cannot
  start), and, once the planner has exited and every remaining descendant (its group and every
  orphan) is SIGKILLed and reaped, ``exit RETURNCODE`` (negative: killed by that signal).
* Its stdin is a pipe from tmpgen.  One byte means tmpgen is done with the run; end of file
  without it means tmpgen died (SIGKILL, the OOM killer): the keeper then kills the planner's
  group and every descendant and removes ``CLEANUP`` (the run's temporary directory).
"""

from __future__ import annotations

import os
import selectors
import shutil
import signal
import subprocess
import sys
import time
from typing import Any, Callable

_PR_SET_PDEATHSIG = 1
_PR_SET_CHILD_SUBREAPER = 36


def _prctl() -> Callable[..., Any] | None:
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl  # type: ignore[no-any-return]
    except (OSError, AttributeError, ImportError):  # not Linux
        return None


def children(me: int) -> list[int]:
    """The pids whose parent is ``me`` (``/proc``; an empty list without it)."""
    try:
        with open(f"/proc/{me}/task/{me}/children") as fh:
            return [int(x) for x in fh.read().split()]
    except OSError:
        pass
    out = []
    for name in os.listdir("/proc") if os.path.isdir("/proc") else ():
        if name.isdigit():
            try:
                with open(f"/proc/{name}/stat") as fh:
                    if int(fh.read().rsplit(")", 1)[1].split()[1]) == me:
                        out.append(int(name))
            except (OSError, ValueError, IndexError):
                pass
    return out


def _reap() -> None:
    while True:
        try:
            pid, _ = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return


def kill_all(proc: subprocess.Popen, me: int, limit: float = 10.0) -> None:
    """SIGKILL the planner's group and every child of the keeper (orphans re-parented to it, and
    theirs in turn), reaping them, until none is left (or ``limit`` seconds passed)."""
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except OSError:
        pass
    end = time.monotonic() + limit
    while time.monotonic() < end:
        if proc.returncode is None:
            proc.poll()
        _reap()
        kids = [k for k in children(me) if k != proc.pid or proc.returncode is None]
        if not kids and proc.returncode is not None:
            return
        for k in kids:
            try:
                os.kill(k, signal.SIGKILL)
            except OSError:
                pass
        time.sleep(0.005)


def _say(status: Any, line: str) -> bool:
    """Write ``line`` on the status pipe; False when tmpgen is gone (its end closed: EPIPE)."""
    try:
        status.write(line)
        return True
    except OSError:
        return False


def main(argv: list[str]) -> int:
    status = os.fdopen(int(argv[1]), "w", buffering=1)
    cleanup, cwd, cmd = argv[2], argv[3] or None, argv[4:]
    me = os.getpid()
    prctl = _prctl()
    if prctl is not None:
        prctl(_PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)

    def preexec() -> None:
        if prctl is not None:
            prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        if os.getppid() != me:  # the keeper died between fork and prctl
            os._exit(137)

    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, cwd=cwd, start_new_session=True, preexec_fn=preexec)
    except OSError as exc:
        _say(status, f"error {exc.strerror or exc}\n")
        return 0
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)
    # tmpgen killed while the planner started: the status pipe is broken before its stdin says so
    died = not _say(status, f"pid {proc.pid}\n")
    sel = selectors.DefaultSelector()
    sel.register(0, selectors.EVENT_READ)
    while not died and proc.poll() is None:
        if sel.select(0.05):
            try:
                data = os.read(0, 1)
            except OSError:
                data = b""
            if not data:  # tmpgen died
                died = True
                break
            sel.unregister(0)
    kill_all(proc, me)
    if not died:
        died = not _say(status, f"exit {proc.returncode}\n")
        try:
            status.close()
        except OSError:
            died = True
        try:
            died = died or not os.read(0, 1)
        except OSError:
            died = True
    if died and cleanup:
        shutil.rmtree(cleanup, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
