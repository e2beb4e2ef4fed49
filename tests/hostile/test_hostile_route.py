"""Hostile input for curved track (issue 19, "Bad input"): every ``track.route`` key and the route
CSV file. Each case: exit 2, the phrase naming the key, no traceback, --out untouched; the
engines that cannot run a curve say what to use."""
from __future__ import annotations

from pathlib import Path

import pytest

from mbsrail import run

ROOT = Path(__file__).resolve().parents[2]
REF = str(ROOT / "scenes" / "ref.yaml")
FAST = ["--set", "simulation.duration=0.5", "--set", "simulation.transient=0.1", "--set", "output.mcap=false",
        "--set", "output.figure=false"]
STRAIGHT = "{type: straight, length: 100}"
TRANS = "{type: transition, length: 50}"


def sections(*items: str) -> list[str]:
    return ["--set", f"track.route.sections=[{', '.join(items)}]"]


def curve(**kw) -> str:
    fields = {"type": "curve", "length": 300, "radius": 1200, "cant": 0.1} | kw
    return "{" + ", ".join(f"{k}: {v}" for k, v in fields.items()) + "}"


CSV = {
    "ok": "# s, curvature, cant\n0, 0, 0\n100, 0.0008333, 0.1\n400, 0.0008333, 0.1\n",
    "decreasing": "0, 0, 0\n100, 0.001, 0.1\n90, 0.001, 0.1\n",
    "nan": "0, 0, 0\n100, nan, 0.1\n200, 0.001, 0.1\n",
    "inf": "0, 0, 0\n100, inf, 0.1\n",
    "two_columns": "0, 0\n100, 0.001\n",
    "one_row": "0, 0, 0\n",
    "text": "s, curvature, cant\n0, 0, 0\n",
    "tight": "0, 0, 0\n100, 0.01, 0.1\n",
    "cant_mm": "0, 0, 0\n100, 0.001, 120\n",
    "starts_curved": "0, 0.001, 0.1\n100, 0.001, 0.1\n",
    "empty": "",
}

CASES = [
    ("radius-below-minimum", sections(STRAIGHT, TRANS, curve(radius=100)), "radius"),
    ("radius-negative", sections(STRAIGHT, TRANS, curve(radius=-500)), "radius"),
    ("radius-missing", sections(STRAIGHT, TRANS, "{type: curve, length: 300}"), "needs a radius"),
    ("radius-on-straight", sections("{type: straight, length: 100, radius: 500}"), "takes no radius"),
    ("cant-above-maximum", sections(STRAIGHT, TRANS, curve(cant=0.3)), "cant"),
    ("cant-in-mm", sections(STRAIGHT, TRANS, curve(cant=150)), "cant"),
    ("cant-negative", sections(STRAIGHT, TRANS, curve(cant=-0.1)), "cant"),
    ("curvature-jump", sections(STRAIGHT, curve()), "insert a section of type: transition"),
    ("cant-jump-between-curves", sections(STRAIGHT, TRANS, curve(), curve(cant=0.05)), "jumps"),
    ("starts-in-a-curve", sections(curve()), "starts in a curve"),
    ("two-transitions", sections(STRAIGHT, TRANS, TRANS, curve()), "two transitions in a row"),
    ("curve-shorter-than-vehicle", sections(STRAIGHT, TRANS, curve(length=10)), "shorter than the vehicle"),
    ("zero-length", sections("{type: straight, length: 0}"), "length"),
    ("unknown-type", sections("{type: spiral, length: 10}"), "type"),
    ("unknown-key", sections("{type: straight, length: 10, radiuss: 3}"), "radiuss"),
    ("bad-direction", sections(STRAIGHT, TRANS, curve(direction="up")), "direction"),
    ("bad-shape", sections(STRAIGHT, "{type: transition, length: 50, shape: spline}", curve()), "shape"),
    ("empty-sections", ["--set", "track.route.sections=[]"], "sections"),
    ("neither-sections-nor-file", ["--set", "track.route={rail_spacing: 1.5}"], "either sections or file"),
    ("both-sections-and-file", ["--set", "track.route={sections: [" + STRAIGHT + "], file: x.csv}"],
     "either sections or file"),
    ("rail-spacing-absurd", [*sections(STRAIGHT), "--set", "track.route.rail_spacing=15"], "rail_spacing"),
    ("cant-pivot-unknown", [*sections(STRAIGHT), "--set", "track.route.cant_pivot=outer_rail"], "cant_pivot"),
    ("allow-jumps-not-bool", [*sections(STRAIGHT), "--set", "track.route.allow_jumps=maybe"], "allow_jumps"),
    ("route-not-a-mapping", ["--set", "track.route=5"], "track.route"),
    ("file-missing", ["--set", "track.route.file=/nonexistent/route.csv"], "no such file"),
    ("file-is-directory", ["--set", "track.route.file={T}"], "is a directory"),
    *((f"csv-{name}", ["--set", f"track.route.file={{T}}/{name}.csv"], phrase) for name, phrase in (
        ("decreasing", "increase strictly"), ("nan", "NaN"), ("inf", "NaN or infinite"),
        ("two_columns", "three columns"), ("one_row", "three columns"), ("text", "numeric"),
        ("tight", "below the minimum 150 m"), ("cant_mm", "above the maximum"),
        ("starts_curved", "starts in a curve"), ("empty", "three columns"))),
    ("lsoda-on-a-clothoid", [*sections(STRAIGHT, TRANS, curve()), "--set", "simulation.integrator=LSODA",
                             "--set", "simulation.engine=reference"],
     "only the fixed-step RK4"),
    ("exudyn-inner-rail-pivot", [*sections(STRAIGHT, TRANS, curve()), "--set", "track.route.cant_pivot=inner_rail",
                                 "--set", "simulation.engine=exudyn"], "use cant_pivot: centreline"),
    ("frequency-on-a-curve", [*sections(STRAIGHT, TRANS, curve()), "--set", "simulation.engine=frequency"],
     "mbsrail curving"),
]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    t = tmp_path_factory.mktemp("route")
    for name, text in CSV.items():
        (t / f"{name}.csv").write_text(text)
    return t


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_route_input(case, files, capsys, tmp_path):
    _, args, phrase = case
    out = tmp_path / "out"
    argv = [REF, *(a.replace("{T}", str(files)) for a in args), *FAST, "--quiet", "--out", str(out)]
    try:
        code = run.main(argv)
    except SystemExit as exc:
        code = exc.code
    _, err = capsys.readouterr()
    assert code == 2, err
    assert phrase in err, err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.iterdir())


