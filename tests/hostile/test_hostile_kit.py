"""Hostile-input corpus of the command kit (issue 18): the newer commands (design, stability,
geometry, compare, crosscheck, replay, study) and the Python API, tried as a hostile user would.

Each case asserts the exit code, a phrase of the message, no traceback, and the output folder
untouched (byte for byte) after a refusal, or complete (``summary.json`` last, no temporary file)
otherwise. In-process (``tests/_cli.py``); a full or read-only disk is simulated by making the
folder's atomic writer fail for one file (``monkeypatch``), and a signal by sending it from a
function the command calls (no hook in the commands).
"""
from __future__ import annotations

import errno
import fcntl
import json
import os
import signal
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml
from _cli import invoke_module, signal_on

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
REF_PROFILES = str(ROOT / "scenes" / "ref_profiles.yaml")
MODULES = {"design": "mbsrail.commands.design", "stability": "mbsrail.commands.stability",
           "geometry": "mbsrail.commands.geometry", "compare": "mbsrail.commands.compare",
           "crosscheck": "mbsrail.commands.crosscheck", "replay": "mbsrail.commands.replay",
           "study": "mbsrail.commands.study", "run": "mbsrail.run", "cli": "mbsrail.commands.cli"}
REFERENCE = ["--set", "simulation.engine=reference"]

QUAD = {"name": "quad", "mode": "optimise", "evaluator": "synthetic.quadratic",
        "variables": {"x": {"low": 0.0, "high": 5.0}, "y": {"low": 0.1, "high": 5.0, "scale": "log"}},
        "objectives": [{"quantity": "f"}],
        "constraints": [{"quantity": "g", "max": 4.0}, {"quantity": "y", "min": 0.5}],
        "optimiser": {"population": 8, "generations": 3, "seed": 3}}
SOBOL = {"name": "ishigami", "mode": "sensitivity", "evaluator": "synthetic.ishigami",
         "variables": {f"x{i}": {"low": -3.14159, "high": 3.14159} for i in (1, 2, 3)},
         "objectives": [{"quantity": "f"}], "sensitivity": {"method": "sobol", "n": 1 << 20}}


def run(command: str, args: list[str]) -> tuple[int | str, str, str]:
    return invoke_module(MODULES[command], [str(a) for a in args])


def snapshot(d: Path) -> dict[str, bytes] | None:
    if not d.exists():
        return None
    if d.is_file():
        return {"": d.read_bytes()}
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else b"<dir>") for p in sorted(d.rglob("*"))
            if p.name != ".mbsrail.lock"}


def assert_clean(code, err: str, want: int, phrase: str) -> None:
    assert "Traceback" not in err, err
    assert code == want, (code, err[-2000:])
    assert phrase.lower() in err.lower(), (phrase, err[-2000:])
    assert len(err) < 10_000


def assert_complete(d: Path, command: str) -> dict:
    s = json.loads((d / "summary.json").read_text())
    assert s["command"] == command
    assert not [p for p in d.iterdir() if p.name.startswith(".tmp-")]
    for name in s["files"].values():
        assert (d / name).is_file() and (d / name).stat().st_size > 0, name
    return s


@pytest.fixture(scope="module")
def geo_cache(tmp_path_factory) -> Path:
    """One geometry-table cache for the module: each table is built once."""
    return tmp_path_factory.mktemp("geometry-cache")


