"""The docs say only what is true (issue 20 item 7), for the claims a test can check: every
``mbsrail COMMAND`` the README and the docs pages name exists; every ``--flag`` they give a command
is in that command's ``--help``, and every other flag is an option of some mbsrail command, of a
script under tools/ or of a named outside tool; every file the docs list for a result folder is
what a small run of that command writes; the counts the docs quote that are cheap to recompute."""
from __future__ import annotations

import re
import sys
from functools import cache
from pathlib import Path

import pytest
import yaml
from _cli import invoke_module

from mbsrail.commands.cli import COMMANDS

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").rglob("*.md"))]
FOLDERS = ROOT / "docs" / "guide" / "folders.md"
MODULE = {name: module for name, (module, _) in COMMANDS.items()}
# flags of outside tools the pages show being called (mkdocs build --strict; pip; python -m build)
OUTSIDE = {"--strict", "--site-dir", "--dry-run", "--report", "--upgrade"}


def _code(text: str) -> list[str]:
    """The code the page shows: each line of a fenced block, and each inline code span."""
    parts: list[str] = []
    for block in re.findall(r"```[^\n]*\n(.*?)```", text, re.S):
        parts += block.splitlines()
    prose = re.sub(r"```[^\n]*\n.*?```", "", text, flags=re.S)
    parts += re.findall(r"`([^`\n]+)`", prose)
    return parts


@cache
def _help(command: str) -> str:
    module = "mbsrail.run" if command == "run" else MODULE[command]
    code, out, err = invoke_module(module, ["--help"])
    assert code == 0 and "usage:" in out, (command, err[-500:])
    return out


def _options(text: str) -> set[str]:
    return set(re.findall(r"(?<![\w-])--[a-z][\w-]*", text))


def _tool_options() -> set[str]:
    found: set[str] = set()
    for script in (ROOT / "tools").glob("*.py"):
        found |= set(re.findall(r"add_argument\(\s*\"(--[a-z][\w-]*)\"", script.read_text()))
    return found


CALL = re.compile(r"(?<![\w./-])(?:mbsrail (?P<cmd>[a-z][\w-]*)|python3? -m mbsrail\.(?:run|commands\.(?P<mod>\w+)))\b")


def _calls() -> list[tuple[Path, str, str]]:
    """(page, command, the rest of the command line up to a comment or the next command)."""
    calls = []
    for page in PAGES:
        for code in _code(page.read_text()):
            matches = list(CALL.finditer(code))
            for i, m in enumerate(matches):
                end = matches[i + 1].start() if i + 1 < len(matches) else len(code)
                rest = re.split(r"\s#|\||;|&&|\$\(", code[m.end():end])[0]
                cmd = m.group("cmd") or m.group("mod") or "run"
                calls.append((page, cmd, rest))
    return calls


def test_every_named_command_exists():
    calls = _calls()
    named = {cmd for _, cmd, _ in calls}
    assert {"run", "study", "design", "stability", "geometry", "compare", "crosscheck", "replay", "examples",
            "explore"} <= named  # the docs name every command
    unknown = sorted({(p.relative_to(ROOT).as_posix(), c) for p, c, _ in calls if c not in MODULE})
    assert not unknown, unknown


def test_the_flags_given_to_a_command_are_in_its_help():
    wrong = []
    for page, cmd, rest in _calls():
        if cmd not in MODULE:
            continue
        for flag in _options(rest) - _options(_help(cmd)):
            wrong.append((page.relative_to(ROOT).as_posix(), f"mbsrail {cmd} {flag}"))
    assert not wrong, sorted(set(wrong))


def test_every_flag_the_docs_mention_exists_somewhere():
    known = set().union(*(_options(_help(c)) for c in MODULE)) | _tool_options() | OUTSIDE
    assert "--watch" not in known  # the flag a newcomer was promised: the check would catch it
    stray = sorted({(p.relative_to(ROOT).as_posix(), f) for p in PAGES for code in _code(p.read_text())
                    for f in _options(code) - known})
    assert not stray, stray


