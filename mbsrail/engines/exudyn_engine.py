"""The Exudyn engine: the seed's vehicle (sec. 2, eqs 3.1-3.3) as an Exudyn multibody system.

This is the only module that imports Exudyn. The wheel/rail loads are those of the reference
engine (:mod:`mbsrail.physics.wheelrail`, called through :mod:`._exudyn_loads`); everything else
comes from Exudyn: inertia, the suspension elements, gravity, the integrator and the sensors.

Formulation: one ``ObjectKinematicTree`` (minimal coordinates), measured and chosen because
- it has exactly the seed's 21 DOFs and no constraints: 7 rigid bodies, each a chain of three
  joints from ground, carbody/bogies [PrismaticY (y), RevoluteZ (yaw), RevoluteX (roll)] and
  wheelsets [PrismaticY (y), RevoluteZ (yaw), RevoluteY (spin)]; the DOFs the seed does not model
  (x, z, pitch; wheelset roll and bounce, which are kinematic in the seed) are simply absent, so
  Exudyn's explicit RK44 keeps its 4th order (EXUDYN.md: CoordinateConstraints with eliminated
  constraints drop it to 1st order; rigid bodies + constraints would also need 42 coordinates);
- the wheelsets really spin: the spin joint turns at V/r0 + omega (a Tait-Bryan node would lock
  at 90 deg of spin), and the contact law receives omega = theta' - V/r0;
- one ``forceUserFunction`` for the whole tree gives all four wheelsets' loads in one call into
  numba (EXUDYN.md: per-wheelset Python load functions ran at RTF 0.2).

Suspension: spring-damper connectors (``CartesianSpringDamper``, global frame) between markers at
the real attachment points, per element as in :class:`mbsrail.scene.Vehicle`:
- primary, per axle box (8): at axle height, +-b_b, on the wheelset's axis; k_xb, k_yb, k_zb,
  c_xb, c_yb, c_zb;
- secondary, per side of each bogie (4): in the secondary plane (h_c below the carbody CoM, h_b2
  above the bogie CoM) at +-b_c; k_xc, k_yc, k_zc, anti-yaw damper c_xc, vertical damper c_zc;
- the secondary lateral damper c_yc, one per bogie on the centre line (2);
- the anti-roll bar k_phic, a torsion spring on the relative roll of carbody and bogie (a
  ``CoordinateSpringDamper`` between the two roll joints) (2).

Terms the seed writes by hand:
- gravitational roll stiffness (-m_c g h_c phi_c in 3.1, -g (h_12 m_c/2 + h_b1 m_b) phi_b in
  3.2): from the multibody model. The vertical elements carry their static preload (the weight
  above them) as a constant global-vertical force pair at the attachment points, so a rolled body
  sees the load at its displaced attachment point; gravity acts on every link (it passes through
  the roll axes, since the seed's bodies roll about their CoMs).
- gyroscopic moments: explicit, documented loads. The seed's wheelset roll is kinematic,
  phi_w = sigma_roll (y - zeta), not a DOF, so real rotation cannot produce J_yw (V/r0) phi_w'
  (3.3b) or J_yw (V/r0) alpha_w' (3.5). Both come from :func:`wheelset_loads`: the first as part of
  M_z, the second inside the normal-force equation. The spinning links are axisymmetric
  (inertia diag(J_zw, J_yw, J_zw)), so the tree adds no spurious spin/yaw coupling; J_xw enters
  only through the normal-force equation, as in the seed.

Measured (2 shared cores, reference scene at 200 km/h, full Polach wheel/rail model):
- cross-check tolerances are met at h = 5 ms (the largest step the 200 Hz output allows): floor RMS
  within 3e-5, carbody/y correlation 0.99999999 against the reference at 1 ms; eigenvalues agree
  to 1e-8; hunting limit cycle at 300 km/h within 0.4 % (amplitude) and 0.02 % (frequency);
- RTF 1.2 at 5 ms (0.27 at 1 ms): below the issue's goal of 20. The cost is not the wheel/rail
  callback (14 us per call, one per stage) but Exudyn's connectors on kinematic-tree markers:
  ~44 us per connector evaluation on this 21-link tree (16 connectors: ~0.7 ms per stage),
  ~9 us on 3-link trees, ~2 us between ObjectRigidBody markers. Rigid bodies would need 42
  coordinates with 21 eliminated CoordinateConstraints (1st order in h, EXUDYN.md; with
  eliminateConstraints=False the explicit solver ignores them) and an Rxyz spin angle that locks
  at 90 deg; the tree is kept for exactness (4th order, real spin, 21 DOFs).

Floor accelerations come from ``SensorKinematicTree`` acceleration sensors on the carbody link.
Runs proceed in chunks of ``chunk_seconds`` (progress, live output, Ctrl-C, divergence checks)
with the state carried over between ``SolveDynamic`` calls.
"""
from __future__ import annotations

