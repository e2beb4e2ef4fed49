"""Shared fixtures of the physics verification tests (issue 2, item 8).

Scenes are built from the validated defaults (seed Table 1, ORE B176 low, 200 km/h) with typed
dotted-key overrides, never by editing files. Runs are kept short.
"""
from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from mbsrail.core.results import RunResult
from mbsrail.engines import get_engine, reference
from mbsrail.model import Model, build_model
from mbsrail.scene.schema import Scene, apply_overrides, scene_dict, scene_from_dict

# One notebook-session id for the whole test session (tools/notebooks.py), set in pytest's main
# process before pytest-xdist starts its workers, which inherit it: a notebook the docs build
# executed in one worker is not executed again by the notebook test in another.
os.environ.setdefault("MBSRAIL_NOTEBOOK_SESSION", f"{os.getpid()}-{time.time_ns()}")

# A short run on the default irregular track: 3 s at 200 km/h, 1 s discarded.
SHORT = {"simulation.duration": 3.0, "simulation.transient": 1.0}


def _make_scene(overrides: dict[str, Any] | None = None) -> Scene:
    return scene_from_dict(apply_overrides(scene_dict(Scene()), overrides or {}))


def _make_model(overrides: dict[str, Any] | None = None) -> Model:
    return build_model(_make_scene(overrides))


def _run(overrides: dict[str, Any] | None = None) -> RunResult:
    result = reference.simulate(_make_model(overrides))
    assert result.ok, result.message
    return result


@pytest.fixture(scope="session")
def compiled_reference() -> None:
    """The engines' compiled model loaded, or compiled, before a test that times a run against a
    hang limit: from a cold numba cache the first compilation takes 40-70 s, and which test meets
    it first depends on how pytest-xdist shares the files out (a fresh clone's CI). The reference
    engine's RK4 and Jacobian, and the Exudyn engine's wheel/rail loads (ref.yaml's engine)."""
    model = _make_model({"simulation.duration": 0.05, "simulation.transient": 0.0})
    for engine in (reference, get_engine("exudyn")):
        result = engine.simulate(model)
        assert result.ok, result.message
    assert reference.linearize(model).A.shape[0] == model.layout.n_state


@pytest.fixture(scope="session")
def make_scene() -> Callable[..., Scene]:
    """``make_scene({"track.speed_kmh": 100, ...})``: the default scene with overrides."""
    return _make_scene


@pytest.fixture(scope="session")
def make_model() -> Callable[..., Model]:
    return _make_model


@pytest.fixture(scope="session")
def run() -> Callable[..., RunResult]:
    """``run(overrides)``: simulate with the reference engine and require status 'ok'."""
    return _run


@pytest.fixture(scope="session")
def short_scene() -> Scene:
    return _make_scene(SHORT)


@pytest.fixture(scope="session")
def short_run() -> RunResult:
    """The short irregular-track run, shared by the tests that only read it."""
    return _run(SHORT)


@pytest.fixture(scope="session")
def vehicle():
    """Seed Table 1 (per element) as the scene's defaults."""
    return Scene().vehicle


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240601)
