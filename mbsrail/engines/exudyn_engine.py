"""The Exudyn engine: the seed's vehicle (sec. 2, eqs 3.1-3.3) as an Exudyn multibody system.

Only this module and its ``_exudyn_*`` helpers import Exudyn. The wheel/rail loads are those of the
reference engine (:mod:`mbsrail.physics.wheelrail`, called through :mod:`._exudyn_loads`);
everything else comes from Exudyn: inertia, the suspension elements, gravity, the integrator
(explicit RK44 at ``simulation.step``) and the sensors.

Two formulations, selected by ``simulation.exudyn_formulation``; they share the vehicle geometry
and elements (:func:`._exudyn_common.layout`), the wheel/rail kernel, the chunked run, the outputs
and failure handling, and the linearisation (all in the common 21-coordinate tree layout):

'rigid' (default; :mod:`._exudyn_rigid`): ordinary rigid bodies, chosen for speed.
- carbody and bogies: ``ObjectRigidBody`` on ``NodeRigidBodyRxyz`` at their CoMs (roll, pitch,
  yaw = rotation coordinates 3/4/5), x, z and pitch locked by CoordinateConstraints to ground;
- wheelsets: planar ``ObjectRigidBody2D`` [x, y, yaw] (mass m_w, J_zw), x locked: the seed's
  wheelset roll and bounce are kinematic, so they are absent rather than constrained;
- spin: a separate coordinate per wheelset (``NodePoint2D`` + ``ObjectMassPoint2D`` of "mass"
  J_yw, two wheelsets per node), the spin angle turning at V/r0 + omega, driven by M_spin; the
  rigid bodies do not spin (an Rxyz pitch angle locks at 90 deg);
- 34 coordinates, 13 constraints, 21 DOFs. Gravity on the 3D bodies and the spring preloads hold
  every locked coordinate in static equilibrium, so no constraint carries a first-order force.
  Measured: Exudyn's explicit solver eliminates CoordinateConstraints by resetting the locked
  coordinates around the stages, which loses RK44's 4th order in proportion to the force they
  carry. With 7 Rxyz bodies and the wheelset roll and z locked (42 + 4 coordinates, 25
  constraints, rotating-spring reactions on the wheelset roll) the carbody/y error against the
  reference fell only linearly with h (119 / 57 / 22 um at 5 / 2.5 / 1 ms; correlation 0.99966 at
  5 ms, front floor RMS 0.28 % off); with the force-free constraints it is 0.5 um at 5 ms
  (correlation 0.99999998, floor RMS within 3e-5), as accurate as the tree;
- wheel/rail: one ``ObjectGenericODE2`` over the wheelset, bogie and spin nodes (no mass, only a
  ``forceUserFunction``) calls the numba kernel once per right-hand side for all four wheelsets;
- cost (5 ms, reference scene, medians of 3, 2 shared cores): RTF ~22 (tree: 1.3). Per RHS
  ~41 us: ~33 us inside Exudyn (7 bodies, 16 Cartesian connectors, mass matrix, 13 constraints,
  sensors), ~9 us wheel/rail (about 4 us numba, 4 us turning Exudyn's lists into arrays). The
  kernel is called through its compiled entry point (:func:`._exudyn_common.compiled_entry`):
  numba's dispatcher spent another ~4 us per call resolving the 12 argument types. Tried and
  rejected: ``computeMassMatrixInversePerBody`` (~10 us less per RHS) is not implemented for
  ``ObjectGenericODE2`` nor ``ObjectRotationalMass1D``; other linear solvers were slower; per-
  wheelset Python loads, a PreStep (first order) and stiff penalty springs were excluded.

'tree' (:mod:`._exudyn_tree`): one ``ObjectKinematicTree`` with the 21 DOFs as minimal
coordinates, the exact reference among the Exudyn models: 7 chains of three joints from ground,
carbody/bogies [PrismaticY, RevoluteZ, RevoluteX], wheelsets [PrismaticY, RevoluteZ, RevoluteY
(real spin at V/r0 + omega)], no constraints, 4th order; one tree ``forceUserFunction`` for the
wheel/rail loads. Connectors on tree markers are slow (~44 us per evaluation on this 21-link tree,
~9 us on 3-link trees, ~2 us between ObjectRigidBody markers): RTF 1.3 at 5 ms (0.27 at 1 ms).

Both meet the cross-check tolerances at h = 5 ms, the largest step the 200 Hz output allows
(:mod:`mbsrail.crosscheck`; numbers in tests/test_exudyn.py and the module's CLI).

Suspension (both): spring-damper connectors (``CartesianSpringDamper``, global frame) between
markers at the real attachment points (:func:`._exudyn_common.layout`): primary per axle box (8),
secondary per side of each bogie (4), the secondary lateral damper per bogie (2), and the anti-roll
bar k_phic as a ``CoordinateSpringDamper`` on the relative roll of carbody and bogie (2).

Terms the seed writes by hand:
- gravitational roll stiffness (-m_c g h_c phi_c in 3.1, -g (h_12 m_c/2 + h_b1 m_b) phi_b in
  3.2): from the multibody model. The vertical elements carry their static preload (the weight
  above them) as the vertical spring's offset, a force pair at the attachment points, so a rolled
  body sees the load at its displaced attachment point; gravity acts at the CoMs (through the roll
  axes, since the seed's bodies roll about their CoMs).
- gyroscopic moments: explicit, documented loads. The seed's wheelset roll is kinematic,
  phi_w = sigma_roll (y - zeta), not a DOF, so real rotation cannot produce J_yw (V/r0) phi_w'
  (3.3b) or J_yw (V/r0) alpha_w' (3.5). Both come from :func:`wheelset_loads`: the first as part of
  M_z, the second inside the normal-force equation. The tree's spinning links are axisymmetric
  (inertia diag(J_zw, J_yw, J_zw)) and the rigid formulation's wheelsets do not spin, so neither
  adds a spurious spin/yaw coupling; J_xw enters only through the normal-force equation, as in the
  seed.

Floor accelerations come from Exudyn acceleration sensors on the carbody (``SensorKinematicTree`` /
``SensorBody``, end-of-step accelerations). Runs proceed in chunks of ``chunk_seconds`` (progress,
live output, Ctrl-C, divergence checks) with the state carried over between ``SolveDynamic`` calls.
"""
from __future__ import annotations

