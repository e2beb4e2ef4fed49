"""What both Exudyn formulations share: the assembled model's bodies and suspension elements
(:mod:`mbsrail.physics.suspension`, the same that give the reference engine's K and C), the
wheel/rail user function (:mod:`._exudyn_loads`), the solver settings, the chunked
run with sensor read-out in the common tree layout, and the linearisation of Exudyn's own ODE2
right-hand side. Each formulation (:mod:`._exudyn_tree`, :mod:`._exudyn_rigid`) only builds its
bodies, markers and wheel/rail user function.
"""
from __future__ import annotations

import contextlib
import io
import os
import sys

# Exudyn's performance notes: the module built without range checks (and with AVX2), chosen by
# sys.exudynFast before the first import. Measured on ref.yaml (tools/profile_exudyn.py, three
# interleaved series on the shared machine): 7-25 % less time per step. It is opt-in
# (MBSRAIL_EXUDYN_FAST=1): its results differ from the regular module's in the last bit, and which
# module a process gets depends on whether Exudyn was imported before, so a default would break
# "same scene and seed, bit-identical results" between a command and a notebook. The module used
# is recorded in every run's engine_info. The import's note goes to stdout, which belongs to the
# commands' output.
if ("exudyn" not in sys.modules and not hasattr(sys, "exudynFast") and "EXUDYN_MODULE" not in os.environ
        and os.environ.get("MBSRAIL_EXUDYN_FAST", "0") == "1"):
    sys.exudynFast = True  # type: ignore[attr-defined]
with contextlib.redirect_stdout(io.StringIO()):
    import exudyn as exu
import numpy as np
from exudyn import itemInterface as ei
from exudyn.solver import SolveDynamic

from mbsrail.core.channels import floor_from_sensor
from mbsrail.core.coordinates import N_LOAD
from mbsrail.engines._exudyn_loads import (
    DOF_SLOTS,
    SPIN,
    WheelRailArgs,
    exudyn_wheelrail,
    loads_history,
    scratch,
    tree_dofs,
    tree_layout,
    wheelrail_args,
)
from mbsrail.model import Model
from mbsrail.physics.suspension import VehicleData


def layout(model: Model) -> VehicleData:
    """The vehicle's bodies and suspension elements (:mod:`mbsrail.physics.suspension`), the
    same from which the reference engine's K and C are assembled. Wheelset inertia is
    (J_xw, J_yw, J_zw); the formulations decide where J_yw (spin) goes."""
    return model.vehicle


def tree_initial(model: Model) -> tuple[np.ndarray, np.ndarray]:
    """Initial (q, q') in the tree layout: the reference state, the spin angles turning at V0/r0 + omega."""
    tree, n = tree_layout(model.layout), model.layout.n_dof
    q0 = np.zeros(tree.n)
    qt0 = np.zeros(tree.n)
    q0[tree.of_q] = model.x0[:n]
    qt0[tree.of_q] = model.x0[n:2 * n]
    qt0[tree.spin] = model.law.v[0] / model.contact.r0 + model.x0[2 * n:]
    return q0, qt0


def compiled_entry(dispatcher, *args):
    """The compiled entry point of a numba dispatcher for these argument types (compiling or
    loading it now), else the dispatcher itself (also when numba is disabled). Measured here: a
    dispatcher call with the 12 wheel/rail arguments (a 29-field NamedTuple among them) spends
    about 4 us resolving types, as much as the wheel/rail arithmetic of all four wheelsets."""
    overloads = getattr(dispatcher, "overloads", None)
    if overloads is None:
        return dispatcher
    dispatcher(*args)
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        return overloads[sig].entry_point
    except (KeyError, AttributeError):
        return dispatcher


