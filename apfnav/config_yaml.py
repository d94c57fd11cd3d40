"""Line-aware YAML loading, ``--set`` overrides and located error messages.

The experiment config is validated by pydantic (:mod:`apfnav.config`); this
module supplies what pydantic does not know: where in the file each key was
written. YAML is *composed* (``yaml.compose``) into nodes whose ``start_mark``
carries the line, and converted into plain Python data alongside a table
``key path -> line`` for every mapping key and sequence item. A pydantic error
``loc`` is then mapped to the line of its longest prefix that exists in the
file, so a message reads ``configs/x.yaml:12: nav.max_speed_m_s: ...``.

Inputs are bounded before anything grows with them: at most
:data:`MAX_CONFIG_BYTES` bytes, nesting at most :data:`MAX_DEPTH` levels
(checked on the parser's event stream, which is iterative: PyYAML's composer
recurses), and at most :data:`MAX_VALUES` values after alias expansion (counted
on the composed node graph with memoisation, so an alias bomb is refused in
time linear in its text, before it is expanded).

Overrides (``--set key.path=value``) are applied to the plain data before
validation; errors at or below an overridden path are reported as
``--set key.path: ...`` instead of a file line.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from apfnav.errors import InputError

Loc = tuple[str | int, ...]

MAX_CONFIG_BYTES = 1 << 20
"""Largest config file (bytes)."""
MAX_DEPTH = 64
"""Deepest nesting of mappings and sequences."""
MAX_VALUES = 100_000
"""Most values (scalars, mappings, sequences) after alias expansion."""


@dataclass
class SourceMap:
    """Where each key path came from.

    Attributes
    ----------
    file: the config file as given by the user (used verbatim in messages).
    lines: key path -> 1-based line of the key (mappings) or item (sequences).
    overrides: key paths set from the command line (``--set``).
    """

    file: str
    lines: dict[Loc, int] = field(default_factory=dict)
    overrides: dict[Loc, str] = field(default_factory=dict)

    def locate(self, loc: Sequence[str | int]) -> str:
        """Prefix for a message about ``loc``: ``'file:LINE: '`` or ``'--set path: '``."""
        loc = tuple(loc)
        for n in range(len(loc), -1, -1):
            if loc[:n] in self.overrides:
                return f"--set {self.overrides[loc[:n]]}: "
        for n in range(len(loc), -1, -1):
            if loc[:n] in self.lines:
                return f"{self.file}:{self.lines[loc[:n]]}: "
        return f"{self.file}: "


def dotted(loc: Iterable[str | int]) -> str:
    """``('nav', 'controller', 'k_att')`` -> ``'nav.controller.k_att'``."""
    return ".".join(str(p) for p in loc)


def _node_to_data(node: yaml.Node, path: Loc, lines: dict[Loc, int], file: str) -> Any:
    """Convert a composed YAML node to plain data, recording key lines."""
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        for key_node, value_node in node.value:
            key = yaml.safe_load(yaml.serialize(key_node)) if not isinstance(
                key_node, yaml.ScalarNode) else key_node.value
            line = key_node.start_mark.line + 1
            if not isinstance(key, str):
                raise InputError(f"{file}:{line}: {dotted(path) or '<top>'}: keys must be "
                                 f"strings, got {key!r}")
            if key in out:
                raise InputError(f"{file}:{line}: {dotted(path + (key,))}: duplicate key "
                                 f"(first on line {lines[path + (key,)]})")
            lines[path + (key,)] = line
            out[key] = _node_to_data(value_node, path + (key,), lines, file)
        return out
    if isinstance(node, yaml.SequenceNode):
        items = []
        for i, item in enumerate(node.value):
            lines[path + (i,)] = item.start_mark.line + 1
            items.append(_node_to_data(item, path + (i,), lines, file))
        return items
    # Scalar: let the safe constructor resolve its tag (int, float, bool, null, str).
    return yaml.SafeLoader.construct_object(_SCALAR_LOADER, node, deep=True)


_SCALAR_LOADER = yaml.SafeLoader("")


def load_yaml_with_lines(path: str | Path) -> tuple[dict[str, Any], SourceMap]:
    """Read a YAML mapping and the line of every key.

    Raises
    ------
    InputError
        Missing/unreadable file, YAML syntax error (with its line), or a top
        level that is not a mapping.
    """
    shown = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{shown}: no such config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{shown}: cannot read config file: {exc}") from None
    src = SourceMap(shown)
    if len(text) > MAX_CONFIG_BYTES:
        raise InputError(f"{shown}: config file larger than {MAX_CONFIG_BYTES >> 20} MiB")
    try:
        check_bounds(text, shown)
        node = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"{shown}:{mark.line + 1}" if mark is not None else shown
        problem = getattr(exc, "problem", None) or str(exc)
        raise InputError(f"{where}: invalid YAML: {problem}") from None
    if node is None:
        return {}, src
    if not isinstance(node, yaml.MappingNode):
        raise InputError(f"{shown}:{node.start_mark.line + 1}: the config must be a mapping "
                         f"of sections (world, robot, nav, ...)")
    expanded_size(node, shown)
    try:
        data = _node_to_data(node, (), src.lines, shown)
    except yaml.YAMLError as exc:
        raise InputError(f"{shown}: invalid YAML: {exc}") from None
    return data, src


def check_bounds(text: str, shown: str, max_depth: int = MAX_DEPTH) -> None:
    """Refuse YAML nested deeper than ``max_depth``
    (:func:`apfnav.nav.maps.yaml_bounds_problem`: flow brackets on the raw text, before
    PyYAML's scanner, which is quadratic in flow depth; then block nesting on the event
    stream, before the recursive composer sees it).

    Raises
    ------
    InputError
        ``FILE:LINE: YAML nested deeper than N levels``.
    yaml.YAMLError
        A syntax error (left to the caller, which reports its line).
    """
    from apfnav.nav.maps import yaml_bounds_problem  # the same bounds as map.yaml files

    problem = yaml_bounds_problem(text, max_depth)
    if problem is not None:
        line, what = problem
        raise InputError(f"{shown}{'' if line is None else f':{line}'}: {what}")


def expanded_size(node: yaml.Node, shown: str, max_values: int = MAX_VALUES) -> int:
    """Number of values ``node`` stands for once its aliases are expanded.

    Each distinct node is counted once (memoised by identity), so the count of an
    alias bomb costs time linear in its text. Recursive aliases (a node inside
    itself) cannot be expanded at all.

    Raises
    ------
    InputError
        The count exceeds ``max_values`` (an alias bomb), or an alias refers to a node
        that contains it; the message names the line.
    """
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(n: yaml.Node) -> int:
        key = id(n)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise InputError(f"{shown}:{n.start_mark.line + 1}: recursive YAML alias "
                             f"(a node that contains itself)")
        active.add(key)
        total = 1
        if isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                total += size(k) + size(v)
                if total > max_values:
                    break
        elif isinstance(n, yaml.SequenceNode):
            for item in n.value:
                total += size(item)
                if total > max_values:
                    break
        active.discard(key)
        if total > max_values:
            raise InputError(f"{shown}:{n.start_mark.line + 1}: YAML aliases expand to more "
                             f"than {max_values} values")
        sizes[key] = total
        return total

    return size(node)


def parse_override(text: str) -> tuple[Loc, Any]:
    """``'nav.max_speed_m_s=0.4'`` -> ``(('nav', 'max_speed_m_s'), 0.4)``.

    The value is parsed as a YAML scalar or flow collection (``[1, 2]``,
    ``{a: 1}``); integer path parts index lists (``world.movers.0.speed_m_s``).
    """
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(f"--set {text}: expected key.path=value")
    parts: list[str | int] = []
    for part in key.split("."):
        if not part:
            raise InputError(f"--set {text}: empty part in key path {key!r}")
        parts.append(int(part) if part.isdigit() else part)
    try:
        value = None
        if raw.strip():
            shown = f"--set {key}"
            check_bounds(raw, shown)
            node = yaml.compose(raw, Loader=yaml.SafeLoader)
            if node is not None:
                expanded_size(node, shown)
            value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise InputError(f"--set {key}: cannot parse value {raw!r}: "
                         f"{getattr(exc, 'problem', exc)}") from None
    return tuple(parts), value


def apply_override(data: dict[str, Any], loc: Loc, value: Any, src: SourceMap) -> None:
    """Set ``data[loc] = value`` in place, creating mappings on the way."""
    shown = dotted(loc)
    node: Any = data
    for i, part in enumerate(loc[:-1]):
        if isinstance(node, dict):
            if not isinstance(part, str):
                raise InputError(f"--set {shown}: {dotted(loc[:i])} is a mapping, "
                                 f"not a list")
            nxt = node.get(part)
            if nxt is None:
                nxt = node[part] = {}
            node = nxt
        elif isinstance(node, list):
            if not isinstance(part, int) or part >= len(node):
                raise InputError(f"--set {shown}: no item {part} in {dotted(loc[:i])} "
                                 f"(it has {len(node)})")
            node = node[part]
        else:
            raise InputError(f"--set {shown}: {dotted(loc[:i])} is a value, not a section")
    last = loc[-1]
    if not isinstance(node, (dict, list)):
        raise InputError(f"--set {shown}: {dotted(loc[:-1])} is a value, not a section")
    if isinstance(node, dict) and isinstance(last, str):
        node[last] = value
    elif isinstance(node, list) and isinstance(last, int) and last < len(node):
        node[last] = value
    else:
        raise InputError(f"--set {shown}: cannot set {last!r} inside "
                         f"{dotted(loc[:-1]) or 'the top level'}")
    src.overrides[loc] = shown


def did_you_mean(name: str, choices: Iterable[str]) -> str:
    """``', did you mean max_speed_m_s?'`` or ``''`` (difflib close matches)."""
    matches = difflib.get_close_matches(name, list(choices), n=1, cutoff=0.6)
    return f", did you mean {matches[0]}?" if matches else ""
