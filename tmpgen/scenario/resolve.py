"""Where a scenario's files are: bundled scenarios by name (:func:`bundled_scenarios`,
:func:`resolve_scenario_path`), the paths a file names resolved inside its folder
(:func:`tmpgen.inputs.resolve_inside`), and ``extends:`` chains read and deep-merged with each
field's file recorded (the provenance the reader's messages name)."""

from __future__ import annotations

import difflib
import os
import re
from pathlib import Path
from typing import Any

from .. import limits
from ..errors import InputFileError, ScenarioError, excerpt
from .fields import _join, _Reader
from ..inputs import resolve_inside
from .yamlfile import _read_yaml, load_yaml


def _load_tree(p: Path, chain: tuple[Path, ...]) -> tuple[dict, dict[str, Path]]:
    """The merged document of ``p`` and its ``extends`` ancestors, with each field's file."""
    return _tree_of(_read_yaml(p), p, chain, p.parent)


def _root_of(file: Path, root: Path | None) -> Path | None:
    """The folder ``file``'s paths must stay in: ``root`` (the folder of the scenario the user
    gave: :mod:`tmpgen.inputs`), or None for a bundled file (package data, trusted: its paths are
    only resolved, wherever an installer put -- or linked -- the files)."""
    from importlib.resources import files

    dirs = {Path(os.path.realpath(str(files("tmpgen.scenarios"))))}
    dirs.update(Path(os.path.realpath(f)).parent for f in bundled_scenarios().values())
    real = Path(os.path.realpath(file))
    return None if any(d in real.parents for d in dirs) else root


def _tree_of(data: Any, p: Path, chain: tuple[Path, ...], root: Path | None) -> tuple[dict, dict[str, Path]]:
    """:func:`_load_tree` of the document ``data`` read from ``p``; every ``extends`` inside
    ``root`` (:func:`_root_of`)."""
    root = _root_of(p, root)
    r = _Reader(p.name)
    d = r.mapping(data, "")
    if "extends" not in d:
        return d, _provenance(d, p, "")
    parent_name = d["extends"]
    if not isinstance(parent_name, str) or not parent_name:
        raise r.fail("extends", f"must be the path of a scenario file or a bundled name, got {excerpt(parent_name)}")
    parent = _named(r, "extends", parent_name, p.parent, root, bundled=bundled_scenarios())
    here = p.resolve()
    if parent in (*chain, here):
        cycle = " -> ".join(q.name for q in (*chain, here, parent))
        raise r.fail("extends", f"cycle of extends: {cycle}")
    if not parent.exists() and re.fullmatch(r"[A-Za-z0-9_-]+", parent_name):
        names = sorted(bundled_scenarios())
        hint = difflib.get_close_matches(parent_name, names, n=1)
        did = f"did you mean {excerpt(hint[0])}? " if hint else ""
        raise r.fail("extends", f"{excerpt(parent_name)} is neither a file in the folder nor a bundled scenario "
                                f"({did}bundled: {', '.join(names)})")
    data = _read_named(r, "extends", parent_name, parent, limits.SCENARIO_BYTES, "scenario file")
    base, base_prov = _tree_of(data, parent, (*chain, here), root)
    child = {k: v for k, v in d.items() if k != "extends"}
    return _merge(base, base_prov, child, p, "")


def _named(r: _Reader, field: str, value: str, folder: Path, root: Path | None, *,
           bundled: dict[str, Path] | None = None) -> Path:
    """:func:`tmpgen.inputs.resolve_inside` with its refusal worded against ``field`` of ``r``'s
    file; ``root`` None (a bundled file): resolved without the policy."""
    if root is None:
        if bundled is not None and value in bundled and not (folder / value).is_file():
            return Path(os.path.realpath(bundled[value]))
        return Path(os.path.realpath(folder / value))
    try:
        return resolve_inside(value, folder, root=root, bundled=bundled)
    except InputFileError as exc:
        raise r.fail(field, str(exc)) from None


def _read_named(r: _Reader, field: str, value: str, path: Path, limit: int, what: str, *,
                parse_errors_here: bool = False) -> Any:
    """The YAML document of ``path``, which ``field`` of ``r``'s file names as ``value``: a file
    that cannot be read (missing, a directory, a FIFO, too large, not UTF-8) is reported against
    that field; a parse error names ``path`` itself (a scenario of the ``extends`` chain), or that
    field too with ``parse_errors_here`` (a map_server file)."""
    from ..fileio import read_text

    try:
        text = read_text(path, limit, what)
    except InputFileError as exc:
        why = str(exc)
        if why.startswith("is "):
            raise r.fail(field, f"{excerpt(value)} {why}") from None
        raise r.fail(field, f"cannot read {excerpt(value)}: {why.removeprefix('cannot read file: ')}") from None
    try:
        return load_yaml(text, source=path.name)
    except ScenarioError as exc:
        if not parse_errors_here:
            raise
        raise r.fail(field, f"cannot read {excerpt(value)}: {exc.detail}") from None


def _provenance(value: Any, origin: Path, path: str) -> dict[str, Path]:
    """Every field path of ``value`` (mappings recursively, lists as leaves) -> ``origin``."""
    out: dict[str, Path] = {}
    if isinstance(value, dict):
        for k, v in value.items():
            sub = _join(path, str(k))
            out[sub] = origin
            out.update(_provenance(v, origin, sub))
    return out


def _merge(base: dict, base_prov: dict[str, Path], child: dict, origin: Path,
           path: str) -> tuple[dict, dict[str, Path]]:
    """Deep-merge ``child`` over ``base`` (mappings merged, everything else replaced)."""
    merged = dict(base)
    prov = dict(base_prov)
    for k, v in child.items():
        sub = _join(path, str(k))
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            merged[k], prov = _merge(base[k], prov, v, origin, sub)
        else:
            merged[k] = v
            prov = {q: f for q, f in prov.items()
                    if not q.startswith((f"{sub}.", f"{sub}[", f"{sub}("))}
            prov.update(_provenance(v, origin, sub))
        prov[sub] = origin
    return merged, prov


def bundled_scenarios() -> dict[str, Path]:
    """The scenarios shipped inside the package, by name."""
    from importlib.resources import files

    root = files("tmpgen.scenarios")
    return {Path(str(f)).stem: Path(str(f)) for f in sorted(root.iterdir(), key=lambda f: f.name)
            if f.name.endswith(".yaml")}


def resolve_scenario_path(path: str | Path) -> Path:
    p = Path(path)
    if p.exists() or p.suffix:
        return p
    bundled = bundled_scenarios()
    if str(path) in bundled:
        return bundled[str(path)]
    return p
