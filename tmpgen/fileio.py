"""File I/O at tmpgen's edge: bounded input, atomic output.

:func:`read_input` reads an input file only if it is a regular file no larger than a limit
(``tmpgen.limits``), so ``ros_map: /dev/zero``, a FIFO or a directory is refused at once and a huge
file is refused before it is parsed.  :func:`write_outputs` writes every file of a stage to a
temporary name in the target directory and renames them into place only once all of them were
written (all or nothing: a failed rename puts the previous set back).  :func:`output_directory`
locks a directory a run writes, :func:`source_directory` one it reads (:func:`held_directories`
both at once).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import secrets
import stat
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

from .errors import InputFileError, OutputError


def _size(n: int) -> str:
    for unit, f in (("TiB", 1 << 40), ("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n} bytes"


def _kind(mode: int) -> str:
    for test, what in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return "not a regular file"


def read_input(path: str | Path, limit: int, what: str = "file") -> bytes:
    """The bytes of ``path``, refused (:class:`~tmpgen.errors.InputFileError`, its message the bare
    reason) unless it is a regular file of at most ``limit`` bytes.

    The file is opened non-blocking (a FIFO cannot block the open), checked with ``fstat`` on the
    open descriptor (no race between check and read), and read up to ``limit + 1`` bytes (files
    whose size ``stat`` does not know, as in /proc, are bounded too).
    """
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise InputFileError(f"cannot read file: {exc.strerror or exc}") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise InputFileError(f"is {_kind(st.st_mode)}, not a {what}")
        if st.st_size > limit:
            raise InputFileError(f"is {_size(st.st_size)}, larger than the {_size(limit)} limit for a {what}")
        chunks, total = [], 0
        while total <= limit:
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:
            raise InputFileError(f"is larger than the {_size(limit)} limit for a {what}")
        return b"".join(chunks)
    except OSError as exc:
        raise InputFileError(f"cannot read file: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def read_text(path: str | Path, limit: int, what: str = "file") -> str:
    """:func:`read_input` decoded as UTF-8 (refused with ``is not UTF-8 text`` otherwise)."""
    return decode_text(read_input(path, limit, what))


def decode_text(data: bytes) -> str:
    """``data`` as UTF-8 text; :class:`~tmpgen.errors.InputFileError` ``is not UTF-8 text`` otherwise."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputFileError(f"is not UTF-8 text (byte {exc.start})") from None


