"""Parameter studies on Dask (issue 5): end to end on a local cluster, resume after an interrupt,
failing points, worker-count independence, worker loss, invalid study files, statistics."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mbsrail.commands.study import main
from mbsrail.studies import execute as X
from mbsrail.studies import stats
from mbsrail.studies.schema import StudyError, load_study

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "scenes" / "studies" / "tiny.yaml"
SEED_STUDIES = ["speed", "k_yc", "c_yc", "k_yb", "c_yb"]
# columns that legitimately differ between executions of the same study
VOLATILE = ["run_time_s", "task_time_s", "worker"]


def _table(d: Path) -> pd.DataFrame:
    return pd.read_parquet(d / "results.parquet").drop(columns=VOLATILE)


def _study_file(tmp_path: Path, name: str, body: str) -> Path:
    p = tmp_path / f"{name}.yaml"
    p.write_text(f"schema_version: 1\nname: {name}\nbase: {ROOT / 'scenes' / 'ref.yaml'}\n" + body)
    return p


@pytest.fixture(scope="module")
def tiny_two_workers(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study") / "tiny2"
    assert main([str(TINY), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    return out


def test_small_study_end_to_end(tiny_two_workers):
    d = tiny_two_workers
    for f in ["results.parquet", "results.csv", "results.jsonl", "points.parquet", "points.csv", "summary.json",
              "study.json", "tiny.png"]:
        assert (d / f).is_file(), f
    rows = pd.read_parquet(d / "results.parquet")
    assert len(rows) == 6 and set(rows["status"]) == {"ok"}
    assert list(rows[["point", "seed"]].itertuples(index=False, name=None)) == [
        (0, 1), (0, 2), (1, 1), (1, 2), (2, 1), (2, 2)]
    for col in ["vehicle.c_yc", "seed", "rms_centre", "rms_front", "rms_rear", "critical_point", "max_abs_a_front",
                "max_abs_Y_Q", "max_flange_force_N", "status", "message", "run_time_s"]:
        assert col in rows.columns, col
    assert (rows[["rms_centre", "rms_front", "rms_rear"]] > 0).all().all()
    csv = pd.read_csv(d / "results.csv")
    assert len(csv) == 6
    np.testing.assert_allclose(csv["rms_front"], rows["rms_front"], rtol=1e-12)
    pts = pd.read_parquet(d / "points.parquet")
    assert len(pts) == 3 and (pts["n_ok"] == 2).all()
    for p in ["centre", "front", "rear"]:
        m = rows.groupby("point")[f"rms_{p}"].mean().to_numpy()
        np.testing.assert_allclose(pts[f"rms_{p}_mean"], m, rtol=1e-12)
        assert (pts[f"rms_{p}_ci_low"] < pts[f"rms_{p}_mean"]).all()
        assert (pts[f"rms_{p}_ci_high"] > pts[f"rms_{p}_mean"]).all()
    summary = json.loads((d / "summary.json").read_text())
    assert summary["runs_by_status"] == {"ok": 6}
    assert {m["point"] for m in summary["minima"]} == {"centre", "front", "rear"}
    assert summary["critical_point"]["by_point"] == pts["critical_point"].tolist()


def test_same_seeds_same_results_for_any_worker_count(tiny_two_workers, tmp_path):
    out = tmp_path / "tiny1"
    assert main([str(TINY), "--out", str(out), "--workers", "1", "--batch", "4", "--quiet", "--no-figures"]) == 0
    pd.testing.assert_frame_equal(_table(out), _table(tiny_two_workers))


def test_failing_point_is_recorded_and_the_others_finish(tmp_path):
    study = _study_file(tmp_path, "bad_point", """
set: {simulation.duration: 2.0, simulation.transient: 1.0, simulation.step: 0.0025}
sweep:
  vehicle.c_yc: [5000.0, -1.0, 20000.0]
  track.speed_kmh: [200.0, 40.0]
