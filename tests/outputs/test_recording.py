"""Run logs, replay and live view (issue 4).

- every channel of a run read back from its MCAP (by the ``mcap`` package's indexed reader and
  mcap-protobuf-support's decoder, not by our writer's code) equals the run's own arrays;
- rerun's MCAP import of that file, converted to .rrd by ``mbsrail replay --rrd`` and read back,
  gives the same scalar values;
- a writer killed with SIGKILL mid-run leaves a file that ``replay`` salvages, with the samples
  before the lost chunk identical to an uninterrupted run; SIGTERM finishes the file;
- the live sink's viewer listens on 127.0.0.1 only and is gone after the run.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import mbsrail
from mbsrail.outputs.run_folder import read_timeseries
from mbsrail.outputs.sinks import MCAP_NAME, PARTIAL_SUFFIX, logged_channels
from mbsrail.recording.mcap_log import read_log
from mbsrail.recording.shapes import poses
from mbsrail.run import main as run_main
from mbsrail.scene.schema import load_scene

MCAP_PARTIAL = MCAP_NAME + PARTIAL_SUFFIX  # the log while it is written (renamed at close)

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
SHORT = ["--set", "simulation.duration=2", "--set", "simulation.transient=0.5", "--set", "output.figure=false"]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run") / "ref"
    assert run_main([REF, *SHORT, "--out", str(run_dir), "--quiet"]) == 0
    t, ch = read_timeseries(run_dir / "timeseries.parquet")
    return run_dir, t, ch


def _logged_rows(t_run: np.ndarray, t_log: np.ndarray) -> np.ndarray:
    """Indices of the run's samples that the log holds (100 Hz of the 200 Hz output)."""
    idx = np.searchsorted(t_run, t_log)
    assert np.allclose(t_run[idx], t_log, atol=1e-12)
    return idx


