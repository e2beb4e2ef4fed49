"""Hostile use of the outputs (issue 9, output half): run folders, MCAP logs and replay, study
files and journals, crosscheck arguments, concurrent and repeated ``--out`` use, and fault
injection (disk full, killed writers, two writers at once).

Every corpus case is (command, arguments, expected exit code, phrase of the message, what the
output folder must be afterwards). The commands run in-process (each subprocess would pay
~5 s of imports); an exception escaping a command is caught and counted as a traceback. Each
case asserts: no "Traceback", the exit code, the phrase, stderr < 10 kB, and the folder either
complete (everything in it reads back, with the run's own readers and independent ones) or
untouched (same names, sizes and modification times as before).
"""
from __future__ import annotations

import contextlib
import errno
import fcntl
import io
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
import yaml
from _cli import invoke_module

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
SHORT = ["--set", "simulation.duration=1.0", "--set", "simulation.transient=0.5", "--quiet"]
RUN_FILES = {"summary.json", "timeseries.parquet", "scene.yaml", "floor_acceleration.png", "run.mcap",
             "run.mcap.partial", "report.html"}
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
MCAP_MAGIC = b"\x89MCAP0\r\n"


# --------------------------------------------------------------------------------------------
# running a command and judging its folder


def invoke(command: str, args: list[str]) -> tuple[int | str, str, str]:
    """(exit code, stdout, stderr) of ``mbsrail <command> args`` in this process."""
    return invoke_module({"run": "mbsrail.run", "replay": "mbsrail.commands.replay", "study": "mbsrail.commands.study",
                          "crosscheck": "mbsrail.commands.crosscheck"}[command], args)


def snapshot(d: Path) -> dict | None:
    """Names, sizes and modification times; the lock file (``.mbsrail.lock``, which a refused
    writer may take for its check) aside."""
    if not d.exists():
        return None
    if d.is_file():
        st = d.stat()
        return {".": (st.st_size, st.st_mtime_ns)}
    return {str(p.relative_to(d)): (p.stat().st_size, p.stat().st_mtime_ns) if p.is_file() else "dir"
            for p in sorted(d.rglob("*")) if p.name != ".mbsrail.lock"}


def assert_run_complete(d: Path) -> dict:
    """A finished run folder: summary.json parses and lists exactly the run files present, and
    every one reads back (parquet by pyarrow, YAML by PyYAML, PNG magic, MCAP by the mcap package's
    own reader as well as ours); no temporary file is left."""
    from mcap.reader import make_reader

    from mbsrail.recording.mcap_log import read_log

    summary = json.loads((d / "summary.json").read_text())
    files = summary["files"]
    present = {p.name for p in d.iterdir() if p.name in RUN_FILES}
    assert present == set(files.values()), (present, files)
    assert not [p.name for p in d.iterdir() if p.name.startswith(".tmp-")]
    table = pq.read_table(d / files["timeseries"])
    t = table.column("t").to_numpy()
    assert t.size >= 2 and np.all(np.diff(t) > 0) and table.num_columns > 50
    scene = yaml.safe_load((d / files["scene"]).read_text())
    if summary["status"] == "ok":
        assert scene["simulation"]["duration"] == pytest.approx(t[-1], abs=1e-9)
    else:
        assert 0 < t[-1] < scene["simulation"]["duration"]
    if "figure" in files:
        assert (d / files["figure"]).read_bytes()[:8] == PNG_MAGIC
    if "log" in files:
        with open(d / files["log"], "rb") as f:  # the mcap package's reader needs the summary section
            stats = make_reader(f).get_summary().statistics
        assert stats.message_count > 0
        log = read_log(d / files["log"])
        assert log.salvage.complete and log.summary is not None and log.t.size > 0
    if "log_partial" in files:
        log = read_log(d / files["log_partial"])  # salvaged: whatever was complete
        assert not log.salvage.complete
    page = (d / files["report"]).read_text()  # the report page: this summary's status and scene
    assert page.rstrip().endswith("</html>") and f'id="status">{summary["status"]}<' in page
    return summary


def assert_study_complete(d: Path) -> None:
    rows = pd.read_parquet(d / "results.parquet")
    pts = pd.read_parquet(d / "points.parquet")
    summary = json.loads((d / "summary.json").read_text())
    meta = json.loads((d / "study.json").read_text())
    assert meta["status"] in {"complete", "interrupted"} and summary["runs_done"] == len(rows)
    assert len(pts) == summary["n_points"]
    ids = set()
    for line in (d / "results.jsonl").read_bytes().splitlines():  # damaged lines stay, skipped
        try:
            ids.add(json.loads(line)["task_id"])
        except (ValueError, TypeError, KeyError, IndexError):
            pass
    assert ids == set(rows["task_id"])


@dataclass
class Case:
    id: str
    command: str
    args: list[str] | Callable[[Path], list[str]]
    code: int
    phrase: str
    folder: str = "untouched"  # untouched | complete | study | none
    setup: Callable[[Path], None] | None = None
    check: Callable[[Path, str], None] | None = None
    where: str = "out"  # the folder judged, relative to the case's tmp dir
    tags: list = field(default_factory=list)


# --------------------------------------------------------------------------------------------
# shared material: one finished run folder, one micro study


