"""Atomic output: nothing half-written after an error.

:func:`write_outputs` writes every file of a stage to a temporary name in the target directory
and renames them into place only once all of them were written.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path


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
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
        raise
    for tmp, final in temps:
        os.replace(tmp, final)
    return [final for _, final in temps]
