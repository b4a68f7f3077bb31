"""Checking helpers over ``yaml.compose`` nodes that keep file, line, column and field path of each value."""

from __future__ import annotations

import math
import re
import unicodedata
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import yaml
from yaml.constructor import ConstructorError, SafeConstructor

from planner.world.errors import MissionError
from planner.world.types import Cell

_INT = "tag:yaml.org,2002:int"
_FLOAT = "tag:yaml.org,2002:float"
_BOOL = "tag:yaml.org,2002:bool"
_NULL = "tag:yaml.org,2002:null"
_STR = "tag:yaml.org,2002:str"
SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
"""A mission name: it names the default output folder, so one path component, no dot-dot, no separator."""
MAX_TEXT_CHARS = 2000
MAX_INTEGER = 1_000_000
"""An integer field without a tighter bound (steps, counts, distances) stays at or below this: a million
steps is eleven days at one step a second, and loops over a step range finish."""
MAX_SEED = 2**32 - 1
MAX_DEPTH = 64
"""YAML nesting deeper than this is refused before PyYAML recurses (a 5000-deep list overflows the stack)."""


def _kind(node: yaml.Node) -> str:
    """A word for a node's type, for messages."""
    if isinstance(node, yaml.MappingNode):
        return "a mapping"
    if isinstance(node, yaml.SequenceNode):
        return "a list"
    return {
        _INT: "an integer",
        _FLOAT: "a number",
        _BOOL: "a boolean",
        _NULL: "null",
        _STR: f"the string {node.value!r}",
    }.get(node.tag, "a scalar")


@dataclass(frozen=True)
class At:
    """A YAML node together with its dotted field path (``fleet.drones[2].goal``)."""

    node: yaml.Node
    field: str

    @property
    def line(self) -> int:
        return int(self.node.start_mark.line) + 1

    @property
    def column(self) -> int:
        return int(self.node.start_mark.column) + 1

    def child(self, node: yaml.Node, name: str | int) -> At:
        if isinstance(name, int):
            return At(node, f"{self.field}[{name}]")
        return At(node, f"{self.field}.{name}" if self.field else name)

    @property
    def is_null(self) -> bool:
        return isinstance(self.node, yaml.ScalarNode) and self.node.tag == _NULL


def _nesting_depth(text: str) -> tuple[int, int, int]:
    """The deepest collection nesting of a YAML text (line, column where it is), from the token stream.

    Tokens are read iteratively, so this does not recurse however deep the document is; a broken text is
    left to the parser's own error.
    """
    depth = deepest = 0
    where = (0, 0)
    opening = (yaml.FlowSequenceStartToken, yaml.FlowMappingStartToken, yaml.BlockSequenceStartToken,
               yaml.BlockMappingStartToken)
    closing = (yaml.FlowSequenceEndToken, yaml.FlowMappingEndToken, yaml.BlockEndToken)
    try:
        for token in yaml.scan(text, Loader=yaml.SafeLoader):
            if isinstance(token, opening):
                depth += 1
                if depth > deepest:
                    deepest, where = depth, (token.start_mark.line + 1, token.start_mark.column + 1)
                    if deepest > MAX_DEPTH:
                        break
            elif isinstance(token, closing):
                depth -= 1
    except yaml.YAMLError:
        pass
    return deepest, where[0], where[1]


