"""Reading scene and study YAML safely: bounded size, depth and alias expansion, no duplicate keys.

``yaml.safe_load`` alone lets a 470-byte file expand by aliases into gigabytes (the "billion
laughs"), recurses once per nesting level (a 5000-deep flow list is a RecursionError) and keeps
the last of two equal keys silently. Scene and study files are a few kB of plain mappings, so
the limits below are far above any real file and far below anything that hurts.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

MAX_BYTES = 256_000  # a scene is ~2 kB, a study < 1 kB; pure-Python parsing takes ~10 s per MB
MAX_DEPTH = 32  # nesting levels (scenes use 4)
MAX_NODES = 20_000  # values after expanding every alias at its full size (a scene has ~100)
MAX_ECHO = 200  # characters of a user's value quoted in a message


class YamlInputError(Exception):
    """A YAML text that is refused before or while parsing; the message names the source."""


def clip(text: str, n: int = MAX_ECHO) -> str:
    """``text`` cut to ``n`` characters, saying how much was left out."""
    return text if len(text) <= n else f"{text[:n]}... ({len(text) - n} more characters)"


def clip_repr(value: Any, n: int = MAX_ECHO) -> str:
    """repr of a user's value, at most ``n`` characters. A huge (aliased) list is not turned into
    a string first: its repr could be gigabytes."""
    if isinstance(value, (list, tuple, dict)) and _count(value, n) > n:
        return f"<a {type(value).__name__} too large to show>"
    return clip(repr(value), n)


def _count(value: Any, limit: int) -> int:
    """Number of leaves of a nested container, stopping once it exceeds ``limit``."""
    seen, stack = 0, [value]
    while stack and seen <= limit:
        v = stack.pop()
        if isinstance(v, dict):
            stack.extend(v.keys())
            stack.extend(v.values())
        elif isinstance(v, (list, tuple)):
            stack.extend(v)
        seen += 1
    return seen


class _Loader(yaml.SafeLoader):
    """SafeLoader with a nesting limit while composing and duplicate keys refused."""

    def __init__(self, stream: str, source: str) -> None:
        super().__init__(stream)
        self.source = source
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        self._depth += 1
        self._nodes += 1
        try:
            if self._nodes > MAX_NODES:  # stop parsing early: the pure-Python scanner is slow
                raise YamlInputError(f"{self.source}: more than {MAX_NODES} values; scene and study files "
                                     f"need no more than a few hundred")
            if self._depth > MAX_DEPTH:
                line = self.peek_event().start_mark.line + 1
                raise YamlInputError(f"{self.source}: line {line}: nested deeper than {MAX_DEPTH} levels")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            lines: dict[Any, int] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":  # '<<: *base' then overrides: legitimate
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    first = lines.get(key)
                except TypeError:  # unhashable: the base class says so
                    continue
                here = key_node.start_mark.line + 1
                if first is not None:
                    raise YamlInputError(
                        f"{self.source}: duplicate key {clip(str(key))!r} at lines {first} and {here} "
                        f"(each key may appear once per mapping)")
                lines[key] = here
        return super().construct_mapping(node, deep)


def _check_expansion(root: yaml.Node, source: str) -> None:
    """Refuse a document whose aliases expand beyond MAX_NODES values or MAX_DEPTH levels.
    Sizes are memoised per node, so the check costs one visit per distinct node."""
    memo: dict[int, tuple[int, int]] = {}  # id -> (values, levels) of the expanded subtree
    open_: set[int] = set()

    def too_deep() -> YamlInputError:
        return YamlInputError(f"{source}: aliases nest the data deeper than {MAX_DEPTH} levels")

    def visit(node: yaml.Node, depth: int) -> tuple[int, int]:
        if depth > MAX_DEPTH:
            raise too_deep()
        k = id(node)
        if k in memo:
            n, h = memo[k]
            if depth + h - 1 > MAX_DEPTH:  # an alias placing a deep subtree further down
                raise too_deep()
            return n, h
        if k in open_:
            raise YamlInputError(f"{source}: line {node.start_mark.line + 1}: an alias refers to itself")
        open_.add(k)
        if isinstance(node, yaml.SequenceNode):
            children = node.value
        elif isinstance(node, yaml.MappingNode):
            children = [c for pair in node.value for c in pair]
        else:
            children = []
        n, h = 1, 1
        for c in children:
            cn, ch = visit(c, depth + 1)
            n, h = n + cn, max(h, ch + 1)
            if n > MAX_NODES:
                raise YamlInputError(
                    f"{source}: aliases expand to more than {MAX_NODES} values (an alias bomb?); "
                    f"scene and study files need no more than a few hundred")
        open_.discard(k)
        memo[k] = (n, h)
        return n, h

    visit(root, 1)


def load_text(text: str, source: str) -> Any:
    """Parse one YAML document with the limits above. Raises :class:`YamlInputError`."""
    if len(text) > MAX_BYTES:
        raise YamlInputError(f"{source}: {len(text)} characters; at most {MAX_BYTES} are accepted")
    loader = _Loader(text, source)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, source)
        return loader.construct_document(node)
    except yaml.YAMLError as exc:
        raise YamlInputError(f"{source}: not valid YAML: {clip(str(exc), 600)}") from None
    except RecursionError:  # a last guard; the depth limit should make it unreachable
        raise YamlInputError(f"{source}: nested too deeply") from None
    finally:
        loader.dispose()


def load_file(path: str | Path, what: str = "scene file") -> Any:
    """Read and parse a YAML file (``what`` names it in messages). Raises :class:`YamlInputError`
    for a missing path, a directory, a special file, an oversized, binary or invalid file."""
    p = Path(path)
    name = clip(str(path))
    try:
        if p.is_dir():
            raise YamlInputError(f"{what} '{name}' is a directory, not a YAML file")
        if not p.exists():
            raise YamlInputError(f"{what} '{name}' not found")
        if not p.is_file():
            raise YamlInputError(f"{what} '{name}' is not a regular file")
        with p.open("rb") as f:
            raw = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise YamlInputError(f"{what} '{name}': cannot read it: {exc.strerror or exc}") from None
    if len(raw) > MAX_BYTES:
        raise YamlInputError(f"{what} '{name}' is larger than {MAX_BYTES // 1000} kB; "
                             f"{what}s are small YAML texts (a few kB)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise YamlInputError(f"{what} '{name}' is not a UTF-8 text file (byte {exc.start} is "
                             f"0x{raw[exc.start]:02x}); is it a binary file?") from None
    if "\x00" in text:
        raise YamlInputError(f"{what} '{name}' contains NUL bytes; is it a binary file?")
    return load_text(text, name)
