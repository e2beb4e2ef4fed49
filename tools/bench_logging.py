"""Cost of the run log (issue 4): time to write the MCAP log per logged sample of the full state.

``bench_logging()`` feeds a run's worth of output samples (the engine's 200 Hz, in the 1 s
chunks the run command passes) to the MCAP sink and reports microseconds per *logged* sample
(decimated to ``output.log_rate``), with every channel and the 7 body poses, plus the file size.
It also times the live sink's rerun logging into an in-memory recording (no viewer).

    .venv/bin/python tools/bench_logging.py [--seconds 20]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import mbsrail  # noqa: E402 (after the path: the tool runs from a checkout)


def _real_run(scene) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """A real run of the reference engine (what the log compresses matters for its cost)."""
    result = mbsrail.simulate(scene).result
    return result.t, result.channels


def bench_logging(seconds: float = 20.0, repeats: int = 3) -> dict:
    """Microseconds per logged sample for the MCAP log (and the live sink), on a real run of the
    reference scene at 200 km/h (``seconds`` simulated, 200 Hz output, 100 Hz log)."""
    from mbsrail.outputs.sinks import McapSink
    from mbsrail.recording.decimate import keep_mask
    from mbsrail.scene.schema import load_scene

    root = Path(__file__).resolve().parent.parent
    scene = load_scene(root / "scenes" / "ref.yaml", [f"simulation.duration={seconds}", "simulation.transient=0"])
    t, ch = _real_run(scene)
    fs = scene.simulation.output_rate
    step = int(round(fs))  # the run command's chunks: about 1 s of output samples
    logged = int(keep_mask(scene, t).sum())
    best, size = float("inf"), 0
    with tempfile.TemporaryDirectory() as d:
        for r in range(repeats):
            path = Path(d) / f"run{r}.mcap"
            t0 = time.perf_counter()
            sink = McapSink(scene, path)
            for a in range(0, t.size, step):
                sink.write(t[a:a + step], {k: v[a:a + step] for k, v in ch.items()})
            sink.close({"status": "ok", "message": ""})
            best = min(best, time.perf_counter() - t0)
            size = path.stat().st_size
    out = {
        "mcap_us_per_logged_sample": best / logged * 1e6,
        "mcap_us_per_output_sample": best / t.size * 1e6,
        "logged_samples": logged,
        "log_rate_hz": scene.output.log_rate,
        "channels": len(ch),
        "mcap_bytes": size,
        "mcap_bytes_per_logged_sample": size / logged,
    }
    out["live_us_per_logged_sample"] = _bench_live(scene, t, ch, step, logged)
    return out


def _bench_live(scene, t, ch, step, logged) -> float:
    """The live sink's rerun logging into a memory recording (viewer and network excluded)."""
    import rerun as rr

    from mbsrail.model import build_model
    from mbsrail.recording.blueprint import DEFAULT_MAGNIFY, log_motion, log_plots
    from mbsrail.recording.decimate import keep_mask

    model = build_model(scene)
    rec = rr.RecordingStream("mbsrail-bench")
    rec.memory_recording()
    t0 = time.perf_counter()
    for a in range(0, t.size, step):
        m = keep_mask(scene, t[a:a + step])
        part = {k: v[a:a + step][m] for k, v in ch.items()}
        log_plots(rec, t[a:a + step][m], part)
        log_motion(rec, scene, t[a:a + step][m], part, DEFAULT_MAGNIFY, track=model.track)
    rec.flush()
    return (time.perf_counter() - t0) / logged * 1e6


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="simulated seconds of the reference run")
    args = p.parse_args(argv)
    print(json.dumps(bench_logging(args.seconds), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
