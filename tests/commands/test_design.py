"""Suspension design machinery (issue 12): the optimiser, Sobol' indices, determinism across
workers and resume, the packaging and stability quantities, and bad input.

The machinery is checked through the same Evaluator interface as the vehicle model, with
analytic functions whose answers are known independently (Lagrange, Ishigami's closed form).
"""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from mbsrail.commands.design import main, run_design
from mbsrail.design.execute import SerialExecutor
from mbsrail.design.schema import load_design

ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "scenes" / "ref.yaml"


def _write(tmp_path: Path, body: dict, name: str = "d.yaml") -> Path:
    p = tmp_path / name
    p.write_text(yaml.safe_dump(body, sort_keys=False))
    return p


QUAD = {"name": "quad", "mode": "optimise", "evaluator": "synthetic.quadratic",
        "variables": {"x": {"low": 0.0, "high": 5.0}, "y": {"low": 0.1, "high": 5.0, "scale": "log"}},
        "objectives": [{"quantity": "f"}],
        "constraints": [{"quantity": "g", "max": 4.0}, {"quantity": "y", "min": 0.5}],
        "optimiser": {"population": 20, "generations": 80, "seed": 3}}


def _run(path: Path, out: Path, executor=None, overrides=None):
    loaded = load_design(path, overrides)
    out.mkdir(parents=True, exist_ok=True)
    return run_design(loaded, out, executor or SerialExecutor(), progress=False, figures=False)


def test_optimiser_finds_the_known_constrained_optimum(tmp_path):
    code, s = _run(_write(tmp_path, QUAD), tmp_path / "o")
    assert code == 0
    # min (x-3)^2 + (y-2)^2 s.t. x + y <= 4: the projection of (3, 2) onto the line x + y = 4
    p, n = np.array([3.0, 2.0]), np.array([1.0, 1.0]) / math.sqrt(2)
    expect = p - (p @ n - 4 / math.sqrt(2)) * n
    got = np.array([s["best"]["values"]["x"], s["best"]["values"]["y"]])
    assert np.all(np.abs(got / expect - 1) < 0.01), (got, expect)
    assert s["best"]["quantities"]["g"] <= 4.0  # the chosen design is feasible
    assert s["evaluations"]["by_status"]["infeasible"] > 0  # the constraint was active in the search


def test_sobol_indices_of_the_ishigami_function(tmp_path):
    body = {"name": "ishigami", "mode": "sensitivity", "evaluator": "synthetic.ishigami",
            "variables": {f"x{i}": {"low": -math.pi, "high": math.pi} for i in (1, 2, 3)},
            "objectives": [{"quantity": "f"}], "sensitivity": {"method": "sobol", "n": 2048, "seed": 2}}
    code, s = _run(_write(tmp_path, body), tmp_path / "o")
    assert code == 0
    a, b, pi = 7.0, 0.1, math.pi  # closed form (Ishigami & Homma 1990; Saltelli et al. 2008)
    V = a**2 / 8 + b * pi**4 / 5 + b**2 * pi**8 / 18 + 0.5
    V1, V2, V13 = 0.5 * (1 + b * pi**4 / 5) ** 2, a**2 / 8, 8 * b**2 * pi**8 / 225
    S1 = {"x1": V1 / V, "x2": V2 / V, "x3": 0.0}
    ST = {"x1": (V1 + V13) / V, "x2": V2 / V, "x3": V13 / V}
    got = s["sensitivity"]["sobol"]["f"]
    for k in S1:
        assert abs(got["S1"][k] - S1[k]) < 0.02, (k, got["S1"][k], S1[k])
        assert abs(got["ST"][k] - ST[k]) < 0.02, (k, got["ST"][k], ST[k])


def _designs(out: Path, phase: str) -> set[str]:
    rows = [json.loads(x) for x in (out / "journal.jsonl").read_text().splitlines()]
    return {r["key"] for r in rows if r["phase"] == phase}


TRADE = {"name": "trade", "mode": "pareto", "evaluator": "synthetic.tradeoff",
         "variables": {"x": {"low": -2.0, "high": 2.0}, "y": {"low": -1.0, "high": 1.0}},
         "objectives": [{"quantity": "f1"}, {"quantity": "f2"}],
         "optimiser": {"population": 16, "generations": 6, "seed": 5}}