def add_kinematic_tree(mbs, vd: VehicleData, q0, qt0, force, base=(), offset=None) -> tuple[int, int, tuple[int, ...]]:
    """(node, object, each body's last link) of one ``ObjectKinematicTree`` over a NodeGenericODE2
    (identity joint transformations, link CoMs at the joints) with the user function ``force``: per
    body of the table the joints ``base`` (each (joint type, link inertia 3x3, link mass), at the
    parent's origin; or ``base(b)``, body b's), then one joint per coordinate of
    :func:`._exudyn_loads.tree_dofs` (the body's DOFs in the canonical order, their joints from
    :data:`._exudyn_loads.DOF_SLOTS`; seed: [PrismaticY (y), RevoluteZ (yaw), RevoluteX (roll) or
    RevoluteY (a wheelset's spin)]) with the body's mass and inertia on its last link, which also
    carries its markers; the first of these at ``offset(b)`` (default: the body's CoM) from the base."""
    types: list = []
    parents: list[int] = []
    offsets: list[list[float]] = []
    inertias: list[np.ndarray] = []
    masses: list[float] = []
    last: list[int] = []
    for b, body in enumerate(vd.layout.table):
        k = len(types)
        joints = base(b) if callable(base) else base
        dofs = tree_dofs(body)
        if not dofs:
            raise ValueError(f"body {body.name!r} has no DOFs: the kinematic tree has no link to carry its mass")
        own = [getattr(exu.JointType, DOF_SLOTS[d].joint) for d in dofs]
        Jx, Jy, Jz = vd.inertia[b]
        if SPIN in dofs:  # the spinning link is axisymmetric: no spurious spin/yaw coupling (J_xw -> 3.19 only)
            Jx = Jz
        types += [j for j, _, _ in joints] + own
        inertias += [i for _, i, _ in joints] + [np.zeros((3, 3))] * (len(own) - 1) + [np.diag([Jx, Jy, Jz])]
        masses += [m for _, _, m in joints] + [0.0] * (len(own) - 1) + [vd.mass[b]]
        n_b = len(joints) + len(own)
        parents += [-1] + [k + i for i in range(n_b - 1)]
        offsets += ([[0.0, 0.0, 0.0]] * len(joints) + [list(offset(b) if offset else vd.com[b])]
                    + [[0.0] * 3] * (len(own) - 1))
        last.append(k + n_b - 1)
    n = len(types)
    node = mbs.AddNode(ei.NodeGenericODE2(referenceCoordinates=[0.0] * n, initialCoordinates=list(q0),
                                          initialCoordinates_t=list(qt0), numberOfODE2Coordinates=n))
    tree = mbs.AddObject(ei.ObjectKinematicTree(
        nodeNumber=node, gravity=[0.0, 0.0, -vd.g], jointTypes=types, linkParents=parents,
        # Exudyn's stubs give Matrix3DList/Vector3DList no initialiser argument; the bindings take a list
        jointTransformations=exu.Matrix3DList([np.eye(3)] * n),  # type: ignore[call-arg]
        jointOffsets=exu.Vector3DList(offsets),  # type: ignore[call-arg]
        linkInertiasCOM=exu.Matrix3DList(inertias),  # type: ignore[call-arg]
        linkCOMs=exu.Vector3DList([[0.0, 0.0, 0.0]] * n),  # type: ignore[call-arg]
        linkMasses=masses, forceUserFunction=force, visualization=ei.VObjectKinematicTree(show=False)))
    return node, tree, tuple(last)


