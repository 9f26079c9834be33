"""The field-path aware accessors every part of the scenario reader uses (:class:`_Reader`):
each check raises a :class:`~tmpgen.errors.ScenarioError` naming the file (the one of the
``extends`` chain that set the field), the field path and the value."""

from __future__ import annotations

import difflib
import math
import re
from pathlib import Path
from typing import Any

from .. import limits
from ..errors import NameError_, ScenarioError, excerpt
from ..inputs import describe
from ..names import Name
from .types import Point


class _Reader:
    """Field-path aware accessors that raise ScenarioError with file, path and value.

    ``provenance`` maps field paths (``sensor``, ``sensor.range``, ``landmarks``...) to the file
    that set them (see ``extends``); an error names the file of the longest matching path, so a
    bad value inherited from a base scenario is reported against the base file.
    """

    def __init__(self, source: str, provenance: dict[str, Path] | None = None):
        self.source = source
        self.provenance = provenance or {}

    def origin(self, path: str) -> Path | None:
        """The file that set field ``path`` (or the closest enclosing field), if known."""
        best: str | None = None
        for key in self.provenance:
            if path == key or path.startswith((f"{key}.", f"{key}[", f"{key}(")):
                if best is None or len(key) > len(best):
                    best = key
        return None if best is None else self.provenance[best]

    def fail(self, path: str, message: str) -> ScenarioError:
        origin = self.origin(path) if path else None
        return ScenarioError(origin.name if origin is not None else self.source, path, message)

    def mapping(self, value: Any, path: str, *, allowed: set[str] | None = None, whole_file: bool = False) -> dict:
        if not isinstance(value, dict):
            if not path or whole_file:  # a whole file's contents: described, never quoted
                raise self.fail(path, f"the top level must be a mapping of fields, got {describe(value)}")
            raise self.fail(path, f"must be a mapping, got {excerpt(value)}")
        bad_keys = sorted((k for k in value if not isinstance(k, str)), key=repr)
        if bad_keys:
            raise self.fail(path, f"field names must be strings, got {excerpt(bad_keys[0])}")
        if allowed is not None:
            unknown = sorted(set(value) - allowed)
            if unknown:
                hint = difflib.get_close_matches(unknown[0], sorted(allowed), n=1)
                did = f"did you mean {excerpt(hint[0])}? " if hint else ""
                key = _short_key(unknown[0])
                raise self.fail(
                    f"{path}.{key}" if path else key,
                    f"unknown field ({did}allowed: {', '.join(sorted(allowed))})",
                )
        return value

    def required(self, d: dict, key: str, path: str) -> Any:
        if key not in d or d[key] is None:
            raise self.fail(_join(path, key), "is required")
        return d[key]

    def number(self, value: Any, path: str, *, gt: float | None = None, ge: float | None = None,
               le: float | None = None, lt: float | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(path, f"must be a number, got {excerpt(value)}{_yaml_float_hint(value)}")
        try:
            v = float(value)
        except OverflowError:  # an integer beyond float range (YAML ints are unbounded)
            raise self.fail(path, f"must be finite, got {excerpt(value)}") from None
        if not math.isfinite(v):
            raise self.fail(path, f"must be finite, got {excerpt(value)}")
        if gt is not None and not v > gt:
            raise self.fail(path, f"must be > {_fmt(gt)}, got {_fmt(value)}")
        if ge is not None and not v >= ge:
            raise self.fail(path, f"must be >= {_fmt(ge)}, got {_fmt(value)}")
        if lt is not None and not v < lt:
            raise self.fail(path, f"must be < {_fmt(lt)}, got {_fmt(value)}")
        if le is not None and not v <= le:
            raise self.fail(path, f"must be <= {_fmt(le)}, got {_fmt(value)}")
        return v

    def integer(self, value: Any, path: str, *, ge: int | None = None, le: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(path, f"must be an integer, got {excerpt(value)}")
        if ge is not None and value < ge:
            raise self.fail(path, f"must be >= {ge}, got {excerpt(value)}")
        if le is not None and value > le:
            raise self.fail(path, f"must be <= {le}, got {excerpt(value)}")
        return value

    def vector(self, value: Any, path: str, n: int, *, bound: float | None = None) -> tuple[float, ...]:
        """``n`` finite numbers, each at most ``bound`` in magnitude when given."""
        if not isinstance(value, (list, tuple)) or len(value) != n:
            raise self.fail(path, f"must be a list of {n} numbers, got {excerpt(value)}")
        lo = None if bound is None else -bound
        return tuple(self.number(v, f"{path}[{i}]", ge=lo, le=bound) for i, v in enumerate(value))

    def name(self, value: Any, path: str) -> Name:
        try:
            return Name(value, what="name")
        except NameError_ as exc:
            raise self.fail(path, str(exc).removeprefix("name: ")) from None

    def points(self, value: Any, path: str, *, min_len: int = 3) -> tuple[Point, ...]:
        if not isinstance(value, (list, tuple)) or len(value) < min_len:
            raise self.fail(path, f"must be a list of at least {min_len} [x, y] points, got {excerpt(value)}")
        return tuple(self.vector(p, f"{path}[{i}]", 2, bound=limits.COORDINATE)  # type: ignore[misc]
                     for i, p in enumerate(value))


_SCI = re.compile(r"([-+]?[0-9]+)(\.[0-9]*)?([eE])([-+]?)([0-9]+)")  # with fullmatch


def _yaml_float_hint(value: Any) -> str:
    """YAML 1.1 (PyYAML) reads ``1e-7`` and ``1.0e300`` as text: it wants a dot in the mantissa
    and a sign in the exponent.  The spelling it reads as the number the user meant, or ''."""
    m = _SCI.fullmatch(value.strip()) if isinstance(value, str) else None
    if m is None:
        return ""
    whole, frac, e, sign, exp = m.groups()
    return f" (YAML reads {value.strip()} as text: write {whole}{frac or '.0'}{e}{sign or '+'}{exp})"


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _short_key(key: str) -> str:
    """A field name as it may appear in a field path of a message (cut when absurdly long)."""
    from ..limits import EXCERPT

    return key if len(key) <= EXCERPT else key[:EXCERPT] + "..."


def _fmt(v: Any) -> str:
    if isinstance(v, float) and v.is_integer() and abs(v) < 1e15:
        return str(int(v))
    return excerpt(v) if not isinstance(v, str) else str(v)
