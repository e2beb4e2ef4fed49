"""Property-based fuzzing of the scene schema (issue 9): random values for every key of every
section, read from the pydantic Scene model itself, including NaN, +-inf, huge, tiny and wrong
types, and duplicated keys in the YAML text. Each example is written as a scene file and run
in-process through ``mbsrail.run.main``, as the command line would.

Properties: the exit code is 0, 2 or 3; no traceback (an exception out of ``main`` fails the
example); exit 0 leaves a summary with finite statistics; exit 3 leaves readable partial results;
a duplicated key is exit 2 naming it; stderr stays below 10 kB.

Runs are kept short (duration forced to at most 0.3 s on the reference engine, no MCAP, no
figure). The CI profile runs FUZZ_EXAMPLES examples; ``tools/fuzz.py --examples 2000`` the long one.
"""
from __future__ import annotations

import collections
import contextlib
import io
import json
import math
import os
import tempfile
import typing
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from mbsrail import run
from mbsrail.core.coordinates import DOF_NAMES
from mbsrail.scene.schema import Scene, accepted_range

FUZZ_EXAMPLES = int(os.environ.get("MBSRAIL_FUZZ_EXAMPLES", "400"))
MAX_DURATION = 0.3
STATS = collections.Counter()  # exit codes seen (tools/fuzz.py reports them)

HOSTILE = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -5e-324, 0, 0.0, -1, -1.0, 1e-300, 10**30,
           True, False, None, "abc", "", "1e3", "inf", "nan", [], [1.0], {}, {"x": 1}, "x" * 300, "y" * 5000,
           "a\x00b", "../..", "/dev/null", "/"]


def _numeric(default: float | None, rng: str | None, integer: bool) -> st.SearchStrategy:
    """Plausible numbers around the default and at the stated range's ends, plus out-of-range ones."""
    lo = hi = None
    if rng:
        a, _, b = rng.partition(" to ")
        lo = None if a.startswith("-inf") else float(a.split()[0])
        hi = None if b.startswith("inf") else float(b.split()[0])
    ends = [v for v in (lo, hi) if v is not None]
    ends += [v * f for v in ends for f in (0.999, 1.001)]
    base = abs(default) if default not in (None, 0) else 1.0
    near = st.floats(0.2, 5.0).map(lambda f: base * f)
    pool = st.one_of(near, st.sampled_from(ends or [base]), st.floats(allow_nan=True, allow_infinity=True))
    return pool.map(lambda v: int(v) if integer and math.isfinite(v) and abs(v) < 1e18 else v)


def _field_strategy(name: str, field, loc: tuple[str, ...]) -> st.SearchStrategy:
    ann = field.annotation
    args = typing.get_args(ann)
    sub = next((a for a in (ann, *args) if isinstance(a, type) and issubclass(a, BaseModel)), None)
    hostile = st.sampled_from(HOSTILE)
    if sub is not None:
        return st.one_of(_section(sub, loc), hostile)
    literals = [v for a in (ann, *args) if typing.get_origin(a) is typing.Literal for v in typing.get_args(a)]
    choices: list[st.SearchStrategy] = [hostile]
    if literals:
        choices.append(st.sampled_from(literals))
    if ann is bool:
        choices.append(st.booleans())
    if ann is str or str in args:
        choices.append(st.text(max_size=20))
    if typing.get_origin(ann) is dict:  # simulation.initial: DOF name -> value
        keys = st.sampled_from(list(DOF_NAMES) + ["nope", ""])
        vals = st.one_of(st.floats(-0.01, 0.01), st.sampled_from([0.03, -0.05]), hostile)  # +-: derails, exit 3
        choices.append(st.dictionaries(keys, vals, max_size=3))
    numeric = [a for a in (ann, *args) if a in (int, float) or typing.get_origin(a) is typing.Annotated]
    if numeric or ann in (int, float):
        integer = "int" in repr(ann) and "float" not in repr(ann)
        default = field.default if isinstance(field.default, (int, float)) else None
        choices.append(_numeric(default, accepted_range(loc), integer))
        choices.append(_numeric(default, accepted_range(loc), integer))  # weight: mostly numbers
    return st.one_of(*choices)


def _section(model: type[BaseModel], loc: tuple[str, ...] = ()) -> st.SearchStrategy:
    """A mapping of a random subset of ``model``'s fields to fuzzed values."""
    fields = {n: _field_strategy(n, f, loc + (n,)) for n, f in model.model_fields.items()}
    return st.fixed_dictionaries({}, optional=fields)


SECTIONS = {n: f.annotation for n, f in Scene.model_fields.items()
            if isinstance(f.annotation, type) and issubclass(f.annotation, BaseModel)}


def _leaves(model: type[BaseModel], loc: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], st.SearchStrategy]]:
    """Every key of the schema, nested sections walked, with its value strategy."""
    out = []
    for n, f in model.model_fields.items():
        sub = next((a for a in (f.annotation, *typing.get_args(f.annotation))
                    if isinstance(a, type) and issubclass(a, BaseModel)), None)
        if sub is not None:
            out += _leaves(sub, loc + (n,))
        out.append((loc + (n,), _field_strategy(n, f, loc + (n,))))
    return out