def design_file(tmp_path: Path, body: dict, name: str = "d.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(body, sort_keys=False))
    return p


# --------------------------------------------------------------------------------------------
# 1. ownership and locks: a folder holding other output is refused, byte for byte untouched

FOREIGN = {
    "run-folder": {"summary.json": '{"status": "ok", "files": {"timeseries": "timeseries.parquet"}}',
                   "timeseries.parquet": b"PAR1-not-really", "scene.yaml": "name: ref\n"},
    "stability-folder": {"summary.json": '{"command": "stability", "files": {"modes_rrd": "modes.rrd"}}',
                         "modes.rrd": b"RRF2"},
    "geometry-folder": {"summary.json": '{"command": "geometry", "files": {"table": "geometry.parquet"}}',
                        "geometry.parquet": b"PAR1"},
    "design-folder": {"summary.json": '{"command": "design"}', "journal.jsonl": '{"key": "a"}\n',
                      "design.json": '{"spec_hash": "x"}'},
    "study-folder": {"summary.json": '{"study": "speed", "files": {}}', "results.jsonl": "{}\n"},
    "bare-summary": {"summary.json": "not even json"},
    "summary-is-a-dir": {"summary.json/keep": "x"},
}


def _argv(command: str, tmp_path: Path, out: Path) -> list:
    if command == "design":
        return [design_file(tmp_path, QUAD), "--serial", "--out", out, "--quiet"]
    if command == "geometry":
        return [REF_PROFILES, "--out", out, "--quiet", "--no-figures", "--cache", tmp_path / "cache"]
    return [REF, *REFERENCE, "--modes", "--out", out, "--quiet"]


@pytest.mark.parametrize("command", ["stability", "geometry", "design"])
@pytest.mark.parametrize("kind", list(FOREIGN))
def test_folder_holding_other_output_is_refused(tmp_path, command, kind):
    out = tmp_path / "out"
    for name, content in FOREIGN[kind].items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    before = snapshot(out)
    code, _, err = run(command, _argv(command, tmp_path, out))
    assert_clean(code, err, 2, "--out")
    assert "--overwrite" in err or "directory" in err
    assert snapshot(out) == before


@pytest.mark.parametrize("command", ["stability", "geometry", "design"])
def test_folder_locked_by_another_writer_is_refused(tmp_path, command):
    out = tmp_path / "out"
    out.mkdir()
    fd = os.open(out / ".mbsrail.lock", os.O_RDWR | os.O_CREAT)  # another open file: another writer
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.write(fd, b"4242\n")
        code, _, err = run(command, _argv(command, tmp_path, out))
    finally:
        os.close(fd)
    assert_clean(code, err, 2, "another mbsrail run (pid 4242) is writing")
    assert snapshot(out) == {}


@pytest.mark.parametrize("command", ["stability", "geometry", "design"])
def test_out_is_a_file(tmp_path, command):
    out = tmp_path / "out"
    out.write_text("precious")
    code, _, err = run(command, _argv(command, tmp_path, out))
    assert_clean(code, err, 2, "is not a folder")
    assert out.read_text() == "precious"


def test_geometry_twice_into_one_folder_and_overwrite(tmp_path, geo_cache):
    out = tmp_path / "g"
    code, _, err = run("geometry", [REF_PROFILES, "--out", out, "--quiet", "--no-figures", "--cache", geo_cache])
    assert code == 0, err
    first = assert_complete(out, "geometry")
    before = snapshot(out)
    code, _, err = run("geometry", [REF_PROFILES, "--out", out, "--quiet", "--no-figures", "--cache", geo_cache])
    assert_clean(code, err, 2, "holds the output of 'mbsrail geometry'")
    assert snapshot(out) == before
    (out / "mine.txt").write_text("not the command's")
    code, _, err = run("geometry", [REF_PROFILES, "--out", out, "--quiet", "--no-figures", "--overwrite",
                                    "--cache", geo_cache])
    assert code == 0, err
    assert assert_complete(out, "geometry")["input_hash"] == first["input_hash"]
    assert (out / "mine.txt").read_text() == "not the command's"  # --overwrite deletes only its own files


def test_geometry_default_folder_is_timestamped(tmp_path, monkeypatch, geo_cache):
    monkeypatch.chdir(tmp_path)
    codes = [run("geometry", [REF_PROFILES, "--quiet", "--no-figures", "--cache", geo_cache])[0] for _ in range(2)]
    assert codes == [0, 0]
    folders = sorted((tmp_path / "logs").iterdir())
    assert len(folders) == 2 and all(f.name.startswith("ref_profiles-geometry-2") for f in folders)
    for f in folders:
        assert_complete(f, "geometry")


# --------------------------------------------------------------------------------------------
# 2. options checked and work bounded before anything is computed (exit 2, the option named)


@dataclass
class Case:
    id: str
    command: str
    args: list
    code: int
    phrase: str
    absent: str = ""  # a phrase the message must not contain (the wrong option named)
    files: dict[str, str | bytes] = field(default_factory=dict)


def S(*kv: str) -> list[str]:
    return [x for k in kv for x in ("--set", k)]


WORK = [
    Case("locus-to-1e6", "stability", [REF, "--locus", "--to", "1e6"], 2, "--to"),
    Case("locus-step-1e-4", "stability", [REF, "--locus", "--step", "1e-4"], 2, "--step"),
    Case("locus-step-0.01", "stability", [REF, "--locus", "--step", "0.01"], 2, "root-locus speeds"),
    Case("locus-from-below-1", "stability", [REF, "--locus", "--from", "0.5"], 2, "--from"),
    Case("locus-from-700", "stability", [REF, "--locus", "--from", "700", "--to", "800"], 2, "--from"),
    Case("locus-inf-to", "stability", [REF, "--locus", "--to", "inf"], 2, "--to"),
    Case("locus-text-step", "stability", [REF, "--locus", "--step", "small"], 2, "--step"),
    Case("modes-speed-1e6", "stability", [REF, "--modes", "--speed", "1e6"], 2, "--speed"),
    Case("modes-speed-0", "stability", [REF, "--modes", "--speed", "0"], 2, "--speed"),
    Case("bif-speeds-100000", "stability", [REF, "--bifurcation", "--speeds", "100000"], 2, "--speeds"),
    Case("bif-speeds-1", "stability", [REF, "--bifurcation", "--speeds", "1"], 2, "--speeds"),
    Case("bif-speeds-negative", "stability", [REF, "--bifurcation", "--speeds", "-3"], 2, "--speeds"),
    Case("bif-reversed", "stability", [REF, "--bifurcation", "--bif-from", "320", "--bif-to", "200"], 2, "--bif-from",
         absent="--ramp"),
    Case("bif-equal", "stability", [REF, "--bifurcation", "--bif-from", "250", "--bif-to", "250"], 2, "--bif-",
         absent="--ramp"),
    Case("bif-to-1e6", "stability", [REF, "--bifurcation", "--bif-to", "1e6"], 2, "--bif-to", absent="--ramp"),
    Case("bif-from-nan", "stability", [REF, "--bifurcation", "--bif-from", "nan"], 2, "--bif-from", absent="--ramp"),
    Case("ramp-from-1e6", "stability", [REF, "--ramp", "--ramp-from", "1e6"], 2, "--ramp-from",
         absent="simulation.duration"),
    Case("ramp-to-0.5", "stability", [REF, "--ramp", "--ramp-to", "0.5"], 2, "--ramp-to"),
    Case("ramp-rate-1e-6", "stability", [REF, "--ramp", "--ramp-rate", "1e-6"], 2, "--ramp-rate",
         absent="simulation.duration"),
    Case("ramp-rate-inf", "stability", [REF, "--ramp", "--ramp-rate", "inf"], 2, "--ramp-rate"),
    Case("ramp-rate-negative", "stability", [REF, "--ramp", "--ramp-rate", "-1"], 2, "--ramp-rate"),
    Case("stab-workers-0", "stability", [REF, "--bifurcation", "--workers", "0"], 2, "--workers"),
    Case("stab-workers-text", "stability", [REF, "--bifurcation", "--workers", "many"], 2, "--workers"),
    Case("stab-scene-is-dir", "stability", [str(ROOT / "scenes")], 2, "scenes"),
    Case("design-1e9-evaluations", "design", ["d.yaml", "--serial"], 2, "optimiser.population",
         files={"d.yaml": yaml.safe_dump(dict(QUAD, optimiser={"population": 10000, "generations": 100000}))}),
    Case("design-1e6-sobol", "design", ["d.yaml", "--serial"], 2, "sensitivity.n",
         files={"d.yaml": yaml.safe_dump(SOBOL)}),
    Case("design-workers-0", "design", ["d.yaml", "--workers", "0"], 2, "--workers",
         files={"d.yaml": yaml.safe_dump(QUAD)}),
    Case("design-resume-nothing", "design", ["d.yaml", "--serial", "--resume", "--out", "nowhere"], 2, "--resume",
         files={"d.yaml": yaml.safe_dump(QUAD)}),
    Case("design-empty-file", "design", ["d.yaml", "--serial"], 2, "d.yaml", files={"d.yaml": ""}),
    Case("design-list", "design", ["d.yaml", "--serial"], 2, "d.yaml", files={"d.yaml": "- 1\n- 2\n"}),
    Case("design-population-text", "design", ["d.yaml", "--serial"], 2, "population",
         files={"d.yaml": yaml.safe_dump(dict(QUAD, optimiser={"population": "big"}))}),
    Case("design-set-not-kv", "design", ["d.yaml", "--serial", "--set", "optimiser.generations"], 2, "KEY=VALUE",
         files={"d.yaml": yaml.safe_dump(QUAD)}),
    Case("compare-realisations-1", "compare", [REF, "--realisations", "1"], 2, "--realisations"),
    Case("compare-realisations-huge-work", "compare", [REF, "--realisations", "10000", "--duration", "86400"], 2,
         "--realisations"),
    Case("compare-duration-nan", "compare", [REF, "--duration", "nan"], 2, "--duration"),
    Case("compare-duration-negative", "compare", [REF, "--duration", "-5"], 2, "--duration"),
    Case("compare-engine-frequency", "compare", [REF, "--engine", "frequency"], 2, "--engine"),
    Case("compare-bad-key", "compare", [REF, *S("vehicle.k_ycc=1")], 2, "unknown key"),
    Case("compare-missing-scene", "compare", ["nope.yaml"], 2, "nope.yaml"),
    Case("cross-unknown-check", "crosscheck", [REF, "--checks", "eig,speed"], 2, "--checks"),
    Case("cross-empty-checks", "crosscheck", [REF, "--checks", ","], 2, "--checks"),
    Case("cross-curve-on-straight", "crosscheck", [REF, "--checks", "curve"], 2, "no curved track.route"),
    Case("cross-speed-text", "crosscheck", [REF, "--speeds", "fast"], 2, "--speeds"),
    Case("cross-speed-1e6", "crosscheck", [REF, "--speeds", "1e6"], 2, "--speeds"),
    Case("cross-hunting-0", "crosscheck", [REF, "--hunting-speed", "0"], 2, "--hunting-speed"),
    Case("cross-exudyn-step-0", "crosscheck", [REF, "--exudyn-step", "0"], 2, "--exudyn-step"),
    Case("cross-exudyn-step-nan", "crosscheck", [REF, "--exudyn-step", "nan"], 2, "--exudyn-step"),
    Case("cross-missing-scene", "crosscheck", ["nope.yaml"], 2, "nope.yaml"),
    Case("cross-bad-key", "crosscheck", [REF, *S("track.speed_kmhh=1")], 2, "unknown key"),
    Case("replay-missing", "replay", ["nope.mcap"], 2, "no such log"),
    Case("replay-text-file", "replay", ["log.mcap"], 2, "not an MCAP file", files={"log.mcap": "hello"}),
    Case("replay-empty-file", "replay", ["log.mcap"], 2, "log.mcap", files={"log.mcap": b""}),
    Case("replay-magnify-0", "replay", ["log.mcap", "--magnify", "0"], 2, "--magnify", files={"log.mcap": "x"}),
    Case("replay-magnify-nan", "replay", ["log.mcap", "--magnify", "nan"], 2, "--magnify", files={"log.mcap": "x"}),
    Case("replay-rrd-is-dir", "replay", ["log.mcap", "--rrd", "."], 2, "--rrd",
         files={"log.mcap": b"\x89MCAP0\r\n" + b"\x00" * 64}),
    Case("replay-port-text", "replay", ["log.mcap", "--port", "http"], 2, "--port", files={"log.mcap": "x"}),
    Case("study-batch-0", "study", [str(ROOT / "scenes" / "studies" / "speed.yaml"), "--batch", "0"], 2, "--batch"),
    Case("study-batch-text", "study", [str(ROOT / "scenes" / "studies" / "speed.yaml"), "--batch", "lots"], 2,
         "--batch"),
    Case("study-seeds-0", "study", [str(ROOT / "scenes" / "studies" / "speed.yaml"), "--seeds", "0"], 2, "--seeds"),
    Case("study-workers-0", "study", [str(ROOT / "scenes" / "studies" / "speed.yaml"), "--workers", "0"], 2,
         "--workers"),
    Case("study-missing", "study", ["nope.yaml"], 2, "nope.yaml"),
    Case("study-same-twice", "study", [str(ROOT / "scenes" / "studies" / "speed.yaml")] * 2, 2, "same name"),
    Case("cli-unknown-command", "cli", ["frobnicate"], 2, "unknown command"),
]


@pytest.mark.parametrize("case", WORK, ids=[c.id for c in WORK])
def test_refused_up_front(tmp_path, monkeypatch, case):
    monkeypatch.chdir(tmp_path)
    for name, content in case.files.items():
        (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    before = snapshot(tmp_path)
    code, _, err = run(case.command, case.args)
    assert_clean(code, err, case.code, case.phrase)
    if case.absent:
        assert case.absent not in err, err
    assert snapshot(tmp_path) == before  # no folder made, nothing written


# --------------------------------------------------------------------------------------------
# 3. design --resume on corrupt inputs: refused, the folder untouched


def _resumable(tmp_path: Path) -> tuple[Path, Path]:
    """A completed small design run, to be resumed."""
    path = design_file(tmp_path, QUAD)
    out = tmp_path / "d"
    code, _, err = run("design", [path, "--serial", "--out", out, "--quiet", "--no-figures"])
    assert code == 0, err
    assert_complete(out, "design")
    return path, out


CORRUPT = {
    "journal-null-line": ("journal.jsonl", lambda t: t.replace("\n", "\nnull\n", 1), "line 2"),
    "journal-list-line": ("journal.jsonl", lambda t: "[1, 2]\n" + t, "line 1"),
    "journal-number-line": ("journal.jsonl", lambda t: t + "42\n", "not an evaluation record"),
    "journal-key-not-text": ("journal.jsonl", lambda t: '{"key": 5}\n' + t, "line 1"),
    "meta-not-json": ("design.json", lambda t: "{not json", "design.json"),
    "meta-a-list": ("design.json", lambda t: "[]", "not a design record"),
    "meta-empty": ("design.json", lambda t: "", "design.json"),
    "meta-binary": ("design.json", lambda t: "\x00\xff\xfe", "design.json"),
    "meta-other-design": ("design.json", lambda t: t.replace('"spec_hash": "', '"spec_hash": "0'), "different design"),
}


@pytest.mark.parametrize("kind", list(CORRUPT))
def test_design_resume_on_corrupt_inputs(tmp_path, kind):
    path, out = _resumable(tmp_path)
    name, spoil, phrase = CORRUPT[kind]
    (out / name).write_bytes(spoil((out / name).read_text(errors="replace")).encode("utf-8", "surrogateescape"))
    before = snapshot(out)
    code, _, err = run("design", [path, "--serial", "--resume", "--out", out, "--quiet", "--no-figures"])
    assert_clean(code, err, 2, phrase)
    assert snapshot(out) == before


def test_design_resume_with_a_cut_line_continues(tmp_path):
    path, out = _resumable(tmp_path)
    with open(out / "journal.jsonl", "a") as fh:
        fh.write('{"key": "cut short by a ki')  # a hard kill mid-line: that evaluation is done again
    code, _, err = run("design", [path, "--serial", "--resume", "--out", out, "--quiet", "--no-figures"])
    assert code == 0, err
    s = assert_complete(out, "design")
    assert s["evaluations"]["new"] == 0 and s["evaluations"]["from_journal"] > 0


def test_design_into_its_own_folder_needs_resume_or_overwrite(tmp_path):
    path, out = _resumable(tmp_path)
    before = snapshot(out)
    code, _, err = run("design", [path, "--serial", "--out", out, "--quiet", "--no-figures"])
    assert_clean(code, err, 2, "--resume")
    assert snapshot(out) == before
    code, _, err = run("design", [path, "--serial", "--out", out, "--quiet", "--no-figures", "--overwrite"])
    assert code == 0, err
    s = assert_complete(out, "design")
    assert s["evaluations"]["from_journal"] == 0  # started afresh


# --------------------------------------------------------------------------------------------
# 4. profile files (through the geometry command: refused before any table is built)


def _prw(kind: str = "1", spline: str = "", points: str | None = None) -> str:
    from mbsrail.profiles.standard import s1002_F

    S = np.linspace(-70, 60, 131)
    pts = points if points is not None else "\n".join(f"{-a:.6f} {b:.6f}" for a, b in zip(S, s1002_F(S)))
    return (f"header.begin\n  version = 1\n  type = {kind}\nheader.end\nspline.begin\n  mirror.y = 0\n{spline}"
            f"  point.begin\n{pts}\n  point.end\nspline.end\n")


PROFILE_FILES = [
    Case("prw-type-inf", "geometry", [], 2, "header type", files={"w.prw": _prw("inf")}),
    Case("prw-type-nan", "geometry", [], 2, "header type", files={"w.prw": _prw("nan")}),
    Case("prw-type-2", "geometry", [], 2, "header type", files={"w.prw": _prw("2")}),
    Case("prw-type-rail", "geometry", [], 2, "rail profile", files={"w.prw": _prw("0")}),
    Case("prw-shift-inf", "geometry", [], 2, "shift.y", files={"w.prw": _prw(spline="  shift.y = inf\n")}),
    Case("prw-units-nan", "geometry", [], 2, "units.len.f", files={"w.prw": _prw(spline="  units.len.f = nan\n")}),
    Case("prw-units-0", "geometry", [], 2, "units.len.f", files={"w.prw": _prw(spline="  units.len.f = 0\n")}),
    Case("prw-bounds-empty", "geometry", [], 2, "bound", files={"w.prw": _prw(
        spline="  bound.y.min = 500\n  bound.y.max = 600\n  bound.z.min = -50\n  bound.z.max = 50\n")}),
    Case("prw-point-nan", "geometry", [], 2, "finite", files={"w.prw": _prw(points="0 0\nnan 1\n5 0.1\n")}),
    Case("prw-point-inf", "geometry", [], 2, "finite", files={"w.prw": _prw(points="0 0\n1 inf\n5 0.1\n")}),
    Case("prw-rotate", "geometry", [], 2, "rotate", files={"w.prw": _prw(spline="  rotate = 5\n")}),
    Case("prw-no-points", "geometry", [], 2, "no points", files={"w.prw": _prw(points="")}),
    Case("flangeback-beyond-gauge", "geometry", S("vehicle.flangeback=1.42", "track.gauge=1.40"), 2,
         "vehicle.flangeback"),
    Case("flangeback-equal-gauge", "geometry", S("vehicle.flangeback=1.41", "track.gauge=1.41"), 2, "track.gauge"),
]


@pytest.mark.parametrize("case", PROFILE_FILES, ids=[c.id for c in PROFILE_FILES])
def test_profile_files_refused(tmp_path, monkeypatch, case):
    monkeypatch.chdir(tmp_path)
    for name, content in case.files.items():
        (tmp_path / name).write_text(content if isinstance(content, str) else content.decode())
    wheel = S(f"contact.wheel={tmp_path / 'w.prw'}") if case.files else []
    before = snapshot(tmp_path)
    code, _, err = run("geometry", [REF_PROFILES, *wheel, *case.args, "--out", tmp_path / "g", "--no-figures",
                                    "--cache", tmp_path / "cache"])
    assert_clean(code, err, case.code, case.phrase)
    assert snapshot(tmp_path) == before


def test_prr_with_both_bounds_reads(tmp_path):
    """bound.y and bound.z together used to index the second mask with the first one's result."""
    from mbsrail.profiles.readers import read_profile
    from mbsrail.profiles.standard import e60_points

    y, z = e60_points(0.5)  # mm
    pts = "\n".join(f"{a:.6f} {b:.6f}" for a, b in zip(y, z))
    body = _prw("0", "  bound.y.min = -30\n  bound.y.max = 30\n  bound.z.min = -1\n  bound.z.max = 10\n", pts)
    (tmp_path / "r.prr").write_text(body)
    r = read_profile(tmp_path / "r.prr", "rail")
    keep = (y >= -30) & (y <= 30) & (z >= -1) & (z <= 10)
    assert 20 < r.y_raw.size == int(keep.sum()) < y.size  # both bounds applied, together
    assert np.all(np.abs(r.y_raw) <= 0.030 + 1e-9)


# --------------------------------------------------------------------------------------------
# 5. full and read-only disks: exit 3, no summary.json, no temporary or empty file


def _fail_writes(monkeypatch, target: str, err: int = errno.ENOSPC) -> None:
    """The folder's atomic writer fails for ``target`` as a full (ENOSPC) or read-only (EROFS)
    disk makes it fail: the temporary file is left partly written, then the error."""
    import mbsrail.commands.design as design_cmd
    import mbsrail.commands.folder as folder
    import mbsrail.outputs.run_folder as output

    real = output.atomic_write

    def failing(path, write):
        if Path(path).name == target:
            def partial(tmp):
                Path(tmp).write_bytes(b"half")
                raise OSError(err, os.strerror(err), str(tmp))
            return real(path, partial)
        return real(path, write)

    monkeypatch.setattr(folder, "atomic_write", failing)
    monkeypatch.setattr(design_cmd, "atomic_write", failing)
    monkeypatch.setattr(design_cmd, "atomic_write_text", lambda p, text: failing(p, lambda tmp: tmp.write_text(text)))


def _no_debris(d: Path) -> None:
    if not d.exists():
        return
    assert not (d / "summary.json").exists()
    left = [p.name for p in d.iterdir() if p.name.startswith(".tmp-") or (p.is_file() and p.stat().st_size == 0
                                                                           and p.name != ".mbsrail.lock")]
    assert not left, left


GEOMETRY_FILES = ["geometry.parquet", "conicity.csv", "delta_r.png", "contact_map.png", "summary.json"]


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS], ids=["full", "read-only"])
@pytest.mark.parametrize("target", GEOMETRY_FILES)
def test_geometry_on_a_failing_disk(tmp_path, monkeypatch, geo_cache, target, err):
    _fail_writes(monkeypatch, target, err)
    out = tmp_path / "g"
    args = [REF_PROFILES, "--out", out, "--quiet", "--cache", geo_cache]
    code, _, stderr = run("geometry", args + ([] if target.endswith(".png") else ["--no-figures"]))
    assert_clean(code, stderr, 3, os.strerror(err))
    _no_debris(out)
    monkeypatch.undo()  # the disk has room again: the same folder is usable, its debris replaced
    code, _, stderr = run("geometry", args + ["--no-figures", "--overwrite"])
    assert code == 0, stderr
    assert_complete(out, "geometry")


