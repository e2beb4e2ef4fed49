"""``mbsrail curving`` and ``mbsrail.steady_curving`` (issue 19 item 5), end to end on a small
grid, with physics checks independent of the command:

- global lateral balance: over the wheelsets, Sigma Y = Sigma m_i a_nc (every body's mass,
  a_nc = V^2 cos(phi_t)/R - g sin(phi_t) computed here), with and without flange contact;
- left and right curves mirror each other (y, angle of attack and the lateral forces change sign,
  the left and right wheels swap);
- a case without a valid steady state exits 3 with the reason and its last state (flange climbing
  beyond Nadal's limit, computed here from beta and mu; no convergence), never a traceback.
"""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from _cli import invoke_module

import mbsrail

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
PROFILES = str(ROOT / "scenes" / "curve_profiles.yaml")
# the columns as issue 19 item 5 lists them, in its order
COLUMNS = ["radius_m", "cant_m", "speed_kmh", "cant_deficiency_mm", "a_nc_ms2", "wheelset", "y_mm", "aoa_mrad",
           "Y_left_kN", "Y_right_kN", "Q_left_kN", "Q_right_kN", "yq_left", "yq_right", "flange_force_kN",
           "tgamma_left_N", "tgamma_right_N", "sum_y_kN"]
RADII, SPEEDS, CANT_MM = ("3000", "1200", "600"), ("120", "160"), "120"


def curving(args: list) -> tuple[int | str, str, str]:
    return invoke_module("mbsrail.commands.curving", [str(a) for a in args])


def read_csv(path: Path) -> tuple[list[str], list[dict]]:
    with path.open(newline="") as f:
        r = csv.DictReader(f)
        rows = [{k: (v if k == "wheelset" else float(v)) for k, v in row.items()} for row in r]
        return list(r.fieldnames or []), rows


@pytest.fixture(scope="module")
def grid(tmp_path_factory) -> dict[str, Path]:
    """The grid 3 radii x 2 speeds at 120 mm cant, in left and in right curves."""
    out = {}
    for direction in ("left", "right"):
        d = tmp_path_factory.mktemp(f"curving-{direction}") / "out"
        code, _, err = curving([REF, "--radius", *RADII, "--speed", *SPEEDS, "--cant", CANT_MM, "--direction",
                                direction, "--out", d, "--quiet"])
        assert code == 0, err
        out[direction] = d
    return out


