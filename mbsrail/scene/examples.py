"""The example scenes, studies and designs that ship with the package (the command is
``mbsrail examples [NAME] [--copy DIR]``, :mod:`mbsrail.commands.examples`).

The repository keeps them in its top-level ``scenes/`` (``python -m mbsrail.run scenes/ref.yaml``);
the wheel carries the same tree as ``mbsrail/scenes/`` (setup.py maps the package to the folder), so
an installed mbsrail runs them from any directory: ``mbsrail run ref``. Their relative references
(``base: ../ref.yaml``, profile and irregularity files) resolve inside the tree, in both places and
in a copy made by ``--copy``.
"""
from __future__ import annotations

from pathlib import Path

from mbsrail.scene.yamlio import YamlInputError, load_file

# the sub-folder of an example names the command that reads it; the top level holds run scenes
COMMAND_OF_FOLDER = {"": "run", "studies": "study", "designs": "design"}


def examples_root() -> Path:
    """The folder of the shipped examples: the wheel's package data, else a source checkout's scenes/."""
    here = Path(__file__).resolve().parents[1]  # the package: mbsrail/scenes/ in the wheel, scenes/ beside it in a checkout
    for root in (here / "scenes", here.parent / "scenes"):
        if root.is_dir():
            return root
    raise FileNotFoundError(f"the example scenes are missing: neither {here / 'scenes'} nor {here.parent / 'scenes'} exists")


def list_examples() -> dict[str, Path]:
    """Example name (its path below the root without ``.yaml``, e.g. ``ref``, ``studies/tiny``) -> file."""
    root = examples_root()
    files = sorted(root.rglob("*.yaml"), key=lambda p: (len(p.relative_to(root).parts), str(p)))
    return {p.relative_to(root).with_suffix("").as_posix(): p for p in files}


def command_of(name: str) -> str:
    folder = name.rpartition("/")[0]
    return COMMAND_OF_FOLDER.get(folder, "run")


def resolve_scene(arg: str) -> str:
    """``arg`` as given when such a path exists, else the file of the example of that name
    (``ref`` or ``ref.yaml``); an unknown name is returned unchanged for the loader to refuse."""
    try:
        if Path(arg).exists():
            return arg
    except (OSError, ValueError):  # a name too long for the file system, a NUL byte: the loader words it
        return arg
    found = list_examples().get(arg.removesuffix(".yaml"))
    return str(found) if found is not None else arg


def description(path: Path) -> str:
    """The example's one-line description (its ``description`` key, shortened)."""
    try:
        data = load_file(path, "example")
    except YamlInputError as exc:
        return f"(unreadable: {exc})"
    text = str(data.get("description", "")) if isinstance(data, dict) else ""
    return text if len(text) <= 100 else text[:97] + "..."  # one line of the listing
