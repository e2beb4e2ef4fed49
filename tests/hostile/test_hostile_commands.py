"""Hostile-input corpus of the commands and keys added after the first corpus (issue 9's rule:
every new key, file format and command joins the corpus): ``stability``, ``design``,
``geometry``, ``compare``, the frequency engine, speed laws, profiles and the stability
criteria. Each case: the command, its arguments, the expected exit code and a phrase its message
must contain. Asserted: no traceback, the exit code, the phrase, at most 10 kB of stderr, and
``--out`` left untouched by a refused input."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest
from _cli import invoke_module

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
LATERAL = (ROOT / "scenes" / "designs" / "lateral.yaml").read_text()
MODULES = {"replay": "mbsrail.commands.replay", "run": "mbsrail.run", "stability": "mbsrail.commands.stability",
           "design": "mbsrail.commands.design", "geometry": "mbsrail.commands.geometry", "compare": "mbsrail.commands.compare"}
FAST = ["--set", "simulation.engine=reference", "--set", "simulation.duration=2", "--set", "simulation.transient=1",
        "--set", "output.mcap=false", "--set", "output.figure=false"]


@dataclass
class Case:
    id: str
    command: str
    args: list[str]
    code: int
    phrase: str
    files: dict[str, str | bytes] = field(default_factory=dict)  # written into tmp_path first


def S(*kv: str) -> list[str]:
    return [x for k in kv for x in ("--set", k)]


def design(replace: tuple[str, str] | None = None, extra: str = "") -> str:
    text = LATERAL.replace("base: ../ref.yaml", f"base: {REF}")
    if replace:
        assert replace[0] in text, replace[0]
        text = text.replace(*replace)
    return text + extra


CASES = [
    # --- mbsrail stability ---------------------------------------------------------------------
    Case("stab-missing-scene", "stability", ["nope.yaml"], 2, "not found"),
    Case("stab-reversed-range", "stability", [REF, "--locus", "--from", "300", "--to", "100"], 2, "--from"),
    Case("stab-empty-range", "stability", [REF, "--locus", "--from", "200", "--to", "200"], 2, "--from"),
    Case("stab-zero-step", "stability", [REF, "--locus", "--step", "0"], 2, "--step"),
    Case("stab-nan-step", "stability", [REF, "--locus", "--step", "nan"], 2, "--step"),
    Case("stab-negative-speed", "stability", [REF, "--modes", "--speed", "-5"], 2, "speed"),
    Case("stab-nan-speed", "stability", [REF, "--modes", "--speed", "nan"], 2, "speed"),
    Case("stab-text-speed", "stability", [REF, "--modes", "--speed", "fast"], 2, "--speed"),
    Case("stab-ramp-upward", "stability", [REF, "--ramp", "--ramp-from", "150", "--ramp-to", "350"], 2, "--ramp"),
    Case("stab-ramp-zero-rate", "stability", [REF, "--ramp", "--ramp-rate", "0"], 2, "--ramp-rate"),
    Case("stab-bad-key", "stability", [REF, *S("vehicle.k_ycc=1")], 2, "unknown key"),
    Case("stab-unknown-option", "stability", [REF, "--frobnicate"], 2, "unrecognized arguments"),
    # --- mbsrail design --------------------------------------------------------------------------
    Case("design-missing-file", "design", ["nope.yaml"], 2, "nope.yaml"),
    Case("design-reversed-bounds", "design", ["d.yaml", "--serial"], 2, "low",
         {"d.yaml": design(("{low: 5.0e4, high: 5.0e5, scale: log}", "{low: 5.0e5, high: 5.0e4, scale: log}"))}),
    Case("design-log-nonpositive", "design", ["d.yaml", "--serial"], 2, "log",
         {"d.yaml": design(("{low: 5.0e4, high: 5.0e5, scale: log}", "{low: 0.0, high: 5.0e5, scale: log}"))}),
    Case("design-not-a-scene-key", "design", ["d.yaml", "--serial"], 2, "vehicle.k_ycc",
         {"d.yaml": design(("vehicle.k_yc:", "vehicle.k_ycc:"))}),
    Case("design-unknown-quantity", "design", ["d.yaml", "--serial"], 2, "comfort_index",
         {"d.yaml": design(("{quantity: rms_max}", "{quantity: comfort_index}"))}),
    Case("design-unknown-mode", "design", ["d.yaml", "--serial"], 2, "mode",
         {"d.yaml": design(("mode: optimise", "mode: dream"))}),
    Case("design-nan-bound", "design", ["d.yaml", "--serial"], 2, "vehicle.k_yc",
         {"d.yaml": design(("{low: 5.0e4, high: 5.0e5, scale: log}", "{low: .nan, high: 5.0e5, scale: log}"))}),
    Case("design-duplicate-key", "design", ["d.yaml", "--serial"], 2, "duplicate key",
         {"d.yaml": design(extra="mode: pareto\n")}),
    Case("design-binary", "design", ["d.yaml"], 2, "d.yaml", {"d.yaml": b"\x89PNG\r\n\x1a\n\x00\x00\xff\xfe"}),
    Case("design-bomb", "design", ["d.yaml"], 2, "alias",
         {"d.yaml": "a: &a [x, x, x, x, x, x, x, x, x, x]\nb: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
                    "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]\nd: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
                    "e: [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]\n"}),
    Case("design-a-list", "design", ["d.yaml"], 2, "d.yaml", {"d.yaml": "- 1\n- 2\n"}),
    Case("design-bad-set", "design", ["d.yaml", "--serial", "--set", "optimiser.population=-3"], 2, "population",
         {"d.yaml": design()}),
    # --- mbsrail geometry ------------------------------------------------------------------------
    Case("geom-missing-scene", "geometry", ["nope.yaml"], 2, "not found"),
    Case("geom-missing-wheel", "geometry", [REF, *S("contact.wheel=missing.prw")], 2, "contact.wheel"),
    Case("geom-missing-rail", "geometry", [REF, *S("contact.rail=missing.csv")], 2, "contact.rail"),
    Case("geom-inclination", "geometry", [REF, *S("contact.inclination=0.5")], 2, "contact.inclination"),
    Case("geom-inclination-text", "geometry", [REF, *S("contact.inclination=steep")], 2, "contact.inclination"),
    Case("geom-gauge", "geometry", [REF, *S("track.gauge=1.2")], 2, "track.gauge"),
    Case("geom-flangeback", "geometry", [REF, *S("vehicle.flangeback=2.0")], 2, "vehicle.flangeback"),
    Case("geom-malformed-profile", "geometry", [REF, *S("contact.wheel=w.csv")], 2, "w.csv",
         {"w.csv": "y,z\nfoo,bar\n1,2\n"}),
    Case("geom-not-single-valued", "geometry", [REF, *S("contact.wheel=w.csv")], 2, "w.csv",
         {"w.csv": "\n".join(f"{y},{0.0}" for y in [*range(-60, 60), *range(59, -60, -1)]) + "\n"}),
    Case("geom-too-coarse", "geometry", [REF, *S("contact.wheel=w.csv")], 2, "w.csv",
         {"w.csv": "-60,0\n0,0\n60,1\n"}),
    Case("geom-binary-profile", "geometry", [REF, *S("contact.wheel=w.prw")], 2, "w.prw",
         {"w.prw": b"\x00\x01\x02\xff" * 64}),
    # --- mbsrail compare -------------------------------------------------------------------------
    Case("compare-missing-scene", "compare", ["nope.yaml"], 2, "not found"),
    Case("compare-zero-realisations", "compare", [REF, "--realisations", "0"], 2, "--realisations"),
    Case("compare-text-realisations", "compare", [REF, "--realisations", "many"], 2, "--realisations"),
    Case("compare-negative-duration", "compare", [REF, "--duration", "-1"], 2, "--duration"),
    Case("compare-bad-engine", "compare", [REF, "--engine", "gensys"], 2, "--engine"),
    # --- replay: a path the file system refuses ---------------------------------------------------
    Case("replay-path-too-long", "replay", ["a" * 5000, "--rrd", "x.rrd"], 2, "file name too long"),
    Case("replay-rrd-too-long", "replay", ["missing.mcap", "--rrd", "b" * 5000], 2, "error"),
    # --- the run command with the newer keys ------------------------------------------------------
    Case("run-geometry-value", "run", [REF, *FAST, *S("contact.geometry=cubic")], 2, "contact.geometry"),
    Case("run-linearisation-value", "run", [REF, *S("simulation.linearisation=exact")], 2, "simulation.linearisation"),
    Case("run-frequency-initial", "run", [REF, *S("simulation.engine=frequency", "simulation.initial={wheelset1/y: 0.003}")],
         2, "initial"),
    Case("run-frequency-tree", "run", [REF, *S("simulation.engine=frequency", "simulation.exudyn_formulation=tree")],
         2, "tree"),
    Case("run-frequency-unstable", "run", [REF, *S("simulation.engine=frequency", "track.speed_kmh=300")], 3,
         "critical speed"),
    Case("run-frequency-profile", "run", [REF, *S("simulation.engine=frequency", "track.speed_law=[[0, 200], [10, 150]]")],
         2, "speed"),
    Case("run-spectrum-file-without-file", "run", [REF, *S("track.irregularity.spectrum=file")], 2, "file"),
    Case("run-profile-first-time", "run", [REF, *FAST, *S("track.speed_law=[[1, 200]]")], 2, "speed_law"),
    Case("run-profile-times", "run", [REF, *FAST, *S("track.speed_law=[[0, 200], [0, 150]]")], 2, "speed_law"),
    Case("run-profile-negative", "run", [REF, *FAST, *S("track.speed_law=[[0, 200], [5, -10]]")], 2, "speed_law"),
    Case("run-profile-nan", "run", [REF, *FAST, *S("track.speed_law=[[0, .nan]]")], 2, "speed_law"),
    Case("run-speed-profile-renamed", "run", [REF, *FAST, *S("track.speed_profile=[[0, 200]]")], 2, "is now track.speed_law"),
    Case("run-profile-bool", "run", [REF, *FAST, *S("track.speed_law=[[0, true]]")], 2, "speed_law"),
    Case("run-profile-not-pairs", "run", [REF, *FAST, *S("track.speed_law=[200, 150]")], 2, "speed_law"),
    Case("run-stability-window", "run", [REF, *FAST, *S("output.stability.window_m=0")], 2, "output.stability.window_m"),
    Case("run-stability-limit", "run", [REF, *FAST, *S("output.stability.sum_y_limit_kN=-1")], 2, "sum_y_limit_kN"),
    Case("run-stability-unknown", "run", [REF, *FAST, *S("output.stability.band_hz=3")], 2, "unknown key"),
    Case("run-fastsim-grid", "run", [REF, *FAST, *S("contact.fastsim_grid=2")], 2, "contact.fastsim_grid"),
    Case("run-creep-law", "run", [REF, *FAST, *S("contact.creep_law=coulomb")], 2, "contact.creep_law"),
    Case("run-equivalent-amplitude", "run", [REF, *FAST, *S("contact.equivalent_amplitude=-0.003")], 2,
         "contact.equivalent_amplitude"),
    Case("run-nominal-radius", "run", [REF, *FAST, *S("contact.nominal_radius=5")], 2, "contact.nominal_radius"),
    Case("run-profiles-missing-wheel", "run", [REF, *FAST, *S("contact.geometry=profiles", "contact.wheel=none.prw")], 2,
         "contact.wheel"),
    Case("run-overwrite-is-a-flag", "run", [REF, *FAST, "--overwrite=yes"], 2, "--overwrite"),
]


def invoke(command: str, args: list[str]) -> tuple[int | str, str, str]:
    return invoke_module(MODULES[command], args)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_command_input(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name, content in case.files.items():
        (tmp_path / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    out_dir = tmp_path / "out"
    args = list(case.args)
    if case.command in ("run", "stability", "geometry", "design"):
        args += ["--out", str(out_dir)]
    code, out, err = invoke(case.command, args)
    text = out + err
    assert "Traceback" not in text, text[-3000:]
    assert code == case.code, (code, text[-2000:])
    assert case.phrase.lower() in text.lower(), text[-2000:]
    assert len(err.encode()) < 10_000
    if case.code == 2:  # refused input: nothing written
        assert not out_dir.exists() or not any(p.name != ".mbsrail.lock" for p in out_dir.rglob("*"))


def test_corpus_covers_every_new_command():
    assert {c.command for c in CASES} == set(MODULES)
    assert len(CASES) >= 60