def test_folder_csv_summary_and_figures(grid):
    d = grid["left"]
    columns, rows = read_csv(d / "curving.csv")
    assert columns == COLUMNS
    assert len(rows) == len(RADII) * len(SPEEDS) * 4  # four wheelsets
    assert {(r["radius_m"], r["speed_kmh"]) for r in rows} == {(float(a), float(b)) for a in RADII for b in SPEEDS}
    assert all(r["cant_m"] == 0.12 for r in rows)
    s = json.loads((d / "summary.json").read_text())
    assert s["command"] == "curving" and s["status"] == "done"
    assert s["seed"] == mbsrail.load_scene(REF).track.irregularity.seed and s["mbsrail_version"] == mbsrail.__version__
    assert s["scene_hash"] and s["cases"] == {"asked": 6, "computed": 6, "valid": 6, "failed": 0}
    assert s["grid"]["radii_m"] == [3000.0, 1200.0, 600.0] and s["grid"]["direction"] == "left"
    for name in ("curving.csv", "curving_radius.png", "curving_deficiency.png"):
        assert name in s["files"].values()
        assert (d / name).stat().st_size > 10_000 or name.endswith(".csv")
    for name in ("curving_radius.png", "curving_deficiency.png"):
        assert (d / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the summary's maxima are the CSV's
    aoa = max(abs(r["aoa_mrad"]) for r in rows)
    assert s["maxima"]["aoa_max_mrad"]["value"] == pytest.approx(aoa, rel=1e-12)


def _a_nc(radius: float, cant: float, speed_kmh: float, spacing: float = 1.5, g: float = 9.81) -> float:
    phi = math.asin(cant / spacing)
    v = speed_kmh / 3.6
    return v * v * math.cos(phi) / radius - g * math.sin(phi)


@pytest.mark.parametrize("direction", ["left", "right"])
def test_global_lateral_balance_with_and_without_flange_contact(grid, direction):
    scene = mbsrail.load_scene(REF)
    assert scene.vehicle.g == 9.81
    total_mass = _total_mass(scene)  # every body's: carbody, bogie frames, wheelsets
    _, rows = read_csv(grid[direction] / "curving.csv")
    sign = 1.0 if direction == "left" else -1.0  # the rails push the vehicle towards the curve's centre
    flanging = set()
    for key in {(r["radius_m"], r["speed_kmh"]) for r in rows}:
        case = [r for r in rows if (r["radius_m"], r["speed_kmh"]) == key]
        a = _a_nc(key[0], 0.12, key[1])
        assert case[0]["a_nc_ms2"] == pytest.approx(a, rel=1e-12)
        assert case[0]["cant_deficiency_mm"] == pytest.approx(a * 1.5 / 9.81 * 1e3, rel=1e-12)
        total = sum(r["sum_y_kN"] for r in case) * 1e3
        assert total == pytest.approx(sign * total_mass * a, rel=1e-3), key
        for r in case:
            assert r["sum_y_kN"] == pytest.approx(r["Y_left_kN"] + r["Y_right_kN"], rel=1e-9, abs=1e-9)
        if any(r["flange_force_kN"] > 1.0 for r in case):
            flanging.add(key)
    assert (1200.0, 160.0) in flanging and (3000.0, 160.0) not in flanging and (3000.0, 120.0) not in flanging


def _total_mass(scene) -> float:
    from mbsrail.model import build_model

    model = build_model(scene, alignment=False)
    assert len(model.vehicle.mass) == len(model.layout.bodies) == 7
    return float(sum(model.vehicle.mass))


def test_left_and_right_curves_mirror(grid):
    _, left = read_csv(grid["left"] / "curving.csv")
    _, right = read_csv(grid["right"] / "curving.csv")
    assert len(left) == len(right)
    flip = {"y_mm": "y_mm", "aoa_mrad": "aoa_mrad", "Y_left_kN": "Y_right_kN", "Y_right_kN": "Y_left_kN",
            "yq_left": "yq_right", "yq_right": "yq_left", "sum_y_kN": "sum_y_kN"}
    swap = {"Q_left_kN": "Q_right_kN", "Q_right_kN": "Q_left_kN", "tgamma_left_N": "tgamma_right_N",
            "tgamma_right_N": "tgamma_left_N", "flange_force_kN": "flange_force_kN",
            "a_nc_ms2": "a_nc_ms2", "cant_deficiency_mm": "cant_deficiency_mm"}
    for lr, rr in zip(left, right):
        assert (lr["radius_m"], lr["speed_kmh"], lr["wheelset"]) == (rr["radius_m"], rr["speed_kmh"], rr["wheelset"])
        for a, b in flip.items():
            assert rr[a] == pytest.approx(-lr[b], rel=1e-6, abs=1e-9), (a, lr, rr)
        for a, b in swap.items():
            assert rr[a] == pytest.approx(lr[b], rel=1e-6, abs=1e-9), (a, lr, rr)
    assert any(abs(r["aoa_mrad"]) > 1.0 for r in left)  # the mirror is not of zeros


def test_api_gives_the_command_numbers(grid):
    _, rows = read_csv(grid["left"] / "curving.csv")
    case = mbsrail.steady_curving(REF, radius=1200, cant=0.12, speed_kmh=160)
    assert case.ok and case.failure is None
    want = [r for r in rows if (r["radius_m"], r["speed_kmh"]) == (1200.0, 160.0)]
    for got, r in zip(case.rows(), want):
        for k in COLUMNS:
            if k == "wheelset":
                assert got[k] == r[k]
            else:  # the command came by continuation from 3000 m, the API from centred running
                assert got[k] == pytest.approx(r[k], rel=1e-5, abs=1e-6), k
    w = case.wheelsets[0]  # SI units on the object
    assert w.aoa == pytest.approx(want[0]["aoa_mrad"] / 1e3, rel=1e-5)
    assert w.Y_right == pytest.approx(want[0]["Y_right_kN"] * 1e3, rel=1e-5)


def _nadal(beta_deg: float, mu: float) -> float:
    t = math.tan(math.radians(beta_deg))
    return (t - mu) / (1 + mu * t)


def test_flange_climbing_beyond_nadal_exits_3_with_the_last_state(tmp_path):
    out = tmp_path / "o"
    # beta 45 deg: Nadal's limit 0.47 at mu 0.36; the 150 m curve at 70 km/h goes beyond it
    code, _, err = curving([REF, "--radius", "600", "150", "--speed", "70", "--cant", "150", "--flange-angle", "45",
                            "--out", out, "--quiet"])
    assert code == 3, err
    assert "Traceback" not in err and "flange climbing" in err and "Nadal" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "failed" and s["cases"]["valid"] == 1 and s["cases"]["failed"] == 1
    limit = _nadal(45.0, 0.36)
    assert s["nadal"]["limit"] == pytest.approx(limit, rel=1e-12)
    failed = s["failed"][0]
    assert failed["radius_m"] == 150.0 and "flange climbing" in failed["reason"]
    climbing = max(max(-r["yq_left"], r["yq_right"]) for r in failed["wheelsets"])  # towards each flange
    assert climbing > limit
    _, rows = read_csv(out / "curving.csv")  # the valid case is kept, below the limit
    assert len(rows) == 4 and {r["radius_m"] for r in rows} == {600.0}
    assert max(max(-r["yq_left"], r["yq_right"]) for r in rows) < limit


def test_no_steady_state_exits_3_with_the_reason(tmp_path):
    # S1002 / 60E1 at 160 km/h in a 600 m curve with 120 mm cant (a_nc 2.5 m/s2, far beyond any
    # permitted cant deficiency): neither Newton nor pseudo-transient continuation settles, also by
    # continuation in the load. (Which absurd case does so depends on the solver: on the seed's
    # conical contact every such case now converges, to a state with a wheel lifted.)
    out = tmp_path / "o"
    code, _, err = curving([PROFILES, "--radius", "3000", "600", "--speed", "160", "--cant", "120", "--out", out,
                            "--quiet", "--no-figures"])
    assert code == 3, err
    assert "Traceback" not in err and "no steady state found" in err and "R = 600 m" in err
    assert "no limit reached: the solver did not settle" in err  # the last iterate is not at Nadal or lift-off
    s = json.loads((out / "summary.json").read_text())
    failed = s["failed"][0]
    assert failed["converged"] is False and failed["residual_N"] > 1e-6 and len(failed["wheelsets"]) == 4
    assert s["nadal"]["flange_angle_source"].startswith("the steepest contact angle")
    _, rows = read_csv(out / "curving.csv")
    assert {r["radius_m"] for r in rows} == {3000.0}


def test_same_input_gives_the_same_csv(grid, tmp_path):
    out = tmp_path / "again"
    code, _, err = curving([REF, "--radius", *RADII, "--speed", *SPEEDS, "--cant", CANT_MM, "--out", out, "--quiet",
                            "--no-figures"])
    assert code == 0, err
    assert (out / "curving.csv").read_bytes() == (grid["left"] / "curving.csv").read_bytes()
    assert np.isfinite([float(x) for x in (out / "curving.csv").read_text().split()[1].split(",")[:5]]).all()


def test_a_wheel_lifting_exits_3_with_the_last_state(tmp_path):
    out = tmp_path / "o"
    # 300 m without cant at 140 km/h: a_nc 5.0 m/s2, beyond the coach's overturning acceleration
    code, _, err = curving([REF, "--radius", "3000", "300", "--speed", "140", "--out", out, "--quiet", "--no-figures"])
    assert code == 3, err
    assert "Traceback" not in err and "lifts" in err
    s = json.loads((out / "summary.json").read_text())
    failed = s["failed"][0]
    assert failed["converged"] is True and failed["radius_m"] == 300.0
    assert min(min(r["Q_left_kN"], r["Q_right_kN"]) for r in failed["wheelsets"]) <= 0.0  # the inner wheel
    assert s["cases"] == {"asked": 2, "computed": 2, "valid": 1, "failed": 1}


def test_a_singular_jacobian_is_a_failed_case_not_a_traceback(tmp_path):
    # 150 m at 200 km/h (a_nc 21 m/s2): from centred running Newton's Jacobian becomes singular
    # (numpy's LinAlgError inside the compiled solver), which is recorded, not raised; pseudo-
    # transient continuation (its Jacobian shifted by D / dt) then finds the state, with a wheel
    # lifted, and the command says so.
    from mbsrail.analyses import curving as cv
    from mbsrail.model import build_model

    model = build_model(mbsrail.load_scene(REF), alignment=False)
    direct = cv.steady_state(model, 150.0, 0.0, 200 / 3.6, transient=False)
    assert not direct.converged and direct.iterations == -1  # the singular Jacobian, recorded
    assert cv.steady_state(model, 150.0, 0.0, 200 / 3.6).converged
    out = tmp_path / "o"
    code, _, err = curving([REF, "--radius", "150", "--speed", "200", "--out", out, "--quiet"])
    assert code == 3 and "Traceback" not in err and "lifts" in err, err
    assert json.loads((out / "summary.json").read_text())["cases"]["failed"] == 1


def test_a_cant_given_in_metres_is_warned_of(tmp_path):
    """--cant is in millimetres, the scene's cant keys in metres: a cant below 1 mm (0.12, meant as
    0.12 m) runs as given, with a warning that says what to write; 120 runs without one."""
    code, _, err = curving([REF, "--radius", "1200", "--speed", "120", "--cant", "0.12", "--out", tmp_path / "a",
                            "--quiet"])
    assert code == 0, err
    assert "warning: --cant is in millimetres: 0.12 mm" in err and "give 120" in err
    s = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert s["grid"]["cants_m"] == [pytest.approx(1.2e-4, rel=1e-12)]
    code, _, err = curving([REF, "--radius", "1200", "--speed", "120", "--cant", "120", "--out", tmp_path / "b",
                            "--quiet"])
    assert code == 0 and "warning" not in err
