"""The stability-against-curving design conflict (issue 19 item 7): named curve cases in a design
file, their quantities '<curve>.<quantity>', the shipped scenes/designs/stability_curving.yaml."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

import mbsrail
from mbsrail.analyses.curving_cases import CASE_QUANTITIES
from mbsrail.commands.design import main
from mbsrail.design.evaluate import make_evaluator
from mbsrail.design.schema import load_design

ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "scenes" / "ref.yaml"
SHIPPED = ROOT / "scenes" / "designs" / "stability_curving.yaml"
CURVE = {"radius": 600.0, "cant": 0.15, "speed_kmh": 110.0}


def _write(tmp_path: Path, body: dict) -> Path:
    p = tmp_path / "d.yaml"
    p.write_text(yaml.safe_dump(body))
    return p


def _body(**change) -> dict:
    body = {"name": "c", "mode": "pareto", "base": str(REF), "engine": "frequency",
            "set": {"track.speed_kmh": 100.0},
            "variables": {"vehicle.k_xb": {"low": 5e6, "high": 1e8, "scale": "log"}},
            "curves": {"R600": CURVE},
            "objectives": [{"quantity": "critical_speed_kmh", "sense": "max"},
                           {"quantity": "R600.tgamma_max", "sense": "min"}],
            "stability": {"margin": None, "min_damping": None}, "packaging": {"enabled": False},
            "sigma_y": {"enabled": False}}
    body.update(change)
    return body


def test_shipped_design_is_the_issue_s_conflict():
    loaded = load_design(SHIPPED)
    d = loaded.design
    assert d.mode == "pareto" and set(d.variables) == {"vehicle.k_xb", "vehicle.k_yb"}
    assert [o.quantity for o in d.objectives] == ["critical_speed_kmh", "R600.tgamma_max"]
    assert d.curves["R600"].radius == 600.0


def test_curve_quantities_are_the_steady_curving_ones(tmp_path):
    """The evaluator's '<curve>.*' equal mbsrail.steady_curving's maxima for the same vehicle; and
    the conflict itself: a stiffer primary yaw stiffness raises the critical speed and the
    leading wheelset's angle of attack and wear in the curve."""
    loaded = load_design(_write(tmp_path, _body()))
    ev = make_evaluator(loaded)
    assert set(f"R600.{q}" for q in CASE_QUANTITIES) <= set(ev.quantities)
    soft, stiff = ev.evaluate({"vehicle.k_xb": 5e6}), ev.evaluate({"vehicle.k_xb": 5e7})
    assert soft["status"] == stiff["status"] == "ok", (soft.get("reason"), stiff.get("reason"))
    ref = mbsrail.steady_curving(mbsrail.load_scene(loaded.base_scene, {"vehicle.k_xb": 5e7,
                                                                        "track.irregularity.spectrum": "none"}),
                                 **CURVE).quantities
    for q in CASE_QUANTITIES:
        assert stiff[f"R600.{q}"] == pytest.approx(ref[q], rel=1e-9)
    assert stiff["critical_speed_kmh"] > soft["critical_speed_kmh"]
    assert stiff["R600.aoa_max"] > soft["R600.aoa_max"]
    assert stiff["R600.tgamma_max"] > soft["R600.tgamma_max"]


@pytest.mark.parametrize("change, expect", [
    ({"curves": {"R600": {**CURVE, "radius": 100.0}}}, "curves.R600.radius"),
    ({"curves": {"R600": {**CURVE, "cant": 0.5}}}, "curves.R600.cant"),
    ({"curves": {"R600": {"radius": 600.0}}}, "curves.R600.speed_kmh"),
    ({"curves": {"R600": {**CURVE, "direction": "up"}}}, "curves.R600.direction"),
    ({"curves": {"6R": CURVE}}, "curves"),
    ({"curves": {"R600": {**CURVE, "radiuss": 3}}}, "radiuss"),
    ({"objectives": [{"quantity": "critical_speed_kmh", "sense": "max"}, {"quantity": "R600.tgamma"}]},
     "unknown quantity 'R600.tgamma'"),
    ({"objectives": [{"quantity": "critical_speed_kmh", "sense": "max"}, {"quantity": "R300.tgamma_max"}]},
     "unknown quantity 'R300.tgamma_max'"),
])
def test_bad_curve_case_exits_2_naming_the_key(tmp_path, capsys, change, expect):
    assert main([str(_write(tmp_path, _body(**change))), "--serial", "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert expect in err, err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_a_curve_without_steady_state_fails_the_design_not_the_run(tmp_path):
    """A case beyond what the vehicle can hold (a 150 m curve at 150 km/h without cant) fails that
    design with the reason; the design run goes on."""
    loaded = load_design(_write(tmp_path, _body(curves={"tight": {"radius": 150.0, "cant": 0.0, "speed_kmh": 150.0}},
                                                objectives=[{"quantity": "critical_speed_kmh", "sense": "max"},
                                                            {"quantity": "tight.tgamma_max"}])))
    out = make_evaluator(loaded).evaluate({"vehicle.k_xb": 3.5e7})
    assert out["status"] == "failed"
    assert "curve tight" in out["reason"]