@pytest.mark.parametrize("target", ["modes.rrd", "summary.json"])
def test_stability_on_a_full_disk(tmp_path, monkeypatch, target):
    _fail_writes(monkeypatch, target)
    out = tmp_path / "s"
    code, _, err = run("stability", [REF, *REFERENCE, "--modes", "--out", out, "--quiet"])
    assert_clean(code, err, 3, "No space left on device")
    _no_debris(out)


@pytest.mark.parametrize("target", ["journal.csv", "journal.parquet", "summary.json", "design.json"])
def test_design_on_a_full_disk(tmp_path, monkeypatch, target):
    _fail_writes(monkeypatch, target)
    out = tmp_path / "d"
    code, _, err = run("design", [design_file(tmp_path, QUAD), "--serial", "--out", out, "--quiet", "--no-figures"])
    assert_clean(code, err, 3, "No space left on device")
    _no_debris(out)  # no 0-byte file either (best.yaml was one)


# --------------------------------------------------------------------------------------------
# 6. the Python API: wrong kinds of arguments refused up front, naming the argument


def _api_cases():
    import mbsrail

    scene = mbsrail.load_scene(REF)
    return {
        "simulate-42": (lambda: mbsrail.simulate(42), "got int 42"),
        "simulate-None": (lambda: mbsrail.simulate(None), "got NoneType"),
        "simulate-list": (lambda: mbsrail.simulate([1, 2]), "got list"),
        "simulate-bytes": (lambda: mbsrail.simulate(b"scenes/ref.yaml"), "got bytes"),
        "simulate-progress-text": (lambda: mbsrail.simulate(scene, progress="x"), "progress"),
        "simulate-should-stop-1": (lambda: mbsrail.simulate(scene, should_stop=1), "should_stop"),
        "simulate-sink-object": (lambda: mbsrail.simulate(scene, sinks=[object()]), "sinks[0]"),
        "simulate-sink-no-close": (lambda: mbsrail.simulate(scene, sinks=[type("W", (), {"write": print})()]),
                                   "no close"),
        "simulate-sinks-5": (lambda: mbsrail.simulate(scene, sinks=5), "sinks"),
        "simulate-sinks-text": (lambda: mbsrail.simulate(scene, sinks="abc"), "sinks"),
        "simulate-unknown-engine": (lambda: mbsrail.simulate(scene, engine="warp"), "warp"),
        "linearize-42": (lambda: mbsrail.linearize(42), "got int"),
        "linearize-speed-text": (lambda: mbsrail.linearize(scene, speed_kmh="fast"), "speed_kmh"),
        "linearize-speed-negative": (lambda: mbsrail.linearize(scene, speed_kmh=-5), "speed_kmh"),
        "load-scene-float": (lambda: mbsrail.load_scene(3.5), "got float"),
        "load-scene-overrides-5": (lambda: mbsrail.load_scene(REF, overrides=5), "overrides"),
        "load-scene-missing": (lambda: mbsrail.load_scene("nope.yaml"), "nope.yaml"),
    }


