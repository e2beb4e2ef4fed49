"""Hostile input (issue 9, input half): a table of bad scene files, --set values, alignment files
and study files, each with the exit code and a phrase its message must contain.

Every case asserts: no traceback, the exit code, the phrase, less than 10 kB on stderr, no Python
warning, and the --out folder untouched after an input error (complete and readable after exit 0).
Most cases run in-process through the same ``main`` the command line uses; the ones marked
``sub`` run as real subprocesses, to prove the no-traceback property end to end. The corpus files
are in tests/hostile/; the few that are large are generated here.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from mbsrail import run
from mbsrail.commands import replay, study

ROOT = Path(__file__).resolve().parents[2]
H = Path(__file__).resolve().parents[1] / "hostile"
REF = str(ROOT / "scenes" / "ref.yaml")
TINY = str(ROOT / "scenes" / "studies" / "tiny.yaml")
MAX_STDERR = 10_000
HANG_S = 30.0  # every case takes < 2 s; beyond this it would have hung (the 9-level bomb ran > 100 s)
# a run that must finish: 0.5 s on the reference engine, no MCAP, no figure (< 0.2 s)
FAST = ["--set", "simulation.duration=0.5", "--set", "simulation.transient=0.1", "--set", "simulation.engine=reference",
        "--set", "output.mcap=false", "--set", "output.figure=false"]


@dataclass(frozen=True)
class Case:
    id: str
    tool: str  # run | study | replay
    args: list[str]
    code: int
    phrase: str
    sub: bool = False  # as a subprocess
    absent: tuple[str, ...] = field(default=())  # phrases that must not appear


def S(*sets: str) -> list[str]:
    return [a for s in sets for a in ("--set", s)]


def R(id, args, code, phrase, **kw) -> Case:
    return Case(id, "run", args, code, phrase, **kw)


def ST(id, args, code, phrase, **kw) -> Case:
    return Case(id, "study", args, code, phrase, **kw)


def A(name: str) -> list[str]:
    """A short run of the reference scene on the alignment file ``tests/hostile/<name>``."""
    return [REF, *S(f"track.irregularity.file={H / name}")]


CASES = [
    # --- defect 2: alias bombs, nesting depth, file size ------------------------------------
    R("bomb-9-levels", [str(H / "bomb9.yaml")], 2, "alias bomb", sub=True),
    R("bomb-8-levels", [str(H / "bomb8.yaml")], 2, "alias bomb"),
    R("alias-to-itself", [str(H / "self_alias.yaml")], 2, "refers to itself"),
    R("aliases-nest-deep", [str(H / "deep_alias.yaml")], 2, "aliases nest the data deeper"),
    R("flow-list-5000-deep", [str(H / "deep_flow_list.yaml")], 2, "nested deeper than 32 levels", sub=True),
    R("flow-map-200-deep", [str(H / "deep_flow_map.yaml")], 2, "nested deeper than 32 levels"),
    R("block-map-40-deep", [str(H / "deep_block.yaml")], 2, "nested deeper than 32 levels"),
    R("file-over-256kB", ["{T}/big.yaml"], 2, "larger than 256 kB"),
    R("25k-values", ["{T}/flat.yaml"], 2, "more than 20000 values"),
    R("set-value-bomb", [REF, *S("vehicle.m_c=[&a [1,1,1,1,1,1,1,1,1,1], *a, *a]", "name=" + "[" * 50 + "]" * 50)],
      2, "nested deeper"),
    R("long-unknown-key", ["{T}/longkey.yaml"], 2, "more characters"),
    R("long-string-for-number", [REF, *S("vehicle.m_c=" + "9" * 20 + "x" * 5000)], 2, "more characters"),
    R("huge-list-for-number", [REF, *S("vehicle.m_c=[" + ",".join(["1"] * 5000) + "]")], 2, "too large to show"),
    R("many-wrong-initials", [REF, *S("simulation.initial={" + ", ".join(f"d{i}: x" for i in range(500)) + "}")],
      2, "more errors"),
    # --- defect 7 / 9: unreadable scene paths -------------------------------------------------
    R("binary-png-scene", [str(H / "binary.png")], 2, "not a UTF-8 text file", sub=True),
    R("utf16-scene", [str(H / "utf16.yaml")], 2, "not a UTF-8 text file"),
    R("latin1-scene", [str(H / "latin1.yaml")], 2, "not a UTF-8 text file"),
    R("nul-bytes", [str(H / "nul.yaml")], 2, "NUL bytes"),
    R("directory-as-scene", [str(H)], 2, "is a directory", absent=("not found",)),
    R("missing-scene", ["{T}/nope.yaml"], 2, "not found"),
    R("scene-name-too-long", ["x" * 5000], 2, "File name too long"),
    R("align-name-too-long", [REF, *S("track.irregularity.file=" + "x" * 5000)], 2, "File name too long"),
    R("align-name-nul", [REF, *S('track.irregularity.file="a\\x00b"')], 2, "track.irregularity.file: 'a\x00b': embedded null"),
    R("initial-long-unknown-dof", ["{T}/initial_long.yaml"], 2, "unknown DOF 'qqq"),
    R("device-as-scene", ["/dev/null"], 2, "not a regular file"),
    R("unclosed-list", [str(H / "unclosed.yaml")], 2, "not valid YAML"),
    R("tab-indent", [str(H / "tabs.yaml")], 2, "not valid YAML"),
    R("python-tag", [str(H / "python_tag.yaml")], 2, "not valid YAML", absent=("pwned",)),
    R("two-documents", [str(H / "two_docs.yaml")], 2, "not valid YAML"),
    R("scalar-scene", [str(H / "scalar.yaml")], 2, "must be a YAML mapping"),
    R("list-scene", [str(H / "list.yaml")], 2, "must be a YAML mapping"),
    # --- defect 8: duplicate keys, bools for numbers --------------------------------------------
    R("duplicate-top-key", [str(H / "dup_top.yaml")], 2, "duplicate key 'vehicle' at lines 1 and 4"),
    R("duplicate-nested-key", [str(H / "dup_nested.yaml")], 2, "duplicate key 'k_yc' at lines 2 and 4"),
    R("duplicate-flow-key", [str(H / "dup_flow.yaml")], 2, "duplicate key 'speed_kmh' at lines 1 and 1"),
    R("true-for-mass-file", [str(H / "bool_number.yaml")], 2, "vehicle.m_c: Input should be a number, not true/false"),
    R("true-for-mass", [REF, *S("vehicle.m_c=true")], 2, "not true/false"),
    R("false-for-speed", [REF, *S("track.speed_kmh=false")], 2, "not true/false"),
    R("true-for-harmonics", [REF, *S("track.irregularity.harmonics=true")], 2, "not true/false"),
    R("true-for-initial", [REF, *S("simulation.initial={wheelset1/y: true}")], 2, "not true/false"),
    R("units-in-number", [str(H / "string_number.yaml")], 2, "vehicle.m_c: Input should be a valid number"),
    R("list-for-number", [REF, *S("vehicle.m_c=[1, 2]")], 2, "vehicle.m_c"),
    R("number-for-section", [REF, *S("vehicle=5")], 2, "vehicle"),
    R("value-as-section", [REF, *S("vehicle.m_c.x=1")], 2, "is a value, not a section"),
    R("no-equals", [REF, *S("vehicle.m_c")], 2, "KEY.PATH=VALUE"),
    R("no-equals-long", [REF, *S("x" * 50_000)], 2, "more characters"),
    R("long-path-value-as-section", [REF, *S("vehicle.m_c." + "y" * 50_000 + "=1")], 2, "is a value, not a section"),
    R("empty-key", [REF, *S("=5")], 2, "empty key"),
    R("bad-engine", [REF, *S("simulation.engine=warp")], 2, "simulation.engine"),
    R("empty-name", [REF, *S("name=''")], 2, "name"),
    R("name-300-chars", [REF, *S("name=" + "n" * 300)], 2, "at most 200 characters"),
    R("output-rate-0.1-on-3s", [REF, *S("simulation.duration=3", "simulation.transient=1", "simulation.step=0.1",
                                         "simulation.output_rate=0.1")], 2, "output samples after the transient"),
    R("output-rate-1-on-3s", [REF, *S("simulation.duration=3", "simulation.transient=1", "simulation.step=0.01",
                                       "simulation.output_rate=1")], 2, "the statistics need at least 10"),
    # --- defect 3: non-finite and out-of-range numbers -------------------------------------------
    R("k_yc-inf", [REF, *S("vehicle.k_yc=inf")], 2, "vehicle.k_yc: Input should be a finite number", sub=True),
    R("h_c-dot-inf", [REF, *S("vehicle.h_c=.inf")], 2, "vehicle.h_c: Input should be a finite number"),
    R("inf-in-file", [str(H / "inf_values.yaml")], 2, "vehicle.k_yc: Input should be a finite number"),
    R("m_c-1e308", [REF, *S("vehicle.m_c=1e308")], 2, "vehicle.m_c: Input should be less than or equal to 1"),
    R("m_c-denormal", [REF, *S("vehicle.m_c=1e-320")], 2, "vehicle.m_c: Input should be greater than or equal to 1"),
    R("m_w-zero", [REF, *S("vehicle.m_w=0")], 2, "vehicle.m_w"),
    R("J_yw-tiny", [REF, *S("vehicle.J_yw=1e-300")], 2, "vehicle.J_yw"),
    R("k_yb-negative", [REF, *S("vehicle.k_yb=-1")], 2, "accepted: 0 to 1e+10"),
    R("c_yc-nan", [REF, *S("vehicle.c_yc=nan")], 2, "vehicle.c_yc: Input should be a finite number"),
    R("g-huge", [REF, *S("vehicle.g=1e6")], 2, "vehicle.g"),
    R("duration-1e308", [REF, *S("simulation.duration=1e308")], 2, "simulation.duration", sub=True),
    R("duration-inf", [REF, *S("simulation.duration=.inf")], 2, "simulation.duration"),
    R("duration-a-day-at-200Hz", [REF, *S("simulation.duration=86400")], 2, "GB of memory"),
    R("step-1e-7-a-day", [REF, *S("simulation.duration=80000", "simulation.step=0.0000001",
                                   "simulation.output_rate=0.01")], 2, "steps; at most"),
    R("harmonics-narrow-band", [REF, *S("track.irregularity.wavelength_min=149", "track.irregularity.harmonics=200000")],
      2, "track alignment"),
    R("harmonics-too-many", [REF, *S("track.irregularity.harmonics=10000000")], 2, "track.irregularity.harmonics"),
    R("wavelength-tiny", [REF, *S("track.irregularity.wavelength_min=1e-300")], 2, "track.irregularity.wavelength_min"),
    R("floor-height-nan", [REF, *S("output.floor_height=.nan")], 2, "output.floor_height: Input should be a finite number"),
    R("scale-nan", [REF, *S("track.irregularity.scale=.nan")], 2, "track.irregularity.scale"),
    R("scale-huge", [REF, *S("track.irregularity.scale=1e300")], 2, "track.irregularity.scale"),
    R("initial-nan", [str(H / "nan_initial.yaml")], 2, "simulation.initial.wheelset1/y: Input should be a finite"),
    R("initial-huge", [REF, *S("simulation.initial={wheelset1/y: 1e300}")], 2, "accepted: -10 to 10"),
    R("speed-nan", [REF, *S("track.speed_kmh=.nan")], 2, "track.speed_kmh"),
    R("speed-neg-inf", [REF, *S("track.speed_kmh=-.inf")], 2, "track.speed_kmh"),
    R("speed-tiny", [REF, *S("track.speed_kmh=1e-300")], 2, "accepted: 1 to 600"),
    R("mu-tiny", [REF, *S("contact.mu=1e-300")], 2, "contact.mu"),
    R("E-inf", [REF, *S("contact.E=inf")], 2, "contact.E"),
    R("G-nan", [REF, *S("contact.G=.nan")], 2, "contact.G"),
    R("Q_0-neg-inf", [REF, *S("contact.Q_0=-.inf")], 2, "contact.Q_0"),
    R("kalker-inf", [REF, *S("contact.kalker.C11=.inf")], 2, "contact.kalker.C11"),
    R("gamma_e-nan", [REF, *S("contact.gamma_e=.nan")], 2, "'derived'"),
    R("sigma-tiny", [REF, *S("contact.sigma=1e-300")], 2, "contact.sigma"),
    R("A-inf", [REF, *S("track.irregularity.spectrum=custom", "track.irregularity.A=.inf")], 2, "track.irregularity.A"),
    R("seed-negative", [REF, *S("track.irregularity.seed=-1")], 2, "track.irregularity.seed"),
    R("seed-float", [REF, *S("track.irregularity.seed=1.5")], 2, "track.irregularity.seed"),
    R("seed-huge", [REF, *S("track.irregularity.seed=" + "9" * 30)], 2, "track.irregularity.seed"),
    R("rtol-nan", [REF, *S("simulation.rtol=.nan")], 2, "simulation.rtol"),
    R("max-flange-excess-inf", [REF, *S("simulation.max_flange_excess=.inf")], 2, "simulation.max_flange_excess"),
    R("log-rate-inf", [REF, *S("output.log_rate=.inf")], 2, "output.log_rate"),
    R("y_q_limit-negative", [REF, *S("output.y_q_limit=-1")], 2, "output.y_q_limit"),
    R("safety-yq-nan", [REF, *S("output.safety.yq_2m_max=.nan")], 2, "output.safety.yq_2m_max"),
    R("safety-alpha-huge", [REF, *S("output.safety.sum_y_alpha=1e300")], 2, "output.safety.sum_y_alpha"),
    R("safety-y-qst-inf", [REF, *S("output.safety.y_qst_max=.inf")], 2, "output.safety.y_qst_max"),
    R("safety-q-qst-negative", [REF, *S("output.safety.q_qst_max=-1")], 2, "output.safety.q_qst_max"),
    R("safety-unloading-above-1", [REF, *S("output.safety.unloading_max=2")], 2, "output.safety.unloading_max"),
    R("safety-flange-angle-90", [REF, *S("output.safety.flange_angle_deg=90")], 2, "accepted: 30 to 89"),
    R("safety-mu-true", [REF, *S("output.safety.nadal_mu=true")], 2, "output.safety.nadal_mu"),
    R("safety-enabled-text", [REF, *S("output.safety.enabled=maybe")], 2, "output.safety.enabled"),
    R("rcf-thresholds-out-of-order", [REF, *S("output.curving.rcf_onset_N=70")], 2, "rcf_onset_N < rcf_peak_N"),
    R("rcf-peak-index-nan", [REF, *S("output.curving.rcf_peak_index=.nan")], 2, "output.curving.rcf_peak_index"),
    R("nu-above-half", [REF, *S("contact.nu=0.7")], 2, "accepted: 0 to 0.5"),
    # --- defect 9: alignment files ---------------------------------------------------------------
    R("align-empty", A("align_empty.csv"), 2, "need >= 4 rows", absent=("Warning", "warning")),
    R("align-comments-only", A("align_comments.csv"), 2, "need >= 4 rows", absent=("Warning", "warning")),
    R("align-binary", A("align_binary.csv"), 2, "is not a text (CSV) file"),
    R("align-text", A("align_text.csv"), 2, "expected two numeric CSV columns"),
    R("align-one-column", A("align_one_column.csv"), 2, "need >= 4 rows"),
    R("align-nan", A("align_nan.csv"), 2, "NaN or infinite"),
    R("align-inf", A("align_inf.csv"), 2, "NaN or infinite"),
    R("align-huge-deviation", A("align_huge.csv"), 2, "at most 1 m"),
    R("align-decreasing", A("align_decreasing.csv"), 2, "increase strictly"),
    R("align-too-short", A("align_short.csv"), 2, "this run needs"),
    R("align-directory", [REF, *S(f"track.irregularity.file={H}")], 2, "is a directory"),
    R("align-missing", [REF, *S("track.irregularity.file=no/such.csv")], 2, "no such file"),
    # --- valid inputs that must keep working (no false alarms) -------------------------------------
    R("ok-reference", [REF, *FAST], 0, ""),
    R("ok-merge-key-override", [str(H / "merge_ok.yaml"), *FAST], 0, ""),
    R("ok-small-alias", [str(H / "alias_ok.yaml"), *FAST], 0, ""),
    R("ok-utf8-bom", [str(H / "bom_ok.yaml"), *FAST], 0, ""),
    R("ok-empty-file", [str(H / "empty.yaml"), *FAST], 0, ""),
    R("ok-comments-only", [str(H / "comments_only.yaml"), *FAST], 0, ""),
    R("ok-string-exponent", [REF, *FAST, *S("vehicle.k_yc=1.7e5")], 0, ""),
    R("ok-int-for-float", [REF, *FAST, *S("vehicle.m_c=34000")], 0, ""),
    R("ok-alignment-file", [REF, *FAST, *S(f"track.irregularity.file={H / 'align_ok.csv'}")], 0, ""),
    R("ok-10-samples", [REF, *FAST, *S("simulation.output_rate=25", "simulation.step=0.001")], 0, ""),
    R("derails-exit-3", [REF, *FAST, *S("simulation.initial={wheelset1/y: 0.05}")], 3, "results up to then are in"),
    # --- study files -------------------------------------------------------------------------------
    ST("study-binary", [str(H / "binary_study.yaml")], 2, "study file", sub=True),
    ST("study-binary-utf8", [str(H / "binary_study.yaml")], 2, "not a UTF-8 text file"),
    ST("study-png", [str(H / "binary.png")], 2, "not a UTF-8 text file"),
    ST("study-bomb", [str(H / "bomb_study.yaml")], 2, "alias bomb"),
    ST("study-deep", [str(H / "deep_study.yaml")], 2, "nested deeper than 32 levels"),
    ST("study-duplicate-key", [str(H / "dup_study.yaml")], 2, "duplicate key 'seeds' at lines 6 and 7"),
    ST("study-directory", [str(H)], 2, "is a directory", absent=("not found",)),
    ST("study-name-too-long", ["y" * 5000], 2, "File name too long"),
    ST("study-base-name-too-long", ["{T}/base_long.yaml"], 2, "File name too long"),
    ST("study-missing", ["{T}/nope.yaml"], 2, "study file '"),
    ST("study-set-bad-key", [TINY, *S("set.simulation.bogus=1")], 2, "set key 'simulation.bogus'",
       absent=("sweep key",)),
    ST("study-set-value-as-section", [TINY, *S("set.vehicle.m_c.x=1")], 2, "set key", absent=("sweep key",)),
    ST("study-set-section", [TINY, *S("set.vehicle=1")], 2, "set key 'vehicle' is a section; set one"),
    ST("study-set-inf", [TINY, *S("set.vehicle.k_yc=.inf")], 2, "vehicle.k_yc: Input should be a finite number"),
    ST("study-set-duration-1e308", [TINY, *S("set.simulation.duration=1e308")], 2, "simulation.duration"),
    ST("study-set-bomb", [TINY, *S("seeds=[&a [1,1,1,1,1,1,1,1,1,1], *a]")], 2, "seeds"),
    ST("study-set-deep", [TINY, *S("seeds=" + "[" * 40 + "]" * 40)], 2, "nested deeper"),
    ST("study-seeds-inf", [TINY, *S("seeds=.inf")], 2, "seeds"),
    ST("study-step-nan", [TINY, *S("step=.nan")], 2, "step"),
    ST("study-seeds-true", [TINY, *S("seeds=true")], 2, "(got True)"),
    ST("study-step-true", [TINY, *S("step=true")], 2, "step"),
    ST("study-confidence-true", [TINY, *S("report.confidence=true")], 2, "not true/false"),
    ST("study-long-set-text", [TINY, *S("x" * 50_000)], 2, "more characters"),
    ST("study-range-inf", ["{T}/range_inf.yaml"], 2, "finite number"),
    ST("study-base-directory", ["{T}/base_dir.yaml"], 2, "is a directory"),
    ST("study-base-binary", ["{T}/base_binary.yaml"], 2, "not a UTF-8 text file"),
    ST("study-base-duplicate", ["{T}/base_dup.yaml"], 2, "duplicate key"),
    ST("study-sweep-key-unknown", ["{T}/sweep_bad.yaml"], 2, "sweep key 'vehicle.k_ycc'"),
    # --- replay arguments --------------------------------------------------------------------------
    Case("replay-magnify-nan", "replay", ["{T}/x.mcap", "--magnify", "nan"], 2, "--magnify", sub=True),
    Case("replay-magnify-inf", "replay", ["{T}/x.mcap", "--magnify", "inf"], 2, "--magnify"),
    Case("replay-magnify-zero", "replay", ["{T}/x.mcap", "--magnify", "0"], 2, "--magnify"),
    Case("replay-magnify-negative", "replay", ["{T}/x.mcap", "--magnify=-3"], 2, "--magnify"),
    Case("replay-scene-attachment-bomb", "replay", ["{T}/bomb.mcap", "--rrd", "{T}/x.rrd"], 2, "alias bomb"),
    Case("replay-scene-attachment-binary", "replay", ["{T}/binary_scene.mcap", "--rrd", "{T}/x.rrd"], 2,
         "not a readable run log"),
]


def _generated(t: Path) -> None:
    """Corpus files too large to keep in the repository, or that need absolute paths."""
    (t / "big.yaml").write_text("description: '" + "x" * 300_000 + "'\n")
    (t / "flat.yaml").write_text("description: [" + ",".join(["0"] * 25_000) + "]\n")
    (t / "longkey.yaml").write_text("? " + "k" * 20_000 + "\n: 1\n")  # an explicit key: no 1024 limit
    head = f"schema_version: 1\nname: gen\nbase: {REF}\n"
    (t / "range_inf.yaml").write_text(head + "sweep:\n  vehicle.k_yc: {start: 1.0, stop: .inf, num: 3}\n")
    (t / "base_dir.yaml").write_text(f"schema_version: 1\nname: gen\nbase: {H}\nsweep:\n  vehicle.k_yc: [1.0]\n")
    (t / "base_binary.yaml").write_text(f"schema_version: 1\nname: gen\nbase: {H / 'binary.png'}\n"
                                        "sweep:\n  vehicle.k_yc: [1.0]\n")
    (t / "base_dup.yaml").write_text(f"schema_version: 1\nname: gen\nbase: {H / 'dup_nested.yaml'}\n"
                                     "sweep:\n  vehicle.k_yc: [1.0]\n")
    (t / "base_long.yaml").write_text(f"schema_version: 1\nname: gen\nbase: {'b' * 5000}\nsweep:\n  vehicle.k_yc: [1.0]\n")
    (t / "initial_long.yaml").write_text("simulation:\n  initial:\n    ? " + "q" * 3000 + "\n    : 0.001\n")
    (t / "sweep_bad.yaml").write_text(head + "sweep:\n  vehicle.k_ycc: [1.0, 2.0]\n")
    from mcap.writer import Writer

    for name, data in (("bomb.mcap", (H / "bomb9.yaml").read_bytes()), ("binary_scene.mcap", b"\xff\xfe\x00")):
        with open(t / name, "wb") as f:  # a run log whose scene attachment is hostile
            w = Writer(f)
            w.start()
            w.add_attachment(0, 0, "scene.yaml", "application/yaml", data)
            w.finish()


def _argv(case: Case, t: Path) -> list[str]:
    args = [a.replace("{T}", str(t)) for a in case.args]
    if case.tool in ("run", "study"):
        args += ["--quiet", "--out", str(t / "out")]
    return args


def _call(case: Case, argv: list[str], capsys) -> tuple[int, str, str]:
    if case.sub:
        mod = {"run": "mbsrail.run", "study": "mbsrail.commands.study", "replay": "mbsrail.commands.cli"}[case.tool]
        pre = ["replay"] if case.tool == "replay" else []
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        p = subprocess.run([sys.executable, "-m", mod, *pre, *argv], capture_output=True, text=True, check=False,
                           timeout=60, env=env, cwd=str(ROOT))
        return p.returncode, p.stdout, p.stderr
    fn = {"run": run.main, "study": study.main, "replay": replay.main}[case.tool]
    try:
        code = fn(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def _check_out(case: Case, code: int, out_dir: Path) -> None:
    if code == 2:  # an input error leaves --out untouched
        assert not out_dir.exists() or not any(out_dir.iterdir()), sorted(out_dir.iterdir())
        return
    if case.tool != "run":
        return
    import pandas as pd

    summary = json.loads((out_dir / "summary.json").read_text())
    table = pd.read_parquet(out_dir / "timeseries.parquet")
    assert len(table) > 0
    if code == 0:
        assert summary["status"] == "ok"
        assert all(math.isfinite(v) for v in summary["rms_lateral_acceleration"].values())
    else:
        assert summary["status"] != "ok"


@pytest.fixture(scope="module")
def corpus_tmp(tmp_path_factory, compiled_reference) -> Path:  # compiled first: the cases are timed
    t = tmp_path_factory.mktemp("hostile")
    _generated(t)
    return t


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_input(case: Case, corpus_tmp: Path, capsys) -> None:
    t = corpus_tmp / case.id
    t.mkdir()
    for f in corpus_tmp.iterdir():
        if f.is_file():
            (t / f.name).symlink_to(f)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code, out, err = _call(case, _argv(case, t), capsys)
    assert time.perf_counter() - t0 < HANG_S, "took too long: a hang"
    text = out + err
    assert "Traceback" not in text, text[-3000:]
    assert code == case.code, (code, err[-2000:])
    assert case.phrase in err, (case.phrase, err[-2000:])
    for a in case.absent:
        assert a not in text, (a, err[-2000:])
    assert len(err.encode()) < MAX_STDERR, len(err)
    ours = [w for w in caught if not issubclass(w.category, (DeprecationWarning, PendingDeprecationWarning))]
    assert not ours, [str(w.message) for w in ours]
    _check_out(case, code, t / "out")


def test_corpus_size() -> None:
    """The issue asks for every input defect and more: at least 70 cases on this side."""
    assert len(CASES) >= 70
    assert len({c.id for c in CASES}) == len(CASES)


def test_last_guard_for_an_unusable_model(monkeypatch, capsys, tmp_path) -> None:
    """Values inside every stated range that still break the model (none known: the fuzzer counts
    them) are exit 2 naming the scene, not a LinAlgError traceback."""
    import numpy as np

    import mbsrail.runs.driver

    def broken(scene):
        raise np.linalg.LinAlgError("Array must not contain infs or NaNs")

    monkeypatch.setattr(mbsrail.runs.driver, "prepare", broken)
    assert run.main([REF, "--quiet", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "unusable model" in err and "LinAlgError" in err and REF in err and "Traceback" not in err
    assert not (tmp_path / "out").exists()