import time
from typing import Callable

import numpy as np

from ..model import N_STATE, Model
from ..results import RunResult, build_channels, floor_points
from . import reference
from ._exudyn_common import ExudynVehicle, load_args
from ._exudyn_loads import N_LOAD, N_TREE, TREE_OF_Q, TREE_SPIN, alignment_history, loads_history
from ._exudyn_rigid import RigidVehicle
from ._exudyn_tree import TreeVehicle

ENGINE = "exudyn"
NQ = 17
FORMULATIONS: dict[str, type[ExudynVehicle]] = {"tree": TreeVehicle, "rigid": RigidVehicle}
Vehicle = TreeVehicle  # the exact reference among the Exudyn models


class UnsupportedScene(Exception):
    """A scene feature the Exudyn engine does not implement (the run ends with this message)."""


def check_supported(model: Model) -> None:
    sim = model.scene.simulation
    if sim.integrator != "rk4":
        raise UnsupportedScene(
            f"simulation.integrator = '{sim.integrator}': the Exudyn engine integrates with Exudyn's "
            "explicit RK44 only (fixed step simulation.step); use integrator: rk4 or engine: reference"
        )


def build_vehicle(model: Model, formulation: str | None = None) -> ExudynVehicle:
    """The assembled Exudyn system of the formulation the scene selects (or ``formulation``)."""
    return FORMULATIONS[formulation or model.scene.simulation.exudyn_formulation](model)