def test_same_seed_same_designs_on_one_and_two_workers(tmp_path):
    from mbsrail.design.execute import DaskExecutor
    from mbsrail.studies.execute import start_client, stop_client

    path = _write(tmp_path, TRADE)
    code1, s1 = _run(path, tmp_path / "serial")
    client, cluster = start_client(None, 2)
    try:
        code2, s2 = _run(path, tmp_path / "dask", DaskExecutor(client, batch=3))
    finally:
        stop_client(client, cluster)
    assert code1 == code2 == 0
    assert _designs(tmp_path / "serial", "pareto") == _designs(tmp_path / "dask", "pareto")
    assert [f["values"] for f in s1["front"]] == [f["values"] for f in s2["front"]]
    # failing and raising designs are recorded with their reason, not fatal
    rows = [json.loads(x) for x in (tmp_path / "dask" / "journal.jsonl").read_text().splitlines()]
    reasons = {r["reason"].split(" (at")[0] for r in rows if r["status"] == "failed"}
    assert "synthetic failure for x > 1.9" in reasons
    assert "RuntimeError: synthetic exception for x < -1" in reasons
    # the front is non-dominated: f1 rises where f2 falls (the analytic front is y = 0, 0 <= x <= 2)
    f = np.array([[r["objectives"]["f1"], r["objectives"]["f2"]] for r in s1["front"]])
    assert np.all(np.diff(f[:, 0]) >= 0) and np.all(np.diff(f[:, 1]) <= 0)


