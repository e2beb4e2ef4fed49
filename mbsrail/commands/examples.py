"""``mbsrail examples [NAME] [--copy DIR]``: list the example scenes, studies and designs that ship
with the package (:mod:`mbsrail.scene.examples`), print one's path, or copy them all to a folder.
Exit codes: 0 done, 2 invalid input, 3 the copy failed, 130 interrupted (nothing is left behind).
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from pathlib import Path

from mbsrail.commands import kit
from mbsrail.errors import EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK
from mbsrail.scene.examples import command_of, description, examples_root, list_examples
from mbsrail.scene.yamlio import clip


def build_parser(prog: str = "mbsrail examples") -> argparse.ArgumentParser:
    p = kit.parser(prog, "List the example scenes that ship with mbsrail, print one's path, or copy them all "
                   "to a folder.", "--copy my-scenes", scene=None, overrides=None, out=None, quiet=None)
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
        print(f"  {name:<{width}}  {description(path)}\n  {'':<{width}}  {how}")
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


def copy_examples(target: Path, stop: kit.StopFlag) -> int:
    """Copy the tree into a hidden sibling first and rename it into place, so ``target`` is either
    the whole copy or untouched (an interrupted or failed copy leaves nothing behind)."""
    reason = _refuse_target(target)
    if reason:
        print(f"error: {reason}", file=sys.stderr)
        return EXIT_INPUT
    name, root, tmp = clip(str(target)), examples_root(), None
    try:
        try:
            target.absolute().parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.partial-", dir=target.absolute().parent))
        except (OSError, ValueError) as exc:  # as a run's --out: a folder one cannot create is the caller's input
            print(f"error: --copy {name}: cannot create the folder: {getattr(exc, 'strerror', None) or exc}",
                  file=sys.stderr)
            return EXIT_INPUT
        staged = tmp / "examples"
        with stop.interruptible():  # one call: Ctrl-C or SIGTERM ends it at once, and the copy is removed
            shutil.copytree(root, staged, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        if target.is_dir():  # empty (checked above); replacing a folder by rename() fails on Windows
            target.rmdir()
        os.replace(staged, target)
    except (KeyboardInterrupt, kit.Interrupted):
        print("interrupted: nothing was copied", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # disk full, the folder changed meanwhile ...
        print(f"error: --copy {name}: the copy failed, nothing was left: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAILED
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
    n = sum(1 for _ in target.rglob("*.yaml"))
    print(f"copied {n} examples to {target}; run one with: mbsrail run {target / 'ref.yaml'}")
    return EXIT_OK


def main(argv: list[str] | None = None, prog: str = "mbsrail examples") -> int:
    args = build_parser(prog).parse_args(argv)
    return kit.execute("examples", lambda work: _main(args, work.stop))


def _main(args, stop: kit.StopFlag) -> int:
    try:
        examples = list_examples()
    except FileNotFoundError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_FAILED
    if args.copy is not None:
        return copy_examples(args.copy, stop)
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
    from mbsrail.core.process import exit_command

    exit_command(main())
