"""``mbsrail examples [NAME] [--copy DIR]``: the example scenes, studies and designs that ship with
the package.

The repository keeps them in its top-level ``scenes/`` (``python -m mbsrail.run scenes/ref.yaml``);
the wheel carries the same tree as ``mbsrail/scenes/`` (setup.py maps the package to the folder), so
an installed mbsrail runs them from any directory: ``mbsrail run ref``. Their relative references
(``base: ../ref.yaml``, profile and irregularity files) resolve inside the tree, in both places and
in a copy made by ``--copy``. Exit codes: 0 done, 2 invalid input, 3 the copy failed, 130 interrupted.
"""
from __future__ import annotations

import argparse
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

from .yamlio import YamlInputError, clip, load_file

EXIT_OK, EXIT_INPUT, EXIT_FAILED, EXIT_INTERRUPTED = 0, 2, 3, 130
# the sub-folder of an example names the command that reads it; the top level holds run scenes
COMMAND_OF_FOLDER = {"": "run", "studies": "study", "designs": "design"}


def examples_root() -> Path:
    """The folder of the shipped examples: the wheel's package data, else a source checkout's scenes/."""
    here = Path(__file__).resolve().parent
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


def _description(path: Path) -> str:
    try:
        data = load_file(path, "example")
    except YamlInputError as exc:
        return f"(unreadable: {exc})"
    text = str(data.get("description", "")) if isinstance(data, dict) else ""
    return text if len(text) <= 100 else text[:97] + "..."  # one line of the listing


def build_parser(prog: str = "mbsrail examples") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="List the example scenes that ship with mbsrail, "
                                "print one's path, or copy them all to a folder.")
    g = p.add_mutually_exclusive_group()
    g.add_argument("name", nargs="?", help="print the path of this example (e.g. ref, studies/tiny)")
    g.add_argument("--copy", type=Path, metavar="DIR",
                   help="copy every example (the folder tree, so relative references still resolve) to DIR; "
                        "DIR must not exist or be an empty folder")
    return p


def _print_list(examples: dict[str, Path]) -> None:
    width = max(len(n) for n in examples)
    print(f"examples in {examples_root()}:")
    for name, path in examples.items():
        cmd = command_of(name)
        how = f"mbsrail run {name}" if cmd == "run" else f"mbsrail {cmd} $(mbsrail examples {name})"
        print(f"  {name:<{width}}  {_description(path)}\n  {'':<{width}}  {how}")
    print("\ncopy them to edit: mbsrail examples --copy DIR")


def _refuse_target(target: Path) -> str | None:
    """Why ``target`` cannot receive the copy, or None."""
    try:
        return _check_target(target)
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte, a folder one may not read
        return f"--copy {clip(str(target))}: cannot use this path: {getattr(exc, 'strerror', None) or exc}"


def _check_target(target: Path) -> str | None:
    name = clip(str(target))
    if target.is_symlink() and not target.exists():
        return f"--copy {name}: is a dangling symbolic link; give a new folder"
    if target.exists():
        if not target.is_dir():
            return f"--copy {name}: exists and is not a folder; give a new or an empty folder"
        if any(target.iterdir()):
            return f"--copy {name}: the folder is not empty; give a new or an empty folder"
    for parent in target.absolute().parents:
        if parent.exists():
            if not parent.is_dir():
                return f"--copy {name}: {parent} is a file, not a folder"
            break
    return None


def _interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def copy_examples(target: Path) -> int:
    """Copy the tree into a hidden sibling first and rename it into place, so ``target`` is either
    the whole copy or untouched (an interrupted or failed copy leaves nothing behind)."""
    reason = _refuse_target(target)
    if reason:
        print(f"error: {reason}", file=sys.stderr)
        return EXIT_INPUT
    name, root, tmp = clip(str(target)), examples_root(), None
    previous = signal.signal(signal.SIGTERM, _interrupt)  # SIGTERM cleans up like Ctrl-C
    try:
        try:
            target.absolute().parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.absolute().parent))
        except (OSError, ValueError) as exc:  # as a run's --out: a folder one cannot create is the caller's input
            print(f"error: --copy {name}: cannot create the folder: {getattr(exc, 'strerror', None) or exc}",
                  file=sys.stderr)
            return EXIT_INPUT
        staged = tmp / "examples"
        shutil.copytree(root, staged, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        if target.is_dir():  # empty (checked above); replacing a folder by rename() fails on Windows
            target.rmdir()
        os.replace(staged, target)
    except KeyboardInterrupt:
        print("interrupted: nothing was copied", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # disk full, the folder changed meanwhile ...
        print(f"error: --copy {name}: the copy failed, nothing was left: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        signal.signal(signal.SIGTERM, previous)
    n = sum(1 for _ in target.rglob("*.yaml"))
    print(f"copied {n} examples to {target}; run one with: mbsrail run {target / 'ref.yaml'}")
    return EXIT_OK


def main(argv: list[str] | None = None, prog: str = "mbsrail examples") -> int:
    args = build_parser(prog).parse_args(argv)
    try:
        examples = list_examples()
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    if args.copy is not None:
        return copy_examples(args.copy)
    if args.name is not None:
        path = examples.get(args.name.removesuffix(".yaml"))
        if path is None:
            print(f"error: no example named '{clip(args.name)}'; the examples are: {', '.join(examples)}",
                  file=sys.stderr)
            return EXIT_INPUT
        print(path)
        return EXIT_OK
    _print_list(examples)
    return EXIT_OK


if __name__ == "__main__":
    from ._exit import exit_command

    exit_command(main())
