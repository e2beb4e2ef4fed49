"""The speed law V(t) of a run: piecewise linear through [t, speed] points and held beyond the
last one (``track.speed_law``), constant speed being the one-point law. The travelled
distance X(t) = integral of V is exact (piecewise quadratic). Before the first point (t < 0: the
linearisations, every wheelset before the track's start) the law holds the first speed.

:func:`kinematics` is the one compiled look-up of (X, V, dV/dt) that every kernel uses; with a
constant speed it returns (V t, V, 0) exactly (0 + V t + 0.5 0 t^2 rounds to V t), so the
constant-speed runs keep their arithmetic.
"""
from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from mbsrail.core.jit import njit


class SpeedLaw(NamedTuple):
    """Breakpoints t_k [s] (t_0 = 0), speed v_k [m/s], acceleration a_k on [t_k, t_k+1) (0 after
    the last point) and distance x_k [m] travelled at t_k."""

    t: np.ndarray
    v: np.ndarray
    a: np.ndarray
    x: np.ndarray


def speed_law(points_kmh: Sequence[Sequence[float]]) -> SpeedLaw:
    """The law through ``[[t, speed_kmh], ...]`` (validated by the scene: t_0 = 0, increasing)."""
    p = np.asarray(points_kmh, dtype=float).reshape(-1, 2)
    t = np.ascontiguousarray(p[:, 0])
    v = np.ascontiguousarray(p[:, 1] / 3.6)
    slopes = np.diff(v) / np.diff(t) if t.size > 1 else np.zeros(0)
    seg = np.diff(t) * (v[:-1] + v[1:]) / 2 if t.size > 1 else np.zeros(0)
    return SpeedLaw(t, v, np.append(slopes, 0.0), np.concatenate([[0.0], np.cumsum(seg)]))


def constant_speed(V: float) -> SpeedLaw:
    """The one-point law of a constant speed V [m/s]."""
    return SpeedLaw(np.zeros(1), np.array([float(V)]), np.zeros(1), np.zeros(1))


@njit(inline="always")
def _segment(t, tk):
    """k with tk[k] <= t < tk[k + 1] (the last segment beyond the last point): bisection."""
    lo, hi = 0, tk.size - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if tk[mid] <= t:
            lo = mid
        else:
            hi = mid - 1
    return lo


@njit(inline="always")
def kinematics(t, law):
    """(X, V, dV/dt) at time t: the travelled distance, the speed and the acceleration."""
    if t < law.t[0]:
        v0 = law.v[0]
        return v0 * t, v0, 0.0
    k = _segment(t, law.t)
    dt = t - law.t[k]
    a = law.a[k]
    return law.x[k] + law.v[k] * dt + 0.5 * a * dt * dt, law.v[k] + a * dt, a


@njit
def kinematics_history(t, law, X, V, A):
    """:func:`kinematics` at every time of ``t`` into X, V, A."""
    for r in range(t.size):
        X[r], V[r], A[r] = kinematics(t[r], law)


def evaluate(law: SpeedLaw, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X, V, dV/dt) at the times ``t`` (arrays)."""
    t = np.ascontiguousarray(np.atleast_1d(np.asarray(t, dtype=float)))
    X, V, A = np.empty(t.size), np.empty(t.size), np.empty(t.size)
    kinematics_history(t, law, X, V, A)
    return X, V, A


def speed_range(law: SpeedLaw) -> tuple[float, float]:
    """(lowest, highest) speed of the law [m/s] (piecewise linear: at its points)."""
    return float(law.v.min()), float(law.v.max())


class SpeedFunction:
    """The law of ``[[t, speed_kmh], ...]`` with numpy evaluation, for the analyses."""

    def __init__(self, points_kmh: Sequence[Sequence[float]]) -> None:
        self.law = speed_law(points_kmh)
        self.t, self.v = self.law.t, self.law.v

    def speed(self, t) -> np.ndarray:
        return evaluate(self.law, t)[1].reshape(np.shape(t))

    def acceleration(self, t) -> np.ndarray:
        return evaluate(self.law, t)[2].reshape(np.shape(t))

    def distance(self, t) -> np.ndarray:
        return evaluate(self.law, t)[0].reshape(np.shape(t))

    def max_speed(self) -> float:
        return float(self.v.max())


def scene_law(speed_ms: float, law_kmh: Sequence[Sequence[float]] | None) -> SpeedLaw:
    """The law of a scene's ``track.speed_law``, or constant ``speed_ms`` without one."""
    return constant_speed(speed_ms) if law_kmh is None else speed_law(law_kmh)


def distance_travelled(speed_ms: float, law_kmh: Sequence[Sequence[float]] | None, t: np.ndarray) -> np.ndarray:
    """x(t) [m] of a run: V t at constant speed, the speed law's integral otherwise."""
    return SpeedFunction(law_kmh).distance(t) if law_kmh is not None else speed_ms * np.asarray(t, float)
