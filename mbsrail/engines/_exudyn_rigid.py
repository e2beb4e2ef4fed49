"""The Exudyn engine's rigid-body formulation (``simulation.exudyn_formulation: rigid``): ordinary
Exudyn rigid bodies and spring-damper connectors, the model's DOFs left free and the others
locked by CoordinateConstraints that carry no force. Design notes and measurements:
:mod:`mbsrail.engines.exudyn_engine`.

Which node a body gets and which of its coordinates are locked derive from its DOFs
(``Body.dofs``, through :data:`._exudyn_loads.DOF_SLOTS`): a body whose DOFs lie within x, y,
alpha is planar (``NodeRigidBody2D``), any other 3D (``NodeRigidBodyRxyz``); the node's
coordinates not among its DOFs are locked. For the seed's body table that gives:

Bodies and coordinates (34, of which 13 locked: the seed's 21 DOFs, mapped by ``tree_index``):
- carbody and bogies: ``ObjectRigidBody`` on ``NodeRigidBodyRxyz`` [x, y, z, roll, pitch, yaw] at
  their CoMs, x, z and pitch locked (9 constraints);
- wheelsets: ``ObjectRigidBody2D`` on ``NodeRigidBody2D`` [x, y, yaw] (mass m_w, yaw inertia
  J_zw) in the horizontal plane; x locked (4 constraints). A planar body has no z, roll or
  pitch: the seed's wheelset roll and bounce are kinematic (the rail carries the vertical loads,
  the roll enters only the normal-force equation), so they are absent instead of constrained;
- spin: four coordinates (two ``NodePoint2D`` with ``ObjectMassPoint2D`` of "mass" J_yw, one
  coordinate per wheelset), the spin angles turning at V/r0 + omega, driven by M_spin.
Gravity acts on the three 3D bodies; with the spring preloads (the weight above each element)
their locked coordinates are in static equilibrium, so no constraint carries a first-order force.
That matters: Exudyn's explicit RK44 eliminates CoordinateConstraints by resetting the locked
coordinates around each stage, which costs its 4th order in proportion to the force on them
(measured, see the engine's docstring).

Wheel/rail loads: one ``ObjectGenericODE2`` over the wheelset, bogie and spin nodes (no mass,
only a ``forceUserFunction``) calls the shared numba code once per right-hand side for all four
wheelsets: F_y on y, M_z (with the explicit gyroscopic moment) on yaw, M_spin on the spin angle.
"""
from __future__ import annotations

from mbsrail.engines import _exudyn_common  # noqa: F401  (first: it selects Exudyn's compiled module)

# isort: split
import exudyn as exu
import numpy as np
from exudyn import itemInterface as ei

from mbsrail.core.coordinates import Body, Layout
from mbsrail.engines._exudyn_common import ExudynVehicle, layout, tree_initial
from mbsrail.engines._exudyn_loads import DOF_SLOTS, SPIN, tree_dofs
from mbsrail.model import Model


def _node_dofs(slot: str) -> tuple[str, ...]:
    at = {getattr(s, slot): d for d, s in DOF_SLOTS.items() if getattr(s, slot) is not None}
    return tuple(at[i] for i in range(len(at)))


RIGID_DOF = _node_dofs("rigid")  # NodeRigidBodyRxyz's coordinates by DOF name: x, y, z, phi, pitch, alpha
PLANAR_DOF = _node_dofs("planar")  # NodeRigidBody2D's: x, y, alpha
WHEELSETS_PER_SPIN_NODE = 2  # a NodePoint2D holds two spin coordinates


def is_planar(body: Body) -> bool:
    """A body whose DOFs all lie in the horizontal plane (x, y, alpha; the seed's wheelsets) goes
    on a NodeRigidBody2D, any other on a NodeRigidBodyRxyz."""
    return all(d in PLANAR_DOF for d in tree_dofs(body) if d != SPIN)


def node_dofs(body: Body) -> tuple[str, ...]:
    """The DOF names of body ``body``'s node coordinates, in node order."""
    return PLANAR_DOF if is_planar(body) else RIGID_DOF


def locked(body: Body) -> tuple[int, ...]:
    """The coordinates of body ``body``'s node that are not among its DOFs: locked by a force-free
    constraint (seed: x, z, pitch of the carbody and bogies, x of the planar wheelsets)."""
    return tuple(c for c, d in enumerate(node_dofs(body)) if d not in body.dofs)