def test_interrupt_and_resume_give_the_same_designs(tmp_path):
    body = dict(QUAD, name="sleepy", evaluator="synthetic.sleepy", optimiser={"population": 10, "generations": 12,
                                                                            "seed": 4})
    path = _write(tmp_path, body)
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "mbsrail.commands.design", str(path), "--out", str(out), "--workers", "2", "--quiet",
           "--no-figures"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "journal.jsonl"
    deadline = time.time() + 90
    while time.time() < deadline and proc.poll() is None:
        if journal.exists() and len(journal.read_text().splitlines()) >= 30:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    before = journal.read_text().splitlines()
    assert 30 <= len(before) < 110
    # resumed in-process (no Dask): the designs must not depend on where they are evaluated
    r = subprocess.run(cmd[:-4] + ["--serial", "--quiet", "--no-figures", "--resume"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    after = journal.read_text().splitlines()
    assert after[:len(before)] == before  # nothing journalled was lost or evaluated again
    assert len({json.loads(x)["key"] for x in after}) == len(after)
    code, straight = _run(path, tmp_path / "straight")
    assert code == 0
    assert _designs(out, "optimise") == _designs(tmp_path / "straight", "optimise")
    resumed = json.loads((out / "summary.json").read_text())
    assert resumed["best"]["values"] == straight["best"]["values"]


# ---------------------------------------------------------------------------------------------
# bad input: exit 2 naming the key


@pytest.mark.parametrize("change, expect", [
    ({"variables": {"vehicle.k_yc": {"low": 5e5, "high": 5e4, "scale": "log"}}}, "variables.vehicle.k_yc: bounds reversed"),
    ({"variables": {"vehicle.k_yc": {"low": 0.0, "high": 5e5, "scale": "log"}}},
     "variables.vehicle.k_yc: a log scale needs low > 0"),
    ({"variables": {"vehicle.k_yq": {"low": 1.0, "high": 2.0}}}, "variables key 'vehicle.k_yq': unknown key 'k_yq'"),
    ({"constraints": [{"quantity": "comfort_index", "max": 1.0}]}, "constraints[0].quantity: unknown quantity 'comfort_index'"),
    ({"objectives": [{"quantity": "rms_maxx"}]}, "objectives[0].quantity: unknown quantity 'rms_maxx'"),
    ({"optimiser": {"populaton": 5}}, "unknown key 'optimiser.populaton'"),
])
def test_bad_design_exits_2_naming_the_key(tmp_path, capsys, change, expect):
    body = {"name": "bad", "mode": "optimise", "base": str(REF), "engine": "reference",
            "variables": {"vehicle.c_yc": {"low": 2e3, "high": 1e5, "scale": "log"}},
            "objectives": [{"quantity": "rms_max"}]}
    body.update(change)
    assert main([str(_write(tmp_path, body)), "--serial", "--quiet", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert expect in err, err
    assert "Traceback" not in err


def test_no_feasible_design_reports_the_least_violating(tmp_path, capsys):
    # x + y >= 11 cannot be met in [0, 5] x [0.1, 5]: the least violation is at the corner (5, 5)
    body = dict(QUAD, constraints=[{"quantity": "g", "min": 11.0}], optimiser={"population": 12, "generations": 25, "seed": 1})
    out = tmp_path / "o"
    assert main([str(_write(tmp_path, body)), "--serial", "--quiet", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no feasible design" in err and "objectives" in err and "least violating" in err
    s = json.loads((out / "summary.json").read_text())
    lv = s["least_violating"]["values"]
    assert lv["x"] > 4.8 and lv["y"] > 4.8
    assert (out / "journal.parquet").is_file()


# ---------------------------------------------------------------------------------------------
# the vehicle quantities


def test_packaging_deflection_matches_springs_in_series():
    from mbsrail.design.evaluate import secondary_deflection
    from mbsrail.scene.schema import Scene

    a_q = 1.0
    v = Scene().vehicle
    d = secondary_deflection(v, a_q)
    # the carbody's lateral equilibrium alone: 4 secondary springs carry m_c a_q
    assert d["max"] == pytest.approx(v.m_c * a_q / (4 * v.k_yc), rel=1e-9)
    # with the suspension planes at the centres of mass (no roll coupling) the springs are in
    # series: bogie y = (m_c + 2 m_b) a_q / (8 k_yb), carbody y = that + m_c a_q / (4 k_yc)
    flat = v.model_copy(update={"h_c": 0.0, "h_b1": 0.0, "h_b2": 0.0})
    f = secondary_deflection(flat, a_q)
    prim = (flat.m_c + 2 * flat.m_b) * a_q / (8 * flat.k_yb)
    assert f["bogie_y"] == pytest.approx(prim, rel=1e-9)
    assert f["carbody_y"] == pytest.approx(prim + flat.m_c * a_q / (4 * flat.k_yc), rel=1e-9)
    # halving k_yc doubles the secondary deflection
    soft = v.model_copy(update={"k_yc": v.k_yc / 2})
    assert secondary_deflection(soft, a_q)["max"] == pytest.approx(2 * d["max"], rel=1e-9)


def test_critical_speed_is_where_the_least_damped_mode_crosses_zero():
    import mbsrail
    from mbsrail.design.evaluate import stability_quantities

    scene = mbsrail.load_scene(REF, {"simulation.engine": "reference", "track.irregularity.spectrum": "none"})
    vc, zeta = stability_quantities(scene, 20.0, 600.0, 40.0, 0.1, 200.0)
    # independent check: the sign of the largest real part on either side, from the eigenvalues
    def re_max(v):
        lam = mbsrail.linearize(scene, speed_kmh=v).eigen().eigenvalues
        return np.max(lam.real[np.abs(lam) > 1e-6])
    assert re_max(vc - 1.0) < 0 < re_max(vc + 1.0)
    grid = np.arange(20.0, vc - 1.0, 10.0)
    assert all(re_max(v) < 0 for v in grid)  # and the vehicle is stable at every lower speed
    lam = mbsrail.linearize(scene, speed_kmh=200.0).eigen().eigenvalues
    osc = lam[lam.imag > 1e-6]
    assert zeta == pytest.approx(np.min(-osc.real / np.abs(osc)), rel=1e-6)  # the fitted A(V): 4e-14
    assert 0 < zeta < 1


def test_shipped_designs_are_valid_and_as_specified():
    lat = load_design(ROOT / "scenes" / "designs" / "lateral.yaml")
    assert lat.design.mode == "optimise"
    assert set(lat.keys) == {f"vehicle.{k}" for k in ("k_yc", "c_yc", "k_yb", "c_yb", "k_xb")}
    assert lat.service_speed_kmh == 200.0
    crit = [c for c in lat.constraints if c.quantity == "critical_speed_kmh"]
    assert crit and crit[0].bound == pytest.approx(220.0)
    assert load_design(ROOT / "scenes" / "designs" / "pareto.yaml").design.mode == "pareto"
    sens = load_design(ROOT / "scenes" / "designs" / "sensitivity.yaml")
    assert sens.design.mode == "sensitivity" and sens.design.sensitivity.n == 1024 and len(sens.keys) == 5


@pytest.mark.slow
def test_one_variable_optimum_agrees_with_the_c_yc_study(tmp_path):
    """The seed study's c_yc optimum (issue 5) against a 1-D optimisation of the same objective,
    on the same engine and realisation (the design file's engine as configured)."""
    from mbsrail.commands.study import main as study_main

    body = {"name": "c_yc_1d", "mode": "optimise", "base": str(REF), "engine": "frequency",
            "set": {"track.speed_kmh": 200.0, "simulation.duration": 25.0, "simulation.transient": 5.0},
            "variables": {"vehicle.c_yc": {"low": 1e3, "high": 1e5, "scale": "log"}},
            "objectives": [{"quantity": "rms_front"}],
            "stability": {"margin": None, "min_damping": None}, "packaging": {"enabled": False},
            "sigma_y": {"enabled": False}, "verify": {"enabled": False},
            "optimiser": {"population": 8, "generations": 15, "seed": 1}}
    path = _write(tmp_path, body)
    loaded = load_design(path)
    code, s = _run(path, tmp_path / "design")
    assert code == 0
    sout = tmp_path / "study"
    assert study_main([str(ROOT / "scenes" / "studies" / "c_yc.yaml"), "--out", str(sout), "--workers", "1",
                       "--quiet", "--no-figures", "--set", f"engine={loaded.engine}",
                       "--set", "step=0.005"]) == 0
    st = json.loads((sout / "summary.json").read_text())
    mn = next(m for m in st["minima"] if m["point"] == "front" and m.get("value") is not None)
    x = s["best"]["values"]["vehicle.c_yc"]
    print(f"1-D optimum c_yc = {x:.5g}; study minimum {mn['value']:.5g} [{mn.get('ci_low')}, {mn.get('ci_high')}]")
    if mn.get("ci_low") is not None:
        assert mn["ci_low"] <= x <= mn["ci_high"], (x, mn)
    else:  # the frequency engine is exact (no scatter, no interval): the study's parabolic
        # interpolation is as fine as its grid, 11 points over two decades (0.2 in log10)
        assert abs(np.log10(x / mn["value"])) <= 0.1, (x, mn)


def test_scene_design_end_to_end_writes_a_runnable_best_scene(tmp_path):
    import pandas as pd

    import mbsrail

    body = {"name": "tiny", "mode": "optimise", "base": str(REF), "engine": "frequency",
            "set": {"simulation.duration": 4.0, "simulation.transient": 1.0},
            "variables": {"vehicle.c_yc": {"low": 5e3, "high": 5e4, "scale": "log"},
                          "vehicle.k_yc": {"low": 1e5, "high": 3e5, "scale": "log"}},
            "objectives": [{"weights": {"rms_max": 1.0, "wd_rms_critical": 0.5}, "name": "ride"}],
            "optimiser": {"population": 4, "generations": 2, "seed": 1}, "verify": {"realisations": 2}}
    out = tmp_path / "o"
    code, s = _run(_write(tmp_path, body), out)
    assert code == 0, s.get("error")
    best = s["best"]
    # the weighted objective is the weighted sum of the quantities it names
    q = best["quantities"]
    assert best["objectives"]["ride"] == pytest.approx(q["rms_max"] + 0.5 * q["wd_rms_critical"], rel=1e-12)
    # the reference vehicle is Table 1 and its packaging deflection is m_c a_q / (4 k_yc) = 50 mm
    assert s["reference"]["values"] == {"vehicle.c_yc": 15205.0, "vehicle.k_yc": 170e3}
    assert s["reference"]["quantities"]["packaging_deflection_m"] == pytest.approx(34000 / (4 * 170e3))
    # Sigma Y from the run's EN 14363 quantities: the worst wheelset's band r.m.s. over half Prud'homme's limit
    ratio = s["reference"]["quantities"]["sigma_y_ratio"]
    assert 0 < ratio < 1 and "sigma_y" not in s.get("reference_notes", "")
    # best.yaml is a ready-to-run scene with the chosen values, on a time-domain engine
    scene = mbsrail.load_scene(out / "best.yaml")
    assert scene.vehicle.c_yc == best["values"]["vehicle.c_yc"] and scene.vehicle.k_yc == best["values"]["vehicle.k_yc"]
    assert scene.simulation.engine in ("reference", "exudyn") and scene.simulation.duration == 4.0
    # the time-domain verification: the best design and the reference over 2 realisations
    ver = s["verification"]
    assert [v["label"] for v in ver["designs"]] == ["best", "reference"]
    assert all(v["realisations"] == 2 for v in ver["designs"])
    journal = pd.read_parquet(out / "journal.parquet")
    assert set(journal["phase"]) == {"reference", "optimise", "verify"}
    assert (out / "journal.csv").is_file() and (out / "summary.json").is_file()


def test_existing_scheduler_is_used_and_left_running(tmp_path):
    import logging

    from distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address=None, silence_logs=logging.CRITICAL)
    try:
        body = dict(QUAD, optimiser={"population": 8, "generations": 3, "seed": 2})
        out = tmp_path / "o"
        assert main([str(_write(tmp_path, body)), "--scheduler", cluster.scheduler_address, "--quiet",
                     "--no-figures", "--out", str(out)]) == 0
        rows = [json.loads(x) for x in (out / "journal.jsonl").read_text().splitlines()]
        workers = {r["worker"] for r in rows}
        with Client(cluster) as c:  # still up, and it did the work
            pids = set(c.run(lambda: __import__("os").getpid()).values())
        assert {int(w.rsplit(":", 1)[1]) for w in workers} <= pids
    finally:
        cluster.close()
