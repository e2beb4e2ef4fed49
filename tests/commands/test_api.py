"""The public API (issue 8): the "Python API" snippet of the documentation (docs/reference/api.md,
which the README links to) runs as printed, and the API gives what the command line gives."""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import mbsrail

ROOT = Path(__file__).resolve().parents[2]
REF = ROOT / "scenes" / "ref.yaml"


API_PAGE = ROOT / "docs" / "reference" / "api.md"


def _readme_snippet() -> str:
    text = API_PAGE.read_text()
    section = text.split("# Python API", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_readme_snippet_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    code = _readme_snippet().replace('"logs/notebook-run"', repr(str(tmp_path / "nb")))
    ns: dict = {}
    exec(compile(code, "docs/reference/api.md (Python API)", "exec"), ns)  # noqa: S102 - the documented snippet itself
    run, lin = ns["run"], ns["lin"]
    assert run.status == "ok" and run.t[-1] == pytest.approx(6.0)
    assert set(run.summary.rms_lateral_acceleration) == {"centre", "front", "rear"}
    assert (tmp_path / "nb" / "summary.json").exists() and (tmp_path / "nb" / "timeseries.parquet").exists()
    assert lin.M.shape == (21, 21) and lin.A.shape == (38, 38)
    df = ns["df"]
    assert list(df.index[:2]) == [0.0, 0.005] and "floor/front/a_y" in df


def test_save_writes_what_the_cli_writes(tmp_path):
    from mbsrail.run import main

    over = ["simulation.engine=reference", "simulation.duration=3", "simulation.transient=1", "output.mcap=false"]
    assert main([str(REF), "--quiet", "--out", str(tmp_path / "cli"), *sum([["--set", o] for o in over], [])]) == 0
    run = mbsrail.simulate(mbsrail.load_scene(REF, over))
    run.save(tmp_path / "api")
    a = json.loads((tmp_path / "cli" / "summary.json").read_text())
    b = json.loads((tmp_path / "api" / "summary.json").read_text())
    for k in ("wall_time_s", "real_time_factor", "engine_info"):
        a.pop(k), b.pop(k)
    assert a == b
    assert sorted(p.name for p in (tmp_path / "cli").iterdir()) == sorted(p.name for p in (tmp_path / "api").iterdir())


def test_load_scene_errors_like_the_cli():
    with pytest.raises(mbsrail.SceneError, match="unknown key 'vehicle.k_ycc'"):
        mbsrail.load_scene(REF, {"vehicle.k_ycc": 1.0})
    with pytest.raises(mbsrail.SceneError, match="track.speed_kmh"):
        mbsrail.load_scene({"track": {"speed_kmh": -5}})


def test_sinks_see_every_sample_once():
    class Collect:
        def __init__(self):
            self.t, self.closed = [], None

        def write(self, t, channels):
            self.t.append(np.array(t))

        def close(self, summary):
            self.closed = summary

    sink = Collect()
    run = mbsrail.simulate(mbsrail.load_scene(REF, {"simulation.engine": "reference", "simulation.duration": 3.5,
                                                    "simulation.transient": 1.0}), sinks=[sink])
    np.testing.assert_array_equal(np.concatenate(sink.t), run.t)
    assert sink.closed["status"] == "ok"


def test_a_failing_sink_is_dropped_and_the_run_goes_on(capsys):
    class Broken:
        def write(self, t, channels):
            raise OSError(28, "No space left on device")

        def close(self, summary):
            pass

    run = mbsrail.simulate(mbsrail.load_scene(REF, {"simulation.engine": "reference", "simulation.duration": 2.0,
                                                    "simulation.transient": 1.0}), sinks=[Broken()])
    assert run.ok and "No space left" in capsys.readouterr().err


def test_linearize_both_engines_agree():
    scene = mbsrail.load_scene(REF)
    a = np.sort_complex(np.linalg.eigvals(mbsrail.linearize(scene, engine="reference", speed_kmh=180).A))
    b = np.sort_complex(np.linalg.eigvals(mbsrail.linearize(scene, engine="exudyn", speed_kmh=180).A))
    np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-5)


def test_linear_model_second_order_form_reproduces_A():
    from mbsrail.model.linear import state_matrix

    lin = mbsrail.linearize(mbsrail.load_scene(REF), engine="reference")
    np.testing.assert_allclose(state_matrix(lin.M, lin.C, lin.K), lin.A, rtol=1e-12, atol=1e-9)
    # symmetric suspension part: the K block of the carbody/bogies (no contact terms there)
    np.testing.assert_allclose(lin.K[:9, :9], lin.K[:9, :9].T, rtol=1e-9, atol=1e-3)


def test_status_enum_and_summary_round_trip():
    run = mbsrail.simulate(mbsrail.load_scene(REF, {"simulation.engine": "reference", "simulation.duration": 2.0,
                                                    "simulation.transient": 1.0}))
    assert run.status is mbsrail.Status.OK and str(run.status) == "ok"
    d = run.summary.to_dict()
    assert mbsrail.Summary.from_dict(d).to_dict() == d
    assert json.loads(json.dumps(d, default=float))["status"] == "ok"