@pytest.fixture(scope="module")
def base_run(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("base") / "run"
    code, _, err = invoke("run", [REF, *SHORT, "--out", str(d)])
    assert code == 0, err
    assert_run_complete(d)
    return d


MICRO = """schema_version: 1
name: micro
base: {base}
set: {{simulation.duration: 1.0, simulation.transient: 0.5}}
sweep:
  vehicle.c_yc: [5000.0, 15205.0]
seeds: 2
engine: reference
step: 0.0025
report: {{figure: false}}
"""


def micro_file(d: Path, body: str | None = None) -> Path:
    p = d / "micro.yaml"
    p.write_text(body if body is not None else MICRO.format(base=REF))
    return p


@pytest.fixture(scope="module")
def micro_run(tmp_path_factory) -> tuple[Path, Path]:
    """(study file, folder) of a straight run of a 2 x 2 study of 1 s runs."""
    d = tmp_path_factory.mktemp("micro")
    study = micro_file(d)
    out = d / "straight"
    code, _, err = invoke("study", [str(study), "--out", str(out), "--workers", "1", "--quiet", "--no-figures"])
    assert code == 0, err
    assert_study_complete(out)
    return study, out


def _copy_run(base: Path) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        shutil.copytree(base, tmp / "out")
    return setup


def _mkfile(name: str, data: bytes) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        (tmp / "out").mkdir(exist_ok=True)
        (tmp / "out" / name).write_bytes(data)
    return setup


def _mkdir(name: str) -> Callable[[Path], None]:
    def setup(tmp: Path) -> None:
        (tmp / "out" / name).mkdir(parents=True)
        (tmp / "out" / name / "inside.txt").write_text("not ours")
    return setup


# --------------------------------------------------------------------------------------------
# the corpus


def run_cases(base: Path) -> list[Case]:
    out = lambda tmp: str(tmp / "out")  # noqa: E731
    return [
        Case("run-fresh-folder", "run", lambda t: [REF, *SHORT, "--out", out(t)], 0, "", "complete"),
        Case("run-reuse-refused", "run", lambda t: [REF, *SHORT, "--out", out(t)], 2, "holds another run",
             setup=_copy_run(base)),
        Case("run-reuse-names-overwrite", "run", lambda t: [REF, *SHORT, "--out", out(t)], 2, "--overwrite",
             setup=_copy_run(base)),
        Case("run-overwrite-without-mcap", "run",
             lambda t: [REF, *SHORT, "--out", out(t), "--overwrite", "--set", "output.mcap=false"], 0, "", "complete",
             setup=_copy_run(base), check=lambda d, err: _assert_no(d, "run.mcap")),
        Case("run-overwrite-without-figure", "run",
             lambda t: [REF, *SHORT, "--out", out(t), "--overwrite", "--set", "output.figure=false"], 0, "",
             "complete", setup=_copy_run(base), check=lambda d, err: _assert_no(d, "floor_acceleration.png")),
        Case("run-summary-json-is-a-directory", "run", lambda t: [REF, *SHORT, "--out", out(t)], 2,
             "'summary.json' there is a directory", setup=_mkdir("summary.json")),
        Case("run-mcap-is-a-directory", "run", lambda t: [REF, *SHORT, "--out", out(t)], 2,
             "'run.mcap' there is a directory", setup=_mkdir("run.mcap")),
        Case("run-mcap-is-a-directory-overwrite", "run", lambda t: [REF, *SHORT, "--out", out(t), "--overwrite"], 2,
             "'run.mcap' there is a directory", setup=_mkdir("run.mcap")),
        Case("run-partial-log-of-killed-run", "run", lambda t: [REF, *SHORT, "--out", out(t)], 2,
             "holds another run (run.mcap.partial)", setup=_mkfile("run.mcap.partial", MCAP_MAGIC + b"junk")),
        Case("run-partial-log-overwrite", "run", lambda t: [REF, *SHORT, "--out", out(t), "--overwrite"], 0, "",
             "complete", setup=_mkfile("run.mcap.partial", MCAP_MAGIC + b"junk")),
        Case("run-temp-file-of-killed-writer", "run", lambda t: [REF, *SHORT, "--out", out(t)], 2,
             "holds another run (.tmp-99999-summary.json)", setup=_mkfile(".tmp-99999-summary.json", b"{")),
        Case("run-foreign-files-kept", "run", lambda t: [REF, *SHORT, "--out", out(t)], 0, "", "complete",
             setup=_mkfile("notes.txt", b"mine"),
             check=lambda d, err: (d / "notes.txt").read_bytes() == b"mine" or pytest.fail("notes.txt changed")),
        Case("run-out-is-a-file", "run", lambda t: [REF, *SHORT, "--out", str(t / "file")], 2, "is not a folder",
             setup=lambda t: (t / "file").write_text("x"), where="file"),
        Case("run-out-below-a-file", "run", lambda t: [REF, *SHORT, "--out", str(t / "file" / "sub")], 2,
             "cannot create the run folder", setup=lambda t: (t / "file").write_text("x"), where="file"),
        Case("run-out-locked-by-another-writer", "run", lambda t: [REF, *SHORT, "--out", out(t)], 2,
             "another mbsrail run (pid 4242) is writing to this folder", setup=_hold_lock),
        Case("run-lock-file-is-a-directory", "run", lambda t: [REF, *SHORT, "--out", out(t)], 2,
             "cannot create the lock file", setup=_mkdir(".mbsrail.lock")),
    ]


_HELD: list[int] = []


def _hold_lock(tmp: Path) -> None:
    """Another writer: a lock taken through a separate open file (as another process would)."""
    d = tmp / "out"
    d.mkdir()
    fd = os.open(d / ".mbsrail.lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    os.write(fd, b"4242\n")
    _HELD.append(fd)


def _assert_no(d: Path, name: str) -> None:
    assert not (d / name).exists(), f"{name} of the earlier run is still there"


def replay_cases(base: Path) -> list[Case]:
    log = base / "run.mcap"

    def folder_with(name: str, data: bytes | Callable[[], bytes] | None = None):
        def setup(tmp: Path) -> None:
            (tmp / "out").mkdir()
            blob = data() if callable(data) else data
            (tmp / "out" / name).write_bytes(blob if blob is not None else log.read_bytes())
        return setup

    rrd = lambda t: str(t / "r" / "x.rrd")  # noqa: E731
    return [
        Case("replay-random-bytes", "replay", lambda t: [str(t / "out" / "r.mcap"), "--rrd", rrd(t)], 2,
             "is not an MCAP file", setup=folder_with("r.mcap", random.Random(1).randbytes(5000))),
        Case("replay-png", "replay", lambda t: [str(base / "floor_acceleration.png"), "--rrd", rrd(t)], 2,
             "is not an MCAP file (it starts with b'\\x89PNG", where="r"),
        Case("replay-empty-file", "replay", lambda t: [str(t / "out" / "e.mcap"), "--rrd", rrd(t)], 2,
             "not an MCAP file (it is empty", setup=folder_with("e.mcap", b"")),
        Case("replay-magic-only", "replay", lambda t: [str(t / "out" / "m.mcap"), "--rrd", rrd(t)], 2,
             "holds nothing to replay", setup=folder_with("m.mcap", MCAP_MAGIC)),
        Case("replay-magic-then-garbage", "replay", lambda t: [str(t / "out" / "g.mcap"), "--rrd", rrd(t)], 2,
             "holds nothing to replay", setup=folder_with("g.mcap", MCAP_MAGIC + b"\xff" * 300)),
        Case("replay-no-such-log", "replay", lambda t: [str(t / "nope.mcap"), "--rrd", rrd(t)], 2, "no such log",
             where="r"),
        Case("replay-folder-without-log", "replay", lambda t: [str(t / "out"), "--rrd", rrd(t)], 2,
             "has no run.mcap", setup=lambda t: (t / "out").mkdir()),
        Case("replay-rrd-is-a-directory", "replay", lambda t: [str(log), "--rrd", str(t / "out")], 2,
             "is a folder; give a file name", setup=lambda t: (t / "out").mkdir()),
        Case("replay-rrd-below-a-file", "replay", lambda t: [str(log), "--rrd", str(t / "out" / "f" / "x.rrd")], 2,
             "is a file, so no folder can be made below it", setup=_mkfile("f", b"x")),
        Case("replay-rrd-is-the-log", "replay", lambda t: [str(t / "out" / "run.mcap"), "--rrd",
                                                           str(t / "out" / "run.mcap")], 2,
             "is the log being replayed", setup=folder_with("run.mcap")),
        Case("replay-log-is-a-directory", "replay", lambda t: [str(t / "out" / "run.mcap"), "--rrd", rrd(t)], 2,
             "is a folder, not a run log", setup=_mkdir("run.mcap")),
        Case("replay-salvages-killed-run-folder", "replay", lambda t: [str(t / "out"), "--rrd", rrd(t)], 0,
             "salvaging run.mcap.partial", "none",
             setup=folder_with("run.mcap.partial", lambda: log.read_bytes()[: int(log.stat().st_size * 0.6)]),
             check=lambda d, err: ("did not finish" in err and (d.parent / "r" / "x.rrd").stat().st_size > 10_000)
             or pytest.fail(err)),
    ]


def study_cases(micro: tuple[Path, Path]) -> list[Case]:
    study, straight = micro

    def sweep(values: str, key: str = "vehicle.c_yc"):
        def args(tmp: Path) -> list[str]:
            body = MICRO.format(base=REF).replace("  vehicle.c_yc: [5000.0, 15205.0]", f"  {key}: {values}")
            return [str(micro_file(tmp, body)), "--out", str(tmp / "out"), "--quiet"]
        return args

    def copy_straight(damage: Callable[[Path], None] | None = None):
        def setup(tmp: Path) -> None:
            shutil.copytree(straight, tmp / "out")
            if damage is not None:
                damage(tmp / "out")
        return setup

    resume = lambda t: [str(study), "--out", str(t / "out"), "--resume", "--workers", "1", "--quiet",  # noqa: E731
                        "--no-figures"]
    journal = lambda d: d / "results.jsonl"  # noqa: E731

    def without_newline(d: Path) -> None:
        journal(d).write_bytes(journal(d).read_bytes()[:-1])

    def garbage_line(d: Path) -> None:
        lines = journal(d).read_bytes().splitlines(keepends=True)
        journal(d).write_bytes(b"".join(lines[:2]) + b"\xff\xfe\x00garbage\n[]\n{}\n5\n" + b"".join(lines[2:]))

    def changed_hash(d: Path) -> None:
        lines = journal(d).read_text().splitlines()
        row = json.loads(lines[0])
        row["input_hash"] = "0" * 64
        journal(d).write_text("\n".join([json.dumps(row), *lines[1:]]) + "\n")

    def hold(d: Path) -> None:
        fd = os.open(d / ".mbsrail.lock", os.O_RDWR | os.O_CREAT)
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        _HELD.append(fd)

    return [
        Case("study-string-among-numbers", "study", sweep('[5000, -1, "abc"]'), 2,
             "sweep.vehicle.c_yc: value 3 ('abc') is not a number", where="out"),
        Case("study-string-among-numbers-resume", "study",
             lambda t: [*sweep('[5000, -1, "abc"]')(t), "--resume"], 2, "is not a number", setup=copy_straight()),
        Case("study-float-for-whole-number", "study", sweep("[100, 150.5]", "track.irregularity.harmonics"), 2,
             "is not a whole number"),
        Case("study-unknown-engine-in-sweep", "study", sweep("[reference, warp]", "simulation.engine"), 2,
             "is not one of 'reference', 'exudyn'"),
        Case("study-number-for-bool", "study", sweep("[true, 1]", "contact.spin"), 2, "is not true or false"),
        Case("study-bool-for-number", "study", sweep("[5000.0, true]"), 2, "value 2 (True) is not a number"),
        Case("study-list-for-number", "study", sweep("[5000.0, [1, 2]]"), 2, "value 2 ([1, 2]) is not a number"),
        Case("study-resume-journal-without-last-newline", "study", resume, 0, "completed it", "study",
             setup=copy_straight(without_newline)),
        Case("study-resume-garbage-lines", "study", resume, 0, "4 unreadable line(s) skipped", "study",
             setup=copy_straight(garbage_line)),
        Case("study-resume-changed-definition", "study", resume, 2, "different study definition",
             setup=copy_straight(changed_hash)),
        Case("study-resume-journal-is-a-directory", "study", resume, 2,
             "'results.jsonl' there is a directory", setup=copy_straight(
                 lambda d: (journal(d).unlink(), journal(d).mkdir()))),
        Case("study-resume-without-study-json", "study", resume, 2, "no earlier run of study 'micro'",
             setup=copy_straight(lambda d: (d / "study.json").unlink())),
        Case("study-again-without-resume", "study", lambda t: [str(study), "--out", str(t / "out"), "--quiet"], 2,
             "holds results of an earlier run", setup=copy_straight()),
        Case("study-out-is-a-file", "study", lambda t: [str(study), "--out", str(t / "file" / "sub"), "--quiet"], 2,
             "cannot create the study folder", setup=lambda t: (t / "file").write_text("x"), where="file"),
        Case("study-folder-locked-by-another-study", "study", resume, 2, "is writing to this folder",
             setup=copy_straight(hold)),
    ]


def crosscheck_cases() -> list[Case]:
    def cc(*a: str):
        return lambda t: [REF, *a]
    return [
        Case("crosscheck-bogus-check", "crosscheck", cc("--checks", "bogus"), 2,
             "unknown check 'bogus'; accepted: eig, time, hunt", where="none"),
        Case("crosscheck-one-bogus-among-good", "crosscheck", cc("--checks", "eig,hnt"), 2, "unknown check 'hnt'",
             where="none"),
        Case("crosscheck-no-check", "crosscheck", cc("--checks", ","), 2, "no check given; accepted", where="none"),
        Case("crosscheck-speeds-abc", "crosscheck", cc("--speeds", "abc"), 2, "--speeds: 'abc' is not a number",
             where="none"),
        Case("crosscheck-speeds-zero", "crosscheck", cc("--speeds", "0"), 2, "greater than or equal to 1", where="none"),
        Case("crosscheck-speeds-negative", "crosscheck", cc("--speeds", "100,-5"), 2, "--speeds: -5 km/h",
             where="none"),
        Case("crosscheck-speeds-nan", "crosscheck", cc("--speeds", "nan"), 2, "not a valid speed", where="none"),
        Case("crosscheck-speeds-empty", "crosscheck", cc("--speeds", ","), 2, "no speed given", where="none"),
        Case("crosscheck-hunting-5000", "crosscheck", cc("--hunting-speed", "5000"), 2,
             "--hunting-speed: 5000.0 km/h is not a valid speed", where="none"),
        Case("crosscheck-hunting-abc", "crosscheck", cc("--hunting-speed", "abc"), 2, "invalid float value",
             where="none"),
        Case("crosscheck-exudyn-step-zero", "crosscheck", cc("--exudyn-step", "0"), 2, "--exudyn-step", where="none"),
    ]


def _judge(case: Case, tmp: Path, code, out: str, err: str, before) -> None:
    assert "Traceback" not in out + err, err
    assert code == case.code, (code, err)
    assert case.phrase in err, err
    assert len(err.encode()) < 10_000, len(err)
    d = tmp / case.where
    if case.folder == "untouched":
        assert snapshot(d) == before, "the folder was changed"
    elif case.folder == "complete":
        assert_run_complete(d)
    elif case.folder == "study":
        assert_study_complete(d)
    if case.check is not None:
        case.check(d, err)


RUN_IDS = [c.id for c in run_cases(Path("."))]
REPLAY_IDS = [c.id for c in replay_cases(Path("x"))]
STUDY_IDS = [c.id for c in study_cases((Path("."), Path(".")))]
CROSS_IDS = [c.id for c in crosscheck_cases()]


def _play(case: Case, tmp: Path) -> None:
    if case.setup is not None:
        case.setup(tmp)
    before = snapshot(tmp / case.where)
    args = case.args(tmp) if callable(case.args) else case.args
    try:
        code, out, err = invoke(case.command, args)
    finally:
        while _HELD:
            os.close(_HELD.pop())
    _judge(case, tmp, code, out, err, before)


@pytest.mark.parametrize("i", range(len(RUN_IDS)), ids=RUN_IDS)
def test_run_folder_case(i, base_run, tmp_path):
    _play(run_cases(base_run)[i], tmp_path)


@pytest.mark.parametrize("i", range(len(REPLAY_IDS)), ids=REPLAY_IDS)
def test_replay_case(i, base_run, tmp_path):
    _play(replay_cases(base_run)[i], tmp_path)


@pytest.mark.parametrize("i", range(len(STUDY_IDS)), ids=STUDY_IDS)
def test_study_case(i, micro_run, tmp_path):
    _play(study_cases(micro_run)[i], tmp_path)


@pytest.mark.parametrize("i", range(len(CROSS_IDS)), ids=CROSS_IDS)
def test_crosscheck_case(i, tmp_path):
    _play(crosscheck_cases()[i], tmp_path)


def test_corpus_size():
    assert len(RUN_IDS) + len(REPLAY_IDS) + len(STUDY_IDS) + len(CROSS_IDS) >= 30


# --------------------------------------------------------------------------------------------
# repeated --out use: the files list only what this run wrote


def test_repeated_overwrite_lists_only_its_own_files(base_run, tmp_path):
    d = tmp_path / "out"
    shutil.copytree(base_run, d)
    old_hash = json.loads((d / "summary.json").read_text())["scene_hash"]
    code, _, err = invoke("run", [REF, *SHORT, "--out", str(d), "--overwrite", "--set", "output.mcap=false",
                                  "--set", "output.figure=false", "--set", "track.irregularity.seed=7"])
    assert code == 0, err
    summary = assert_run_complete(d)
    assert set(summary["files"]) == {"scene", "timeseries", "summary", "report"} and summary["scene_hash"] != old_hash
    # and back: the log and the figure are this run's again, from the scene it ran
    code, _, err = invoke("run", [REF, *SHORT, "--out", str(d), "--overwrite"])
    assert code == 0, err
    summary = assert_run_complete(d)
    from mbsrail.recording.mcap_log import read_log

    assert read_log(d / "run.mcap").summary["scene_hash"] == summary["scene_hash"] == old_hash


# --------------------------------------------------------------------------------------------
# fault injection: disk full


class FullSink:
    """A sink on a full disk."""

    def write(self, t, channels):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def close(self, summary):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_disk_full_in_a_sink_keeps_the_run(monkeypatch, tmp_path):
    import mbsrail.outputs.sinks as sinks

    real = sinks.make_sinks
    monkeypatch.setattr(sinks, "make_sinks", lambda *a, **k: [*real(*a, **k), FullSink()])
    code, _, err = invoke("run", [REF, *SHORT, "--out", str(tmp_path / "out")])
    assert code == 0 and "Traceback" not in err, err
    assert "FullSink stopped" in err and "No space left on device" in err
    summary = assert_run_complete(tmp_path / "out")
    assert summary["files"]["log"] == "run.mcap"


def test_an_unwritable_geometry_cache_does_not_stop_a_profile_run(monkeypatch, tmp_path):
    """The contact-geometry table's cache is a convenience: where MBSRAIL_CACHE cannot hold it (here
    a file, not a folder) the table is built, used, and the run says it could not keep it."""
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    monkeypatch.setenv("MBSRAIL_CACHE", str(blocker))
    code, _, err = invoke("run", [str(ROOT / "scenes" / "ref_profiles.yaml"), *SHORT, "--out", str(tmp_path / "out")])
    assert code == 0 and "Traceback" not in err, err
    summary = assert_run_complete(tmp_path / "out")
    assert "not-a-folder" in summary["derived"]["geometry_table_cache_error"]
    assert any("could not be cached" in w and "MBSRAIL_CACHE" in w for w in summary["warnings"])


def test_two_builders_of_one_geometry_table_both_finish(monkeypatch, tmp_path):
    """Two builders of the same table into one cache folder at once (two runs of a new profile
    pair), both with their files written before either renames it (a barrier in the writer):
    each writes a temporary file of its own, both finish, and the cached table is whole. (With
    one shared temporary name the second rename found no file.)"""
    import threading

    import mbsrail
    from mbsrail.profiles.contact_table import geometry_table, setup_from_scene

    setup = setup_from_scene(mbsrail.load_scene(ROOT / "scenes" / "ref_profiles.yaml"))
    out, errors = [], []
    written = threading.Barrier(2, timeout=60)
    real = pd.DataFrame.to_parquet

    def to_parquet(self, path, *a, **k):
        real(self, path, *a, **k)
        written.wait()

    monkeypatch.setattr(pd.DataFrame, "to_parquet", to_parquet)

    def build():
        try:
            out.append(geometry_table(setup, cache_dir=tmp_path)[0])
        except Exception as exc:  # noqa: BLE001 - the point of the test
            errors.append(exc)

    threads = [threading.Thread(target=build) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(out) == 2, errors
    monkeypatch.undo()
    files = list(tmp_path.iterdir())
    assert len(files) == 1 and files[0].suffix == ".parquet"  # no temporary file left
    cached, info = geometry_table(setup, cache_dir=tmp_path)
    assert info["cached"]
    pd.testing.assert_frame_equal(cached, out[0])


def test_disk_full_in_the_log_writer_leaves_a_salvageable_partial(monkeypatch, tmp_path):
    from mbsrail.recording import mcap_log

    real = mcap_log.McapLogWriter._write_chunk
    calls = {"n": 0}

    def write_chunk(self, rows, ts):
        calls["n"] += 1
        if calls["n"] > 1:  # the second chunk hits a full disk half way
            self._f.write(b"\x06" * 100)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(self, rows, ts)

    monkeypatch.setattr(mcap_log.McapLogWriter, "_write_chunk", write_chunk)
    d = tmp_path / "out"
    code, _, err = invoke("run", [REF, "--set", "simulation.duration=4.0", "--set", "simulation.transient=0.5",
                                  "--quiet", "--out", str(d)])
    assert code == 0 and "Traceback" not in err, err
    assert "McapSink stopped" in err and "No space left" in err
    summary = assert_run_complete(d)  # reads the partial back as a salvage
    assert summary["files"].get("log_partial") == "run.mcap.partial" and "log" not in summary["files"]
    from mbsrail.recording.mcap_log import read_log

    log = read_log(d / "run.mcap.partial")
    assert log.salvage.chunks == 1 and log.t.size > 0 and log.t[0] == 0.0


@pytest.mark.skipif(not Path("/proc/self/fd").is_dir(), reason="needs /proc to name the file being synced")
@pytest.mark.parametrize("target", ["timeseries.parquet", "floor_acceleration.png", "summary.json"])
def test_disk_full_writing_the_run_folder(monkeypatch, tmp_path, target):
    """A write that fails (at the fsync, as a full disk may report it) leaves no summary.json,
    no temporary file, and the files already in place whole; the exit code is 3, not 0."""
    real = os.fsync

    def sync(fd):
        if os.readlink(f"/proc/self/fd/{fd}").endswith(target):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real(fd)

    monkeypatch.setattr(os, "fsync", sync)  # the disk 'full' at the fsync of one file
    d = tmp_path / "out"
    code, _, err = invoke("run", [REF, *SHORT, "--out", str(d)])
    assert code == 3 and "Traceback" not in err, err
    assert "could not write the run folder" in err and "No space left on device" in err
    assert not (d / "summary.json").exists() and not (d / target).exists()
    assert not [p for p in d.iterdir() if p.name.startswith(".tmp-")]
    if (d / "timeseries.parquet").exists():
        assert pq.read_table(d / "timeseries.parquet").num_rows > 0
    if (d / "scene.yaml").exists():
        yaml.safe_load((d / "scene.yaml").read_text())
    if target != "summary.json":
        return
    # the folder is still usable: the lock was released and --overwrite replaces the debris
    monkeypatch.setattr(os, "fsync", real)
    code, _, err = invoke("run", [REF, *SHORT, "--out", str(d), "--overwrite"])
    assert code == 0, err
    assert_run_complete(d)


def test_disk_full_inside_the_parquet_writer(monkeypatch, tmp_path):
    import mbsrail.outputs.run_folder as output

    def half_write(table, path, **kw):
        Path(path).write_bytes(b"PAR1" + b"\0" * 1000)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(output.pq, "write_table", half_write)
    d = tmp_path / "out"
    code, _, err = invoke("run", [REF, *SHORT, "--out", str(d)])
    assert code == 3 and "No space left" in err and "Traceback" not in err
    assert sorted(p.name for p in d.iterdir() if not p.name.startswith(".mbsrail")) == ["run.mcap", "scene.yaml"]


# --------------------------------------------------------------------------------------------
# fault injection: killed writers, concurrent writers (subprocesses)


def _start(out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mbsrail.run", REF, "--quiet", "--out", str(out), *extra],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _judge_killed(d: Path) -> str:
    """After a SIGKILL: no summary.json, or everything reads back. Any file under a final name is
    whole; a run.mcap.partial salvages. Returns what was found."""
    from mbsrail.recording.mcap_log import read_log

    if not d.exists():
        return "nothing"
    if (d / "summary.json").exists():
        assert_run_complete(d)
        return "complete"
    if (d / "timeseries.parquet").exists():
        assert pq.read_table(d / "timeseries.parquet").num_rows > 0
    if (d / "scene.yaml").exists():
        assert yaml.safe_load((d / "scene.yaml").read_text())["simulation"]
    if (d / "run.mcap").exists():
        assert read_log(d / "run.mcap").salvage.complete
    if (d / "run.mcap.partial").exists() and (d / "run.mcap.partial").stat().st_size >= 8:
        read_log(d / "run.mcap.partial")
    if (d / "floor_acceleration.png").exists():
        assert (d / "floor_acceleration.png").read_bytes()[:8] == PNG_MAGIC
    return "no summary"


def test_killed_writer_at_several_moments(tmp_path):
    """SIGKILL a run when each stage of writing starts (its log, then each file of the folder) and
    once at a random moment; four runs at once to keep the test short."""
    events = ["run.mcap.partial", "scene.yaml", "timeseries.parquet", "floor_acceleration.png"]
    rng = random.Random(int(time.time()))
    procs = {e: _start(tmp_path / e.replace(".", "_"), "--set", "simulation.duration=30") for e in events}
    found = {}
    deadline = time.monotonic() + 120
    pending = dict(procs)
    while pending and time.monotonic() < deadline:
        for e, p in list(pending.items()):
            d = tmp_path / e.replace(".", "_")
            if (d / e).exists() or (d / f".tmp-{p.pid}-{e}").exists() or p.poll() is not None:
                time.sleep(rng.uniform(0, 0.05))
                if p.poll() is None:
                    os.killpg(p.pid, signal.SIGKILL)
                p.wait()
                found[e] = (p.returncode, _judge_killed(d))
                del pending[e]
        time.sleep(0.002)
    assert not pending, "runs did not reach the moment to be killed"
    assert any(code == -signal.SIGKILL for code, _ in found.values()), found
    for e, (code, what) in found.items():
        if code == 0:
            assert what == "complete", (e, what)


def test_two_writers_one_folder(tmp_path):
    """Writer A holds the folder; B, started while A runs, exits 2 naming the folder and A's pid;
    A, stopped by SIGTERM, leaves a complete folder that B did not touch."""
    from mbsrail.recording.mcap_log import read_log

    d = tmp_path / "out"
    a = _start(d, "--set", "simulation.engine=reference", "--set", "track.irregularity.spectrum=none",
               "--set", "simulation.initial={wheelset1/y: 0.002}", "--set", "simulation.duration=3000",
               "--set", "output.figure=false", "--set", "simulation.output_rate=10", "--set", "output.log_rate=10")
    try:
        end = time.monotonic() + 90
        while not (d / "run.mcap.partial").exists() and time.monotonic() < end:
            assert a.poll() is None, a.stderr.read()
            time.sleep(0.05)
        b = subprocess.run([sys.executable, "-m", "mbsrail.run", REF, *SHORT, "--out", str(d), "--overwrite"],
                           cwd=ROOT, capture_output=True, text=True, timeout=120)
        assert a.poll() is None, "A finished before B tried: the test proves nothing"
        assert b.returncode == 2 and "Traceback" not in b.stderr, b.stderr
        assert f"--out {d}: another mbsrail run (pid {a.pid}) is writing to this folder" in b.stderr
        assert len(b.stderr) < 10_000
        os.killpg(a.pid, signal.SIGTERM)
        _, err = a.communicate(timeout=60)
    finally:
        if a.poll() is None:
            os.killpg(a.pid, signal.SIGKILL)
    assert a.returncode == 130, err
    summary = assert_run_complete(d)
    assert summary["status"] == "interrupted" and summary["files"]["log"] == "run.mcap"
    log = read_log(d / "run.mcap")
    t = pq.read_table(d / "timeseries.parquet").column("t").to_numpy()
    np.testing.assert_allclose(log.t, t[: log.t.size], atol=1e-9)  # one run's samples, none of B's


def test_two_writers_started_together(tmp_path):
    """Started at the same moment: exactly one succeeds, the other exits 2 (locked, or the folder
    already holds the first's run), and the survivor's folder reads back whole."""
    from mbsrail.recording.mcap_log import read_log

    d = tmp_path / "out"
    procs = [_start(d, "--set", "simulation.engine=reference", "--set", "simulation.duration=50",
                    "--set", "output.figure=false", "--set", f"track.irregularity.seed={s}") for s in (1, 2)]
    results = [(p.wait(timeout=180), p.stderr.read()) for p in procs]
    codes = sorted(c for c, _ in results)
    assert codes == [0, 2], results
    loser = next(err for c, err in results if c == 2)
    assert "Traceback" not in loser and ("is writing to this folder" in loser or "holds another run" in loser)
    winner_seed = 1 + [c for c, _ in results].index(0)
    summary = assert_run_complete(d)
    assert summary["seed"] == winner_seed
    assert read_log(d / "run.mcap").summary["seed"] == winner_seed


# --------------------------------------------------------------------------------------------
# study journals cut by a crash, and Ctrl-C on a study


def _cut_journal(straight: Path, d: Path, k: int) -> tuple[bytes, dict]:
    """Copy ``straight`` to ``d`` with the journal's last line cut to its first k bytes."""
    shutil.copytree(straight, d)
    raw = (d / "results.jsonl").read_bytes()
    start = raw.rstrip(b"\n").rfind(b"\n") + 1
    last = raw[start:]
    (d / "results.jsonl").write_bytes(raw[:start] + last[:k])
    return last, json.loads(last)


def test_cut_journal_every_offset_function_level(micro_run, tmp_path):
    """For every cut of the last line: the first resume (Journal opened, the missing run redone
    and appended) and the second (Journal opened again) give the straight journal's rows, with
    each run once in the file, and nothing left to do after the first."""
    from mbsrail.studies import execute as X
    from mbsrail.studies.schema import load_study

    study, straight = micro_run
    loaded = load_study(study)
    cols = X.columns(loaded)
    full = {json.loads(x)["task_id"]: json.loads(x) for x in (straight / "results.jsonl").read_text().splitlines()}
    last, last_row = _cut_journal(straight, tmp_path / "j", 0)
    shutil.rmtree(tmp_path / "j")
    src = (straight / "results.jsonl").read_bytes()
    head = src[: src.rstrip(b"\n").rfind(b"\n") + 1]
    d = tmp_path / "j"
    d.mkdir()
    err = io.StringIO()
    cycle = set(range(0, len(last), 23)) | {1, len(last) - 2, len(last) - 1}
    for k in range(len(last)):  # k = len(last) - 1: only the newline is missing
        (d / "results.jsonl").write_bytes(head + last[:k])
        with contextlib.redirect_stderr(err):
            j = X.Journal(d, cols)
        assert (d / "results.jsonl").read_bytes() == head + (last if k == len(last) - 1 else b""), k
        redo = [r for tid, r in full.items() if X.needs_run(j.rows.get(tid))]
        assert [r["task_id"] for r in redo] == ([] if k == len(last) - 1 else [last_row["task_id"]]), k
        if k not in cycle:  # the append and second open (pandas, fsync: ~10 ms) at a sample of offsets
            j.close()
            continue
        j.append(redo)  # the first resume computes the missing run again ...
        j.close()
        with contextlib.redirect_stderr(err):
            j = X.Journal(d, cols)  # ... the second finds nothing to do
        j.close()
        assert j.rows == full, k
        ids = [json.loads(x)["task_id"] for x in (d / "results.jsonl").read_text().splitlines()]
        assert sorted(ids) == sorted(full), k  # every run once: none computed twice
    assert "removed a partial last line" in err.getvalue() and "completed it" in err.getvalue()


@pytest.mark.parametrize("where", ["first-byte", "last-byte"])
def test_cut_journal_resume_end_to_end(micro_run, tmp_path, where):
    study, straight = micro_run
    d = tmp_path / "cut"
    last, _ = _cut_journal(straight, d, 0)
    k = {"first-byte": 1, "middle": len(last) // 2, "last-byte": len(last) - 2}[where]
    shutil.rmtree(d)
    _cut_journal(straight, d, k)
    args = [str(study), "--out", str(d), "--resume", "--workers", "1", "--quiet", "--no-figures"]
    code, _, err = invoke("study", args)
    assert code == 0 and "Traceback" not in err, err
    assert "removed a partial last line" in err
    after_first = (d / "results.jsonl").read_text().splitlines()
    code, _, err2 = invoke("study", args)
    assert code == 0 and "removed" not in err2, err2
    assert (d / "results.jsonl").read_text().splitlines() == after_first  # the second resume computed nothing
    ids = [json.loads(x)["task_id"] for x in after_first]
    assert len(ids) == len(set(ids)) == 4
    volatile = ["run_time_s", "task_time_s", "worker"]
    pd.testing.assert_frame_equal(pd.read_parquet(d / "results.parquet").drop(columns=volatile),
                                  pd.read_parquet(straight / "results.parquet").drop(columns=volatile))
    assert_study_complete(d)


def test_a_failing_point_never_stops_the_study_outputs(micro_run, tmp_path, monkeypatch):
    """Statistics that raise (here: forced) or a table Arrow cannot type still leave every other
    output written and study.json's status final."""
    from mbsrail.studies import execute as X
    from mbsrail.studies import stats
    from mbsrail.studies.schema import load_study

    study, straight = micro_run
    d = tmp_path / "s"
    shutil.copytree(straight, d)
    run = X.prepare(load_study(study), d, resume=True)
    run.journal.rows[next(iter(run.journal.rows))]["message"] = 12.5  # a float among the messages
    monkeypatch.setattr(stats, "summarise", lambda *a: (_ for _ in ()).throw(ValueError("forced")))
    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        summary = X.finalise(run, "complete", figures=False)
    assert summary["statistics_error"] == "ValueError: forced" and "statistics: ValueError" in err.getvalue()
    assert pd.read_parquet(d / "results.parquet")["message"].map(type).eq(str).all()
    assert json.loads((d / "study.json").read_text())["status"] == "complete"
    assert json.loads((d / "summary.json").read_text())["runs_done"] == 4


def test_ctrl_c_on_a_study_stops_quietly_within_2_s(tmp_path):
    """Ctrl-C in a terminal signals the whole process group (the study and its Dask workers)."""
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "mbsrail.commands.study", str(ROOT / "scenes" / "studies" / "tiny.yaml"), "--out", str(out),
           "--workers", "1", "--batch", "1", "--set", "set.simulation.duration=12.0", "--set", "seeds=8", "--quiet"]
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         start_new_session=True)
    try:
        end = time.monotonic() + 120
        journal = out / "results.jsonl"
        while time.monotonic() < end and p.poll() is None and not (journal.exists() and journal.stat().st_size):
            time.sleep(0.02)
        assert p.poll() is None, p.stderr.read()
        time.sleep(0.2)  # the workers are inside their next runs
        t0 = time.monotonic()
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
        dt = time.monotonic() - t0
    finally:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and len(err) < 10_000, err
    assert "continue with --resume" in err
    assert dt < 2.0, f"took {dt:.2f} s"
    assert json.loads((out / "study.json").read_text())["status"] == "interrupted"
    assert len(pd.read_parquet(out / "results.parquet")) >= 1
    end = time.monotonic() + 5
    while True:  # the workers end with the study (the resource tracker follows its pipe's close)
        left = subprocess.run(["pgrep", "-s", str(p.pid)], capture_output=True, text=True).stdout.split()
        if not left or time.monotonic() > end:
            break
        time.sleep(0.1)
    assert not left, f"processes of the study left running: {left}"


# --------------------------------------------------------------------------------------------
# the lock file of a finished folder (issue 18 item 4b)


def test_a_finished_folder_keeps_no_lock_file(tmp_path):
    """The run command (time domain and frequency engine), Run.save and a kit command's folder:
    finished cleanly, no .mbsrail.lock is left; the folder can be locked again at once."""
    import mbsrail
    from mbsrail.commands.folder import OutputFolder
    from mbsrail.outputs.run_folder import lock_run_dir, release_run_dir

    for engine in ("reference", "frequency"):
        d = tmp_path / engine
        code, _, err = invoke_module("mbsrail.run", [REF, "--out", str(d), *SHORT, "--set", f"simulation.engine={engine}"])
        assert code == 0, err
        assert (d / "summary.json").is_file() and not (d / ".mbsrail.lock").exists(), engine
    run = mbsrail.simulate(mbsrail.load_scene(REF, {"simulation.engine": "frequency"}))
    run.save(tmp_path / "saved")
    assert (tmp_path / "saved" / "summary.json").is_file() and not (tmp_path / "saved" / ".mbsrail.lock").exists()
    f = OutputFolder(tmp_path / "kit", "x", "test")
    f.write_text("a.txt", "a")
    f.finish({"status": "done"})
    assert not (tmp_path / "kit" / ".mbsrail.lock").exists()
    lock_run_dir(tmp_path / "kit")  # a later writer locks it again (and is refused by the contents, not the lock)
    assert (tmp_path / "kit" / ".mbsrail.lock").is_file()
    release_run_dir(tmp_path / "kit")
    empty = OutputFolder(tmp_path / "abandoned", "x", "test")
    empty.abandon()  # created and nothing written: removed, lock file and all
    assert not (tmp_path / "abandoned").exists()


def test_a_writer_that_locks_a_removed_lock_file_takes_the_one_at_the_path(tmp_path, monkeypatch):
    """The race that removing the lock file would open: writer B opens .mbsrail.lock while A holds
    it; A finishes (removes the file, then releases its lock); B's flock then succeeds on the
    removed file. B must notice and lock the file at the path, so that a third writer C, which
    finds (or creates) the file at the path, is refused while B writes."""
    from mbsrail.outputs import run_folder as output

    d = tmp_path / "out"
    d.mkdir()
    lock = d / ".mbsrail.lock"
    a = os.open(lock, os.O_RDWR | os.O_CREAT)  # writer A, another process's lock
    fcntl.flock(a, fcntl.LOCK_EX | fcntl.LOCK_NB)
    real = fcntl.flock
    calls = []

    def flock_after_a_finished(fd, op):
        if not calls:  # B opened the file already: A finishes right before B's flock
            os.unlink(lock)
            os.close(a)
        calls.append(fd)
        return real(fd, op)

    monkeypatch.setattr(fcntl, "flock", flock_after_a_finished)
    output.lock_run_dir(d)  # writer B
    monkeypatch.setattr(fcntl, "flock", real)
    try:
        assert len(calls) == 2  # B took the removed file's lock first, then the one at the path
        c = os.open(lock, os.O_RDWR | os.O_CREAT)  # writer C
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(c, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(c)
    finally:
        output.release_run_dir(d)