def test_a_good_route_file_runs(files, capsys, tmp_path):
    out = tmp_path / "out"
    code = run.main([REF, "--set", f"track.route.file={files}/ok.csv", "--set", "simulation.engine=reference", *FAST,
                     "--quiet", "--out", str(out)])
    assert code == 0, capsys.readouterr().err
    assert (out / "summary.json").is_file()


def test_corpus_size():
    assert len(CASES) >= 35


# ------------------------------------------------------------------------------------------
# a route's sections by index in --set and study sweeps (studies over radius, cant and speed)

ROUTE3 = sections(STRAIGHT, TRANS, curve())


@pytest.mark.parametrize("args, phrase", [
    ([*ROUTE3, "--set", "track.route.sections.5.radius=900"], "not an index of the 3 entries"),
    ([*ROUTE3, "--set", "track.route.sections.x.radius=900"], "not an index"),
    ([*ROUTE3, "--set", "track.route.sections.2=5"], "is a list"),
    ([*ROUTE3, "--set", "track.route.sections.2.radius=50"], "radius"),
])
def test_bad_section_override(args, phrase, capsys, tmp_path):
    out = tmp_path / "out"
    code = run.main([REF, *args, *FAST, "--quiet", "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and phrase in err and "Traceback" not in err, err


def test_a_section_override_changes_that_section(tmp_path):
    from mbsrail.model import build_model
    from mbsrail.scene.schema import load_scene

    sc = load_scene(REF, [a for a in ROUTE3 if a != "--set"] + ["track.route.sections.2.radius=900"])
    assert sc.track.route.sections[2].radius == 900.0
    assert build_model(sc, alignment=False).derived["route_min_radius_m"] == 900.0


def test_a_study_may_sweep_a_section_key():
    from mbsrail.studies.schema import StudyError, _check_key, _field_type

    _check_key("track.route.sections.2.radius", "s.yaml")
    assert _field_type("track.route.sections.2.cant") is not None
    with pytest.raises(StudyError, match="is a list; name an entry by its index"):
        _check_key("track.route.sections.radius", "s.yaml")
    with pytest.raises(StudyError, match="unknown key 'radiuss'"):
        _check_key("track.route.sections.0.radiuss", "s.yaml")
