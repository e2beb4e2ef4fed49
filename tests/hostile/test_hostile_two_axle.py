"""Hostile-input cases of the vehicle type (``vehicle.type``, issue 18 item 2), through the
``mbsrail`` entry point (``mbsrail.commands.cli.main``): the exit code, a phrase of the message, no
traceback, and ``--out`` left untouched by a refused input."""
from __future__ import annotations

from pathlib import Path

import pytest
from _cli import invoke_module

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
TWO = str(ROOT / "scenes" / "two_axle.yaml")
FAST = ["--set", "simulation.engine=reference", "--set", "simulation.duration=2", "--set", "simulation.transient=1",
        "--set", "output.mcap=false", "--set", "output.figure=false"]

CASES = [
    # (id, command, args, exit code, phrase)
    ("type-unknown", "run", [REF, "--set", "vehicle.type=monorail"], 2, "'bogie_coach' or 'two_axle'"),
    ("type-number", "run", [REF, "--set", "vehicle.type=2"], 2, "vehicle.type"),
    ("type-list", "run", [REF, "--set", "vehicle.type=[two_axle]"], 2, "vehicle.type"),
    ("type-case", "run", [TWO, "--set", "vehicle.type=Two_Axle"], 2, "'bogie_coach' or 'two_axle'"),
    ("type-empty", "run", [TWO, "--set", "vehicle.type="], 2, "vehicle.type"),
    ("two-axle-bogie-initial", "run", [TWO, *FAST, "--set", "simulation.initial={bogie1/y: 0.001}"], 2,
     "unknown DOF 'bogie1/y'"),
    ("two-axle-third-wheelset", "run", [TWO, *FAST, "--set", "simulation.initial={wheelset3/omega: 0.1}"], 2,
     "accepted: carbody/y"),
    ("stability-type-unknown", "stability", [TWO, "--set", "vehicle.type=tram"], 2, "vehicle.type"),
]


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_hostile_vehicle_type(case, tmp_path, monkeypatch):
    _, command, args, expected, phrase = case
    monkeypatch.chdir(tmp_path)
    out_dir = tmp_path / "out"
    code, out, err = invoke_module("mbsrail.commands.cli", [command, *args, "--out", str(out_dir)])
    text = out + err
    assert "Traceback" not in text, text[-3000:]
    assert code == expected, (code, text[-2000:])
    assert phrase.lower() in text.lower(), text[-2000:]
    assert not out_dir.exists() or not any(p.name != ".mbsrail.lock" for p in out_dir.rglob("*"))
