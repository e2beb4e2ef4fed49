"""The Exudyn engine on curved track (any scene with a curved ``track.route``): one
``ObjectKinematicTree`` whose bodies move along the route in inertial coordinates, so that their
headings really turn and every inertial effect of the curve (centrifugal force, gravity in the
cant, the frame's yaw and roll accelerations, the gyroscopic moments of the spinning wheelsets,
the suspension's deflections between bodies at different arc lengths) is Exudyn's own, computed
independently of the reference engine's track-following frame (:mod:`mbsrail.model.rhs`).

Per body a chain of joints from ground:
- the base, prescribed along the route at the body's arc length s_i (:func:`._exudyn_loads.exudyn_route_wheelrail`,
  the large-mass method): PrismaticX and PrismaticY (the centreline's plan-view position,
  :func:`mbsrail.physics.route.pose_at`), RevoluteZ (the heading), RevoluteX at rail level (the
  cant, -phi_t);
- for a body on springs (carbody, bogie) without a DOF z of its own, a free PrismaticZ along the
  canted frame's normal: the heave. The lateral model has no vertical coordinate, and its vertical elements carry their
  preload and the rolls' differences only; a real body rises or sinks on its springs until they
  do. Held at its own rail level, a body would not: on a canted curve a bogie's frame, a versine
  (1 - cos kappa x) / kappa inside the carbody's, lies that times sin(phi_t) above the carbody's
  track plane (15 mm at 300 m with 150 mm cant), and the carbody's rolling about its CoM lifts its
  secondary points; the vertical springs would push with k_z times that, a force that turns with
  the carbody's roll (2.7 % more carbody roll at 300 m, docs/guide/curves.md). The heave carries
  what the base carried along the normal, m (g cos phi_t + V^2 kappa sin phi_t), as a load, and
  :meth:`RouteTreeVehicle.settle_heave` starts it where the springs carry nothing more. A body
  whose table row has a z (a vertical model) has that z take the heave's place, load and settling
  included (:func:`normal_coord`): z is then, like every coordinate of the model, measured from the
  quasi-static state, whose loads the shared kernel carries;
- the body's coordinates of the tree layout in that local track frame (:func:`._exudyn_loads.tree_dofs`),
  for the seed PrismaticY (y, at the CoM's height), RevoluteZ (yaw alpha from the local tangent),
  RevoluteX (roll phi) or, for a wheelset, RevoluteY (spin).
The suspension elements are ``ObjectConnectorRigidBodySpringDamper`` acting in the upper body's
axes (the Cartesian connector of the straight-track formulations acts in global axes, which the
turning headings would mix), the roll bars the same with a roll stiffness. The floor channels are
the carbody's acceleration relative to its track frame, y'' + x_p alpha'' - h phi'' from Exudyn's
coordinate accelerations, as the reference engine reports them.
"""
from __future__ import annotations

from mbsrail.engines import _exudyn_common  # noqa: F401  (first: it selects Exudyn's compiled module)

# isort: split
import exudyn as exu
import numpy as np
from exudyn import itemInterface as ei

from mbsrail.core.channels import floor_channels
from mbsrail.core.coordinates import N_LOAD, Layout
from mbsrail.engines._exudyn_common import ExudynVehicle, add_kinematic_tree, compiled_entry, layout
from mbsrail.engines._exudyn_loads import (
    RouteArgs,
    base_reference,
    exudyn_route_wheelrail,
    route_loads_history,
    route_scratch,
    tree_dofs,
    tree_layout,
    wheelrail_args,
)
from mbsrail.model import Model
from mbsrail.model.rhs import system
from mbsrail.physics.route import pose_table
from mbsrail.physics.speed import evaluate as speed_evaluate

BASE = ("track_x", "track_y", "track_psi", "track_roll")
# the large-mass drive: 1e10 kg (kg m2) against the vehicle's 1e3-1e5, its error decaying at 100 rad/s
# critically damped, fast enough to follow a kink in the cant within about 20 ms (-100 1/s is well inside
# RK44's stability region at the scenes' steps); tools/exudyn_drive_check.py: 4th order kept, no rounding loss up to 1e14
# (the drive's values are the tool's)
DRIVE = np.array([1e10, 100.0, 1.0])
POSE_STEP = 0.5  # m between the plan view's nodes


def has_heave(body) -> bool:
    """A body that rests on springs (carbody, bogie) and has no z of its own gets a free heave
    (module docstring); a wheelset's height is the rails'."""
    return body.kind != "wheelset" and "z" not in body.dofs


def normal_coord(body) -> str | None:
    """The body's coordinate along the canted frame's normal, which carries the weight and the
    centripetal force's normal component as a load and is settled at the start (module docstring):
    its own z if the table gives it one, else its heave; None for a wheelset without z."""
    if "z" in body.dofs:
        return f"{body.name}/z"
    return f"{body.name}/heave" if has_heave(body) else None


