"""Scenario and map_server files as YAML, read strictly (:func:`load_yaml`, :class:`_StrictLoader`):
safe tags only, no duplicate keys, bounded nesting and alias expansion, every failure a
:class:`~tmpgen.errors.ScenarioError` naming the file."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from .. import limits
from ..errors import InputFileError, ScenarioError, excerpt


def _read_yaml(p: Path, *, limit: int = limits.SCENARIO_BYTES, what: str = "scenario file") -> Any:
    """A YAML file read with :func:`load_yaml` (``limit`` bytes at most, a regular file)."""
    from ..fileio import read_text

    try:
        text = read_text(p, limit, what)
    except InputFileError as exc:
        raise ScenarioError(p.name, "", str(exc)) from None
    return load_yaml(text, source=p.name)


def load_yaml(text: str, *, source: str) -> Any:
    """Parse one YAML document with :class:`_StrictLoader`: safe tags only, no duplicate keys, at
    most ``limits.NESTING`` levels and ``limits.YAML_NODES`` nodes with every alias expanded,
    no recursive alias.  Every failure is a :class:`ScenarioError` naming ``source``."""
    try:
        return yaml.load(text, Loader=_StrictLoader)  # noqa: S506 -- a SafeLoader subclass
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = str(getattr(exc, "problem", None) or exc)
        raise ScenarioError(source, "", f"not valid YAML{where}: {problem[:200]}") from None
    except ValueError as exc:  # Python refuses str -> int beyond 4300 digits
        if "digits" in str(exc):
            raise ScenarioError(source, "", "not usable YAML: an integer of more than 4300 digits") from None
        raise ScenarioError(source, "", f"not usable YAML: {str(exc)[:200]}") from None


class _StrictLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses duplicate keys (PyYAML silently keeps the last one), deep
    nesting (its composer recurses once per level) and documents whose aliases expand beyond
    ``limits.YAML_NODES`` nodes (a kilobyte of nested aliases can stand for 10^9 nodes: PyYAML
    shares them, but every walk over the data -- the ``extends`` provenance, a message quoting a
    value -- would expand them)."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > limits.NESTING:
                raise yaml.composer.ComposerError(None, None, f"nested deeper than {limits.NESTING} levels",
                                                  self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def get_single_node(self) -> Any:
        node = super().get_single_node()
        if node is not None:
            _check_expansion(node)
        return node


def _check_expansion(root: yaml.Node) -> None:
    """Count the nodes of ``root`` with aliases expanded (each shared node counted once per use,
    memoised: linear in the composed graph), refusing recursive aliases."""
    size: dict[int, int] = {}
    active: set[int] = set()
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]

    def children(n: yaml.Node) -> list[yaml.Node]:
        if isinstance(n, yaml.SequenceNode):
            return list(n.value)
        if isinstance(n, yaml.MappingNode):
            return [x for kv in n.value for x in kv]
        return []

    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            active.discard(key)
            size[key] = 1 + sum(size[id(c)] for c in children(node))
            if size[key] > limits.YAML_NODES:
                raise yaml.composer.ComposerError(
                    None, None, f"aliases expand to more than {limits.YAML_NODES} nodes", node.start_mark)
            continue
        if key in size:
            continue
        if key in active:
            raise yaml.composer.ComposerError(None, None, "recursive alias (a node containing itself)",
                                              node.start_mark)
        active.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in children(node) if id(c) not in size)


def _construct_mapping(loader: _StrictLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    loader.flatten_mapping(node)
    out: dict = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in out
        except TypeError:  # unhashable key: let the field checks report it
            raise yaml.constructor.ConstructorError(
                None, None, f"unhashable field name {excerpt(key)}", key_node.start_mark) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate field {excerpt(key)}", key_node.start_mark)
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_StrictLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)