def test_dev_py_offers_what_its_docstring_and_the_docs_name():
    source = (ROOT / "tools" / "dev.py").read_text()
    offered = set(re.findall(r'"(\w+)"', re.search(r"argv\[0\] not in \{([^}]*)\}", source).group(1)))
    doc = source.split('"""', 2)[1]
    in_doc = set(re.findall(r"^- ``(\w+)", doc, re.M))
    in_pages = {w for p in PAGES for w in re.findall(r"tools/dev\.py (\w+)", p.read_text())}
    assert in_doc == offered and in_pages <= offered, (in_doc, in_pages, offered)


def test_readme_is_a_first_visit_and_links_every_command_to_a_page():
    text = README.read_text()
    assert len(text.splitlines()) < 200
    assert "python3 tools/dev.py run" in text and "python3 tools/dev.py test" in text
    rows = {m.group(1): m.group(2) for m in re.finditer(r"^\| `mbsrail (\w+)[^|]*\|[^|]*\| \[[^]]+\]\(([^)]+)\) \|$",
                                                         text, re.M)}
    assert set(rows) == set(MODULE), set(MODULE) ^ set(rows)
    for target in rows.values():
        assert (ROOT / target.split("#")[0]).is_file(), target
    for link in re.findall(r"\]\((docs/[^)#]+)", text):
        assert (ROOT / link).is_file(), link


# ---------------------------------------------------------------------------------------------
# the files of each result folder, from docs/guide/folders.md, against a small run of each

REF = str(ROOT / "scenes" / "ref.yaml")
SHORT = ["--set", "simulation.duration=2", "--set", "simulation.transient=0.5"]
SMALL_SENSITIVITY = ["--set", "sensitivity.n=8", "--set", "sensitivity.trajectories=2", "--set",
                     "sensitivity.method=morris", "--serial", "--no-verify"]
QUAD = {"name": "quad", "mode": "optimise", "evaluator": "synthetic.quadratic",
        "variables": {"x": {"low": 0.0, "high": 5.0}, "y": {"low": 0.1, "high": 5.0, "scale": "log"}},
        "objectives": [{"quantity": "f"}], "optimiser": {"population": 6, "generations": 2, "seed": 3}}
# section of folders.md -> the conditions of its table each case covers, and the command
CASES = {
    "run": ("Run (", {"output.mcap: true"}, "mbsrail.run", [REF, "--set", "simulation.engine=reference", *SHORT]),
    "run-frequency": ("Run on the frequency engine", set(), "mbsrail.run", [REF, "--set", "simulation.engine=frequency"]),
    "stability-modes": ("Stability", {"--modes"}, "mbsrail.commands.stability", [REF, "--modes"]),
    "stability-locus": ("Stability", {"--locus"}, "mbsrail.commands.stability",
                        [REF, "--locus", "--from", "150", "--to", "300", "--step", "50"]),
    "design-sensitivity": ("Suspension design", {"mode: sensitivity"}, "mbsrail.commands.design",
                           [str(ROOT / "scenes" / "designs" / "sensitivity.yaml"), *SMALL_SENSITIVITY]),
    "design-optimise": ("Suspension design", {"mode: optimise"}, "mbsrail.commands.design", ["QUAD", "--serial"]),
    "geometry": ("Contact geometry", {"--no-figures"}, "mbsrail.commands.geometry", [str(ROOT / "scenes" / "ref_profiles.yaml")]),
    "study": ("Parameter study", {"report.figure: true"}, "mbsrail.commands.study",
              [str(ROOT / "scenes" / "studies" / "tiny.yaml"), "--set", "engine=frequency"]),
}


def _folder_table(section: str) -> list[tuple[str, str]]:
    """(file, when) rows of the table under the heading of folders.md that starts with section."""
    text = FOLDERS.read_text()
    part = next(s for s in text.split("\n## ")[1:] if s.startswith(section))
    rows = re.findall(r"^\| `([^`]+)` \| ([^|]+) \|", part, re.M)
    assert rows, section
    return [(name, when.strip()) for name, when in rows]


def _applies(when: str, covered: set[str]) -> bool:
    if when == "always":
        return True
    if when.startswith("unless "):
        return not any(c in when for c in covered)
    return any(c in when for c in covered)