""")
    out = tmp_path / "out"
    assert main([str(study), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    rows = pd.read_parquet(out / "results.parquet")
    assert len(rows) == 6
    bad = rows[rows["vehicle.c_yc"] < 0]
    assert set(bad["status"]) == {"invalid"}
    assert all("c_yc" in m and "greater than or equal to 0" in m for m in bad["message"])
    # a step beyond the RK4 limit at 40 km/h: caught on the worker, recorded with the engine's message
    slow = rows[(rows["vehicle.c_yc"] > 0) & (rows["track.speed_kmh"] == 40.0)]
    assert set(slow["status"]) == {"invalid"} and all("RK4 stability limit" in m for m in slow["message"])
    good = rows[(rows["vehicle.c_yc"] > 0) & (rows["track.speed_kmh"] == 200.0)]
    assert set(good["status"]) == {"ok"} and len(good) == 2
    pts = pd.read_parquet(out / "points.parquet")
    assert pts["status"].tolist().count("failed") == 4


def test_interrupted_study_resumes_to_the_same_table(tiny_two_workers, tmp_path):
    out = tmp_path / "resumed"
    # longer runs, one per task, one worker, 3 points x 8 seeds: an interrupt lands mid-study
    n_runs = 24
    cmd = [sys.executable, "-m", "mbsrail.commands.study", str(TINY), "--out", str(out), "--workers", "1", "--batch", "1",
           "--set", "set.simulation.duration=12.0", "--set", "seeds=8", "--quiet"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    journal = out / "results.jsonl"
    deadline = time.time() + 90
    while time.time() < deadline:
        if journal.exists() and len(journal.read_text().splitlines()) >= 2:
            break
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    before = journal.read_text().splitlines()
    assert 2 <= len(before) < n_runs
    partial = pd.read_parquet(out / "results.parquet")  # a readable table of what finished
    assert len(partial) == len(before)

    rc = subprocess.run(cmd + ["--resume"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert rc.returncode == 0, rc.stderr
    after = journal.read_text().splitlines()
    assert after[:len(before)] == before  # nothing finished was lost or recomputed
    assert len(after) == n_runs and len({json.loads(x)["task_id"] for x in after}) == n_runs

    ref = tmp_path / "straight"
    assert main([str(TINY), "--out", str(ref), "--workers", "2", "--quiet", "--no-figures",
                 "--set", "set.simulation.duration=12.0", "--set", "seeds=8"]) == 0
    pd.testing.assert_frame_equal(_table(out), _table(ref))
    # resuming a complete study submits nothing and leaves the table alone
    assert main([str(TINY), "--out", str(out), "--resume", "--quiet", "--no-figures",
                 "--set", "set.simulation.duration=12.0", "--set", "seeds=8"]) == 0
    assert journal.read_text().splitlines() == after
    # a changed definition is refused
    assert main([str(TINY), "--out", str(out), "--resume", "--quiet",
                 "--set", "set.simulation.duration=11.0", "--set", "seeds=8"]) == 2


def test_resume_reruns_failed_runs_only(tmp_path):
    """--resume runs again what failed (an exception, a lost worker), keeps every other outcome,
    and the latest journal line of a run is the one that counts."""
    loaded = load_study(TINY)
    run = X.prepare(loaded, tmp_path / "r", resume=False)
    run.journal.close()
    forged = {}
    for t, status in zip(loaded.tasks, ["failed", "ok", "diverged", "invalid", "failed", "ok"]):
        row = X.W.empty_row(X._item(loaded, t))
        row.update(status=status, message=f"forged {status}")
        if status == "ok":
            row.update({"rms_centre": 123.0, "rms_front": 124.0, "rms_rear": 125.0, "critical_point": "rear"})
        forged[t.task_id] = row
    lost = dict(forged[loaded.tasks[0].task_id], message="task failed on the cluster after retries: KilledWorker")
    older_failure = dict(forged[loaded.tasks[5].task_id], status="failed")  # superseded by the later ok line
    lines = [lost, *(forged[t.task_id] for t in loaded.tasks[1:5]), older_failure, forged[loaded.tasks[5].task_id]]
    journal = run.out_dir / "results.jsonl"
    before = [json.dumps(r) for r in lines]
    journal.write_text("".join(x + "\n" for x in before))

    assert main([str(TINY), "--out", str(run.out_dir), "--resume", "--workers", "1", "--quiet", "--no-figures"]) == 0
    after = journal.read_text().splitlines()
    assert after[:len(before)] == before  # the journal is only appended to
    assert sorted(json.loads(x)["task_id"] for x in after[len(before):]) == [
        loaded.tasks[0].task_id, loaded.tasks[4].task_id]
    rows = pd.read_parquet(run.out_dir / "results.parquet").set_index("task_id")
    assert len(rows) == 6
    assert rows["status"].tolist() == ["ok", "ok", "diverged", "invalid", "ok", "ok"]
    for t in (loaded.tasks[0], loaded.tasks[4]):  # recomputed
        assert rows.loc[t.task_id, "rms_centre"] < 10 and rows.loc[t.task_id, "message"] == ""
    for t in (loaded.tasks[1], loaded.tasks[5]):  # not recomputed
        assert rows.loc[t.task_id, "rms_centre"] == 123.0


def test_lost_worker_tasks_are_retried(tmp_path):
    loaded = load_study(TINY, ["set.simulation.duration=6.0"])
    run = X.prepare(loaded, tmp_path / "lost", resume=False)
    client, cluster = X.start_client(None, 2)
    pids = client.run(os.getpid)
    killed = []

    def kill_a_busy_worker(r, rows):
        if killed:
            return
        busy = [w for w, tasks in client.processing().items() if tasks]
        if busy:
            killed.append(busy[0])
            os.kill(pids[busy[0]], signal.SIGKILL)  # the worker process dies mid-task

    try:
        ex = X.execute_runs([run], client, batch=1, progress=False, on_rows=kill_a_busy_worker)
    finally:
        X.stop_client(client, cluster)
    assert killed and not ex.interrupted
    X.finalise(run, "complete", figures=False)
    rows = run.outputs["rows"]
    assert len(rows) == 6 and set(rows["status"]) == {"ok"}, rows[["status", "message"]]


@pytest.mark.parametrize("body, expect", [
    ("sweep: {vehicle.k_yx: [1.0, 2.0]}\n", "unknown key 'k_yx'"),
    ("sweep: {vehicle.k_yc: {start: 5.0, stop: 1.0, num: 3}}\n", "stop (1.0) must be above start"),
    ("sweep: {vehicle.k_yc: {start: 1.0, stop: 5.0, step: 1.0, scale: log}}\n", "takes 'num', not 'step'"),
    ("sweep: {vehicle.k_yc: [1.0]}\nseeds: 0\n",
     "seeds: a whole number from 1 to 100000 or a list of whole numbers >= 0 (got 0)"),
    ("sweep: {vehicle.k_yc: [1.0]}\nseeds: [3, -1]\n", "seeds.1: Input should be greater than or equal to 0"),
    ("sweep: {vehicle.k_yc: [1.0]}\nbatch: 0\n", "batch: a whole number from 1 to 10000 or 'auto' (got 0)"),
    ("sweep: {vehicle.k_yc: [1.0]}\nstep: {auto: true, bogus: 1}\n",
     "unknown key 'step.bogus'; accepted here: auto, max, safety"),
    ("sweep: {vehicle.k_yc: {start: 1.0, stop: 5.0, num: 3, stpe: 1}}\n",
     "unknown key 'sweep.vehicle.k_yc.stpe'; accepted here: num, scale, start, step, stop"),
    ("sweep: {vehicle.k_yc: 3.0}\n", "sweep.vehicle.k_yc: a list of values or a mapping {start, stop, num"),
    ("sweep: {vehicle.k_yc: [1.0]}\nreport: {points: [middle]}\n", "report.points"),
    ("sweep: {vehicle.k_yc: [1.0]}\nbogus: 1\n", "unknown key 'bogus'; accepted here: base, batch, combine"),
    ("sweep: {vehicle.k_yc: [1.0]}\nreport: {figures: false}\n",
     "unknown key 'report.figures'; accepted here: blocks, bootstrap, confidence, csv, figure,"),
    ("sweep: {vehicle.k_yc: [1.0]}\nset: {simulation.duration: -1}\n", "simulation.duration"),
    ("sweep: {track.irregularity.seed: [1, 2]}\n", "use 'seeds'"),
    ("sweep: {}\n", "sweep"),
])
def test_invalid_study_file_exit_2(tmp_path, capsys, body, expect):
    study = _study_file(tmp_path, "broken", body)
    assert main([str(study), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and expect in err, err
    assert "Traceback" not in err
    for internal in ("constrained-", "list[", "function-", "literal[", "StepRule", "Range", "Value error"):
        assert internal not in err, err  # pydantic's names for union branches stay out of messages


@pytest.mark.parametrize("base_text, expect", [
    ("track: {speed_kmh: [120\n", "not valid YAML"),
    ("- track\n- vehicle\n", "must be a YAML mapping, got list"),
])
def test_invalid_base_scene_exit_2(tmp_path, capsys, base_text, expect):
    base = tmp_path / "base_scene.yaml"
    base.write_text(base_text)
    study = tmp_path / "b.yaml"
    study.write_text("schema_version: 1\nname: b\nbase: base_scene.yaml\nsweep: {vehicle.k_yc: [1.0]}\n")
    assert main([str(study), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {study}: base: ") and str(base) in err and expect in err, err
    assert "Traceback" not in err


def test_invalid_study_cli_exit_2_without_traceback(tmp_path):
    study = _study_file(tmp_path, "broken", "sweep: {vehicle.k_yc: {start: 1.0, stop: 2.0}}\n")
    r = subprocess.run([sys.executable, "-m", "mbsrail.commands.study", str(study)], cwd=ROOT, capture_output=True,
                       text=True, timeout=60)
    assert r.returncode == 2 and "exactly one of 'num'" in r.stderr and "Traceback" not in r.stderr
    r = subprocess.run([sys.executable, "-m", "mbsrail.commands.study", str(tmp_path / "missing.yaml")], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "not found" in r.stderr and "Traceback" not in r.stderr


def test_seed_studies_are_valid_and_as_specified():
    d = ROOT / "scenes" / "studies"
    speed = load_study(d / "speed.yaml")
    assert [p["track.speed_kmh"] for p in speed.points] == [float(v) for v in range(20, 201, 20)]
    ranges = {"k_yc": (1e4, 5e5), "c_yc": (1e3, 1e5), "k_yb": (1e6, 5e7), "c_yb": (1e3, 1e5)}
    for name, (lo, hi) in ranges.items():
        s = load_study(d / f"{name}.yaml")
        xs = [p[f"vehicle.{name}"] for p in s.points]
        assert xs[0] == pytest.approx(lo) and xs[-1] == pytest.approx(hi) and len(xs) >= 9
        assert np.allclose(np.diff(np.log(xs)), np.log(xs[1] / xs[0]))  # logarithmic
        assert s.scales[f"vehicle.{name}"] == "log" and s.base_scene.track.speed_kmh == 200.0
        sc = s.tasks[0].scene
        assert sc["simulation"]["duration"] - sc["simulation"]["transient"] == pytest.approx(20.0)


def test_expansion_grid_zip_seeds_and_ranges(tmp_path):
    s = load_study(_study_file(tmp_path, "grid", """