import math
import time
from typing import Callable

import exudyn as exu
import numpy as np
from exudyn import itemInterface as ei
from exudyn.solver import SolveDynamic

from ..model import N_STATE, Model
from ..results import RunResult, build_channels, floor_points
from . import reference
from ._exudyn_loads import N_LOAD, N_TREE, TREE_OF_Q, TREE_SPIN, loads_history, tree_wheelrail_forces

ENGINE = "exudyn"
NQ = 17
BODY_CARBODY, BODY_BOGIE1, BODY_BOGIE2 = 0, 1, 2
LINK_CARBODY = 2  # the carbody's roll link carries its mass, markers and floor sensors


class UnsupportedScene(Exception):
    """A scene feature the Exudyn engine does not implement (the run ends with this message)."""


def check_supported(model: Model) -> None:
    sim = model.scene.simulation
    if sim.integrator != "rk4":
        raise UnsupportedScene(
            f"simulation.integrator = '{sim.integrator}': the Exudyn engine integrates with Exudyn's "
            "explicit RK44 only (fixed step simulation.step); use integrator: rk4 or engine: reference"
        )


class Vehicle:
    """The assembled Exudyn system of one model, with the handles the engine needs."""

    def __init__(self, model: Model):
        self.model = model
        v, cc, g = model.scene.vehicle, model.contact, model.track
        self.V = model.V
        self.SC = exu.SystemContainer()
        self.mbs = mbs = self.SC.AddSystem()
        self.t_shift = 0.0  # linearisation evaluates at t < 0, i.e. on the design alignment
        self._f = np.zeros(N_TREE)
        self._loads = np.zeros((4, N_LOAD))
        self._zeta = np.zeros(4)
        self.load_args = (model.V, cc, g.z0, g.z1, g.z2, g.dx, model.offsets, v.k_yb, v.c_yb, v.h_b1, v.a_b)

        # heights above rail of the CoMs: wheelset axle r0, bogie r0 + h_b1, carbody + h_b2 + h_c
        z_w = cc.r0
        z_b = z_w + v.h_b1
        z_c = z_b + v.h_b2 + v.h_c
        x_bogie = (v.a_c, -v.a_c)
        x_ws = (v.a_c + v.a_b, v.a_c - v.a_b, -v.a_c + v.a_b, -v.a_c - v.a_b)
        J = exu.JointType
        bodies = [([0.0, 0.0, z_c], J.RevoluteX, v.m_c, np.diag([v.J_xc, v.J_zc, v.J_zc]))]
        bodies += [([x, 0.0, z_b], J.RevoluteX, v.m_b, np.diag([v.J_xb, v.J_zb, v.J_zb])) for x in x_bogie]
        bodies += [([x, 0.0, z_w], J.RevoluteY, v.m_w, np.diag([v.J_zw, v.J_yw, v.J_zw])) for x in x_ws]
        types, parents, offsets, inertias, masses = [], [], [], [], []
        for base, last, m, inertia in bodies:
            k = len(types)
            types += [J.PrismaticY, J.RevoluteZ, last]
            parents += [-1, k, k + 1]
            offsets += [base, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
            inertias += [np.zeros((3, 3)), np.zeros((3, 3)), inertia]
            masses += [0.0, 0.0, m]
        q0 = np.zeros(N_TREE)
        qt0 = np.zeros(N_TREE)
        q0[TREE_OF_Q] = model.x0[:NQ]
        qt0[TREE_OF_Q] = model.x0[NQ:2 * NQ]
        qt0[TREE_SPIN] = self.V / cc.r0 + model.x0[2 * NQ:]
        self.node = mbs.AddNode(ei.NodeGenericODE2(
            referenceCoordinates=[0.0] * N_TREE, initialCoordinates=list(q0), initialCoordinates_t=list(qt0),
            numberOfODE2Coordinates=N_TREE))
        self.tree = mbs.AddObject(ei.ObjectKinematicTree(
            nodeNumber=self.node, gravity=[0.0, 0.0, -v.g], jointTypes=types, linkParents=parents,
            jointTransformations=exu.Matrix3DList([np.eye(3)] * N_TREE), jointOffsets=exu.Vector3DList(offsets),
            linkInertiasCOM=exu.Matrix3DList(inertias), linkCOMs=exu.Vector3DList([[0.0, 0.0, 0.0]] * N_TREE),
            linkMasses=masses, forceUserFunction=self._wheelrail,
            visualization=ei.VObjectKinematicTree(show=False)))

        def marker(body, local):
            return mbs.AddMarker(ei.MarkerKinematicTreeRigid(objectNumber=self.tree, linkNumber=3 * body + 2,
                                                             localPosition=list(local)))

        def element(m0, m1, k, c, preload=0.0):
            """Spring-damper from marker m0 (lower body) to m1; ``preload`` [N] pushes m1 up, m0 down.
            The preload is the vertical spring's offset (a separate force pair only if k_z = 0:
            loads on tree markers cost as much as a connector)."""
            offset = [0.0, 0.0, preload / k[2] if k[2] > 0.0 else 0.0]
            mbs.AddObject(ei.ObjectConnectorCartesianSpringDamper(
                markerNumbers=[m0, m1], stiffness=list(k), damping=list(c), offset=offset,
                visualization=ei.VObjectConnectorCartesianSpringDamper(show=False)))
            if preload != 0.0 and k[2] <= 0.0:
                mbs.AddLoad(ei.LoadForceVector(markerNumber=m1, loadVector=[0.0, 0.0, preload]))
                mbs.AddLoad(ei.LoadForceVector(markerNumber=m0, loadVector=[0.0, 0.0, -preload]))

        # static loads per element: the weight of everything above it
        q_sec = v.m_c * v.g / 4.0
        q_pri = (v.m_c / 2.0 + v.m_b) * v.g / 4.0
        for i in range(2):
            b = 1 + i
            for side in (1.0, -1.0):
                element(marker(b, [0.0, side * v.b_c, v.h_b2]), marker(BODY_CARBODY, [x_bogie[i], side * v.b_c, -v.h_c]),
                        (v.k_xc, v.k_yc, v.k_zc), (v.c_xc, 0.0, v.c_zc), q_sec)
            element(marker(b, [0.0, 0.0, v.h_b2]), marker(BODY_CARBODY, [x_bogie[i], 0.0, -v.h_c]),
                    (0.0, 0.0, 0.0), (0.0, v.c_yc, 0.0))
            if v.k_phic > 0.0:
                mc = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.node, coordinate=2))
                mb = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.node, coordinate=3 * b + 2))
                mbs.AddObject(ei.ObjectConnectorCoordinateSpringDamper(
                    markerNumbers=[mb, mc], stiffness=v.k_phic, damping=0.0,
                    visualization=ei.VObjectConnectorCoordinateSpringDamper(show=False)))
            for jj in range(2):
                w = 3 + 2 * i + jj
                dxw = x_ws[2 * i + jj] - x_bogie[i]
                for side in (1.0, -1.0):
                    element(marker(w, [0.0, side * v.b_b, 0.0]), marker(b, [dxw, side * v.b_b, -v.h_b1]),
                            (v.k_xb, v.k_yb, v.k_zb), (v.c_xb, v.c_yb, v.c_zb), q_pri)

        h_floor = model.scene.output.floor_height
        self.floor = {
            p: mbs.AddSensor(ei.SensorKinematicTree(objectNumber=self.tree, linkNumber=LINK_CARBODY,
                                                    localPosition=[xp, 0.0, h_floor], storeInternal=True, writeToFile=False,
                                                    outputVariableType=exu.OutputVariableType.Acceleration))
            for p, xp in floor_points(model.scene).items()
        }
        self.s_q = mbs.AddSensor(ei.SensorNode(nodeNumber=self.node, storeInternal=True, writeToFile=False,
                                               outputVariableType=exu.OutputVariableType.Coordinates))
        self.s_qt = mbs.AddSensor(ei.SensorNode(nodeNumber=self.node, storeInternal=True, writeToFile=False,
                                                outputVariableType=exu.OutputVariableType.Coordinates_t))
        mbs.Assemble()

    def _wheelrail(self, mbs, t, itemNumber, q, q_t):
        tree_wheelrail_forces(t + self.t_shift, np.asarray(q), np.asarray(q_t), *self.load_args,
                              self._f, self._loads, self._zeta)
        return self._f

    def settings(self, t0: float, n_steps: int) -> exu.SimulationSettings:
        sim = self.model.scene.simulation
        s = exu.SimulationSettings()
        ti = s.timeIntegration
        ti.startTime = t0
        ti.endTime = t0 + n_steps * sim.step
        ti.numberOfSteps = n_steps
        ti.verboseMode = 0
        ti.explicit.computeEndOfStepAccelerations = True  # the floor sensors need them
        s.solution.file.write = False
        s.solution.sensors.writePeriod = 1.0 / sim.output_rate
        s.show.computationTime = False
        s.show.statistics = False
        return s

    def run(self, t0: float, n_steps: int) -> dict[str, np.ndarray]:
        """Integrate n_steps from t0 (the state of the previous call); the sensor samples."""
        SolveDynamic(self.mbs, self.settings(t0, n_steps), solverType=exu.DynamicSolverType.RK44,
                     updateInitialValues=True, storeSolver=False)
        get = self.mbs.GetSensorStoredData
        out = {"q": get(self.s_q), "qt": get(self.s_qt)}
        out.update({p: get(s) for p, s in self.floor.items()})
        return out