def route_coords(lay: Layout) -> tuple[str, ...]:
    """The route tree's coordinates: per body its base, a sprung body's free heave, and its
    coordinates of the tree layout (:func:`._exudyn_loads.tree_dofs`; the seed's three). A body
    with a z of its own has no heave: its z is the heave (two PrismaticZ in a row would make the
    mass matrix singular)."""
    return tuple(f"{b.name}/{d}" for b in lay.table
                 for d in BASE + (("heave",) if has_heave(b) else ()) + tree_dofs(b))


def base_joints(body) -> list[tuple]:
    """(joint type, inertia, mass) of the links from ground to a body's own coordinates: its base,
    driven along the route by the large mass (module docstring), then a sprung body's free heave,
    after the cant: along the canted frame's normal."""
    J, zero, M_big = exu.JointType, np.zeros((3, 3)), float(DRIVE[0])
    driven = [(J.PrismaticX, zero, 0.0), (J.PrismaticY, zero, M_big), (J.RevoluteZ, np.diag([0.0, 0.0, M_big]), 0.0),
              (J.RevoluteX, np.diag([M_big, 0.0, 0.0]), 0.0)]
    return driven + [(J.PrismaticZ, zero, 0.0)] if has_heave(body) else driven


class RouteTreeVehicle(ExudynVehicle):
    formulation = "route tree"
    description = "ObjectKinematicTree along the route, RK44"  # the counts are the model's, set in __init__

    def __init__(self, model: Model):
        super().__init__(model)
        mbs = self.mbs
        lay = layout(model)
        table = lay.layout.table
        names = route_coords(lay.layout)
        self.names = names
        at = {n: i for i, n in enumerate(names)}
        n_coords = len(names)
        free = tree_layout(lay.layout)
        self.free = free
        self.tree_index = np.array([at[n] for n in free.coords])  # the 21 free coordinates
        n_heave = sum(has_heave(b) for b in table)
        self.description = (f"ObjectKinematicTree along the route ({n_coords} coordinates: {free.n + n_heave} free, "
                            f"{n_coords - free.n - n_heave} driven along the route), RK44")
        sy = system(model)
        # the plan view over every arc length a body reaches (linearisation looks before the start)
        X = speed_evaluate(model.law, np.array([-2.0 - 10.0 * model.offsets[-1] / model.law.v[0],
                                                model.run.duration + 1.0]))[0]
        s0, s1 = X[0] + sy.bodies.xs.min() - 20.0, X[1] + sy.bodies.xs.max() + 20.0
        pose = pose_table(model.route, s0, s1, POSE_STEP)
        base = np.array([[at[f"{b.name}/{d}"] for d in BASE] for b in table], dtype=np.int64)
        of_q = np.array([at[n] for n in lay.layout.dof_names], dtype=np.int64)
        heave = np.array([at.get(normal_coord(b) or "", -1) for b in table], dtype=np.int64)
        self.heave = heave[heave >= 0]
        self.args = RouteArgs(wheelrail_args(model, at), sy, pose, base, of_q, DRIVE.copy(), heave)
        self.work = route_scratch(n_coords, sy)
        z = np.zeros(n_coords)
        self._kernel = compiled_entry(exudyn_route_wheelrail, 0.0, z, z, self.args, self.work)
        args, work = self.args, self.work

        def user_function(mbs, t, itemNumber, q, q_t):
            self._kernel(t + self.t_shift, np.asarray(q), np.asarray(q_t), args, work)
            return work.f

        self._wheelrail = user_function
        q0, qt0 = self.initial(model, at, free)

        def base_of(b):
            return base_joints(table[b])

        # last: each body's last link (its mass, markers), after its base and its own joints
        self.node, self.tree, last = add_kinematic_tree(mbs, lay, q0, qt0, self._wheelrail, base_of,
                                                        lambda b: [0.0, 0.0, lay.com[b][2]])

        def marker(body, local):
            return mbs.AddMarker(ei.MarkerKinematicTreeRigid(objectNumber=self.tree, linkNumber=last[body],
                                                             localPosition=list(local)))

        def connector(m0, m1, k6, c6, offset6):
            # forces in marker 0's axes, the displacement of marker 1 from marker 0 expressed there
            mbs.AddObject(ei.ObjectConnectorRigidBodySpringDamper(
                markerNumbers=[m0, m1], stiffness=np.diag(k6), damping=np.diag(c6), offset=list(offset6),
                useIntrinsicFormulation=False, visualization=ei.VObjectConnectorRigidBodySpringDamper(show=False)))

        for e in lay.elements:
            # marker 0 on the upper body: the lower one may be a wheelset, whose link spins (the
            # element's axes would turn with it). No preload offset: in body axes it would turn
            # with the upper body's roll, a follower force the seed's elements (fixed in the track
            # frame) do not have; the weights' roll moments it stands for are a load instead
            # (gravity_stiffness, in the user function), and each body's weight is carried by its base
            connector(marker(e.b1, e.local1), marker(e.b0, e.local0), list(e.k) + [0.0] * 3, list(e.c) + [0.0] * 3,
                      [0.0] * 6)
        for bar in lay.roll_bars:
            connector(marker(bar.b1, (0.0, 0.0, 0.0)), marker(bar.b0, (0.0, 0.0, 0.0)), [0.0] * 3 + [bar.k, 0.0, 0.0],
                      [0.0] * 6, [0.0] * 6)
        ovt = exu.OutputVariableType
        self.s_q = self.sensor(kind="SensorNode", nodeNumber=self.node, outputVariableType=ovt.Coordinates)
        self.s_qt = self.sensor(kind="SensorNode", nodeNumber=self.node, outputVariableType=ovt.Coordinates_t)
        self.s_qtt = self.sensor(kind="SensorNode", nodeNumber=self.node, outputVariableType=ovt.Coordinates_tt)
        self.floor = {}  # the floor channels come from the coordinate accelerations (module docstring)
        mbs.Assemble()
        self.settle_heave()

    def settle_heave(self, iterations: int = 3) -> None:
        """Start the bodies' normal coordinates (:func:`normal_coord`) where their vertical springs
        carry no common-mode force (module docstring): Newton's method on their accelerations from
        Exudyn's own right-hand side and mass matrix, with a finite-difference Jacobian. On
        straight, level track the heave is zero and nothing moves."""
        mbs, idx = self.mbs, self.heave
        solver = self.explicit_solver()
        cur = exu.ConfigurationType.Current

        def heave_acc(q):
            mbs.systemData.SetODE2Coordinates(list(q), cur)
            solver.ComputeODE2RHS(mbs)  # type: ignore[call-arg, misc]
            solver.ComputeMassMatrix(mbs)
            M = np.array(solver.GetSystemMassMatrix())  # type: ignore[misc]
            return np.linalg.solve(M, np.array(solver.GetSystemResidual()))[idx]  # type: ignore[misc]

        q = np.array(mbs.systemData.GetODE2Coordinates(cur))
        for _ in range(iterations):
            a = heave_acc(q)
            if not np.any(np.abs(a) > 1e-9):
                break
            J = np.empty((idx.size, idx.size))
            for c, i in enumerate(idx):
                e = np.zeros(q.size)
                e[i] = 1e-6
                J[:, c] = (heave_acc(q + e) - heave_acc(q - e)) / 2e-6
            q[idx] -= np.linalg.solve(J, a)
        mbs.systemData.SetODE2Coordinates(list(q), cur)
        mbs.systemData.SetODE2Coordinates(list(q), exu.ConfigurationType.Initial)

    def initial(self, model: Model, at: dict, free) -> tuple[np.ndarray, np.ndarray]:
        """Initial coordinates: the scene's state in the free ones, the bases on the route at t = 0."""
        n = model.layout.n_dof
        q0 = np.zeros(len(at))
        qt0 = np.zeros(len(at))
        idx = np.array([at[c] for c in free.coords])
        q_free = np.zeros(free.n)
        qt_free = np.zeros(free.n)
        q_free[free.of_q] = model.x0[:n]
        qt_free[free.of_q] = model.x0[n:2 * n]
        qt_free[free.spin] = model.law.v[0] / model.contact.r0 + model.x0[2 * n:]
        q0[idx], qt0[idx] = q_free, qt_free
        ref, rate = base_reference(0.0, self.args)
        q0[self.args.base.ravel()] = ref.ravel()
        qt0[self.args.base.ravel()] = rate.ravel()
        return q0, qt0

    def _states(self):
        keep = np.concatenate([[0], 1 + self.tree_index])
        return (np.asarray(self.mbs.GetSensorStoredData(self.s_q))[:, keep],
                np.asarray(self.mbs.GetSensorStoredData(self.s_qt))[:, keep])

    def run(self, t0: float, n_steps: int) -> dict[str, np.ndarray]:
        """:meth:`ExudynVehicle.run`, and every coordinate with its rates and accelerations
        ("q_all", "qt_all", "qtt_all": [t, ...]) for :meth:`history`."""
        out = super().run(t0, n_steps)
        for key, sensor in (("q_all", self.s_q), ("qt_all", self.s_qt), ("qtt_all", self.s_qtt)):
            out[key] = np.asarray(self.mbs.GetSensorStoredData(sensor))
        return out

    def history(self, t: np.ndarray, raw: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, dict]:
        """Loads and zeta from the curved-track user function on all coordinates; the floor
        accelerations relative to the carbody's track frame from the coordinate accelerations."""
        q, qt, qtt = (raw[k][:, 1:] for k in ("q_all", "qt_all", "qtt_all"))
        lay = self.model.layout
        loads = np.zeros((t.size, lay.n_wheelsets, N_LOAD))
        zeta = np.zeros((t.size, lay.n_wheelsets))
        if t.size:
            with np.errstate(all="ignore"):
                route_loads_history(np.ascontiguousarray(t), np.ascontiguousarray(q), np.ascontiguousarray(qt),
                                    self.args, route_scratch(q.shape[1], self.args.sy), loads, zeta)
        qdd = qtt[:, self.tree_index][:, self.free.of_q]
        floor = floor_channels(qdd, self.model.floor, self.model.run.floor_height, lay)
        return loads, zeta, floor
