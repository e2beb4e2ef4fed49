"""Hostile use of the frequency engine from the command line (issue 18): options it cannot honour
(exit 2 naming the flag or key and what to use, no folder), a resource estimate that counts only
what it builds, and a full disk (exit 3, no summary.json saying "ok"). Each case asserts the exit
code, a phrase of the message, no traceback, and the output folder complete or absent."""
from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from _cli import invoke_module

import mbsrail.runs.frequency_run as frun

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
FREQ = ["--set", "simulation.engine=frequency", "--quiet"]
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run(args: list[str]) -> tuple[int | str, str, str]:
    return invoke_module("mbsrail.run", [REF, *FREQ, *args])


def assert_complete(d: Path) -> dict:
    """summary.json lists exactly the files present, each reads back; no temporary file."""
    summary = json.loads((d / "summary.json").read_text())
    present = {p.name for p in d.iterdir() if not p.name.startswith(".mbsrail")}
    assert present == set(summary["files"].values()), (present, summary["files"])
    assert pq.read_table(d / "spectra.parquet").num_rows > 0
    assert (d / "psd.png").read_bytes()[:8] == PNG_MAGIC
    return summary


REFUSED = [  # (arguments, phrases of the message)
    (["--live"], ["--live", "no time history", "simulation.engine=reference"]),
    (["--set", "simulation.integrator=LSODA"], ["simulation.integrator 'LSODA'", "simulation.engine: reference"]),
    (["--set", "simulation.integrator=Radau"], ["simulation.integrator 'Radau'"]),
    (["--set", "output.mcap=true"], ["output.mcap=true", "no MCAP", "simulation.engine=reference"]),
]


@pytest.mark.parametrize("args, phrases", REFUSED, ids=[" ".join(a) for a, _ in REFUSED])
def test_options_the_frequency_engine_cannot_honour_are_refused(args, phrases, tmp_path):
    d = tmp_path / "out"
    code, _, err = run([*args, "--out", str(d)])
    assert code == 2 and "Traceback" not in err, err
    for phrase in phrases:
        assert phrase in err, (phrase, err)
    assert not d.exists()


def test_output_mcap_false_and_the_scene_default_are_accepted(tmp_path):
    """The default (on, for the time-domain engines) and an explicit false are not refused."""
    for i, extra in enumerate(([], ["--set", "output.mcap=false"])):
        d = tmp_path / f"out{i}"
        code, _, err = run([*extra, "--out", str(d)])
        assert code == 0, err
        assert "run.mcap" not in assert_complete(d)["files"].values()


def test_the_memory_estimate_counts_only_what_the_frequency_engine_builds(tmp_path):
    """wavelength_min = 149 m: the time-domain alignment's inverse FFT would need ~10 GB and stays
    refused there; the frequency engine synthesises no alignment and runs."""
    band = ["--set", "track.irregularity.wavelength_min=149"]
    code, _, err = invoke_module("mbsrail.run", [REF, *band, "--set", "simulation.engine=reference", "--quiet",
                                                 "--out", str(tmp_path / "td")])
    assert code == 2 and "GB" in err and "track alignment" in err and "Traceback" not in err, err
    d = tmp_path / "fq"
    code, _, err = run([*band, "--out", str(d)])
    assert code == 0 and "Traceback" not in err, err
    summary = assert_complete(d)
    assert summary["status"] == "ok" and summary["rms_lateral_acceleration"]["front"] > 0


def _full_disk_at(monkeypatch, name: str) -> None:
    """The writer of ``name`` fails as a full disk does once its data is written (atomic_write
    then removes the temporary file); summary.json is written by write_summary."""
    real_atomic, real_summary = frun.atomic_write, frun.write_summary

    def enospc():
        return OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def atomic_write(path, write):
        if Path(path).name != name:
            return real_atomic(path, write)

        def failing(tmp):
            write(tmp)
            raise enospc()

        return real_atomic(path, failing)

    def write_summary(run_dir, summary, files=None):
        if name == "summary.json":
            raise enospc()
        return real_summary(run_dir, summary, files)

    monkeypatch.setattr(frun, "atomic_write", atomic_write)
    monkeypatch.setattr(frun, "write_summary", write_summary)


@pytest.mark.parametrize("name", ["spectra.parquet", "psd.png", "summary.json"])
def test_a_full_disk_exits_3_and_leaves_no_summary(monkeypatch, tmp_path, name):
    _full_disk_at(monkeypatch, name)
    d = tmp_path / "out"
    code, _, err = run(["--out", str(d)])
    assert code == 3 and "Traceback" not in err, err
    assert "could not write the run folder" in err and "No space left on device" in err
    assert not (d / "summary.json").exists()
    assert not [p for p in d.iterdir() if p.name.startswith(".tmp-")]
    monkeypatch.undo()  # the folder is still usable: --overwrite replaces the debris
    code, _, err = run(["--out", str(d), "--overwrite"])
    assert code == 0, err
    assert assert_complete(d)["status"] == "ok"