def linearize(model: Model, x: np.ndarray | None = None, eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exudyn's linearised M, K, D in the tree's 21 coordinates about centred running (default)
    or the state ``x`` (reference layout), wheelsets spinning at V/r0 + omega, on the track's
    design alignment (t < 0).

    M is Exudyn's mass matrix; K = -d f/d q and D = -d f/d q' are central differences of Exudyn's
    own ODE2 right-hand side f (inertia, connectors, loads, the wheel/rail user function), with the
    reference Jacobian's step. Not ``exudyn.solver.ComputeLinearizedSystem``: measured here, it
    omits the geometric stiffness of constant loads at moving points, i.e. exactly the spring
    preloads' -m_c g h_c and -g (h_12 m_c/2 + h_b1 m_b) roll terms (its K is too stiff by 433.6
    kN m/rad in carbody roll), though Exudyn's nonlinear equations contain them.
    """
    veh = Vehicle(model if x is None else _with_initial(model, x))
    veh.t_shift = -1.0 - 10.0 * model.offsets[-1] / model.V
    mbs = veh.mbs
    solver = exu.MainSolverExplicit()
    s = veh.settings(0.0, 1)
    s.timeIntegration.solverType = exu.DynamicSolverType.RK44
    solver.InitializeSolver(mbs, s)
    cur = exu.ConfigurationType.Current
    q0 = np.array(mbs.systemData.GetODE2Coordinates(cur))
    v0 = np.array(mbs.systemData.GetODE2Coordinates_t(cur))

    def f(q, v):
        mbs.systemData.SetODE2Coordinates(list(q), cur)
        mbs.systemData.SetODE2Coordinates_t(list(v), cur)
        solver.ComputeODE2RHS(mbs)
        return np.array(solver.GetSystemResidual())

    K = np.empty((N_TREE, N_TREE))
    D = np.empty((N_TREE, N_TREE))
    for i in range(N_TREE):
        e = np.zeros(N_TREE)
        e[i] = eps * max(1.0, abs(q0[i]))
        K[:, i] = -(f(q0 + e, v0) - f(q0 - e, v0)) / (2 * e[i])
        e[i] = eps * max(1.0, abs(v0[i]))
        D[:, i] = -(f(q0, v0 + e) - f(q0, v0 - e)) / (2 * e[i])
    mbs.systemData.SetODE2Coordinates(list(q0), cur)
    mbs.systemData.SetODE2Coordinates_t(list(v0), cur)
    solver.ComputeMassMatrix(mbs)
    M = np.array(solver.GetSystemMassMatrix())
    return M, K, D


def _with_initial(model: Model, x: np.ndarray) -> Model:
    from dataclasses import replace

    return replace(model, x0=np.asarray(x, dtype=float))


def state_matrix(model: Model) -> np.ndarray:
    """The linearised first-order system in the reference engine's 38 states [q, q', omega]:
    the spin angles are dropped (nothing depends on them, their K columns are zero)."""
    M, K, D = linearize(model)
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
    t = samples["q"][:, 0]
    q_tree = samples["q"][:, 1:]
    qt_tree = samples["qt"][:, 1:]
    n = t.size
    loads = np.zeros((n, 4, N_LOAD))
    zeta = np.zeros((n, 4))
    veh_args = _load_args(model)
    if n:
        loads_history(np.ascontiguousarray(t), np.ascontiguousarray(q_tree), np.ascontiguousarray(qt_tree),
                      *veh_args, loads, zeta)
    q = q_tree[:, TREE_OF_Q]
    omega = qt_tree[:, TREE_SPIN] - model.V / model.contact.r0
    floor = {p: samples[p][:, 2] for p in floor_points(model.scene)}  # global y component
    channels = build_channels(model.scene, q, omega, floor, loads, zeta)
    return RunResult(t=t, channels=channels, status=status, message=message, wall_time_s=wall, engine=ENGINE)


def _load_args(model: Model) -> tuple:
    v, g = model.scene.vehicle, model.track
    return (model.V, model.contact, g.z0, g.z1, g.z2, g.dx, model.offsets, v.k_yb, v.c_yb, v.h_b1, v.a_b)


def _first_failure(model: Model, samples: dict) -> tuple[int, int]:
    """(row, status) of the first non-finite or derailed sample, (-1, OK) if none."""
    q = samples["q"][:, 1:]
    bad = ~np.all(np.isfinite(q), axis=1) | ~np.all(np.isfinite(samples["qt"][:, 1:]), axis=1)
    for p in floor_points(model.scene):
        bad |= ~np.all(np.isfinite(samples[p][:, 1:]), axis=1)
    t = samples["q"][:, 0]
    zeta = np.zeros((t.size, 4))
    for r in range(t.size):
        for j in range(4):
            zeta[r, j] = _zeta(model, t[r], j)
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


def _zeta(model: Model, t: float, j: int) -> float:
    from ..physics.track import alignment_at

    g = model.track
    return alignment_at(model.V * t - model.offsets[j], g.z0, g.z1, g.z2, g.dx)[0]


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
    veh = Vehicle(model)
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
    res.info["formulation"] = "ObjectKinematicTree, 21 minimal coordinates, RK44"
    return res
