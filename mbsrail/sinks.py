"""Where a run's samples go while it runs (MCAP log, live rerun view): issue 4 fills this in.

A sink has ``write(t, channels)`` (called once per chunk of new output samples) and
``close(summary)`` (called once, also after a failure or an interruption).
"""
from __future__ import annotations

from pathlib import Path


def make_sinks(scene, model, run_dir: Path, live: bool = False) -> list:
    return []
