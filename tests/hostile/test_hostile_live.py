"""Hostile values of ``--pace`` (issue 20 item 5) for ``mbsrail run`` and ``mbsrail replay``:
exit 2, a message naming ``--pace`` and what is accepted, no traceback, and no run folder (the
value is refused before a scene is read or a viewer started)."""
from __future__ import annotations

from pathlib import Path

import pytest
from _cli import invoke_module

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")

BAD_PACE = ["nan", "inf", "-inf", "-1", "0", "-0", "abc", "", "1e-9", "1e9", "1,5", "0x10", "1e400"]


@pytest.mark.parametrize("value", BAD_PACE)
def test_run_refuses_a_bad_pace(value, tmp_path):
    d = tmp_path / "out"
    code, _, err = invoke_module("mbsrail.run", [REF, "--live", f"--pace={value}", "--out", str(d), "--quiet"])
    assert code == 2 and "Traceback" not in err, err
    assert "argument --pace" in err and "positive finite number from 0.001 to 1000" in err, err
    assert not d.exists()


@pytest.mark.parametrize("value", ["nan", "0", "-2", "1e9"])
def test_pace_without_live_is_checked_the_same(value, tmp_path):
    """--pace implies --live: the same refusal without --live."""
    d = tmp_path / "out"
    code, _, err = invoke_module("mbsrail.run", [REF, f"--pace={value}", "--out", str(d), "--quiet"])
    assert code == 2 and "Traceback" not in err and "argument --pace" in err, err
    assert not d.exists()


def test_pace_with_the_frequency_engine_is_refused_as_live(tmp_path):
    """--pace implies --live, which the frequency engine (no time history) refuses."""
    d = tmp_path / "out"
    code, _, err = invoke_module("mbsrail.run", [REF, "--pace", "0.5", "--set", "simulation.engine=frequency",
                                                 "--out", str(d), "--quiet"])
    assert code == 2 and "Traceback" not in err, err
    assert "--live" in err and "no time history" in err, err
    assert not d.exists()


@pytest.mark.parametrize("value", ["nan", "0", "-1", "abc", "1e9"])
def test_replay_refuses_a_bad_pace(value, tmp_path):
    code, _, err = invoke_module("mbsrail.commands.replay", [str(tmp_path / "no.mcap"), "--web", f"--pace={value}"])
    assert code == 2 and "Traceback" not in err, err
    assert "argument --pace" in err and "positive finite number" in err, err


def test_replay_pace_with_rrd_is_refused(tmp_path):
    code, _, err = invoke_module("mbsrail.commands.replay", [str(tmp_path / "no.mcap"), "--pace", "1",
                                                    "--rrd", str(tmp_path / "x.rrd")])
    assert code == 2 and "Traceback" not in err, err
    assert "--pace" in err and "--rrd" in err and "give one of them" in err, err
    assert not (tmp_path / "x.rrd").exists()


def test_replay_pace_of_a_log_without_scene_is_refused(tmp_path):
    """A log with samples but no scene attachment cannot be played back paced (no 3D model)."""
    import numpy as np

    from mbsrail.recording.mcap_log import McapLogWriter

    path = tmp_path / "bare.mcap"
    w = McapLogWriter(path, ["carbody/y"])
    w.write(np.array([0, 10_000_000], dtype=np.int64), np.zeros((2, len(w.double_keys))))
    w.finish()
    code, _, err = invoke_module("mbsrail.commands.replay", [str(path), "--web", "--pace", "1"])
    assert code == 2 and "Traceback" not in err, err
    assert "--pace" in err and "holds no scene" in err, err
