"""The up-front resource estimates (mbsrail/scene/limits.py) against what a run really allocates,
measured with tracemalloc (numpy reports its buffers to it), and the YAML limits' edges."""
from __future__ import annotations

import tracemalloc

import pytest

from mbsrail import model as M
from mbsrail.engines import reference
from mbsrail.scene import limits
from mbsrail.scene.schema import Scene, SceneError, apply_overrides, scene_dict, scene_from_dict
from mbsrail.scene.yamlio import MAX_DEPTH, MAX_NODES, YamlInputError, load_text


def _scene(over: dict) -> Scene:
    return scene_from_dict(apply_overrides(scene_dict(Scene()), over))


def _peak(fn) -> tuple[object, int]:
    tracemalloc.start()
    try:
        out = fn()
        return out, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_constants_agree_with_the_model():
    assert limits.TRACK_DX == M.TRACK_DX


def test_track_estimate_bounds_the_measured_peak():
    """A narrow band makes the inverse FFT long (M = 2 pi / (dOmega dx) = 1.1e6 points here):
    the estimate must cover the measured peak without overstating it more than 3x."""
    sc = _scene({"simulation.duration": 1.0, "simulation.transient": 0.1,
                 "track.irregularity.wavelength_min": 100.0, "track.irregularity.harmonics": 2000})
    _, peak = _peak(lambda: M.build_alignment(sc))
    est = limits.estimate(sc)["track_bytes"]
    assert peak > 10e6  # the case is big enough to mean something
    assert peak <= est <= 3 * peak, (peak, est)


def test_track_estimate_covers_a_speed_law():
    """Under a speed law the alignment covers the distance travelled (model.track_length):
    the estimate, made at the profile's top speed, must not fall below it, however low
    track.speed_kmh is (it sized the track at track.speed_kmh before)."""
    over = {"simulation.duration": 20.0, "simulation.transient": 1.0, "track.speed_kmh": 50.0,
            "track.irregularity.spectrum": "none"}
    sc = _scene(over | {"track.speed_law": [[0, 50], [2, 400]]})
    const = _scene(over)
    n_grid = M.track_length(sc) / limits.TRACK_DX + 2
    assert M.track_length(sc) > 5 * M.track_length(const)
    assert limits.estimate(sc)["track_bytes"] >= 3 * 8 * n_grid * 2


def test_output_estimate_bounds_the_result_arrays():
    """The engine's output arrays: one third of the estimate (which allows three copies)."""
    sc = _scene({"simulation.engine": "reference", "simulation.duration": 0.5, "simulation.transient": 0.1,
                 "track.irregularity.spectrum": "none"})
    res = reference.simulate(M.build_model(sc))
    held = sum(v.nbytes for v in res.channels.values())
    one_copy = limits.estimate(sc)["output_bytes"] / 3
    assert held == pytest.approx(one_copy, rel=0.05)


def test_memory_refusal_is_at_the_limit():
    """Just below the limit passes, just above is refused, with the estimate in the message."""
    rate = 200.0
    per_second = limits.estimate(_scene({"simulation.duration": 10.0, "simulation.transient": 1.0,
                                         "track.irregularity.spectrum": "none"}))
    per_s = (per_second["output_bytes"] + per_second["track_bytes"]) / 10.0
    ok_d = 0.9 * limits.MEMORY_LIMIT_BYTES / per_s
    _scene({"simulation.duration": ok_d, "simulation.output_rate": rate, "track.irregularity.spectrum": "none"})
    with pytest.raises(SceneError, match=r"would need about 2\.\d+ GB of memory"):
        _scene({"simulation.duration": 1.1 * limits.MEMORY_LIMIT_BYTES / per_s, "track.irregularity.spectrum": "none"})


@pytest.mark.parametrize("depth, ok", [(MAX_DEPTH - 1, True), (MAX_DEPTH + 1, False)])
def test_depth_limit_edges(depth, ok):
    text = "[" * depth + "]" * depth  # the document is one level, each list one more
    if ok:
        assert load_text(text, "t") is not None
    else:
        with pytest.raises(YamlInputError, match="nested deeper"):
            load_text(text, "t")


def test_alias_expansion_counted_exactly():
    """k aliases of a list of n values expand to 1 + k (n + 1) nodes: the limit falls between."""
    n = 99
    inner = "[" + ",".join(["0"] * n) + "]"

    def doc(k):
        return f"a: &a {inner}\nb: [" + ",".join(["*a"] * k) + "]\n"

    # the root mapping, 2 keys, list b: 4 nodes, plus the anchor's list once and k alias copies
    k_ok = (MAX_NODES - 4) // (n + 1) - 1
    load_text(doc(k_ok), "t")
    with pytest.raises(YamlInputError, match="alias bomb"):
        load_text(doc(k_ok + 1), "t")
