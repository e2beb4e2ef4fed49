"""The run command as a user meets it: outputs, exit codes, clear errors, reproducibility."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from mbsrail.core.channels import channel_names
from mbsrail.outputs.run_folder import read_timeseries
from mbsrail.scene.schema import load_scene, scene_hash

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
SHORT = ["--set", "simulation.duration=3", "--set", "simulation.transient=1"]


def run_cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "mbsrail.run", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout)


def test_run_writes_the_run_folder(tmp_path):
    out = tmp_path / "run"
    p = run_cli(REF, *SHORT, "--out", str(out))
    assert p.returncode == 0, p.stderr
    summary = json.loads((out / "summary.json").read_text())
    rms = summary["rms_lateral_acceleration"]
    assert set(rms) == {"centre", "front", "rear"} and all(v > 0 for v in rms.values())
    assert summary["critical_point"] == max(rms, key=rms.get)
    for key in ("real_time_factor", "wall_time_s", "scene_hash", "mbsrail_version", "seed", "max_abs_Y_Q"):
        assert summary[key] is not None, key
    # the resolved scene reproduces the run's hash
    resolved = load_scene(out / "scene.yaml")
    assert scene_hash(resolved) == summary["scene_hash"]
    t, ch = read_timeseries(out / "timeseries.parquet")
    assert set(ch) == set(channel_names())
    assert t[0] == 0.0 and abs(t[-1] - 3.0) < 1e-9 and np.all(np.diff(t) > 0)
    assert (out / "floor_acceleration.png").stat().st_size > 10_000
    assert "centre" in p.stdout and "critical" in p.stdout  # the results table


def test_same_scene_and_seed_is_bit_identical(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        assert run_cli(REF, *SHORT, "--quiet", "--out", str(d)).returncode == 0
    ta, ca = read_timeseries(a / "timeseries.parquet")
    tb, cb = read_timeseries(b / "timeseries.parquet")
    assert np.array_equal(ta, tb)
    for k in ca:
        assert np.array_equal(ca[k], cb[k], equal_nan=True), k
    c = tmp_path / "c"
    assert run_cli(REF, *SHORT, "--quiet", "--set", "track.irregularity.seed=2", "--out", str(c)).returncode == 0
    _, cc = read_timeseries(c / "timeseries.parquet")
    assert not np.array_equal(ca["carbody/y"], cc["carbody/y"])


@pytest.mark.parametrize(
    "override, must_say",
    [
        ("track.irregularty.seed=3", ["unknown key 'track.irregularty'", "irregularity"]),
        ("vehicle.m_c=-5", ["vehicle.m_c", "greater than or equal to 1", "accepted: 1 to 1e+06"]),
        ("vehicle.k_yc=soft", ["vehicle.k_yc", "number"]),
        ("simulation.step=0.02", ["simulation.step", "output interval"]),
        (["track.speed_kmh=20", "simulation.step=0.0025"], ["simulation.step", "stability limit", "20 km/h"]),
        ("track.irregularity.spectrum=pink", ["track.irregularity.spectrum", "ore_b176_low"]),
        ("track.irregularity.file=no/such.csv", ["track.irregularity.file", "no such file"]),
        ("simulation.initial={wheelset9/y: 0.001}", ["simulation.initial", "wheelset9/y"]),
        ("simulation.transient=30", ["transient", "duration"]),
    ],
)
def test_bad_input_is_a_clear_error(override, must_say):
    sets = [a for o in ([override] if isinstance(override, str) else override) for a in ("--set", o)]
    p = run_cli(REF, *sets, "--quiet")
    assert p.returncode == 2, (p.returncode, p.stderr)
    assert "Traceback" not in p.stderr
    for text in must_say:
        assert text in p.stderr, (text, p.stderr)


def test_missing_and_malformed_scene_files(tmp_path):
    p = run_cli(str(tmp_path / "nope.yaml"))
    assert p.returncode == 2 and "not found" in p.stderr and "Traceback" not in p.stderr
    bad = tmp_path / "bad.yaml"
    bad.write_text("vehicle: [1, 2\n")
    p = run_cli(str(bad))
    assert p.returncode == 2 and "not valid YAML" in p.stderr and "Traceback" not in p.stderr
    p = run_cli(REF, "--set", "novalue")
    assert p.returncode == 2 and "KEY.PATH=VALUE" in p.stderr


def test_measured_alignment_file(tmp_path):
    """A CSV alignment replaces the synthesis; a pure sine gives the sine under each wheelset."""
    x = np.arange(0.0, 400.0, 0.25)
    np.savetxt(tmp_path / "align.csv", np.column_stack([x, 1e-3 * np.sin(2 * np.pi * x / 40.0)]), delimiter=",")
    scene = dict(yaml.safe_load(Path(REF).read_text()))
    scene["track"]["irregularity"] = {"file": "align.csv"}
    scene["simulation"].update(duration=4.0, transient=1.0)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(scene))
    out = tmp_path / "run"
    p = run_cli(str(tmp_path / "s.yaml"), "--quiet", "--out", str(out))
    assert p.returncode == 0, p.stderr
    t, ch = read_timeseries(out / "timeseries.parquet")
    V = 200 / 3.6
    xs = V * t - 2 * 9.5  # wheelset 3 is 2 a_c behind
    expect = np.where(xs > 0, 1e-3 * np.sin(2 * np.pi * xs / 40.0), 0.0)
    assert np.max(np.abs(ch["wheelset3/zeta"] - expect)) < 1e-6
    # a file too short for the run is refused with the covered range
    scene["simulation"].update(duration=20.0)
    (tmp_path / "s2.yaml").write_text(yaml.safe_dump(scene))
    p = run_cli(str(tmp_path / "s2.yaml"), "--quiet")
    assert p.returncode == 2 and "covers" in p.stderr


ENGINES = [["--set", "simulation.engine=reference"], ["--set", "simulation.engine=exudyn"],
           ["--set", "simulation.engine=reference", "--set", "simulation.integrator=RK45"]]
ENGINE_IDS = ["reference", "exudyn", "reference-RK45"]


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_derailment_stops_with_when_and_where_and_keeps_results(tmp_path, engine):
    """A rail far too soft to hold the flange lets a hunting wheelset run off: exit 3."""
    out = tmp_path / "run"
    p = run_cli(REF, *engine, "--quiet", "--out", str(out), "--set", "track.speed_kmh=400", "--set", "contact.k_yr=1e4",
                "--set", "simulation.initial={wheelset1/y: 0.005}", "--set", "track.irregularity.spectrum=none",
                "--set", "simulation.duration=20", "--set", "simulation.transient=1")
    assert p.returncode == 3, (p.returncode, p.stderr)
    assert "left the track" in p.stderr and "t = " in p.stderr and "wheelset" in p.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "derailed" and summary["simulated_s"] < 20
    t, ch = read_timeseries(out / "timeseries.parquet")
    assert t.size > 10 and np.all(np.isfinite(ch["carbody/y"]))
    _log_matches_timeseries(out)


@pytest.mark.parametrize("engine", ENGINES, ids=ENGINE_IDS)
def test_sigterm_keeps_what_was_computed(tmp_path, engine):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "mbsrail.run", REF, *engine, "--quiet", "--out", str(out),
                             "--set", "track.irregularity.spectrum=none", "--set", "simulation.duration=3000",
                             "--set", "simulation.initial={wheelset1/y: 0.002}"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    # wait until the model is built and integrating (the run folder exists), then stop it
    while not out.exists() and time.time() < deadline:
        time.sleep(0.2)
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    t, ch = read_timeseries(out / "timeseries.parquet")
    assert 0 < t[-1] < 3000 and np.all(np.isfinite(ch["carbody/y"]))
    assert (out / "run.mcap").read_bytes()[-8:] == b"\x89MCAP0\r\n"  # the log was finished properly
    _log_matches_timeseries(out)


def _log_matches_timeseries(out):
    """The MCAP log holds exactly the run's samples thinned to the log rate: from t = 0, none
    twice, none missing (a chunk handed over when the signal came must not be written again)."""
    from mbsrail.recording.mcap_log import read_log

    log = read_log(out / "run.mcap")
    t, _ = read_timeseries(out / "timeseries.parquet")
    thinned = t[np.isclose((t * 100.0) % 1.0, 0.0, atol=1e-6) | np.isclose((t * 100.0) % 1.0, 1.0, atol=1e-6)]
    assert log.t[0] == 0.0 and np.all(np.diff(log.t) > 0)
    np.testing.assert_allclose(log.t, thinned, atol=1e-9)


def test_console_script_dispatches():
    exe = Path(sys.executable).with_name("mbsrail")
    if not exe.exists():
        pytest.skip("console script not installed in this environment")
    p = subprocess.run([str(exe), "--help"], capture_output=True, text=True)
    assert p.returncode == 0 and "run" in p.stdout and "study" in p.stdout
    p = subprocess.run([str(exe), "frobnicate"], capture_output=True, text=True)
    assert p.returncode == 2
    env = dict(os.environ)
    p = subprocess.run([str(exe), "run", "missing.yaml"], capture_output=True, text=True, env=env)
    assert p.returncode == 2 and "not found" in p.stderr


def test_errors_from_the_command_line_name_the_override(tmp_path):
    p = run_cli(REF, "--set", "track.speed_kmh=-1", "--quiet")
    assert p.returncode == 2 and "--set track.speed_kmh=-1" in p.stderr
    p = run_cli(REF, "--set", "simulation.integrator=rk4", "--set", "simulation.step=0.003", "--quiet")
    assert p.returncode == 2 and "--set simulation.step=0.003" in p.stderr, p.stderr
    p = run_cli(REF, "--set", "contact.gamma_e=derivd", "--quiet")
    assert p.returncode == 2 and "'derived'" in p.stderr and "constrained" not in p.stderr
    blocker = tmp_path / "file"
    blocker.write_text("")
    p = run_cli(REF, "--quiet", "--out", str(blocker / "run"))
    assert p.returncode == 2 and "--out" in p.stderr and "Traceback" not in p.stderr


def test_alignment_file_with_nan_is_refused(tmp_path):
    x = np.arange(0.0, 2000.0, 0.5)
    y = np.zeros_like(x)
    y[10] = np.nan
    np.savetxt(tmp_path / "bad.csv", np.column_stack([x, y]), delimiter=",")
    p = run_cli(REF, "--quiet", "--set", f"track.irregularity.file={tmp_path / 'bad.csv'}")
    assert p.returncode == 2 and "NaN" in p.stderr and "Traceback" not in p.stderr