@pytest.mark.parametrize("case", sorted(CASES))
def test_every_file_the_docs_list_for_a_folder_is_written(case, tmp_path):
    section, covered, module, args = CASES[case]
    if args[0] == "QUAD":
        args = [str(tmp_path / "quad.yaml"), *args[1:]]
        (tmp_path / "quad.yaml").write_text(yaml.safe_dump(QUAD, sort_keys=False))
    out = tmp_path / "out"
    code, _, err = invoke_module(module, [*args, "--out", str(out), "--quiet"])
    assert code == 0 and "Traceback" not in err, err[-2000:]
    written = {p.name for p in out.iterdir()}
    name = "tiny" if case == "study" else None
    expected = {f.replace("<name>", name or "<name>") for f, when in _folder_table(section) if _applies(when, covered)}
    assert expected and expected <= written, (sorted(expected - written), sorted(written))
    if covered and case not in ("geometry",):  # a condition the case does not meet: its file is absent
        absent = {f for f, when in _folder_table(section) if when != "always" and not _applies(when, covered)
                  and f.endswith((".png", ".csv", ".rrd"))}
        assert not (absent & written) or case.startswith(("design", "stability-locus")), sorted(absent & written)


def test_the_run_tables_of_readme_and_getting_started_list_what_a_run_writes(tmp_path):
    code, _, err = invoke_module("mbsrail.run", [REF, "--set", "simulation.engine=reference", *SHORT, "--out",
                                                 str(tmp_path / "r"), "--quiet"])
    assert code == 0, err[-2000:]
    written = {p.name for p in (tmp_path / "r").iterdir() if not p.name.startswith(".")}  # .mbsrail.lock: the lock
    for page in (README, ROOT / "docs" / "getting-started.md"):
        section = page.read_text().split("## What a run gives you", 1)[1].split("\n## ", 1)[0]
        listed = set(re.findall(r"^\| `([\w.]+)` \|", section, re.M))
        assert listed == written, (page.name, listed ^ written)


def test_run_save_writes_the_cli_folder_without_its_log(tmp_path):
    """docs/reference/api.md: "the run folder as the CLI writes it, without run.mcap"."""
    import mbsrail

    api = (ROOT / "docs" / "reference" / "api.md").read_text()
    assert "the run folder as the CLI writes it, without run.mcap" in api
    scene = mbsrail.load_scene(REF, {"simulation.engine": "reference", "simulation.duration": 2.0,
                                     "simulation.transient": 0.5})
    mbsrail.simulate(scene).save(tmp_path / "api")
    saved = {p.name for p in (tmp_path / "api").iterdir() if not p.name.startswith(".")}
    code, _, err = invoke_module("mbsrail.run", [REF, "--set", "simulation.engine=reference", *SHORT, "--out",
                                                 str(tmp_path / "cli"), "--quiet"])
    assert code == 0, err[-2000:]
    cli = {p.name for p in (tmp_path / "cli").iterdir() if not p.name.startswith(".")}
    assert "run.mcap" not in saved and cli - saved == {"run.mcap"}


# ---------------------------------------------------------------------------------------------
# counts


def test_the_sensitivity_counts_the_docs_quote():
    sys.path.insert(0, str(ROOT / "tools"))
    import docs_numbers

    plan = docs_numbers.sensitivity_plan()
    morris, distinct = plan["morris"]
    sobol = plan["sobol"][0]
    design = (ROOT / "docs" / "guide" / "design.md").read_text()
    flat = " ".join(design.split())
    assert f"{sobol} Saltelli + {morris} Morris points" in flat
    assert f"the Morris plan of this file holds {distinct} distinct designs, the {morris - distinct} repeats" in flat
    speed = " ".join((ROOT / "docs" / "guide" / "speed.md").read_text().split())
    assert f"{sobol} Saltelli + {morris} Morris points, {distinct} distinct" in speed
    for page in PAGES:  # the wrong counts are gone
        flat = " ".join(page.read_text().split())
        assert "115 designs on the front" not in flat and "120 Morris evaluations" not in flat, page
        assert "8 times faster" not in flat and "exactly as the CLI" not in flat, page