def test_mcap_channels_equal_run_arrays(short_run):
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    run_dir, t_run, ch = short_run
    path = run_dir / MCAP_NAME
    decoded: dict[str, list] = {}
    times: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.chunk_count >= 2
        for chunk_index in summary.chunk_indexes:
            assert chunk_index.compression == "zstd"
            assert chunk_index.uncompressed_size <= 256 * 1024
        for _schema, channel, message, proto in reader.iter_decoded_messages(log_time_order=True):
            decoded.setdefault(channel.topic, []).append(proto)
            times.setdefault(channel.topic, []).append(message.log_time)
        attachments = {a.name: a for a in reader.iter_attachments()}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
    assert {"scene.yaml", "summary.json"} <= set(attachments)
    assert metadata["run"]["log_rate_hz"] == "100.0" and "scene_hash" in metadata["run"]
    assert metadata["result"]["status"] == "ok"

    t_log = np.array(times["/floor"]) / 1e9
    np.testing.assert_allclose(np.diff(t_log), 0.01, atol=1e-12)  # decimated to output.log_rate
    assert t_log[0] == 0.0 and abs(t_log[-1] - 2.0) < 1e-12
    rows = _logged_rows(t_run, t_log)
    for topic, ts in times.items():
        assert ts == times["/floor"], topic
    assert len(logged_channels()) == 64
    for channel in logged_channels():
        group, _, rest = channel.partition("/")
        field = rest.replace("/", "_")
        got = np.array([getattr(m, field) for m in decoded[f"/{group}"]])
        np.testing.assert_array_equal(got, ch[channel][rows], err_msg=channel)

    # the 7 body poses in foxglove.FrameTransforms, relative to the travelling frame
    scene = load_scene(run_dir / "scene.yaml")
    expect = poses(scene, {k: v[rows] for k, v in ch.items()})
    frames = decoded["/tf"]
    assert [tr.child_frame_id for tr in frames[0].transforms] == [
        "carbody", "bogie1", "bogie2", "wheelset1", "wheelset2", "wheelset3", "wheelset4"]
    for i, msg in enumerate(frames[:: max(1, len(frames) // 17)]):
        k = i * max(1, len(frames) // 17)
        for tr in msg.transforms:
            assert tr.parent_frame_id == "vehicle"
            assert tr.timestamp.seconds * 10**9 + tr.timestamp.nanos == times["/tf"][k]
            got = [tr.translation.x, tr.translation.y, tr.translation.z,
                   tr.rotation.x, tr.rotation.y, tr.rotation.z, tr.rotation.w]
            want = [expect[(tr.child_frame_id, q)][k] for q in ("tx", "ty", "tz", "qx", "qy", "qz", "qw")]
            assert got == want
    # wheelset roll follows the seed's kinematics: phi_w = gamma_0/(e_0 - r_0 gamma_0) (y - zeta)
    c = scene.contact
    phi = c.gamma_0 / (c.e_0 - c.r_0 * c.gamma_0) * ch["wheelset1/y_rel"][rows]
    roll = 2 * np.arctan2(expect[("wheelset1", "qx")], expect[("wheelset1", "qw")])
    np.testing.assert_allclose(roll, phi, rtol=1e-9, atol=1e-15)


def test_rerun_import_converted_to_rrd_gives_the_same_scalars(short_run, tmp_path):
    from rerun.chunk import RrdReader

    from mbsrail.commands.replay import main as replay_main
    from mbsrail.recording.blueprint import TIMELINE, plot_entities

    run_dir, t_run, ch = short_run
    rrd = tmp_path / "run.rrd"
    assert replay_main([str(run_dir / MCAP_NAME), "--rrd", str(rrd)]) == 0
    reader = RrdReader(rrd)
    assert reader.blueprints(), "the .rrd carries the layout"
    series: dict[str, list] = {}
    for chunk in reader.stream():
        rb = chunk.to_record_batch()
        if chunk.entity_path.startswith("/plots/") and "Scalars:scalars" in rb.schema.names and TIMELINE in rb.schema.names:
            t = rb.column(TIMELINE).cast("int64").to_numpy()
            vals = rb.column("Scalars:scalars").to_pylist()
            series.setdefault(chunk.entity_path, []).extend(zip(t.tolist(), vals))
    for entity, chans, _names, _colors in plot_entities():
        got = sorted(series[entity])
        t_ns = np.array([g[0] for g in got])
        rows = _logged_rows(t_run, t_ns / 1e9)
        vals = np.array([g[1] for g in got], dtype=np.float64)
        want = np.stack([ch[c][rows] for c in chans], axis=1)
        np.testing.assert_array_equal(vals, want, err_msg=entity)
    assert "/plots/y_rel/flange_clearance" in series


def _wait_for_size(path: Path, size: int, proc: subprocess.Popen, timeout: float = 90) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and path.stat().st_size >= size:
            return
        assert proc.poll() is None, "the run ended before the test could interrupt it"
        time.sleep(0.05)
    raise AssertionError(f"{path} did not reach {size} bytes")


def _start_long_run(run_dir: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "mbsrail.run", REF, "--set", "simulation.duration=50", "--set",
         "track.irregularity.harmonics=1500", "--set", "output.figure=false", "--out", str(run_dir), "--quiet"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)


def test_killed_writer_is_salvaged(tmp_path):
    from mbsrail.commands.replay import main as replay_main

    run_dir = tmp_path / "killed"
    proc = _start_long_run(run_dir)
    try:
        _wait_for_size(run_dir / MCAP_PARTIAL, 300_000, proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert not (run_dir / MCAP_NAME).exists()  # a killed run never leaves a run.mcap that looks finished
    log = read_log(run_dir / MCAP_PARTIAL)
    assert not log.salvage.complete and log.summary is None
    assert log.salvage.chunks >= 3 and log.t.size > 100
    assert log.scene is not None and log.scene["simulation"]["duration"] == 50
    np.testing.assert_allclose(np.diff(log.t), 0.01, atol=1e-12)
    text = log.salvage.describe(log)
    assert "did not finish" in text and f"{log.t.size} samples" in text and "lost" in text
    # what was recovered is what an uninterrupted run computes
    scene = load_scene(REF, ["simulation.duration=50", "track.irregularity.harmonics=1500"])
    scene = scene.model_copy(update={"simulation": scene.simulation.model_copy(
        update={"duration": float(np.ceil(log.t[-1])) + 0.5, "transient": 0.0})})
    result = mbsrail.simulate(scene).result
    rows = _logged_rows(result.t, log.t)
    for c in ("carbody/y", "wheelset1/y_rel", "floor/front/a_y", "wheelset4/wheel2/Q"):
        np.testing.assert_array_equal(log.channels[c], result.channels[c][rows], err_msg=c)
    # replay salvages it, says so, and writes the plots
    rrd = tmp_path / "killed.rrd"
    assert replay_main([str(run_dir), "--rrd", str(rrd)]) == 0  # the run folder: its .partial is used
    assert rrd.stat().st_size > 100_000


def test_sigterm_finishes_the_log(tmp_path):
    run_dir = tmp_path / "terminated"
    proc = _start_long_run(run_dir)
    try:
        _wait_for_size(run_dir / MCAP_PARTIAL, 300_000, proc)
        os.killpg(proc.pid, signal.SIGTERM)
        assert proc.wait(timeout=60) == 130
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert not (run_dir / MCAP_PARTIAL).exists()
    log = read_log(run_dir / MCAP_NAME)
    assert log.salvage.complete
    assert log.summary is not None and log.summary["status"] == "interrupted"
    assert log.metadata["result"]["status"] == "interrupted"
    t, ch = read_timeseries(run_dir / "timeseries.parquet")
    rows = _logged_rows(t, log.t)
    # everything the sinks were given is in the log: at most the engine's last chunk (1 s of
    # output) can be missing, when the signal lands between computing it and passing it on
    assert rows[-1] >= t.size - 1 - 200 - 1
    np.testing.assert_array_equal(log.channels["bogie2/alpha"], ch["bogie2/alpha"][rows])


def _listening(port: int) -> list[str]:
    """Local addresses (hex, as in /proc/net/tcp*) listening on ``port``."""
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            parts = line.split()
            addr, p = parts[1].split(":")
            if int(p, 16) == port and parts[3] == "0A":
                out.append(addr)
    return out


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")
def test_live_sink_serves_on_localhost_only_and_stops(tmp_path, capsys, compiled_reference):  # the run is timed
    import mbsrail
    from mbsrail.recording.live import LiveSink

    scene = load_scene(REF, ["simulation.duration=1", "simulation.transient=0.2"])
    sink = LiveSink(scene, web=True)
    server = sink.server
    try:
        for port in (server.grpc_port, server.web_port):
            addrs = _listening(port)
            assert addrs and all(a == "0100007F" for a in addrs), (port, addrs)  # 127.0.0.1
        url = capsys.readouterr().err
        assert f"http://127.0.0.1:{server.web_port}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{server.grpc_port}%2Fproxy" in url
        t0 = time.perf_counter()
        run = mbsrail.simulate(scene, sinks=[sink])  # closes the sink with the summary
        assert run.ok and time.perf_counter() - t0 < 30
    finally:
        if sink.proc.is_alive():
            sink.close({"status": "ok"})
    assert sink.proc.exitcode == 0 and sink.dropped == 0  # the logger process sent everything
    assert server.proc.poll() is not None
    assert not _listening(server.grpc_port) and not _listening(server.web_port)
