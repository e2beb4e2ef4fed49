"""Hostile input for ``mbsrail curving`` and ``mbsrail.steady_curving`` (issue 19 item 5): every
option out of range, of the wrong kind or asking for too much exits 2 naming it, before anything
is computed (the output folder not created); a folder holding other output is refused byte for
byte; Ctrl-C and SIGTERM keep the cases computed (the signal is sent from a function the command
calls, on a given call: no timing)."""
from __future__ import annotations

import csv
import json
import signal
from pathlib import Path

import pytest
from _cli import invoke_module, signal_on

import mbsrail

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")


def curving(args: list) -> tuple[int | str, str, str]:
    return invoke_module("mbsrail.commands.curving", [str(a) for a in args])


def assert_clean(code, err: str, want: int, *phrases: str) -> None:
    assert "Traceback" not in err, err
    assert code == want, (code, err[-2000:])
    for phrase in phrases:
        assert phrase.lower() in err.lower(), (phrase, err[-2000:])
    assert len(err) < 10_000


def snapshot(d: Path) -> dict[str, bytes] | None:
    if not d.exists():
        return None
    return {str(p.relative_to(d)): (p.read_bytes() if p.is_file() else b"<dir>") for p in sorted(d.rglob("*"))
            if p.name != ".mbsrail.lock"}


BAD = {
    "radius-below-150": (["--radius", "149.9"], ["--radius", "150"]),
    "radius-zero": (["--radius", "0"], ["--radius"]),
    "radius-negative": (["--radius", "-600"], ["--radius"]),
    "radius-nan": (["--radius", "nan"], ["--radius"]),
    "radius-inf": (["--radius", "inf"], ["--radius"]),
    "radius-one-bad-of-many": (["--radius", "3000", "1200", "100"], ["--radius", "got 100"]),
    "radius-text": (["--radius", "wide"], ["--radius", "'wide' is not a number"]),
    "radius-missing": ([], ["--radius"]),
    "radius-no-value": (["--radius"], ["--radius"]),
    "cant-above-200mm": (["--radius", "1200", "--cant", "201"], ["--cant", "200 mm"]),
    "cant-in-metres-by-mistake": (["--radius", "1200", "--cant", "0.12", "--cant", "1e6"], ["--cant"]),
    "cant-negative": (["--radius", "1200", "--cant", "-10"], ["--cant"]),
    "cant-nan": (["--radius", "1200", "--cant", "nan"], ["--cant"]),
    "cant-text": (["--radius", "1200", "--cant", "150mm"], ["--cant", "not a number"]),
    "speed-zero": (["--radius", "1200", "--speed", "0"], ["--speed"]),
    "speed-negative": (["--radius", "1200", "--speed", "-160"], ["--speed"]),
    "speed-absurd": (["--radius", "1200", "--speed", "5000"], ["--speed", "600 km/h"]),
    "speed-inf": (["--radius", "1200", "--speed", "inf"], ["--speed"]),
    "speed-text": (["--radius", "1200", "--speed", "fast"], ["--speed", "not a number"]),
    "direction-unknown": (["--radius", "1200", "--direction", "up"], ["--direction"]),
    "flange-angle-90": (["--radius", "1200", "--flange-angle", "90"], ["--flange-angle"]),
    "flange-angle-text": (["--radius", "1200", "--flange-angle", "steep"], ["--flange-angle"]),
    "too-many-cases": (["--radius", *[str(150 + k) for k in range(201)], "--speed", *[str(1 + k) for k in range(100)]],
                       ["--radius", "201 radii x 100 speeds", "at most 2e+04 are accepted"]),
    "scene-key": (["--radius", "1200", "--set", "contact.mu=-1"], ["contact.mu"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_bad_option_exits_2_naming_it_before_any_work(tmp_path, case):
    args, phrases = BAD[case]
    out = tmp_path / "out"
    code, _, err = curving([REF, *args, "--out", out, "--quiet"])
    assert_clean(code, err, 2, *phrases)
    assert not out.exists()  # refused before the folder was made


FOREIGN = {
    "run-folder": {"summary.json": '{"status": "ok", "files": {"timeseries": "timeseries.parquet"}}',
                   "timeseries.parquet": "PAR1-not-really", "scene.yaml": "name: ref\n"},
    "curving-folder": {"summary.json": '{"command": "curving", "files": {"table": "curving.csv"}}',
                       "curving.csv": "radius_m\n1200\n"},
    "a-csv-alone": {"curving.csv": "someone's table\n"},
}


@pytest.mark.parametrize("kind", list(FOREIGN))
def test_out_onto_other_output_is_refused_untouched(tmp_path, kind):
    out = tmp_path / "out"
    out.mkdir()
    for name, text in FOREIGN[kind].items():
        (out / name).write_text(text)
    before = snapshot(out)
    code, _, err = curving([REF, "--radius", "1200", "--out", out, "--quiet", "--no-figures"])
    assert_clean(code, err, 2, "--out", "--overwrite")
    assert snapshot(out) == before


def test_overwrite_replaces_its_own_output(tmp_path):
    out = tmp_path / "out"
    args = [REF, "--radius", "1200", "--speed", "160", "--cant", "120", "--out", out, "--quiet", "--no-figures"]
    assert curving(args)[0] == 0
    code, _, err = curving(args)
    assert_clean(code, err, 2, "--overwrite", "mbsrail curving")
    code, _, err = curving([*args, "--overwrite"])
    assert code == 0, err
    assert json.loads((out / "summary.json").read_text())["status"] == "done"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_signal_keeps_the_cases_computed(tmp_path, monkeypatch, sig):
    import mbsrail.analyses.curving_cases as cc

    signal_on(monkeypatch, cc, "solve_case", sig, nth=3)  # during the third case of six
    out = tmp_path / "out"
    code, _, err = curving([REF, "--radius", "3000", "1200", "600", "--speed", "120", "160", "--cant", "120",
                            "--out", out, "--quiet"])
    assert_clean(code, err, 130, "interrupted")
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["cases"]["computed"] == 3 and s["cases"]["asked"] == 6
    with (out / "curving.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 3 * 4 and {r["speed_kmh"] for r in rows} == {"120.0"}
    assert not [p for p in out.iterdir() if p.name.startswith(".tmp-")]
    for name in s["files"].values():
        assert (out / name).is_file()


API_BAD = {
    "radius-small": ({"radius": 100}, "radius"),
    "radius-text": ({"radius": "1200"}, "radius"),
    "radius-bool": ({"radius": True}, "radius"),
    "cant-in-mm-by-mistake": ({"radius": 1200, "cant": 120}, "cant"),
    "cant-negative": ({"radius": 1200, "cant": -0.1}, "cant"),
    "speed-zero": ({"radius": 1200, "speed_kmh": 0}, "speed_kmh"),
    "speed-nan": ({"radius": 1200, "speed_kmh": float("nan")}, "speed_kmh"),
    "direction": ({"radius": 1200, "direction": "up"}, "direction"),
}


@pytest.mark.parametrize("case", list(API_BAD))
def test_api_refuses_bad_arguments_naming_them(case):
    kwargs, name = API_BAD[case]
    with pytest.raises(mbsrail.SceneError) as exc:
        mbsrail.steady_curving(REF, **kwargs)
    assert str(exc.value).startswith(f"{name}:"), str(exc.value)


def test_api_refuses_a_scene_of_the_wrong_kind():
    with pytest.raises(mbsrail.SceneError, match="got int 42"):
        mbsrail.steady_curving(42, radius=1200)
