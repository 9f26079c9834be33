"""File I/O at tmpgen's edge: bounded input, atomic output.

:func:`read_input` reads an input file only if it is a regular file no larger than a limit
(``tmpgen.limits``), so ``ros_map: /dev/zero``, a FIFO or a directory is refused at once and a huge
file is refused before it is parsed.  :func:`write_outputs` writes every file of a stage to a
temporary name in the target directory and renames them into place only once all of them were
written.
"""

from __future__ import annotations

import json
import os
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .errors import InputFileError


def _size(n: int) -> str:
    for unit, f in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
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
    data = read_input(path, limit, what)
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
        raise InputFileError(f"not valid JSON: {exc.msg} at line {exc.lineno}, column {exc.colno}") from None
    except RecursionError:
        raise InputFileError(f"not usable JSON: nested deeper than {NESTING} levels") from None
    except ValueError as exc:  # an integer too long for str -> int
        raise InputFileError(f"not usable JSON: {str(exc)[:120]}") from None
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


def write_outputs(directory: str | Path, files: Mapping[str, str | bytes]) -> list[Path]:
    """Write ``{file name: content}`` into ``directory`` atomically; returns the final paths."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    temps: list[tuple[Path, Path]] = []
    try:
        for name in sorted(files):
            content = files[name]
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=d)
            with os.fdopen(fd, "wb") as fh:
                fh.write(content.encode("utf-8") if isinstance(content, str) else content)
            temps.append((Path(tmp), d / name))
    except BaseException:
        for written, _ in temps:
            written.unlink(missing_ok=True)
        raise
    for written, final in temps:
        os.replace(written, final)
    return [final for _, final in temps]
