"""Interruption stress test (issue 8): SIGTERM at 20 different moments of a run.

Most moments are hit deterministically: the run command, started through ``tests/_signal_at.py``,
sends itself SIGTERM the n-th time it reaches a named phase (``phase:n``; the wrapper wraps the
functions the command calls, the command has no test hook): before
the scene is read, after the model is built, after a chunk, inside a sink's hand-over, while a
sink closes, after the simulation, before each file of the run folder. A few more are sent from
outside at fixed delays into a long run (where they land within a chunk does not matter: the
properties below must hold wherever they land).

Every time: exit code 130, ``summary.json`` status ``interrupted``, and the MCAP log holds exactly
the run's samples thinned to the log rate, none twice and none missing.
"""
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

from mbsrail.outputs.run_folder import read_timeseries

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
SHORT = ["--set", "simulation.duration=4", "--set", "simulation.transient=1"]
REFERENCE = ["--set", "simulation.engine=reference"]

HOOKED = [
    ("start", REFERENCE), ("prepared", REFERENCE), ("chunk:1", REFERENCE), ("chunk:2", REFERENCE),
    ("chunk:3", REFERENCE), ("sink:1", REFERENCE), ("sink:2", REFERENCE), ("sink:4", REFERENCE),
    ("close", REFERENCE), ("simulated", REFERENCE), ("writing:1", REFERENCE), ("writing:2", REFERENCE),
    ("writing:3", REFERENCE), ("writing:4", REFERENCE),
    ("chunk:1", []), ("sink:2", []), ("writing:2", []),  # the Exudyn engine (ref.yaml's own)
]
TIMED = [0.3, 0.8, 1.6]  # s after the run folder appears, into a long reference run


def _check_folder(out: Path, proc: subprocess.CompletedProcess | subprocess.Popen, err: str) -> None:
    from mbsrail.recording.mcap_log import read_log

    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted", summary["status"]
    t, ch = read_timeseries(out / "timeseries.parquet")
    assert np.all(np.isfinite(ch["carbody/y"]))
    assert (out / "run.mcap").read_bytes()[-8:] == b"\x89MCAP0\r\n"  # the log was finished properly
    log = read_log(out / "run.mcap")
    every = int(round(200.0 / 100.0))  # output_rate / log_rate of ref.yaml
    k = np.rint(t * 200.0).astype(int)
    thinned = t[k % every == 0]
    assert log.t.size == thinned.size, (log.t.size, thinned.size)
    if thinned.size:
        assert log.t[0] == 0.0 and np.all(np.diff(log.t) > 0)  # none twice, in order
        np.testing.assert_allclose(log.t, thinned, atol=1e-9)  # none missing
        np.testing.assert_allclose(log.channels["carbody/y"], ch["carbody/y"][k % every == 0], rtol=0, atol=0)


@pytest.mark.parametrize("phase,engine", HOOKED, ids=[f"{p}-{'ref' if e else 'exudyn'}" for p, e in HOOKED])
def test_signal_at_a_phase(tmp_path, phase, engine):
    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    p = subprocess.run([sys.executable, str(ROOT / "tests" / "_signal_at.py"), phase, REF, *engine, *SHORT,
                        "--quiet", "--out", str(out)], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    _check_folder(out, p, p.stderr)


@pytest.mark.parametrize("delay", TIMED)
def test_signal_from_outside_mid_run(tmp_path, delay):
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "mbsrail.run", REF, *REFERENCE, "--quiet", "--out", str(out),
                             "--set", "simulation.duration=600", "--set", "track.irregularity.spectrum=none",
                             "--set", "simulation.initial={wheelset1/y: 0.002}"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not out.exists() and time.time() < deadline:  # the handlers are installed by then
        time.sleep(0.05)
    time.sleep(delay)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    _check_folder(out, proc, err)