class Checker:
    """Turns nodes into checked Python values, raising MissionError that points at the offending node."""

    def __init__(self, path: str) -> None:
        self.path = path
        self._constructor = SafeConstructor()

    # --- errors ----------------------------------------------------------------------------------------

    def error(self, at: At, message: str) -> MissionError:
        """The MissionError for ``at`` (the caller raises it, so the stack shows where)."""
        return MissionError(self.path, at.line, at.column, at.field, message)

    def compose(self, text: str) -> At:
        """Parse YAML text into the root node (an empty document is an empty mapping)."""
        depth = _nesting_depth(text)
        if depth[0] > MAX_DEPTH:
            raise MissionError(self.path, depth[1], depth[2], "", f"nested deeper than {MAX_DEPTH} levels")
        try:
            root = yaml.compose(text, Loader=yaml.SafeLoader)
        except RecursionError:
            raise MissionError(self.path, 0, 0, "", f"nested deeper than {MAX_DEPTH} levels") from None
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            line = mark.line + 1 if mark else 0
            column = mark.column + 1 if mark else 0
            raise MissionError(
                self.path, line, column, "", f"broken YAML: {exc.problem or exc.context}"
            ) from None
        except yaml.YAMLError as exc:
            raise MissionError(self.path, 0, 0, "", f"broken YAML: {exc}") from None
        if root is None:
            root = yaml.MappingNode(_STR, [])
            root.start_mark = yaml.Mark(self.path, 0, 0, 0, None, 0)
        return At(root, "")

    # --- containers ------------------------------------------------------------------------------------

    def mapping(self, at: At, allowed: Collection[str], required: Collection[str] = (), *,
                extensions: bool = False) -> dict[str, At]:
        """A mapping with only ``allowed`` keys (all ``required`` ones present), keyed by name.

        With ``extensions``, keys starting ``x-`` are skipped unchecked (a place for YAML anchors).
        """
        if not isinstance(at.node, yaml.MappingNode):
            raise self.error(at, f"expected a mapping, got {_kind(at.node)}")
        pairs, merged = self._flatten(at)
        result: dict[str, At] = {}
        from_merge: set[str] = set()
        for index, (key_node, value_node) in enumerate(pairs):
            key_at = at.child(key_node, str(key_node.value))
            if not isinstance(key_node, yaml.ScalarNode) or key_node.tag not in (_STR, _INT):
                raise self.error(At(key_node, at.field), "keys must be plain names")
            key = str(key_node.value)
            if key in result and key not in from_merge:
                raise self.error(key_at, "duplicate key")
            # merged values are defaults: a later merge or an explicit key overrides them (as PyYAML does)
            if index < merged:
                from_merge.add(key)
            else:
                from_merge.discard(key)
            if extensions and key.startswith("x-"):
                continue
            if key not in allowed:
                raise self.error(key_at, f"unknown key (expected one of: {', '.join(sorted(allowed))})")
            result[key] = at.child(value_node, key)
        for key in required:
            if key not in result:
                raise self.error(at.child(at.node, key), "required field is missing")
        return result

    def _flatten(self, at: At) -> tuple[list[tuple[yaml.Node, yaml.Node]], int]:
        """The mapping's pairs with ``<<: *anchor`` merges expanded first, and how many came from merges.

        Works on a copy: a node may be checked more than once (the original keeps its merge keys).
        """
        original = at.node.value
        if not any(k.tag == "tag:yaml.org,2002:merge" for k, _ in original):
            return list(original), 0
        copy = yaml.MappingNode(at.node.tag, list(original), at.node.start_mark, at.node.end_mark)
        try:
            self._constructor.flatten_mapping(copy)
        except ConstructorError as exc:
            raise self.error(at, f"bad merge: {exc.problem}") from None
        explicit = sum(1 for k, _ in original if k.tag != "tag:yaml.org,2002:merge")
        return list(copy.value), len(copy.value) - explicit

    def sequence(self, at: At, *, min_items: int = 0) -> list[At]:
        """A list's items, each with its indexed field path."""
        if not isinstance(at.node, yaml.SequenceNode):
            raise self.error(at, f"expected a list, got {_kind(at.node)}")
        items = [at.child(node, index) for index, node in enumerate(at.node.value)]
        if len(items) < min_items:
            raise self.error(at, f"expected at least {min_items} item{'s' if min_items > 1 else ''}")
        return items

    # --- scalars ---------------------------------------------------------------------------------------

    def _scalar(self, at: At) -> object:
        if not isinstance(at.node, yaml.ScalarNode):
            return None
        try:
            return self._constructor.construct_object(at.node, deep=True)
        except ConstructorError as exc:
            raise self.error(at, str(exc.problem)) from None

    def integer(self, at: At, *, minimum: int | None = None, maximum: int | None = None) -> int:
        """An integer (not a bool, not a float) within the inclusive bounds."""
        if not isinstance(at.node, yaml.ScalarNode) or at.node.tag != _INT:
            raise self.error(at, f"expected an integer, got {_kind(at.node)}")
        value: int = int(self._scalar(at))  # type: ignore[call-overload]
        self._bounds(at, value, -MAX_INTEGER if minimum is None else minimum,
                     MAX_INTEGER if maximum is None else maximum)
        return value

    def seed(self, at: At) -> int:
        """A random seed: 0 .. 2**32 - 1 (what numpy's generators take)."""
        return self.integer(at, minimum=0, maximum=MAX_SEED)

    def number(
        self,
        at: At,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        above: float | None = None,
    ) -> float:
        """An int or float; ``above`` is an exclusive lower bound."""
        if not isinstance(at.node, yaml.ScalarNode) or at.node.tag not in (_INT, _FLOAT):
            raise self.error(at, f"expected a number, got {_kind(at.node)}")
        value = float(self._scalar(at))  # type: ignore[arg-type]
        if not math.isfinite(value):
            raise self.error(at, "expected a finite number")
        if above is not None and value <= above:
            raise self.error(at, f"must be greater than {above:g}, got {value:g}")
        self._bounds(at, value, minimum, maximum)
        return value

    def _bounds(self, at: At, value: float, minimum: float | None, maximum: float | None) -> None:
        if minimum is not None and value < minimum:
            word = "negative" if minimum == 0 else f"less than {minimum:g}"
            raise self.error(at, f"must not be {word}, got {value:g}")
        if maximum is not None and value > maximum:
            raise self.error(at, f"must be at most {maximum:g}, got {value:g}")

    def boolean(self, at: At) -> bool:
        """true or false (YAML 1.1 spellings such as yes/no are booleans too)."""
        if not isinstance(at.node, yaml.ScalarNode) or at.node.tag != _BOOL:
            raise self.error(at, f"expected true or false, got {_kind(at.node)}")
        return bool(self._scalar(at))

    def string(self, at: At, *, max_chars: int = MAX_TEXT_CHARS, lines: bool = True) -> str:
        """A non-empty string of printable text (control characters would reach terminals and logs)."""
        if not isinstance(at.node, yaml.ScalarNode) or at.node.tag != _STR or not at.node.value:
            raise self.error(at, f"expected a non-empty string, got {_kind(at.node)}")
        value = str(at.node.value)
        if len(value) > max_chars:
            raise self.error(at, f"longer than {max_chars} characters")
        bad = next((c for c in value if unicodedata.category(c)[0] == "C" and not (lines and c in "\t\n")), None)
        if bad is not None:
            raise self.error(at, f"contains the control character U+{ord(bad):04X}")
        return value

    def name(self, at: At) -> str:
        """An identifier: a string, or an integer taken as its decimal text (``id: 7``)."""
        if isinstance(at.node, yaml.ScalarNode) and at.node.tag == _INT:
            return str(self.integer(at))
        return self.string(at, max_chars=64, lines=False)

    def mission_name(self, at: At) -> str:
        """The mission's name: letters, digits, ``_ . -``, not starting with a dot (it names a folder)."""
        value = self.string(at, max_chars=64, lines=False)
        if not SAFE_NAME.match(value):
            raise self.error(at, f"{value!r} is not a plain name (letters, digits, _ . -, at most 64, "
                                 "not starting with . or -)")
        return value

    def choice(self, at: At, options: Sequence[str]) -> str:
        """One of ``options`` (an enum value)."""
        value = self.string(at) if isinstance(at.node, yaml.ScalarNode) and at.node.tag == _STR else None
        if value not in options:
            got = repr(value) if value is not None else _kind(at.node)
            raise self.error(at, f"expected one of {', '.join(options)}, got {got}")
        return str(value)

    def choice_int(self, at: At, options: Sequence[int]) -> int:
        """One of the integer ``options``."""
        value = self.integer(at)
        if value not in options:
            raise self.error(at, f"expected one of {', '.join(str(o) for o in options)}, got {value}")
        return value

    # --- cells and vectors -----------------------------------------------------------------------------

    def triple(self, at: At, *, values: Collection[int] | None = None) -> tuple[int, int, int]:
        """Three integers, each in ``values`` when given."""
        items = self.sequence(at)
        if len(items) != 3:
            raise self.error(at, f"expected [x, y, z] (3 integers), got {len(items)} items")
        result = tuple(self.integer(item) for item in items)
        if values is not None and any(v not in values for v in result):
            raise self.error(at, f"components must be in {{{', '.join(str(v) for v in sorted(values))}}}")
        return result  # type: ignore[return-value]

    def cell(self, at: At, size: tuple[int, int, int]) -> Cell:
        """A cell ``[x, y, z]`` inside the grid."""
        cell = Cell(*self.triple(at))
        self.inside(at, cell, size)
        return cell

    def inside(self, at: At, cell: tuple[int, int, int], size: tuple[int, int, int]) -> None:
        """Raise unless ``cell`` lies inside a grid of ``size``."""
        if not all(0 <= c < n for c, n in zip(cell, size, strict=True)):
            raise self.error(at, f"cell {tuple(cell)} is outside the {size[0]}x{size[1]}x{size[2]} grid")

    def vector(self, at: At) -> tuple[int, int, int]:
        """A wind or velocity vector: three components in {-1, 0, 1}."""
        return self.triple(at, values=(-1, 0, 1))