def linearize(model: Model, x: np.ndarray | None = None, eps: float = 1e-7,
              formulation: str | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exudyn's linearised M, K, D in the 21 tree-layout coordinates (see :mod:`._exudyn_loads`)
    about centred running (default) or the state ``x`` (reference layout), wheelsets spinning at
    V/r0 + omega, on the track's design alignment (t < 0). For the rigid formulation these are
    its 21 independent coordinates (the constrained ones stay fixed, their rows and columns are
    dropped).

    M is Exudyn's mass matrix; K = -d f/d q and D = -d f/d q' are central differences of Exudyn's
    own ODE2 right-hand side f (inertia, connectors, loads, the wheel/rail user function), with the
    reference Jacobian's step. Not ``exudyn.solver.ComputeLinearizedSystem``: measured here, it
    omits the geometric stiffness of constant loads at moving points, i.e. exactly the spring
    preloads' -m_c g h_c and -g (h_12 m_c/2 + h_b1 m_b) roll terms (its K is too stiff by 433.6
    kN m/rad in carbody roll), though Exudyn's nonlinear equations contain them.
    """
    veh = build_vehicle(model if x is None else _with_initial(model, x), formulation)
    veh.t_shift = -1.0 - 10.0 * model.offsets[-1] / model.V
    return veh.linearize(eps)


def _with_initial(model: Model, x: np.ndarray) -> Model:
    from dataclasses import replace

    return replace(model, x0=np.asarray(x, dtype=float))


def state_matrix(model: Model, formulation: str | None = None) -> np.ndarray:
    """The linearised first-order system in the reference engine's 38 states [q, q', omega]:
    the spin angles are dropped (nothing depends on them, their K columns are zero)."""
    M, K, D = linearize(model, formulation=formulation)
    Minv = np.linalg.inv(M)
    A_q = -Minv @ K
    A_v = -Minv @ D
    A = np.zeros((N_STATE, N_STATE))
    idx_v = np.concatenate([TREE_OF_Q, TREE_SPIN])  # velocity-like tree coordinates -> [q', omega]
    A[:NQ, NQ:2 * NQ] = np.eye(NQ)
    rows = np.arange(NQ, N_STATE)
    A[np.ix_(rows, np.arange(NQ))] = A_q[np.ix_(idx_v, TREE_OF_Q)]
    A[np.ix_(rows, np.arange(NQ, N_STATE))] = A_v[np.ix_(idx_v, idx_v)]
    return A


def _to_result(model: Model, samples: dict, status: str, message: str, wall: float) -> RunResult:
    # Exudyn's sensor times accumulate step by step; put them on the exact output grid, the
    # reference engine's k * (1 / output_rate), so both engines' time columns are identical
    sim = model.scene.simulation
    dt_out = max(1, int(round(1.0 / (sim.output_rate * sim.step)))) * sim.step
    t = np.rint(samples["q"][:, 0] / dt_out) * dt_out
    q_tree = samples["q"][:, 1:]
    qt_tree = samples["qt"][:, 1:]
    n = t.size
    loads = np.zeros((n, 4, N_LOAD))
    zeta = np.zeros((n, 4))
    veh_args = load_args(model)
    if n:
        loads_history(np.ascontiguousarray(t), np.ascontiguousarray(q_tree), np.ascontiguousarray(qt_tree),
                      *veh_args, loads, zeta)
    q = q_tree[:, TREE_OF_Q]
    omega = qt_tree[:, TREE_SPIN] - model.V / model.contact.r0
    floor = {p: samples[p][:, 2] for p in floor_points(model.scene)}  # global y component
    channels = build_channels(model.scene, q, omega, floor, loads, zeta)
    return RunResult(t=t, channels=channels, status=status, message=message, wall_time_s=wall, engine=ENGINE)


def _first_failure(model: Model, samples: dict) -> tuple[int, int]:
    """(row, status) of the first non-finite or derailed sample, (-1, OK) if none."""
    q = samples["q"][:, 1:]
    bad = ~np.all(np.isfinite(q), axis=1) | ~np.all(np.isfinite(samples["qt"][:, 1:]), axis=1)
    for p in floor_points(model.scene):
        bad |= ~np.all(np.isfinite(samples[p][:, 1:]), axis=1)
    t = np.ascontiguousarray(samples["q"][:, 0])
    zeta = np.zeros((t.size, 4))
    g = model.track
    alignment_history(t, model.V, g.z0, g.z1, g.z2, g.dx, model.offsets, zeta)
    excess = np.abs(q[:, TREE_OF_Q[9:17:2]] - zeta) > reference._derail_bound(model)
    first = None
    status = reference.STATUS_OK
    if bad.any():
        first, status = int(np.argmax(bad)), reference.STATUS_NAN
    if excess.any():
        r = int(np.argmax(excess.any(axis=1)))
        if first is None or r < first:
            first, status = r, reference.STATUS_DERAIL + int(np.argmax(excess[r]))
    return (-1, status) if first is None else (first, status)


def _concat(parts: list[dict]) -> dict:
    keys = parts[0].keys()
    return {k: np.concatenate([p[k] for p in parts]) if parts else np.zeros((0, 1)) for k in keys}


def simulate(
    model: Model,
    progress: Callable[[float], None] | None = None,
    on_chunk: Callable[[np.ndarray, dict], None] | None = None,
    chunk_seconds: float = 1.0,
) -> RunResult:
    """Same contract as :func:`mbsrail.engines.reference.simulate`: status 'ok', 'diverged',
    'derailed' or 'interrupted' with the results computed up to the end of the run."""
    try:
        check_supported(model)
    except UnsupportedScene as exc:
        return RunResult(t=np.zeros(0), channels={}, status="failed", message=str(exc), engine=ENGINE)
    sim = model.scene.simulation
    h = sim.step
    every = max(1, int(round(1.0 / (sim.output_rate * h))))
    n_steps = int(round(sim.duration / h))
    chunk = max(every, int(round(chunk_seconds / h)) // every * every)
    veh = build_vehicle(model)
    parts: list[dict] = []
    done, state, message = 0, "ok", ""
    t_wall = time.perf_counter()
    try:
        while done < n_steps:
            todo = min(chunk, n_steps - done)
            try:
                with np.errstate(all="ignore"):
                    samples = veh.run(done * h, todo)
            except Exception as exc:  # Exudyn reports a failed step, or Ctrl-C inside a callback, as an exception
                if "KeyboardInterrupt" in repr(exc):
                    raise KeyboardInterrupt from None
                state, message = reference._failure_message(model, reference.STATUS_NAN, done * h)
                message += f" (Exudyn: {exc})"
                break
            if parts:  # the first sample of a chunk repeats the last one of the previous chunk
                samples = {k: v[1:] for k, v in samples.items()}
            row, st = _first_failure(model, samples)
            if row >= 0:
                t_fail = float(samples["q"][row, 0])
                keep = row + 1 if st != reference.STATUS_NAN else row
                parts.append({k: v[:keep] for k, v in samples.items()})
                state, message = reference._failure_message(model, st, t_fail)
                done += todo
                break
            parts.append(samples)
            done += todo
            if on_chunk is not None:
                part = _to_result(model, samples, "ok", "", 0.0)
                on_chunk(part.t, part.channels)
            if progress is not None:
                progress(done * h)
    except (KeyboardInterrupt, reference.Stop):
        state, message = "interrupted", f"interrupted by the user at t = {done * h:.2f} s"
    wall = time.perf_counter() - t_wall
    if parts:
        samples = _concat(parts)
    else:
        samples = {k: np.zeros((0, N_TREE + 1)) for k in ("q", "qt")}
        samples.update({p: np.zeros((0, 4)) for p in floor_points(model.scene)})
    res = _to_result(model, samples, state, message, wall)
    res.info["steps"] = done
    res.info["formulation"] = f"{veh.formulation}: {veh.description}"
    return res