sweep:
  track.speed_kmh: {start: 100, stop: 200, step: 50}
  vehicle.k_yc: {start: 1.0e4, stop: 1.0e6, num: 3, scale: log}
seeds: 2
seed_start: 7
"""))
    assert len(s.points) == 9 and s.seeds == [7, 8] and len(s.tasks) == 18
    assert s.points[1] == {"track.speed_kmh": 100.0, "vehicle.k_yc": 1e5}
    assert {t.scene["track"]["irregularity"]["seed"] for t in s.tasks} == {7, 8}
    z = load_study(_study_file(tmp_path, "zip", "combine: zip\nsweep: {vehicle.k_yc: [1.0, 2.0], vehicle.c_yc: [3.0, 4.0]}\n"))
    assert z.points == [{"vehicle.k_yc": 1.0, "vehicle.c_yc": 3.0}, {"vehicle.k_yc": 2.0, "vehicle.c_yc": 4.0}]
    with pytest.raises(StudyError, match="zip needs equally long"):
        load_study(_study_file(tmp_path, "zip2", "combine: zip\nsweep: {vehicle.k_yc: [1.0], vehicle.c_yc: [3.0, 4.0]}\n"))


def test_parabolic_minimum_and_its_interval():
    u = np.linspace(0.0, 4.0, 9)
    y = 0.3 + 0.1 * (u - 1.7) ** 2
    us, ys, at_b = stats._vertex(u, y[None, :])
    assert us[0] == pytest.approx(1.7) and ys[0] == pytest.approx(0.3) and not at_b[0]
    us, _, at_b = stats._vertex(u, (u * 0.1)[None, :])
    assert us[0] == 0.0 and at_b[0]
    # a synthetic log study: RMS = a + b (log10 x - log10 x0)^2 + noise over 6 seeds
    rng = np.random.default_rng(2)  # (a 95 % interval misses the truth for 1 noise draw in 20, e.g. seed 1)

    class L:  # the attributes stats.minima uses
        keys = ["vehicle.c_yc"]
        scales = {"vehicle.c_yc": "log"}
        points = [{"vehicle.c_yc": float(x)} for x in np.logspace(3, 5, 9)]
        seeds = list(range(1, 7))
        name = "synthetic"

        class study:
            class report:
                points = ["centre"]
                confidence = 0.95
                blocks = 4
                bootstrap = 2000
                minimum = True
            description = ""

    rows = []
    for i, p in enumerate(L.points):
        for s in L.seeds:
            r = 0.1 + 0.02 * (np.log10(p["vehicle.c_yc"]) - np.log10(8000.0)) ** 2 + rng.normal(0, 0.0005)
            rows.append({"point": i, "seed": s, "status": "ok", "message": "", "critical_point": "centre",
                         "rms_centre": r, "rms_front": r / 2, "rms_rear": r / 3,
                         "rms_centre_se_run": np.nan, "rms_front_se_run": np.nan, "rms_rear_se_run": np.nan})
    rows = pd.DataFrame(rows)
    pts = stats.point_table(rows, L)
    assert (pts["ci_dof"] == 5).all()
    sd = rows.groupby("point")["rms_centre"].std(ddof=1).to_numpy()
    mean = pts["rms_centre_mean"].to_numpy()
    # Student t(5), 95 %, on log(mean) with se(log m) = se / m: high / m = m / low = exp(t se / m)
    np.testing.assert_allclose(np.log(pts["rms_centre_ci_high"] / mean), 2.5706 * sd / np.sqrt(6) / mean, rtol=1e-4)
    np.testing.assert_allclose(np.log(mean / pts["rms_centre_ci_low"]), 2.5706 * sd / np.sqrt(6) / mean, rtol=1e-4)
    (mn,) = stats.minima(rows, pts, L)
    assert "bootstrap" in mn["ci_method"] and not mn["at_boundary"]
    assert mn["ci_low"] < 8000.0 < mn["ci_high"] and mn["value"] == pytest.approx(8000.0, rel=0.25)


def test_critical_point_migration():
    class L:
        keys = ["track.speed_kmh"]
        scales = {"track.speed_kmh": "linear"}
        points = [{"track.speed_kmh": v} for v in (100.0, 150.0, 200.0)]

    pts = pd.DataFrame({"point": [0, 1, 2], "critical_point": ["rear", "rear", "front"],
                        "rms_front_mean": [0.1, 0.2, 0.4], "rms_rear_mean": [0.2, 0.3, 0.3],
                        "rms_centre_mean": [0.05, 0.05, 0.05]})
    (m,) = stats.migrations(pts, L)
    assert (m["from"], m["to"], m["between"]) == ("rear", "front", [150.0, 200.0])
    assert m["at"] == pytest.approx(175.0)


def test_existing_cluster_by_address_is_used_and_left_running(tmp_path):
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        out = tmp_path / "ext"
        assert main([str(TINY), "--scheduler", cluster.scheduler_address, "--out", str(out), "--quiet",
                     "--no-figures", "--set", "seeds=1"]) == 0
        rows = pd.read_parquet(out / "results.parquet")
        assert len(rows) == 3 and set(rows["status"]) == {"ok"} and rows["worker"].nunique() == 1
        with Client(cluster.scheduler_address) as c:  # still up for its other users
            assert len(c.scheduler_info()["workers"]) == 1
    assert main([str(TINY), "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1", "--out", str(tmp_path / "x"),
                 "--quiet"]) == 3


def _study_stub(key: str, xs, scale: str, seeds):
    class L:  # the attributes stats.point_table / stats.minima use
        keys = [key]
        scales = {key: scale}
        points = [{key: float(x)} for x in xs]
        name = "synthetic"

        class study:
            class report:
                points = ["centre"]
                confidence = 0.95
                blocks = 4
                bootstrap = 200
                minimum = True
            description = ""

    L.seeds = list(seeds)
    return L


def _minimum_of(key, xs, scale, f, seeds=(1, 2, 3)):
    """stats.minima on noise-free data y = f(x) (every seed equal)."""
    L = _study_stub(key, xs, scale, seeds)
    rows = pd.DataFrame([{"point": i, "seed": s, "status": "ok", "message": "", "critical_point": "centre",
                          "rms_centre": f(x), "rms_front": 0.0, "rms_rear": 0.0, "rms_centre_se_run": np.nan,
                          "rms_front_se_run": np.nan, "rms_rear_se_run": np.nan}
                         for i, x in enumerate(xs) for s in L.seeds])
    pts = stats.point_table(rows, L)
    (mn,) = stats.minima(rows, pts, L)
    return mn


def test_minimum_on_uneven_log_spacing_is_exact_for_a_log_parabola():
    """Three points determine a parabola, whatever their spacing: on y = 0.1 + 0.05 (log10 x -
    log10 x0)^2 sampled at uneven, log-spaced x the interpolated minimiser is x0 exactly, and the
    minimum 0.1; the same data on a linear scale gives a different (wrong) x."""
    x0 = 7300.0
    xs = [1e3, 2.2e3, 3.1e3, 9e3, 3.5e4, 1e5]  # x0 between unequal neighbours
    f = lambda x: 0.1 + 0.05 * (math.log10(x) - math.log10(x0)) ** 2
    mn = _minimum_of("vehicle.c_yc", xs, "log", f)
    assert mn["scale"] == "log" and not mn["at_boundary"]
    assert mn["value"] == pytest.approx(x0, rel=1e-9)
    assert mn["rms_min"] == pytest.approx(0.1, rel=1e-9)
    assert mn["grid_value"] == 9e3
    assert mn["ci_low"] == pytest.approx(x0, rel=1e-9) and mn["ci_high"] == pytest.approx(x0, rel=1e-9)
    lin = _minimum_of("vehicle.c_yc", xs, "linear", f)
    assert abs(lin["value"] / x0 - 1) > 0.05


def test_minimum_of_an_asymmetric_curve():
    """y = e^(u - u0) - (u - u0) (minimum 1 at u0, steeper above it), u = log10 x on an uneven
    grid: the vertex equals the parabola through the discrete minimum and its two neighbours,
    computed here with numpy.polyfit, and lies between those neighbours; linear x: likewise."""
    u0 = math.log10(4.2e5)
    xs = np.array([1e5, 1.7e5, 3.3e5, 5.0e5, 1.2e6, 2e6])
    f = lambda x: math.exp(math.log10(x) - u0) - (math.log10(x) - u0)
    mn = _minimum_of("vehicle.k_yc", xs, "log", f)
    u, y = np.log10(xs), np.array([f(x) for x in xs])
    j = int(np.argmin(y))
    c2, c1, _ = np.polyfit(u[j - 1:j + 2], y[j - 1:j + 2], 2)
    assert mn["value"] == pytest.approx(10 ** (-c1 / (2 * c2)), rel=1e-9)
    assert xs[j - 1] < mn["value"] < xs[j + 1]
    assert abs(math.log10(mn["value"]) - u0) < 0.05  # close to the true minimiser
    g = lambda x: (x - 3.0) ** 2 * (1 + 0.3 * (x - 3.0))  # asymmetric cubic, local minimum at 3
    xl = np.array([1.0, 2.0, 2.6, 3.7, 5.0])
    mn = _minimum_of("vehicle.c_yc", xl, "linear", g)
    yl = g(xl)
    j = int(np.argmin(yl))
    c2, c1, _ = np.polyfit(xl[j - 1:j + 2], yl[j - 1:j + 2], 2)
    assert mn["value"] == pytest.approx(-c1 / (2 * c2), rel=1e-9)
    assert xl[j - 1] < mn["value"] < xl[j + 1]