API = list(_api_cases())


@pytest.mark.parametrize("name", API)
def test_api_refuses_wrong_arguments(name):
    from mbsrail.errors import InputError

    call, phrase = _api_cases()[name]
    with pytest.raises(InputError) as info:
        call()
    assert phrase in str(info.value), str(info.value)


def test_api_save_speaks_of_its_own_arguments(tmp_path):
    import mbsrail

    scene = mbsrail.load_scene(REF, {"simulation.duration": 3.0, "simulation.transient": 1.0, "output.mcap": False})
    run_ = mbsrail.simulate(scene, engine="reference")
    out = tmp_path / "r"
    run_.save(out)
    before = snapshot(out)
    from mbsrail.errors import InputError

    with pytest.raises(InputError) as info:
        run_.save(out)
    msg = str(info.value)
    assert "run_dir" in msg and "overwrite=True" in msg and "--out" not in msg and "--overwrite" not in msg
    assert snapshot(out) == before
    with pytest.raises(InputError, match="run_dir"):
        run_.save(5)


# --------------------------------------------------------------------------------------------
# 7. signals: exit 130, what was computed kept, no traceback


@pytest.mark.parametrize("when", ["at-start", "mid-ramp"])
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_stability_ramp_interrupted(tmp_path, monkeypatch, sig, when):
    from mbsrail import api  # the ramp runs through the public API's simulate

    if when == "at-start":
        signal_on(monkeypatch, api, "simulate", sig)
    else:  # once 2 s of the ramp's run are simulated (its progress report)
        real = api.simulate

        def simulate(*a, progress=None, **kw):
            def report(t):
                if t > 2.0:
                    os.kill(os.getpid(), sig)
                if progress is not None:
                    progress(t)
            return real(*a, progress=report, **kw)

        monkeypatch.setattr(api, "simulate", simulate)
    out = tmp_path / "s"
    code, _, err = run("stability", [REF, *REFERENCE, "--ramp", "--ramp-from", "300", "--ramp-to", "280",
                                     "--ramp-rate", "20", "--out", out, "--quiet"])
    assert_clean(code, err, 130, "interrupted")
    s = assert_complete(out, "stability")
    assert s["status"] == "interrupted"
    assert s["ramp_down"]["status"] == "interrupted"  # the ramp as far as it got is kept
    assert (s["ramp_down"]["simulated_s"] > 2.0) == (when == "mid-ramp")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_stability_locus_interrupted_keeps_the_modes(tmp_path, monkeypatch, sig):
    import mbsrail.stability.locus as locus

    signal_on(monkeypatch, locus, "eig_all", sig, nth=40)  # within the root locus, after the critical speed
    out = tmp_path / "s"
    code, _, err = run("stability", [REF, *REFERENCE, "--modes", "--locus", "--from", "100", "--to", "300",
                                     "--step", "2", "--out", out, "--quiet", "--no-rrd"])
    assert_clean(code, err, 130, "interrupted")
    s = assert_complete(out, "stability")
    assert s["status"] == "interrupted" and len(s["modes"]["list"]) > 0


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_stability_bifurcation_interrupted(tmp_path, monkeypatch, sig, compiled_reference):  # timed: compiled first
    import time

    import mbsrail.stability.nonlinear as nl

    def blocking_start(*a, **kw):  # stands in for the Dask cluster's start and waits
        os.kill(os.getpid(), sig)
        time.sleep(30)
        raise AssertionError("the signal did not end the blocking call")

    monkeypatch.setattr(nl, "start_client", blocking_start)
    out = tmp_path / "s"
    t0 = time.monotonic()
    code, _, err = run("stability", [REF, *REFERENCE, "--modes", "--bifurcation", "--speeds", "3", "--out", out,
                                     "--quiet", "--no-rrd"])
    assert time.monotonic() - t0 < 25
    assert_clean(code, err, 130, "interrupted")
    s = assert_complete(out, "stability")
    assert s["status"] == "interrupted" and "modes" in s and "bifurcation" not in s


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_crosscheck_interrupted_is_not_failed(monkeypatch, sig):
    from mbsrail import api  # crosscheck runs both engines through the public API

    signal_on(monkeypatch, api, "simulate", sig)
    code, out, err = run("crosscheck", [REF, "--checks", "time", *S("simulation.duration=6", "simulation.transient=1"),
                                        "--quiet"])
    assert_clean(code, err, 130, "interrupted")
    assert "FAILED" not in out + err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_geometry_interrupted(tmp_path, monkeypatch, geo_cache, sig):
    import mbsrail.commands.geometry as geo

    signal_on(monkeypatch, geo, "conicity_table", sig)
    out = tmp_path / "g"
    code, _, err = run("geometry", [REF_PROFILES, "--out", out, "--quiet", "--cache", geo_cache])
    assert_clean(code, err, 130, "interrupted")
    s = assert_complete(out, "geometry")
    assert s["status"] == "interrupted" and "geometry.parquet" in s["files"].values()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_design_interrupted_then_resumed(tmp_path, monkeypatch, sig):
    import mbsrail.design.execute as E

    path = design_file(tmp_path, dict(QUAD, optimiser={"population": 8, "generations": 6, "seed": 3}))
    signal_on(monkeypatch, E.Book, "evaluate", sig, nth=3)
    out = tmp_path / "d"
    code, _, err = run("design", [path, "--serial", "--out", out, "--quiet", "--no-figures"])
    assert_clean(code, err, 130, "--resume")
    s = assert_complete(out, "design")
    assert s["status"] == "interrupted"
    monkeypatch.undo()
    code, _, err = run("design", [path, "--serial", "--resume", "--out", out, "--quiet", "--no-figures"])
    assert code == 0, err
    s = assert_complete(out, "design")
    assert s["status"] == "done" and s["evaluations"]["from_journal"] > 0


