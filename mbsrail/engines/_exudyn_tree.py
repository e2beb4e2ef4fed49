"""The Exudyn engine's kinematic-tree formulation (``simulation.exudyn_formulation: tree``): one
``ObjectKinematicTree`` with the model's DOFs as minimal coordinates, the exact reference among
the Exudyn models (4th order, real wheelset spin). Design notes and measurements:
:mod:`mbsrail.engines.exudyn_engine`.
"""
from __future__ import annotations

import exudyn as exu
from exudyn import itemInterface as ei

from mbsrail.engines._exudyn_common import ExudynVehicle, add_kinematic_tree, layout, tree_initial
from mbsrail.model import Model


class TreeVehicle(ExudynVehicle):
    """The assembled kinematic-tree system of one model. Per body a chain of joints from ground,
    one per coordinate of the body (its DOFs and a wheelset's spin in the canonical order,
    :func:`._exudyn_loads.tree_dofs`), for the seed carbody/bogies [PrismaticY (y), RevoluteZ
    (yaw), RevoluteX (roll)], wheelsets [PrismaticY (y), RevoluteZ (yaw), RevoluteY (spin)]; the
    tree's coordinates are the common tree layout itself."""

    formulation = "tree"
    description = "ObjectKinematicTree, minimal coordinates, RK44"  # the count is the model's, set in __init__

    def __init__(self, model: Model):
        super().__init__(model)
        mbs = self.mbs
        lay = layout(model)
        table, coord, n_tree = lay.layout.table, self.coords.at, self.coords.n
        self.description = f"ObjectKinematicTree, {n_tree} minimal coordinates, RK44"
        # the tree's coordinates are the tree layout
        self._wheelrail = self.wheelrail_function(coord, n_tree)
        q0, qt0 = tree_initial(model)
        self.node, self.tree, last = add_kinematic_tree(mbs, lay, q0, qt0, self._wheelrail)

        def marker(body, local):  # on the body's last link, which carries its mass
            return mbs.AddMarker(ei.MarkerKinematicTreeRigid(objectNumber=self.tree, linkNumber=last[body],
                                                             localPosition=list(local)))

        for e in lay.elements:
            # the preload is the vertical spring's offset (a separate force pair would cost as much
            # as a connector on tree markers); elements without k_z carry none
            mbs.AddObject(ei.ObjectConnectorCartesianSpringDamper(
                markerNumbers=[marker(e.b0, e.local0), marker(e.b1, e.local1)], stiffness=list(e.k),
                damping=list(e.c), offset=e.offset, visualization=ei.VObjectConnectorCartesianSpringDamper(show=False)))
        for bar in lay.roll_bars:
            b, c = bar.b0, bar.b1
            mb = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.node, coordinate=coord[f"{table[b].name}/phi"]))
            mc = mbs.AddMarker(ei.MarkerNodeCoordinate(nodeNumber=self.node, coordinate=coord[f"{table[c].name}/phi"]))
            mbs.AddObject(ei.ObjectConnectorCoordinateSpringDamper(
                markerNumbers=[mb, mc], stiffness=bar.k, damping=0.0,
                visualization=ei.VObjectConnectorCoordinateSpringDamper(show=False)))

        h_floor = model.run.floor_height
        ovt = exu.OutputVariableType
        link_carbody = last[lay.layout.bodies.index("carbody")]  # the link with the carbody's mass, markers and floor sensors
        self.floor = {p: self.sensor(kind="SensorKinematicTree", objectNumber=self.tree, linkNumber=link_carbody,
                                     localPosition=[xp, 0.0, h_floor], outputVariableType=ovt.Acceleration)
                      for p, xp in model.floor.items()}
        self.s_q = self.sensor(kind="SensorNode", nodeNumber=self.node, outputVariableType=ovt.Coordinates)
        self.s_qt = self.sensor(kind="SensorNode", nodeNumber=self.node, outputVariableType=ovt.Coordinates_t)
        mbs.Assemble()

    def _states(self):
        return self.mbs.GetSensorStoredData(self.s_q), self.mbs.GetSensorStoredData(self.s_qt)