class ExudynVehicle:
    """Base of an assembled Exudyn system. A formulation sets ``tree_index`` (the global ODE2
    index of each of the 21 tree-layout coordinates), ``floor`` (point -> acceleration sensor)
    and implements :meth:`_states` (sensor samples -> [t, q_tree], [t, q'_tree])."""

    formulation = ""
    description = ""

    def __init__(self, model: Model):
        self.model = model
        self.SC = exu.SystemContainer()
        self.mbs = self.SC.AddSystem()
        self.t_shift = 0.0  # linearisation evaluates at t < 0, i.e. on the design alignment
        self.coords = tree_layout(model.layout)  # the tree layout of the model's body table
        self.tree_index = np.arange(self.coords.n)
        self.floor: dict[str, int] = {}
        self._history: tuple | None = None  # the kernel's arguments and work arrays for history()

    def wheelrail_function(self, coord: dict[str, int], n_coords: int):
        """The user function (mbs, t, itemNumber, q, q_t) -> forces of a wheel/rail object whose
        ``n_coords`` coordinates are named by ``coord`` (see :func:`._exudyn_loads.wheelrail_args`).
        It calls ``self._kernel`` (the compiled :func:`._exudyn_loads.exudyn_wheelrail`), looked up
        at each call so that tools/profile_exudyn.py can time it."""
        args: WheelRailArgs = wheelrail_args(self.model, coord)
        work = scratch(n_coords, self.model.layout.n_wheelsets)
        z = np.zeros(n_coords)
        self._kernel = compiled_entry(exudyn_wheelrail, 0.0, z, z, args, work)

        def user_function(mbs, t, itemNumber, q, q_t):
            self._kernel(t + self.t_shift, np.asarray(q), np.asarray(q_t), args, work)
            return work.f

        return user_function

    def sensor(self, **kw) -> int:
        """An internally stored sensor of type ``kind`` (an ``exudyn.itemInterface`` class name)."""
        kind = kw.pop("kind")
        return self.mbs.AddSensor(getattr(ei, kind)(storeInternal=True, writeToFile=False, **kw))

    def settings(self, t0: float, n_steps: int) -> exu.SimulationSettings:
        sim = self.model.run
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
        self.tune(s)
        return s

    def tune(self, s: exu.SimulationSettings) -> None:
        """Formulation-specific solver settings."""

    def _states(self) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def history(self, t: np.ndarray, raw: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, dict]:
        """(loads, zeta, floor accelerations) at the output samples ``t`` of a chunk's sensor
        samples ``raw`` (:meth:`run`, rows already on ``t``): the wheel/rail kernel again on the
        tree-layout states, the floor channels from the floor sensors (:func:`floor_from_sensor`)."""
        model = self.model
        nw = model.layout.n_wheelsets
        loads = np.zeros((t.size, nw, N_LOAD))
        zeta = np.zeros((t.size, nw))
        if t.size:
            if self._history is None:
                self._history = (wheelrail_args(model, self.coords.at), scratch(self.coords.n, nw))
            with np.errstate(all="ignore"):
                loads_history(np.ascontiguousarray(t), np.ascontiguousarray(raw["q"][:, 1:]),
                              np.ascontiguousarray(raw["qt"][:, 1:]), *self._history, loads, zeta)
        return loads, zeta, {k: a for p in model.floor for k, a in floor_from_sensor(p, raw[p]).items()}

    def run(self, t0: float, n_steps: int) -> dict[str, np.ndarray]:
        """Integrate n_steps from t0 (the state of the previous call); the sensor samples as
        {"q": [t, q_tree], "qt": [t, q'_tree], floor point: [t, a_x, a_y, a_z]}."""
        SolveDynamic(self.mbs, self.settings(t0, n_steps), solverType=exu.DynamicSolverType.RK44,
                     updateInitialValues=True, storeSolver=False)
        q, qt = self._states()
        out: dict[str, np.ndarray] = {"q": q, "qt": qt}
        # Exudyn's stubs say ArrayLike; the binding returns an ndarray
        out.update({p: self.mbs.GetSensorStoredData(s) for p, s in self.floor.items()})  # type: ignore[misc]
        return out

    def explicit_solver(self) -> exu.MainSolverExplicit:
        """Exudyn's RK44 solver initialised on this system, for evaluating its right-hand side."""
        solver = exu.MainSolverExplicit()
        s = self.settings(0.0, 1)
        s.timeIntegration.solverType = exu.DynamicSolverType.RK44
        solver.InitializeSolver(self.mbs, s)  # type: ignore[call-arg,misc]  # Exudyn's stub lacks the arguments
        return solver

    def linearize(self, eps: float = 1e-7) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M, K = -df/dq, D = -df/dq' in the 21 tree-layout coordinates (central differences of
        Exudyn's ODE2 right-hand side f; M from Exudyn's mass matrix). Constrained coordinates
        stay at their values: their rows and columns are dropped."""
        mbs = self.mbs
        solver = self.explicit_solver()
        cur = exu.ConfigurationType.Current
        q0 = np.array(mbs.systemData.GetODE2Coordinates(cur))
        v0 = np.array(mbs.systemData.GetODE2Coordinates_t(cur))
        idx = self.tree_index

        def f(q, v):
            mbs.systemData.SetODE2Coordinates(list(q), cur)
            mbs.systemData.SetODE2Coordinates_t(list(v), cur)
            # Exudyn's bundled stub lacks the binding's mbs argument and types the residual as an attribute
            solver.ComputeODE2RHS(mbs)  # type: ignore[call-arg, misc]
            return np.array(solver.GetSystemResidual())[idx]  # type: ignore[misc]

        n = idx.size
        K = np.empty((n, n))
        D = np.empty((n, n))
        for col, i in enumerate(idx):
            e = np.zeros(q0.size)
            e[i] = eps * max(1.0, abs(q0[i]))
            K[:, col] = -(f(q0 + e, v0) - f(q0 - e, v0)) / (2 * e[i])
            e[i] = eps * max(1.0, abs(v0[i]))
            D[:, col] = -(f(q0, v0 + e) - f(q0, v0 - e)) / (2 * e[i])
        mbs.systemData.SetODE2Coordinates(list(q0), cur)
        mbs.systemData.SetODE2Coordinates_t(list(v0), cur)
        solver.ComputeMassMatrix(mbs)
        M = np.array(solver.GetSystemMassMatrix())[np.ix_(idx, idx)]  # type: ignore[misc]  # stub: an attribute, binding: a method
        return M, K, D
