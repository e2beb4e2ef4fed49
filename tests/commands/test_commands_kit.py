"""The command kit (issue 18 item 3): one parser (defaults and an example in every ``--help``),
one map from the error hierarchy to the exit codes, the signal flag, ``mbsrail --version``, and
one definition of a mode's frequency (Im(lambda)/2pi) in ``stability`` and ``crosscheck``."""
from __future__ import annotations

import contextlib
import io
import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from mbsrail import __version__
from mbsrail.commands import kit
from mbsrail.commands.cli import COMMANDS
from mbsrail.commands.cli import main as cli_main
from mbsrail.errors import InputError, Interrupted, RunFailed

ROOT = Path(__file__).resolve().parents[2]


def _cli(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        try:
            code = cli_main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue()


KIT_COMMANDS = [name for name, (module, _) in COMMANDS.items() if module.startswith("mbsrail.commands.")]


def test_the_commands_are_in_the_commands_package():
    # every command but 'explore' (a browser app of its own, added after the kit) is built from it
    assert set(COMMANDS) - set(KIT_COMMANDS) <= {"explore"}
    assert {"run", "study", "design", "stability", "geometry", "compare", "crosscheck", "replay"} <= set(KIT_COMMANDS)


@pytest.mark.parametrize("command", KIT_COMMANDS)
def test_every_help_shows_defaults_an_example_and_the_exit_codes(command):
    import argparse
    import importlib

    code, text = _cli([command, "--help"])
    assert code == 0
    assert f"example:\n  mbsrail {command} " in text, text
    assert "exit codes: 0 done, 2 invalid input, 3 failed, 130 interrupted" in text
    parser = importlib.import_module(COMMANDS[command][0]).build_parser(f"mbsrail {command}")
    formatter = parser.formatter_class(prog=parser.prog)
    for action in parser._actions:  # every option with a default says it
        if action.default not in (None, False, [], argparse.SUPPRESS) and action.help != argparse.SUPPRESS:
            assert "default" in formatter._get_help_string(action), (command, action.dest)


@pytest.mark.parametrize("command", ["run", "stability", "geometry", "design", "compare", "crosscheck", "study"])
def test_common_options_come_from_the_kit(command):
    _, text = _cli([command, "--help"])
    for option in ("--set", "--quiet"):
        assert option in text, (command, option)


def test_version():
    assert _cli(["--version"]) == (0, f"mbsrail {__version__}\n")
    code, text = _cli(["stability", "--version"])
    assert code == 0 and text.strip() == f"mbsrail stability {__version__}"


def test_exit_codes_from_the_hierarchy():
    from mbsrail.outputs.run_folder import RunFolderError
    from mbsrail.profiles import ProfileError
    from mbsrail.scene.schema import SceneError

    assert [kit.exit_code(e) for e in (InputError("x"), RunFailed("x"), Interrupted("x"), KeyboardInterrupt(),
                                       ValueError("x"), OSError("x"))] == [2, 3, 130, 130, 3, 3]
    # an error is an input error because it says so, not through the scene's error
    assert issubclass(SceneError, InputError)
    from mbsrail.design.schema import DesignError
    from mbsrail.studies.schema import StudyError

    for cls in (RunFolderError, ProfileError, DesignError, StudyError):
        assert issubclass(cls, InputError) and not issubclass(cls, SceneError), cls


def test_execute_maps_and_says_one_line():
    def failing(work):
        raise RunFailed("the engine diverged")

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert kit.execute("x", failing) == 3
    assert err.getvalue() == "error: the engine diverged\n"


def test_stop_flag_polls_outside_and_raises_inside_interruptible():
    before = signal.getsignal(signal.SIGTERM)
    stop = kit.StopFlag()
    try:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
        assert stop() and stop.name == "SIGTERM"
        with pytest.raises(Interrupted, match="SIGTERM"):
            stop.check()
        stop.caught = 0
        with pytest.raises(KeyboardInterrupt):
            with stop.interruptible():
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(1.0)  # a blocking call: the signal ends it at once
    finally:
        stop.restore()
    assert signal.getsignal(signal.SIGTERM) == before


def test_refuse_work_names_the_option():
    kit.refuse_work("--speeds", 10, 400, "speeds", "hint")
    with pytest.raises(InputError, match=r"--speeds: this asks for 1e\+05 speeds; at most 400"):
        kit.refuse_work("--speeds", 1e5, 400, "speeds", "hint")
    with pytest.raises(InputError):
        kit.refuse_work("--step", float("nan"), 400, "speeds", "hint")


def test_one_definition_of_a_mode_frequency():
    """crosscheck's frequency of an eigenvalue is the one stability reports: Im(lambda)/2pi."""
    import mbsrail
    from mbsrail.analyses.modes import mode_table
    from mbsrail.commands.crosscheck import modal

    lin = mbsrail.linearize(str(ROOT / "scenes" / "ref.yaml"), engine="reference", speed_kmh=200.0)
    table = mode_table(lin)
    lam = np.array([m.eigenvalue for m in table])
    f, zeta = modal(lam)
    np.testing.assert_allclose(f, [m.frequency_hz for m in table], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f, np.abs(lam.imag) / (2 * np.pi), rtol=0, atol=0)
    np.testing.assert_allclose(zeta, [m.damping_ratio for m in table], rtol=1e-9, atol=1e-12)
    damped = np.abs(lam.imag) > 0
    assert np.all(f[damped] < np.abs(lam[damped]) / (2 * np.pi))  # not the undamped |lambda|/2pi


# --------------------------------------------------------------------------------------------
# a reader that closes the output early (`mbsrail examples | head -1`)


def _with_widowed_stdout(argv: list[str], tmp_path: Path):
    """Run ``python -m argv...`` with stdout a pipe whose reader has already closed it (every write
    fails, as after `| head -1` took its line): (exit code, stderr)."""
    import subprocess
    import sys

    r, w = os.pipe()
    os.close(r)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    try:
        p = subprocess.run([sys.executable, "-m", *argv], stdout=w, stderr=subprocess.PIPE, cwd=tmp_path, env=env,
                           timeout=600)
    finally:
        os.close(w)
    return p.returncode, p.stderr.decode()


def test_a_closed_output_pipe_ends_a_command_quietly_with_141(tmp_path):
    code, err = _with_widowed_stdout(["mbsrail.commands.cli", "examples"], tmp_path)
    assert (code, err) == (kit.EXIT_BROKEN_PIPE, "") == (141, "")  # no message, no "Exception ignored"


def test_a_run_whose_table_cannot_be_shown_still_finishes_its_folder(tmp_path):
    """The run command prints its table before the figure and summary.json are in place: a closed
    pipe there still leaves a complete folder (summary.json), then ends with 141."""
    import json

    out = tmp_path / "run"
    code, err = _with_widowed_stdout(["mbsrail.run", str(ROOT / "scenes" / "ref.yaml"), "--out", str(out),
                                      "--set", "simulation.engine=reference", "--set", "simulation.duration=0.6",
                                      "--set", "simulation.transient=0.1"], tmp_path)
    assert code == 141, err
    assert "Traceback" not in err and "error" not in err
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"
    assert (out / "floor_acceleration.png").is_file() and not list(out.glob(".tmp-*"))


def test_a_broken_pipe_that_is_not_a_std_stream_is_the_commands_failure():
    """A BrokenPipeError of the command's own (a socket), with stdout and stderr open: exit 3, said."""
    def body(work):
        raise BrokenPipeError(32, "Broken pipe")

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        assert kit.execute("x", body) == 3
    assert "Broken pipe" in err.getvalue()
