"""Time to result (issue 14): what a command imports, the figure drawn by a background process,
and the replacements of scipy on the way (AGM elliptic integrals, numpy Welch), each against the
scipy function it replaces; the normal-force iteration's non-convergence reaching the summary."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mbsrail

ROOT = Path(__file__).resolve().parents[2]


def test_run_command_imports_no_plotting_or_signal_processing():
    """Importing the run command and everything a run computes with leaves scipy.signal,
    matplotlib and pandas unloaded (they cost 0.3, 0.3 and 0.14 s before anything is computed)."""
    code = ("import sys; import mbsrail.run, mbsrail.commands.cli, mbsrail.model, mbsrail.outputs.run_folder, "
            "mbsrail.outputs.plots, mbsrail.core.results,"
            " mbsrail.analyses.comfort, mbsrail.runs.driver, mbsrail.physics.hertz, mbsrail.engines.reference; "
            "print(','.join(m for m in ('scipy.signal', 'matplotlib', 'pandas', 'scipy.optimize', 'scipy.linalg') "
            "if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert r.stdout.strip() == ""


def test_agm_elliptic_integrals_match_scipy():
    from scipy.special import ellipe, ellipk

    from mbsrail.physics.hertz import ellipke

    for m in (0.0, 1e-9, 0.1, 0.4781, 0.9, 0.999, 1.0 - 1e-9):
        K, E = ellipke(m)
        assert K == pytest.approx(ellipk(m), rel=1e-14)
        assert E == pytest.approx(ellipe(m), rel=1e-14)


@pytest.mark.parametrize("n, nperseg", [(4001, 2000), (5000, 2048), (1001, 499)])
def test_welch_matches_scipy(n, nperseg):
    from scipy.signal import welch

    from mbsrail.outputs.plots import welch_psd

    x = np.random.default_rng(n).standard_normal(n) + 0.3
    f_ref, p_ref = welch(x, fs=200.0, nperseg=nperseg)
    f, p = welch_psd(x, 200.0, nperseg)
    np.testing.assert_array_equal(f, f_ref)
    np.testing.assert_allclose(p, p_ref, rtol=1e-12)


def _fake_run(make_scene):
    from mbsrail.core.results import RunResult

    scene = make_scene({"simulation.duration": 10.0, "simulation.transient": 2.0})
    t = np.arange(2001) / 200.0
    ch = {f"floor/{p}/a_y": np.sin(2 * np.pi * (1.0 + k) * t) * (0.1 + 0.05 * k)
          for k, p in enumerate(("centre", "front", "rear"))}
    summary = {"rms_lateral_acceleration": {"centre": 0.07, "front": 0.1, "rear": 0.14}}
    return scene, RunResult(t=t, channels=ch), summary


def test_figure_worker_draws_the_same_png_as_in_process(make_scene, tmp_path):
    from mbsrail.outputs.plots import FigureWorker, floor_figure

    scene, result, summary = _fake_run(make_scene)
    worker = FigureWorker()
    worker.submit(tmp_path / "worker.png", scene, result, summary)
    worker.wait()
    assert worker.proc.returncode == 0  # drawn by the worker, not by the fallback
    floor_figure(tmp_path / "here.png", scene, result, summary)
    assert (tmp_path / "worker.png").read_bytes() == (tmp_path / "here.png").read_bytes()


def test_figure_worker_without_a_job_exits(make_scene):
    from mbsrail.outputs.plots import FigureWorker

    worker = FigureWorker()
    proc = worker.proc
    worker.wait()  # no job: ends the worker
    assert proc.wait(timeout=30) == 0


def test_figure_worker_draws_several_jobs_and_the_command_draws_what_it_could_not(make_scene, tmp_path):
    """Several jobs in one worker, in order; a job that fails there (bad data) is tried again in
    this process and, failing again, leaves no file; a worker killed with jobs queued: the
    command draws them itself."""
    from mbsrail.outputs.plots import FigureWorker, figure_data

    scene, result, summary = _fake_run(make_scene)
    data = figure_data(scene, result, summary)
    worker = FigureWorker()
    paths = [tmp_path / "a.png", tmp_path / "bad.png", tmp_path / "b.png"]
    worker.submit_job(paths[0], "mbsrail.outputs.plots:render_floor_figure", data)
    worker.submit_job(paths[1], "mbsrail.outputs.plots:render_floor_figure", {"t": "not an array"})
    worker.submit_job(paths[2], "mbsrail.outputs.plots:render_floor_figure", dict(data, title="second"))
    assert worker.wait_all() == paths
    assert worker.proc.returncode == 0
    assert paths[0].is_file() and paths[2].is_file() and not paths[1].exists()
    assert paths[0].read_bytes() != paths[2].read_bytes()  # the second job's own title

    killed = FigureWorker()
    killed.proc.kill()
    killed.proc.wait(timeout=30)
    late = tmp_path / "late.png"
    killed.submit_job(late, "mbsrail.outputs.plots:render_floor_figure", data)  # the pipe is broken: no error
    assert killed.wait_all() == [late]
    assert late.read_bytes() == paths[0].read_bytes()  # drawn here, the same PNG


def test_iteration_cut_at_max_iter_warns(make_scene):
    """One iteration is never enough for the tolerance of eq. 3.21's iteration: every sample is
    flagged, the channels say so, and the summary warns."""
    scene = make_scene({"simulation.duration": 1.0, "simulation.transient": 0.5,
                        "contact.normal_force_max_iter": 1})
    run = mbsrail.simulate(scene)
    result, summary = run.result, run.summary
    nc = np.concatenate([result.channels[f"wheelset{j}/not_converged"] for j in range(1, 5)])
    it = np.concatenate([result.channels[f"wheelset{j}/iterations"] for j in range(1, 5)])
    assert np.all(nc == 1.0) and np.all(it == 2.0)
    assert any("did not converge" in w for w in summary["warnings"])
    ok_run = mbsrail.simulate(make_scene({"simulation.duration": 1.0, "simulation.transient": 0.5}))
    ok, ok_summary = ok_run.result, ok_run.summary
    assert not any("did not converge" in w for w in ok_summary["warnings"])
    assert np.all(ok.channels["wheelset1/not_converged"] == 0.0)
