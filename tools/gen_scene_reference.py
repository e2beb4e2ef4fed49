#!/usr/bin/env python3
"""The scene reference of the documentation, generated from the schema itself (mbsrail/scene/schema.py).

``python tools/gen_scene_reference.py [OUT.md]`` prints (or writes) one table per section of a
scene: every key with its type, unit, accepted range, default and description. The docs build
(docs/hooks.py) calls :func:`render` on every build, so the page cannot drift from the schema;
tests/project/test_docs.py checks with :func:`keys` that every key has a description and, when it holds
numbers, a unit.

The unit is the last ``[...]`` of a key's description (the schema's convention, ``[-]`` for a
dimensionless number); the range comes from :func:`mbsrail.scene.schema.accepted_range`, which also
words the range in error messages.
"""
from __future__ import annotations

import html
import json
import re
import sys
import types
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, Union, get_args, get_origin

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pydantic import BaseModel  # noqa: E402

from mbsrail.scene.schema import Scene, accepted_range  # noqa: E402

UNIT = re.compile(r"\s*\[([^\[\]]+)\](?!.*\[[^\[\]]+\])")  # the last [..] group, not nested


@dataclass(frozen=True)
class Key:
    path: str          # dotted, e.g. vehicle.k_yc
    kind: str          # number, integer, text, true/false, one of ..., list, mapping
    numeric: bool      # holds numbers (so it needs a unit)
    unit: str | None
    range: str | None
    default: str
    description: str   # without the unit


def _nested_model(annotation: Any) -> type[BaseModel] | None:
    for a in (annotation, *get_args(annotation)):
        if isinstance(a, type) and issubclass(a, BaseModel):
            return a
    return None


def _kinds(annotation: Any) -> list[str]:
    """Words for the accepted types of ``annotation`` (Annotated and unions unwrapped)."""
    origin = get_origin(annotation)
    if origin is not None and getattr(origin, "__name__", "") == "Annotated" or hasattr(annotation, "__metadata__"):
        return _kinds(get_args(annotation)[0])
    if origin in (Union, types.UnionType):
        return [k for a in get_args(annotation) for k in _kinds(a)]
    if origin is Literal:
        return ["one of " + ", ".join(json.dumps(v) for v in get_args(annotation))]
    if origin in (list, tuple):
        return ["list"]
    if origin is dict:
        return ["mapping"]
    return [{float: "number", int: "integer", str: "text", bool: "true/false", type(None): "null"}.get(annotation,
                                                                                                   str(annotation))]


def _numeric(annotation: Any) -> bool:
    """Does the key hold numbers (alone, or inside a list or mapping)?"""
    if annotation is bool:
        return False
    if annotation in (float, int):
        return True
    if get_origin(annotation) is Literal:
        return False
    return any(_numeric(a) for a in get_args(annotation) if not isinstance(a, (str, int, float)) or isinstance(a, type))


def _default(field: Any) -> str:
    if field.default_factory is not None:
        value = field.default_factory()
    else:
        value = field.default
    return json.dumps(value)


def keys(model: type[BaseModel] = Scene, prefix: str = "") -> list[Key]:
    """Every leaf key of ``model``, depth first in the schema's order."""
    out: list[Key] = []
    for name, field in model.model_fields.items():
        path = f"{prefix}{name}"
        nested = _nested_model(field.annotation)
        if nested is not None:
            out.extend(keys(nested, f"{path}."))
            continue
        text = field.description or ""
        numeric = _numeric(field.annotation)
        m = UNIT.search(text) if numeric else None  # a text key's brackets are prose (a CSV's columns)
        unit = m.group(1) if m else None
        description = (text[:m.start()] + text[m.end():]).strip() if m else text.strip()
        kind = " or ".join(dict.fromkeys(_kinds(field.annotation)))
        out.append(Key(path, kind, numeric, unit, accepted_range(tuple(path.split("."))),
                       _default(field), description))
    return out


def _cell(text: str) -> str:
    """Markdown table cell: a description's <name> or <= is text, not HTML."""
    return html.escape(text, quote=False).replace("|", "\\|").replace("\n", " ")


def render() -> str:
    """The Markdown page."""
    lines = [
        "# Scene reference",
        "",
        "Every key a scene file accepts, generated from the schema (`mbsrail/scene/schema.py`) when this site",
        "was built by `tools/gen_scene_reference.py`. Units are SI except `track.speed_kmh`; `[-]` is a",
        "dimensionless number. Vehicle parameters are given **per element**. An unknown key, a wrong type",
        "or a value outside its range is an error naming the key (exit code 2). Override any key on the",
        "command line with `--set KEY=VALUE`, e.g. `--set track.speed_kmh=160`.",
        "",
    ]
    section = None
    for k in keys():
        top = k.path.split(".")[0] if "." in k.path else "scene"
        if top != section:
            section = top
            lines += ["", f"## `{top}`" if top != "scene" else "## Top level", "",
                      "| key | type | unit | range | default | description |", "|---|---|---|---|---|---|"]
        lines.append("| " + " | ".join(_cell(c) for c in (
            f"`{k.path}`", k.kind, k.unit or "", k.range or "", f"`{k.default}`", k.description)) + " |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    page = render()
    if len(sys.argv) > 1:
        Path(sys.argv[1]).write_text(page)
    else:
        sys.stdout.write(page)
