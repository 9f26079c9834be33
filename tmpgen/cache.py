"""A content-hash cache of expensive build results (numpy arrays), shared by every run of a user.

What is cached is named by a *kind* (``"chance"``) and a key, the SHA-256 of everything the result
is computed from (inputs and the source of the code that computes it), so an entry is never stale:
a changed input or a changed tmpgen is another key.  Where:

* ``$TMPGEN_CACHE_DIR`` when set, else ``$XDG_CACHE_HOME/tmpgen`` (``~/.cache/tmpgen`` when
  ``XDG_CACHE_HOME`` is unset or empty), one ``.npz`` file per entry under ``KIND/``;
* ``TMPGEN_CACHE=0`` (or ``off``, ``no``, ``false``) disables it, and so does :func:`disabled`
  (``tmpgen build|solve --no-cache``).

Safety: an entry is written to a temporary file in the same directory and renamed over its name
(``os.replace``, atomic on POSIX), so a reader sees a whole entry or none, and two runs that
compute the same entry at once each publish a whole, equal file.  An entry that cannot be read
(truncated, not an npz, missing arrays) is ignored: the caller recomputes and overwrites it.  A
cache that cannot be written (read-only, full disk) is skipped silently: caching never fails a
build.
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import os
import tempfile
import zipfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

import numpy as np

__all__ = ["cache_dir", "disabled", "digest", "load", "store", "source_digest"]

_OFF = {"0", "off", "no", "false"}
_enabled: contextvars.ContextVar[bool] = contextvars.ContextVar("tmpgen_cache_enabled", default=True)


def cache_dir() -> Path | None:
    """The cache's root directory, or None when the cache is off."""
    if not _enabled.get() or os.environ.get("TMPGEN_CACHE", "").strip().lower() in _OFF:
        return None
    if os.environ.get("TMPGEN_CACHE_DIR"):
        return Path(os.environ["TMPGEN_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "tmpgen"


@contextlib.contextmanager
def disabled() -> Iterator[None]:
    """Within the block, nothing is read from or written to the cache."""
    token = _enabled.set(False)
    try:
        yield
    finally:
        _enabled.reset(token)


def digest(*parts: bytes | str) -> str:
    """SHA-256 (hex) of ``parts``, each length-prefixed (no two part lists collide)."""
    h = hashlib.sha256()
    for p in parts:
        b = p.encode() if isinstance(p, str) else p
        h.update(len(b).to_bytes(8, "little") + b)
    return h.hexdigest()


def source_digest(files: Iterable[str | os.PathLike[str]]) -> str:
    """SHA-256 of the bytes of ``files`` (the modules a cached result is computed by)."""
    return digest(*(Path(f).read_bytes() for f in files))


def _path(kind: str, key: str) -> Path | None:
    root = cache_dir()
    return None if root is None else root / kind / f"{key}.npz"


def load(kind: str, key: str, names: Iterable[str]) -> dict[str, np.ndarray] | None:
    """The arrays ``names`` of entry ``key``, or None (cache off, no entry, or an entry that cannot
    be read whole: then it is ignored, and the caller's :func:`store` replaces it)."""
    p = _path(kind, key)
    if p is None or not p.is_file():
        return None
    try:
        with np.load(p, allow_pickle=False) as z:
            return {n: np.array(z[n]) for n in names}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None


def store(kind: str, key: str, arrays: Mapping[str, np.ndarray]) -> None:
    """Write entry ``key`` atomically (temporary file, then rename); silently nothing when the cache
    is off or cannot be written."""
    p = _path(kind, key)
    if p is None:
        return
    tmp = None
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{key[:16]}-", suffix=".tmp", dir=p.parent)
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **dict(arrays))  # type: ignore[arg-type]
        os.replace(tmp, p)
        tmp = None
    except OSError:
        pass
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