def read_json(path: str | Path, limit: int, what: str = "JSON file") -> Any:
    """A JSON document read with :func:`read_text`; parse errors, nesting beyond
    ``limits.NESTING`` and integers too long to convert are :class:`InputFileError` too."""
    from .limits import NESTING

    text = read_text(path, limit, what)
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputFileError(f"is not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
    except RecursionError:
        raise InputFileError(f"is not usable JSON: nested deeper than {NESTING} levels") from None
    except ValueError as exc:  # an integer too long for str -> int
        raise InputFileError(f"is not usable JSON: {str(exc)[:120]}") from None
    _check_depth(data, NESTING)
    return data


def _check_depth(data: Any, limit: int) -> None:
    stack = [(data, 1)]
    while stack:
        v, d = stack.pop()
        if d > limit:
            raise InputFileError(f"is nested deeper than {limit} levels")
        if isinstance(v, dict):
            stack.extend((x, d + 1) for x in v.values())
        elif isinstance(v, list):
            stack.extend((x, d + 1) for x in v)


# --------------------------------------------------------------------------- output directories

#: What each stage writes into a directory.  A stage's outputs replace the previous run's files of
#: that stage *and* of every later stage as a whole (docs/solve.md, "Output directories"): a new
#: build removes an old plan and result, a new result removes old plots.
BUILD_FILES = ("domain.pddl", "problem.pddl", "names.json", "roadmap.json",
               "ground/domain.pddl", "ground/problem.pddl", "ground/actions.json")
RESULT_FILES = ("result.json", "plan.pddl", "enhsp.log", "relaxed/plan.pddl", "relaxed/relaxed.json",
                "suggested/suggestion.json", "suggested/landmarks.yaml", "suggested/plan.pddl")
PLOT_FILES = ("plan.png", "plan.svg", "trace.png", "trace.svg")
#: What ``tmpgen simulate`` writes.
SIMULATE_FILES = ("simulate.json", "simulate.png")
#: Everything made from a plan after the solve (``tmpgen plot``, ``tmpgen simulate``).
DERIVED_FILES = PLOT_FILES + SIMULATE_FILES
#: What ``tmpgen sample`` writes; it replaces a build of another roadmap and all made from it.
SAMPLE_FILES = ("roadmap.json", "roadmap.png")
#: Published after every other file of a set: a plan is never on disk before the result.json
#: that describes it.
PUBLISHED_LAST = ("plan.pddl",)


def _output_error(path: Path, exc: OSError, what: str = "cannot write") -> OutputError:
    if isinstance(exc, FileExistsError) and path.is_symlink() and not path.exists():
        return OutputError(f"{path}: is a dangling symbolic link")
    if isinstance(exc, (FileExistsError, NotADirectoryError)) and not path.is_dir():
        bad = next((q for q in (path, *path.parents) if q.exists() and not q.is_dir()), None)
        if bad is not None:
            return OutputError(f"{path}: {what}: {bad} is not a directory")
    return OutputError(f"{path}: {what}: {exc.strerror or exc}")


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def publish(directory: str | Path, files: Mapping[str, str | bytes], *, replaces: Iterable[str] = ()) -> list[Path]:
    """Write ``{relative name: content}`` into ``directory`` as one set, all or nothing.

    Every target is checked first (one that is a directory is refused before anything is
    written); every file is then written in full to a temporary name beside its final one (an
    OS error -- disk full, read-only file system, a path under a file -- removes every temporary
    file and raises :class:`~tmpgen.errors.OutputError`, one line, the directory as it was);
    then the files of ``replaces`` that are not in ``files`` are removed (a previous run's outputs
    that this set supersedes), and the temporary files are renamed into place, those of
    :data:`PUBLISHED_LAST` last.  The old files are kept under backup names (hard links) until the
    last rename succeeded: a rename that fails puts every replaced and removed file back, so no
    file of the new set is visible beside the old ones.  Files get the mode a plain ``open``
    would give them (``0o666`` minus the umask).  Returns the final paths in ``files``' sorted
    order.
    """
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise _output_error(d, exc, "cannot create the output directory") from None
    check_replaceable(d, files)
    mode = 0o666 & ~_umask()
    temps: list[tuple[Path, Path]] = []
    try:
        for name in sorted(files):
            final = d / name
            try:
                final.parent.mkdir(parents=True, exist_ok=True)
                fd, tmp_name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp", dir=final.parent)
            except OSError as exc:
                raise _output_error(final, exc) from None
            temps.append((Path(tmp_name), final))
            content = files[name]
            try:
                with os.fdopen(fd, "wb") as fh:
                    os.fchmod(fh.fileno(), mode)
                    fh.write(content.encode("utf-8") if isinstance(content, str) else content)
            except OSError as exc:
                raise _output_error(final, exc) from None
    except BaseException:
        for written, _ in temps:
            written.unlink(missing_ok=True)
        raise
    new = {str(Path(n)) for n in files}
    stale = [d / name for name in replaces if str(Path(name)) not in new]
    with _signals_held(), _publish_errors(d, temps):
        _commit(stale, sorted(temps, key=lambda t: (t[1].name in PUBLISHED_LAST, str(t[1]))))
    for path in stale:  # an emptied subdirectory of the old set (ground/) goes with it
        if path.parent != d and path.parent.is_dir() and not any(path.parent.iterdir()):
            with contextlib.suppress(OSError):
                path.parent.rmdir()
    return [final for _, final in temps]


def check_replaceable(directory: str | Path, names: Iterable[str]) -> None:
    """Refuse (:class:`~tmpgen.errors.OutputError`) when a file of ``names`` in ``directory``
    could not be replaced: it is a directory.  :func:`publish` checks its set before writing; a
    run checks what it may publish before the work (``tmpgen solve`` before the planner)."""
    for name in names:
        final = Path(directory) / name
        if final.is_dir() and not final.is_symlink():
            raise OutputError(f"{final}: cannot publish the outputs: it is a directory (remove it, or choose "
                              "another -o)")


def _backup(path: Path) -> Path | None:
    """A hard link to ``path`` (a file or a symbolic link) under a fresh hidden name beside it, or
    None when there is nothing at ``path``.  Linking (not renaming) keeps ``path`` in place until
    the new file replaces it atomically."""
    if not (path.is_file() or path.is_symlink()):
        return None
    while True:
        bak = path.with_name(f".{path.name}.{secrets.token_hex(4)}.old.tmp")
        try:
            os.link(path, bak, follow_symlinks=False)
            return bak
        except FileExistsError:
            continue
        except OSError:  # a file system without hard links: a copy does
            import shutil

            shutil.copy2(path, bak, follow_symlinks=False)
            return bak


def _commit(stale: list[Path], renames: list[tuple[Path, Path]]) -> None:
    """Remove ``stale`` and rename each ``(temporary, final)`` into place; on an OS error, undo
    what was done (the old files back from their backups, new files removed) and re-raise."""
    undo: list[tuple[Path | None, Path]] = []  # (backup or None: the path did not exist, path)
    backups: list[Path] = []
    try:
        for path in stale:
            bak = _backup(path)
            if bak is None:
                continue
            backups.append(bak)
            undo.append((bak, path))
            path.unlink()
        for written, final in renames:
            bak = _backup(final)
            if bak is not None:
                backups.append(bak)
            undo.append((bak, final))
            os.replace(written, final)
    except BaseException:
        for bak, path in reversed(undo):
            with contextlib.suppress(OSError):
                if bak is not None:
                    os.replace(bak, path)
                else:
                    path.unlink(missing_ok=True)
        for bak in backups:
            bak.unlink(missing_ok=True)
        raise
    for bak in backups:
        with contextlib.suppress(OSError):
            bak.unlink()


@contextlib.contextmanager
def _publish_errors(d: Path, temps: list[tuple[Path, Path]]) -> Iterator[None]:
    try:
        yield
    except OSError as exc:
        for written, _ in temps:
            written.unlink(missing_ok=True)
        raise _output_error(d, exc, "cannot publish the outputs") from None


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP held back (delivered right after) while a set is renamed into
    place, so an interrupt cannot leave half of the new set beside half of the old one."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _lock(fd: int, d: Path, op: int) -> None:
    import fcntl

    try:
        fcntl.flock(fd, op | fcntl.LOCK_NB)
    except BlockingIOError:
        raise OutputError(f"{d}: another tmpgen run is writing into this directory (wait for it, "
                          "or choose another -o)") from None


@contextlib.contextmanager
def output_directory(directory: str | Path) -> Iterator[Path]:
    """Hold ``directory`` for one run: created if missing, locked against other tmpgen runs
    (``flock`` on the directory itself: nothing is added to it, and the lock dies with the
    process), and removed again if this run created it and leaves it empty (an error before
    anything was published leaves the file system as it was).

    A second run into a locked directory is refused at once with
    :class:`~tmpgen.errors.OutputError`, before it writes anything; so is a run into a directory
    another run reads (:func:`source_directory`).
    """
    import fcntl

    d = Path(directory)
    created = not d.exists() and not d.is_symlink()
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd = os.open(d, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise _output_error(d, exc, "cannot create the output directory") from None
    try:
        _lock(fd, d, fcntl.LOCK_EX)
        try:
            yield d
        finally:
            if created:
                with contextlib.suppress(OSError):
                    d.rmdir()  # only if empty
    finally:
        os.close(fd)


@contextlib.contextmanager
def source_directory(directory: str | Path) -> Iterator[Path]:
    """Hold an existing ``directory`` that a run reads (a solved build that ``plot`` or
    ``simulate`` draws from): a shared ``flock``, so readers run side by side, but a run that
    writes into it (:func:`output_directory`) cannot replace the plan while it is read, and a
    reader is refused while such a run holds it.  Nothing is created."""
    import fcntl

    d = Path(directory)
    try:
        fd = os.open(d, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise OutputError(f"{d}: cannot read the directory: {exc.strerror or exc}") from None
    try:
        _lock(fd, d, fcntl.LOCK_SH)
        yield d
    finally:
        os.close(fd)


@contextlib.contextmanager
def held_directories(source: str | Path, output: str | Path) -> Iterator[Path]:
    """``source`` read and ``output`` written by one run: :func:`output_directory` on ``output``
    and, when it is another directory, :func:`source_directory` on ``source`` (source first, so
    a run whose output is locked has read nothing).  Yields the output directory."""
    src, out = Path(source), Path(output)
    with contextlib.ExitStack() as stack:
        same = out.exists() and src.exists() and os.path.samefile(src, out)
        if not same:
            stack.enter_context(source_directory(src))
        yield stack.enter_context(output_directory(out))


def file_digest(path: str | Path) -> str:
    """The SHA-256 of a file's bytes, as hex (``""`` when it cannot be read): what a derived file
    records of the plan it was made from."""
    try:
        with open(path, "rb") as fh:
            return hashlib.file_digest(fh, "sha256").hexdigest()
    except OSError:
        return ""


def write_outputs(directory: str | Path, files: Mapping[str, str | bytes]) -> list[Path]:
    """Write ``{file name: content}`` into ``directory`` atomically (:func:`publish`, replacing
    nothing else); returns the final paths."""
    return publish(directory, files)