def wheelset_parents(lay: Layout) -> list[str]:
    """The bodies carrying wheelsets (the bogies; the carbody of a two-axle vehicle), in table order."""
    parents = {lay.body[w].parent for w in lay.wheelsets}
    return [b for b in lay.bodies if b in parents]


def wheelrail_coords(lay: Layout) -> dict[str, int]:
    """The wheel/rail object's coordinates by name: its nodes are [the wheelsets (the seed's planar),
    their parents (the seed's 3D, whose roll the normal-force equation reads), the spin nodes], in
    body-table order."""
    names = [f"{w}/{d}" for w in lay.wheelsets for d in node_dofs(lay.body[w])]
    names += [f"{b}/{d}" for b in wheelset_parents(lay) for d in node_dofs(lay.body[b])]
    names += [f"{w}/{SPIN}" for w in lay.wheelsets]
    return {n: i for i, n in enumerate(names)}



class RigidVehicle(ExudynVehicle):
    formulation = "rigid"

    def __init__(self, model: Model):
        super().__init__(model)
        mbs = self.mbs
        lay = layout(model)
        table, coord, n_tree = lay.layout.table, self.coords.at, self.coords.n
        wheelsets, bodies = lay.layout.wheelsets, lay.layout.bodies
        n2 = sum(is_planar(body) for body in table)
        self.description = (f"{len(table) - n2} ObjectRigidBody (Rxyz) + {n2} ObjectRigidBody2D (planar) + spin, "
                            f"{sum(len(locked(body)) for body in table)} force-free CoordinateConstraints, RK44")
        q0, qt0 = tree_initial(model)
        ground = mbs.AddNode(ei.NodePointGround())
        m_ground = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=ground, coordinate=0))
        self.nodes, self.bodies = [], []

        def lock(node, coordinates):
            for c in coordinates:
                m = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=node, coordinate=c))
                mbs.AddObject(ei.ObjectConnectorCoordinate(markerNumbers=[m_ground, m],
                                                           visualization=ei.VObjectConnectorCoordinate(show=False)))

        # each tree-layout coordinate's (node, coordinate of that node): the bodies on their nodes
        # (NodeRigidBodyRxyz or, planar, NodeRigidBody2D), the spins two per NodePoint2D
        n_bodies = len(table)
        self.node_coord: dict[str, tuple[int, int]] = {}
        for b, body in enumerate(table):
            for d in tree_dofs(body):
                if d == SPIN:
                    j = wheelsets.index(body.name)
                    self.node_coord[f"{body.name}/{d}"] = (n_bodies + j // WHEELSETS_PER_SPIN_NODE,
                                                           j % WHEELSETS_PER_SPIN_NODE)
                else:
                    self.node_coord[f"{body.name}/{d}"] = (b, node_dofs(body).index(d))
        n_spin = -(-len(wheelsets) // WHEELSETS_PER_SPIN_NODE)
        init = [np.zeros(len(node_dofs(body))) for body in table]
        init += [np.zeros(WHEELSETS_PER_SPIN_NODE) for _ in range(n_spin)]
        init_t = [a.copy() for a in init]
        for name, (node, c) in self.node_coord.items():
            init[node][c] = q0[coord[name]]
            init_t[node][c] = qt0[coord[name]]
        for b, body in enumerate(table):
            Jx, Jy, Jz = lay.inertia[b]
            if not is_planar(body):
                node = mbs.AddNode(ei.NodeRigidBodyRxyz(
                    referenceCoordinates=list(lay.com[b]) + [0.0] * 3, initialCoordinates=list(init[b]),
                    initialVelocities=list(init_t[b]), visualization=ei.VNodeRigidBodyRxyz(show=False)))
                body_item = mbs.AddObject(ei.ObjectRigidBody(
                    mass=lay.mass[b], inertia=[Jx, Jy, Jz, 0.0, 0.0, 0.0], nodeNumber=node,
                    visualization=ei.VObjectRigidBody(show=False)))
                mbs.AddLoad(ei.LoadMassProportional(
                    markerNumber=mbs.AddMarker(ei.MarkerBodyMass(bodyNumber=body_item)), loadVector=[0.0, 0.0, -lay.g]))
                lock(node, locked(body))
            else:
                node = mbs.AddNode(ei.NodeRigidBody2D(
                    referenceCoordinates=[lay.com[b][0], 0.0, 0.0], initialCoordinates=list(init[b]),
                    initialVelocities=list(init_t[b]), visualization=ei.VNodeRigidBody2D(show=False)))
                body_item = mbs.AddObject(ei.ObjectRigidBody2D(mass=lay.mass[b], inertia=Jz, nodeNumber=node,
                                                               visualization=ei.VObjectRigidBody2D(show=False)))
                lock(node, locked(body))
            self.nodes.append(node)
            self.bodies.append(body_item)
        self.spin = [mbs.AddNode(ei.NodePoint2D(referenceCoordinates=[0.0, 0.0], initialCoordinates=[0.0, 0.0],
                                                initialVelocities=list(init_t[n_bodies + k]),
                                                visualization=ei.VNodePoint2D(show=False))) for k in range(n_spin)]
        for n in self.spin:
            mbs.AddObject(ei.ObjectMassPoint2D(mass=model.contact.J_yw, nodeNumber=n,
                                               visualization=ei.VObjectMassPoint2D(show=False)))

        def marker(b, local):
            # the planar bodies (the wheelsets) lie in z = 0: their attachment points are at their
            # CoM's height (a wheelset's: axle height z = r0)
            z = lay.com[b][2] if is_planar(table[b]) else 0.0
            return mbs.AddMarker(ei.MarkerBodyRigid(bodyNumber=self.bodies[b],
                                                    localPosition=[local[0], local[1], local[2] + z]))

        for e in lay.elements:
            mbs.AddObject(ei.ObjectConnectorCartesianSpringDamper(
                markerNumbers=[marker(e.b0, e.local0), marker(e.b1, e.local1)], stiffness=list(e.k),
                damping=list(e.c), offset=e.offset, visualization=ei.VObjectConnectorCartesianSpringDamper(show=False)))
        for bar in lay.roll_bars:
            b, c = bar.b0, bar.b1
            mb = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[b], coordinate=node_dofs(table[b]).index("phi")))
            mc = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.nodes[c], coordinate=node_dofs(table[c]).index("phi")))
            mbs.AddObject(ei.ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[mb, mc], stiffness=bar.k, damping=0.0,
                visualization=ei.VObjectConnectorCoordinateSpringDamper(show=False)))

        wr = wheelrail_coords(lay.layout)
        self._wheelrail = self.wheelrail_function(wr, len(wr))
        ws_nodes = [self.nodes[bodies.index(w)] for w in wheelsets]
        bogie_nodes = [self.nodes[bodies.index(b)] for b in wheelset_parents(lay.layout)]
        mbs.AddObject(ei.ObjectGenericODE2(nodeNumbers=ws_nodes + bogie_nodes + self.spin,
                                           forceUserFunction=self._wheelrail,
                                           visualization=ei.VObjectGenericODE2(show=False)))

        h_floor = model.run.floor_height
        ovt = exu.OutputVariableType
        self.floor = {p: self.sensor(kind="SensorBody", bodyNumber=self.bodies[bodies.index("carbody")],
                                     localPosition=[xp, 0.0, h_floor],
                                     outputVariableType=ovt.Acceleration)
                      for p, xp in model.floor.items()}
        state_nodes = self.nodes + self.spin
        self.s_q = [self.sensor(kind="SensorNode", nodeNumber=n, outputVariableType=ovt.Coordinates)
                    for n in state_nodes]
        self.s_qt = [self.sensor(kind="SensorNode", nodeNumber=n, outputVariableType=ovt.Coordinates_t)
                     for n in state_nodes]
        mbs.Assemble()
        # the global ODE2 index of each tree-layout coordinate (known after Assemble)
        state_nodes = self.nodes + self.spin
        tree_index = np.zeros(n_tree, dtype=np.int64)
        for name, (node, c) in self.node_coord.items():
            tree_index[coord[name]] = mbs.GetNodeODE2Index(state_nodes[node]) + c
        self.tree_index = tree_index

    def _states(self):
        out = []
        for sensors in (self.s_q, self.s_qt):
            data = [np.asarray(self.mbs.GetSensorStoredData(s)) for s in sensors]
            x = np.empty((data[0].shape[0], self.coords.n + 1))
            x[:, 0] = data[0][:, 0]
            for name, (node, c) in self.node_coord.items():
                x[:, 1 + self.coords.at[name]] = data[node][:, 1 + c]
            out.append(x)
        return out[0], out[1]
