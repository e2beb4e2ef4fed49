"""The paced live view (issue 20 item 5): ``--live`` holds each chunk back until wall time
catches up with simulated time / pace, keeps serving after the run until Ctrl-C (exit 0, the run
folder complete), and a Ctrl-C during the paced run still stops it at once (exit 130).

The pacing is in the live sink only, so the results are bit-identical with and without it: the
paced run's timeseries.parquet is compared with an unpaced run's of the same scene."""
from __future__ import annotations

import json
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from _cli import invoke_module

from mbsrail.recording.pace import POLL_S, SLICE_WALL_S, Pacer

ROOT = Path(__file__).resolve().parents[2]
SHORT = ["--set", "simulation.duration=2", "--set", "simulation.transient=0.5", "--set", "output.figure=false",
         "--quiet"]


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, s: float) -> None:
        self.slept.append(s)
        self.now += s


def test_pacer_hands_each_piece_over_when_its_last_sample_is_due():
    clock = FakeClock()
    pace = 0.25
    pacer = Pacer(pace, clock=clock, sleep=clock.sleep)
    t = [i / 100 for i in range(300)]  # 3 s at 100 Hz, handed over in three chunks
    seen: list[int] = []
    for lo in (0, 100, 200):
        chunk = t[lo:lo + 100]
        for piece in pacer.pieces(chunk):
            idx = list(range(lo, lo + 100))[piece]
            assert idx, "empty piece"
            due = 100.0 + (t[idx[-1]] - t[0]) / pace
            assert clock.now == pytest.approx(due, abs=1e-9)  # not before, and not later than due
            assert t[idx[-1]] - t[idx[0]] < SLICE_WALL_S * pace  # small pieces: the view moves smoothly
            seen += idx
    assert seen == list(range(300))  # every sample once, in order
    assert clock.now - 100.0 == pytest.approx(2.99 / pace)
    assert max(clock.slept) <= POLL_S  # short waits, so an interruption is seen at once


def test_pacer_stops_waiting_once_told_to():
    clock = FakeClock()
    calls = {"n": 0}

    def should_stop() -> bool:
        calls["n"] += 1
        return calls["n"] > 3

    pacer = Pacer(0.001, should_stop, clock=clock, sleep=clock.sleep)
    pieces = list(pacer.pieces([i / 100 for i in range(1000)]))
    assert sum(p.stop - p.start for p in pieces) == 1000
    assert clock.now - 100.0 <= 3 * POLL_S  # 10 s at pace 0.001 would be 10 000 s of waiting
    with pytest.raises(ValueError, match="positive finite"):
        Pacer(0.0)


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "mbsrail.run", "scenes/ref.yaml", *args], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, start_new_session=True)


def _wait_line(proc: subprocess.Popen, phrase: str, timeout_s: float) -> tuple[str, list[str]]:
    lines: list[str] = []
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        line = proc.stderr.readline()
        if not line:
            break
        lines.append(line)
        if phrase in line:
            return line, lines
    raise AssertionError(f"no line with {phrase!r}:\n" + "".join(lines))


def _listening(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) == 0


def test_live_run_is_paced_serves_after_the_run_and_ctrl_c_exits_0(tmp_path):
    pace = 2.0
    paced, plain = tmp_path / "paced", tmp_path / "plain"
    proc = _start([*SHORT, "--live", "--pace", str(pace), "--out", str(paced)])
    try:
        line, _ = _wait_line(proc, "still serving", 120)
        url = re.search(r"open (http://127\.0\.0\.1:\d+/\S+)", line).group(1)
        summary = json.loads((paced / "summary.json").read_text())  # the folder is complete while serving
        assert summary["status"] == "ok"
        # paced: 2 s simulated at 2x real time cannot take less than about 1 s of wall time
        assert summary["wall_time_s"] >= 0.95 * summary["simulated_s"] / pace, summary["wall_time_s"]
        with urllib.request.urlopen(url, timeout=10) as r:  # the viewer is still served after the run
            assert r.status == 200
        web_port = int(re.search(r"127\.0\.0\.1:(\d+)/", url).group(1))
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0  # like replay --web: Ctrl-C ends the serving, not the run
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not _listening(web_port)
    assert json.loads((paced / "summary.json").read_text())["status"] == "ok"
    from mbsrail.run import main

    assert main([*SHORT, "scenes/ref.yaml", "--out", str(plain)]) == 0
    a, b = pq.read_table(paced / "timeseries.parquet"), pq.read_table(plain / "timeseries.parquet")
    assert a.num_rows > 100 and a.equals(b)  # bit-identical with and without pacing

    # replay --pace plays the log back the same way: paced, then served (here for 0.5 s)
    t0 = time.monotonic()
    code, out, err = invoke_module("mbsrail.commands.replay", [str(paced), "--web", "--pace", "4",
                                                               "--serve-seconds", "0.5"])
    assert code == 0 and "played to the end; still serving" in err, (code, out, err)
    assert time.monotonic() - t0 >= 0.95 * summary["simulated_s"] / 4 + 0.5


def test_ctrl_c_during_a_paced_run_stops_it_at_once(tmp_path, compiled_reference):  # timed: compiled first
    """At pace 0.01 the run would take 200 s: a Ctrl-C ends the waiting, the run stops at the next
    chunk (exit 130, the folder complete with status 'interrupted') and the viewer goes."""
    d = tmp_path / "slow"
    proc = _start([*SHORT, "--pace", "0.01", "--out", str(d)])
    try:
        line, _ = _wait_line(proc, "live view: open", 120)
        web_port = int(re.search(r"127\.0\.0\.1:(\d+)/", line).group(1))
        time.sleep(1.0)  # into the paced run (nothing to poll for: it only waits)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
        assert time.monotonic() - t0 < 30
    finally:
        if proc.poll() is None:
            proc.kill()
    summary = json.loads((d / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["simulated_s"] < 2
    assert (d / "run.mcap").is_file() and not _listening(web_port)
