"""The engine interface and the one driver that runs every time-domain engine.

An engine implements only what differs between engines (:class:`Engine`):

- ``check_supported(model)``: raise :class:`~mbsrail.scene.schema.SceneError` for a scene it cannot run;
- ``stability(model)``: the fixed-step limit of its integrator and the fastest eigenvalue;
- ``start(model)``: a :class:`Stepper` positioned at t = 0;
- ``linearize(model)``: the :class:`~mbsrail.model.linear.LinearModel` about centred running.

A :class:`Stepper` advances by a number of integrator steps and returns the output samples of
those steps (:class:`Samples`) plus, if the engine itself detected one, a :class:`Failure`.
:func:`drive` does the rest once for all engines: chunking, progress, interruption (a KeyboardInterrupt, or
the ``should_stop`` poll used by the command line), divergence and derailment checks on every
output sample, the output grid and the assembly of the :class:`~mbsrail.core.results.RunResult`.
"""
from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mbsrail.analyses.curving_outputs import curving_channels
from mbsrail.core.channels import build_channels, floor_channel_names
from mbsrail.core.coordinates import N_LOAD, SEED_LAYOUT, Layout
from mbsrail.core.results import RunResult, Status

ProgressFn = Callable[[float], None]
ChunkFn = Callable[[np.ndarray, dict], None]


@dataclass
class Samples:
    """Output samples of a run or a chunk: what :func:`mbsrail.core.channels.build_channels` takes."""

    t: np.ndarray  # (n,)
    q: np.ndarray  # (n, n_dof)
    omega: np.ndarray  # (n, wheelsets)
    floor: dict[str, np.ndarray]  # floor channel (core.channels.floor_channels) -> (n,)
    loads: np.ndarray  # (n, wheelsets, N_LOAD)
    zeta: np.ndarray  # (n, wheelsets)
    layout: Layout = SEED_LAYOUT  # the vehicle's body table (the channels' names)

    def __len__(self) -> int:
        return int(self.t.size)

    def head(self, n: int) -> Samples:
        return Samples(self.t[:n], self.q[:n], self.omega[:n], {p: a[:n] for p, a in self.floor.items()},
                       self.loads[:n], self.zeta[:n], self.layout)

    @staticmethod
    def empty(lay: Layout = SEED_LAYOUT) -> Samples:
        nw = lay.n_wheelsets
        return Samples(np.zeros(0), np.zeros((0, lay.n_dof)), np.zeros((0, nw)),
                       {name: np.zeros(0) for name in floor_channel_names()}, np.zeros((0, nw, N_LOAD)), np.zeros((0, nw)), lay)

    @staticmethod
    def concat(parts: list[Samples], lay: Layout = SEED_LAYOUT) -> Samples:
        parts = [p for p in parts if len(p)]
        if not parts:
            return Samples.empty(lay)
        if len(parts) == 1:
            return parts[0]
        return Samples(np.concatenate([p.t for p in parts]), np.concatenate([p.q for p in parts]),
                       np.concatenate([p.omega for p in parts]),
                       {k: np.concatenate([p.floor[k] for p in parts]) for k in parts[0].floor},
                       np.concatenate([p.loads for p in parts]), np.concatenate([p.zeta for p in parts]),
                       parts[0].layout)

    def channels(self, model=None) -> dict[str, np.ndarray]:
        """The named channels; with the ``model``, the curving outputs too (mbsrail/analyses/curving_outputs.py)."""
        ch = build_channels(self.q, self.omega, self.floor, self.loads, self.zeta, self.layout)
        if model is not None:
            ch.update(curving_channels(model, self.t, ch))
        return ch


@dataclass(frozen=True)
class Failure:
    """A run that cannot go on: ``kind`` 'diverged' (non-finite state) or 'derailed' (wheelset
    ``wheelset`` 1..4 beyond the derailment bound), at time ``t``."""

    kind: str
    t: float
    wheelset: int = 0
    detail: str = ""


class Stepper(Protocol):
    info: dict

    def advance(self, n_steps: int) -> tuple[Samples, Failure | None]:
        """Integrate ``n_steps`` steps. Returns the output samples of the steps s taken (those
        with s % every == 0, at the step's start) and, after the run's last step, the sample at
        t = duration; with a failure the engine detected itself, if any."""
        ...


class Engine(Protocol):
    @property
    def name(self) -> str: ...
    def check_supported(self, model) -> None: ...
    def stability(self, model) -> dict: ...
    def start(self, model) -> Stepper: ...
    def linearize(self, model): ...


def rk4_stability_limit(eigenvalues: np.ndarray) -> float:
    """Largest step h with |R(h lambda)| <= 1 for every eigenvalue, R(z) = sum_{k<=4} z^k/k!."""

    def stable(h: float) -> bool:
        z = h * eigenvalues
        r = 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24
        return bool(np.all(np.abs(r) <= 1.0 + 1e-12))

    lam_max = float(np.max(np.abs(eigenvalues)))
    if lam_max == 0:
        return math.inf
    lo, hi = 0.0, 3.0 / lam_max  # |R| > 1 for every |z| > 2.79
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def step_limit_over_speeds(model, state_matrix: Callable[..., np.ndarray]) -> dict:
    """The RK4 step limit of ``state_matrix(model)`` (an engine's linearisation about centred
    running) and its fastest eigenvalue, at the run's speed; under a speed law at its lowest and
    highest speeds, the stricter of the two (the creep damping scales with 1/V, the gyroscopic
    terms with V)."""
    worst: dict = {}
    for V in sorted(set(model.speed_range)):
        eig = np.linalg.eigvals(state_matrix(model.at_speed(V)))
        # unstable (hunting) modes are the physics, not the integrator: judge the decaying ones
        info = {"rk4_step_limit_s": rk4_stability_limit(eig[eig.real <= 0]),
                "max_abs_eigenvalue_1_s": float(np.max(np.abs(eig))), "at_speed_kmh": V * 3.6}
        if not worst or info["rk4_step_limit_s"] < worst["rk4_step_limit_s"]:
            worst = info
    return worst