def test_two_studies_interrupted_between_them(tmp_path, monkeypatch):
    import mbsrail.studies.execute as X

    body = yaml.safe_load((ROOT / "scenes" / "studies" / "speed.yaml").read_text())
    files = []
    for name in ("one", "two"):
        b = dict(body, name=name, engine="frequency")
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(b).replace("base: ../ref.yaml", f"base: {REF}"))
        files.append(tmp_path / f"{name}.yaml")
    signal_on(monkeypatch, X, "finalise", signal.SIGINT)  # while the first study's tables are written
    out = tmp_path / "st"
    code, _, err = run("study", [*files, "--out", out, "--quiet", "--no-figures"])
    assert_clean(code, err, 130, "interrupted")
    for name in ("one", "two"):
        assert json.loads((out / name / "summary.json").read_text())["runs_total"] > 0


# --------------------------------------------------------------------------------------------
# 8. two processes on one folder: the second is refused, the first's journal holds each design once


def test_two_designs_on_one_folder_at_once(tmp_path):
    import subprocess
    import sys
    import time

    body = dict(QUAD, name="sleepy", evaluator="synthetic.sleepy", optimiser={"population": 8, "generations": 8,
                                                                            "seed": 4})
    path = design_file(tmp_path, body)
    out = tmp_path / "D"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    first = subprocess.Popen([sys.executable, "-m", "mbsrail.commands.design", str(path), "--out", str(out), "--serial",
                              "--quiet", "--no-figures"], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 60
        while time.time() < deadline and not (out / "journal.jsonl").exists() and first.poll() is None:
            time.sleep(0.05)
        code, _, err = run("design", [path, "--out", out, "--serial", "--quiet", "--no-figures"])
        assert_clean(code, err, 2, f"another mbsrail run (pid {first.pid}) is writing")
    finally:
        _, first_err = first.communicate(timeout=120)
    assert first.returncode == 0, first_err
    assert_complete(out, "design")
    keys = [json.loads(x)["key"] for x in (out / "journal.jsonl").read_text().splitlines()]
    assert len(keys) == len(set(keys)) > 0  # every evaluation once


@pytest.mark.parametrize("target", ["best.yaml", "summary.json"])
def test_scene_design_on_a_full_disk_leaves_no_empty_best_yaml(tmp_path, monkeypatch, target):
    """The design of scenes/designs/lateral.yaml (frequency engine) used to leave a 0-byte best.yaml."""
    text = (ROOT / "scenes" / "designs" / "lateral.yaml").read_text().replace("base: ../ref.yaml", f"base: {REF}")
    path = tmp_path / "lateral.yaml"
    path.write_text(text)
    _fail_writes(monkeypatch, target)
    out = tmp_path / "d"
    code, _, err = run("design", [path, "--serial", "--no-verify", "--no-figures", "--quiet", "--out", out,
                                  "--set", "optimiser.population=6", "--set", "optimiser.generations=2",
                                  "--set", "stability.min_damping=0.01"])
    assert_clean(code, err, 3, "No space left on device")
    _no_debris(out)  # no 0-byte best.yaml, no temporary file, no summary.json
    assert target == "summary.json" or not (out / "best.yaml").exists()
    if target == "summary.json":  # written before summary.json, whole
        assert yaml.safe_load((out / "best.yaml").read_text())["name"] == "lateral-best"


def test_design_failing_says_why_even_quiet(tmp_path):
    text = (ROOT / "scenes" / "designs" / "lateral.yaml").read_text().replace("base: ../ref.yaml", f"base: {REF}")
    path = tmp_path / "lateral.yaml"
    path.write_text(text)
    out = tmp_path / "d"
    code, _, err = run("design", [path, "--serial", "--no-verify", "--no-figures", "--quiet", "--out", out,
                                  "--set", "optimiser.population=4", "--set", "optimiser.generations=1",
                                  "--set", "stability.min_damping=0.9"])  # no design can be feasible
    assert code in (2, 3) and "Traceback" not in err
    assert "error:" in err and "min_damping" in err, err
    assert_complete(out, "design")