LEAVES = _leaves(Scene)


@st.composite
def _few_keys(draw) -> dict:
    """Most examples: up to four keys anywhere in the schema changed, the rest default, so that
    many examples pass validation and run (a wholly random scene is nearly always exit 2)."""
    data: dict = {name: {} for name in SECTIONS}
    for loc, strat in draw(st.lists(st.sampled_from(LEAVES), max_size=4)):
        node = data
        for part in loc[:-1]:
            nxt = node.setdefault(part, {})
            if not isinstance(nxt, dict):
                break
            node = nxt
        else:
            node[loc[-1]] = draw(strat)
    for name in SECTIONS:
        if not isinstance(data.get(name), dict):
            data[name] = {}  # a whole section replaced by a hostile value: keep the forced keys possible
    return data


@st.composite
def scene_texts(draw) -> tuple[str, str | None]:
    """(YAML text of a fuzzed scene, the duplicated key or None)."""
    if draw(st.integers(0, 4)) == 0:  # one in five: every section wholly random
        data = {name: draw(_section(model, (name,))) for name, model in SECTIONS.items()}
    else:
        data = draw(_few_keys())
    if draw(st.booleans()):
        data["name"] = draw(st.one_of(st.text(max_size=30), st.sampled_from(HOSTILE)))
    sim = data["simulation"]
    sim["engine"] = "reference"
    sim.setdefault("transient", 0.1)
    d = sim.get("duration", MAX_DURATION)
    if isinstance(d, (int, float)) and not isinstance(d, bool) and math.isfinite(d) and d > MAX_DURATION:
        sim["duration"] = MAX_DURATION  # short runs; hostile durations are kept (they are refused fast)
    else:
        sim.setdefault("duration", MAX_DURATION)
    if isinstance(sim.get("step"), float) and 0 < sim["step"] < 2.5e-4:
        sim["step"] = 2.5e-4  # below this a run takes seconds; the schema's lower end is in the corpus
    if sim.get("integrator") in ("Radau", "BDF", "LSODA"):  # implicit solvers: slow on 38 states
        sim["duration"] = 0.15
    h = data["track"].get("irregularity")
    if isinstance(h, dict) and isinstance(h.get("harmonics"), int) and h["harmonics"] > 20000:
        h["harmonics"] = 20000
    out = data["output"]
    out["mcap"] = out["figure"] = False
    text = "".join(yaml.safe_dump({k: v}, sort_keys=False) for k, v in data.items())
    dup = None
    candidates = [(s, k) for s, v in data.items() if isinstance(v, dict) for k in v if isinstance(k, str) and k]
    if candidates and draw(st.integers(0, 9)) == 0:  # one example in ten repeats a key
        s, k = draw(st.sampled_from(candidates))
        text += yaml.safe_dump({s: {k: 1.0}}, sort_keys=False)  # a second '<s>:' mapping: duplicate s
        dup = s
    return text, dup


def check_one(text: str, dup: str | None, workdir: Path) -> int:
    """Run one fuzzed scene; assert the properties; return the exit code."""
    scene = workdir / "scene.yaml"
    scene.write_text(text)
    out_dir = workdir / "out"
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = run.main([str(scene), "--quiet", "--out", str(out_dir)])
        except SystemExit as exc:
            code = exc.code
    e = err.getvalue()
    STATS[code] += 1
    assert "Traceback" not in e + out.getvalue(), e[-3000:]
    assert code in (0, 2, 3), (code, e[-2000:], text)
    assert len(e.encode()) < 10_000, len(e)
    if dup is not None:
        assert code == 2 and f"duplicate key '{dup}'" in e, (code, e[-1000:])
    if code == 2:
        assert "error:" in e
        if "unusable model" in e:  # run.py's last guard: a gap in the schema's ranges (reported by tools/fuzz.py)
            STATS["guard"] += 1
        return code
    import pandas as pd

    summary = json.loads((out_dir / "summary.json").read_text())
    pd.read_parquet(out_dir / "timeseries.parquet")
    rms = summary.get("rms_lateral_acceleration") or {}
    if code == 0:
        assert summary["status"] == "ok", summary["status"]
        assert rms and all(isinstance(v, float) and math.isfinite(v) for v in rms.values()), rms
    else:
        assert summary["status"] in ("diverged", "derailed", "failed"), summary["status"]
    return code


def _fuzz(text_dup) -> None:
    text, dup = text_dup
    with tempfile.TemporaryDirectory() as d:
        check_one(text, dup, Path(d))


@settings(max_examples=FUZZ_EXAMPLES, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(scene_texts())
def test_fuzz_scene(text_dup) -> None:
    _fuzz(text_dup)


def test_fuzz_runs_reach_the_engine() -> None:
    """The fuzzer is only worth something if it also produces scenes that run: a plain example
    through the same path, so a broken generator (everything exit 2) is caught."""
    text = "".join(yaml.safe_dump({k: v}) for k, v in {
        "simulation": {"engine": "reference", "duration": MAX_DURATION, "transient": 0.1},
        "output": {"mcap": False, "figure": False}}.items())
    with tempfile.TemporaryDirectory() as d:
        assert check_one(text, None, Path(d)) == 0