@dataclass(frozen=True)
class EngineFunctions:
    """An :class:`Engine` made of a module's functions; ``simulate`` runs :func:`drive` on it
    (without the checks and the sinks of :func:`mbsrail.simulate`: for tests and tools)."""

    name: str
    check_supported: Callable
    stability: Callable
    start: Callable
    linearize: Callable

    def simulate(self, model, progress: ProgressFn | None = None, on_chunk: ChunkFn | None = None,
                 should_stop: Callable[[], bool] | None = None, chunk_seconds: float = 1.0) -> RunResult:
        return drive(self, model, progress=progress, on_chunk=on_chunk, should_stop=should_stop,
                     chunk_seconds=chunk_seconds)


def derail_bound(model) -> float:
    """|y_w - zeta| beyond which a wheelset has left the track: sigma/2 + max_flange_excess."""
    return model.contact.half_sigma + model.run.max_flange_excess


def failure_message(model, failure: Failure) -> str:
    where = f"at t = {failure.t:.4f} s, x = {model.distance(failure.t):.1f} m along the track"
    if failure.kind == Status.DIVERGED:
        return f"the simulation diverged (non-finite state) {where}" + (f" ({failure.detail})" if failure.detail else "")
    return (f"wheelset {failure.wheelset} left the track {where}: |y_w - zeta| exceeded sigma/2 + "
            f"simulation.max_flange_excess = {derail_bound(model) * 1e3:.1f} mm")


def first_failure(model, s: Samples) -> tuple[int, Failure | None]:
    """The first sample that is non-finite or has a wheelset beyond the derailment bound."""
    if not len(s):
        return -1, None
    bound = derail_bound(model)
    with np.errstate(all="ignore"):
        off_rail = np.abs(s.q[:, list(model.layout.wheelset_y)] - s.zeta)
        # the common case, every sample fine, in a few reductions (a sum is finite only if every
        # term is; an overflow to inf only sends it to the row-by-row search below)
        fine = (math.isfinite(float(s.q.sum()) + float(s.omega.sum()) + sum(float(a.sum()) for a in s.floor.values()))
                and float(np.max(off_rail)) <= bound)
    if fine:
        return -1, None
    bad = ~(np.isfinite(s.q).all(axis=1) & np.isfinite(s.omega).all(axis=1))
    for a in s.floor.values():
        bad |= ~np.isfinite(a)
    with np.errstate(invalid="ignore"):
        excess = off_rail > bound
    rows = np.flatnonzero(bad | excess.any(axis=1))
    if rows.size == 0:
        return -1, None
    r = int(rows[0])
    if bad[r]:
        return r, Failure(Status.DIVERGED, float(s.t[r]))
    return r, Failure(Status.DERAILED, float(s.t[r]), int(np.argmax(excess[r])) + 1)


def steps_of(model) -> tuple[float, int, int]:
    """(step h, output every n steps, total steps) of the scene."""
    sim = model.run
    h = sim.step
    return h, max(1, int(round(1.0 / (sim.output_rate * h)))), int(round(sim.duration / h))


def drive(
    engine: Engine,
    model,
    progress: ProgressFn | None = None,
    on_chunk: ChunkFn | None = None,
    should_stop: Callable[[], bool] | None = None,
    chunk_seconds: float = 1.0,
) -> RunResult:
    """Run ``model`` on ``engine`` over ``simulation.duration``.

    ``progress(t)`` after every chunk; ``on_chunk(t, channels)`` with each chunk's new output
    samples (every sample exactly once, in order); ``should_stop()`` polled between chunks. The
    result has status ok / diverged / derailed / interrupted and holds every sample computed
    before the end (a non-finite sample is dropped, a derailed one kept)."""
    h, every, n_steps = steps_of(model)
    chunk = max(every, int(round(chunk_seconds / h)) // every * every)
    parts: list[Samples] = []
    done, status, message = 0, Status.OK, ""
    t_wall = time.perf_counter()
    stepper = None
    try:
        stepper = engine.start(model)
        while done < n_steps:
            if should_stop is not None and should_stop():
                raise KeyboardInterrupt
            todo = min(chunk, n_steps - done)
            samples, failure = stepper.advance(todo)
            row, found = first_failure(model, samples)
            if found is not None and (failure is None or found.t <= failure.t):
                failure = found
                samples = samples.head(row + (1 if found.kind == Status.DERAILED else 0))
            if failure is not None:
                parts.append(samples)
                done = min(n_steps, int(round(failure.t / h)))
                status, message = Status(failure.kind), failure_message(model, failure)
                break
            parts.append(samples)
            done += todo
            if on_chunk is not None and len(samples):
                on_chunk(samples.t, samples.channels(model))
            if progress is not None:
                progress(done * h)
    except KeyboardInterrupt:
        status, message = Status.INTERRUPTED, f"interrupted by the user at t = {done * h:.2f} s"
    wall = time.perf_counter() - t_wall
    out = Samples.concat(parts, model.layout)
    info = dict(getattr(stepper, "info", {}) or {})
    info.setdefault("steps", done)
    return RunResult(t=out.t, channels=out.channels(model), status=status, message=message,
                     wall_time_s=wall, engine=engine.name, info=info)
