"""The Exudyn engine: the seed's vehicle (sec. 2, eqs 3.1-3.3) as an Exudyn multibody system.

Only this module and its ``_exudyn_*`` helpers import Exudyn. The wheel/rail loads come from the
assembled model's kernel, the one the reference engine's right-hand side calls
(:func:`mbsrail.model.rhs.wheelrail` with the speed law and the track look-up, through
:mod:`._exudyn_loads` and an index table); inertia, the suspension elements (the model's list),
gravity, the integrator (explicit RK44 at ``simulation.step``) and the sensors are Exudyn's.
Two formulations (``simulation.exudyn_formulation``): 'rigid' (:mod:`._exudyn_rigid`, rigid
bodies with force-free locked coordinates, the fast default) and 'tree' (:mod:`._exudyn_tree`,
one kinematic tree with the 21 minimal coordinates, the exact reference). The design choices,
the measured costs and what was tried and rejected are in the README (sections "Engines" and
"Speed").
"""
from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np

from mbsrail.core.results import Status
from mbsrail.engines._exudyn_common import ExudynVehicle
from mbsrail.engines._exudyn_loads import tree_layout
from mbsrail.engines._exudyn_rigid import RigidVehicle
from mbsrail.engines._exudyn_route import RouteTreeVehicle
from mbsrail.engines._exudyn_tree import TreeVehicle
from mbsrail.engines.base import EngineFunctions, Failure, Samples, step_limit_over_speeds, steps_of
from mbsrail.model import Model
from mbsrail.model.linear import LinearModel
from mbsrail.physics.speed import evaluate as speed_evaluate
from mbsrail.scene.schema import SceneError

NAME = "exudyn"
FORMULATIONS: dict[str, type[ExudynVehicle]] = {"tree": TreeVehicle, "rigid": RigidVehicle}


def check_supported(model: Model) -> None:
    sim = model.run
    if model.curved and model.cant_pivot != "centreline":
        raise SceneError("track.route.cant_pivot = 'inner_rail': the Exudyn engine turns the cant about the "
                         "centreline only (the inner-rail pivot raises the centreline, a vertical motion the "
                         "lateral model does not have); use cant_pivot: centreline or simulation.engine: reference")
    if sim.integrator != "rk4":
        raise SceneError(
            f"simulation.integrator = '{sim.integrator}': the Exudyn engine integrates with Exudyn's "
            "explicit RK44 only (fixed step simulation.step); use integrator: rk4 or engine: reference"
        )


def build_vehicle(model: Model, formulation: str | None = None) -> ExudynVehicle:
    """The assembled Exudyn system of the formulation the scene selects (or ``formulation``); on
    a curved route always the route tree (:mod:`._exudyn_route`), the bodies moving along the
    curve in inertial coordinates."""
    if model.curved:
        return RouteTreeVehicle(model)
    return FORMULATIONS[formulation or model.run.exudyn_formulation](model)


def linearize_tree(model: Model, x: np.ndarray | None = None, eps: float = 1e-7,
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
    veh.t_shift = -1.0 - 10.0 * model.offsets[-1] / model.law.v[0]  # every wheelset before the track's start
    return veh.linearize(eps)


def _with_initial(model: Model, x: np.ndarray) -> Model:
    return replace(model, x0=np.asarray(x, dtype=float))


def state_matrix(model: Model, formulation: str | None = None) -> np.ndarray:
    """The linearised first-order system in the reference engine's 38 states [q, q', omega]:
    the spin angles are dropped (nothing depends on them, their K columns are zero)."""
    M, K, D = linearize_tree(model, formulation=formulation)
    Minv = np.linalg.inv(M)
    A_q = -Minv @ K
    A_v = -Minv @ D
    n, n_state = model.layout.n_dof, model.layout.n_state
    tree = tree_layout(model.layout)
    A = np.zeros((n_state, n_state))
    idx_v = _tree_to_ours(model)  # velocity-like tree coordinates -> [q', omega]
    A[:n, n:2 * n] = np.eye(n)
    rows = np.arange(n, n_state)
    A[np.ix_(rows, np.arange(n))] = A_q[np.ix_(idx_v, tree.of_q)]
    A[np.ix_(rows, np.arange(n, n_state))] = A_v[np.ix_(idx_v, idx_v)]
    return A


def _tree_to_ours(model: Model) -> np.ndarray:
    """Tree-layout index of each coordinate [q (17), theta (4)] of :mod:`mbsrail.model.linear`."""
    tree = tree_layout(model.layout)
    return np.concatenate([tree.of_q, tree.spin])


def linearize(model: Model) -> LinearModel:
    """Exudyn's own linearisation (see :func:`linearize_tree`) in the 21 coordinates [q, theta].
    The alignment input matrices are not derived from Exudyn (``E`` is None)."""
    M, K, D = linearize_tree(model)
    idx = _tree_to_ours(model)
    M, K, D = (X[np.ix_(idx, idx)] for X in (M, K, D))
    return LinearModel(speed_kmh=model.run.speed_kmh, engine=NAME, M=M, C=D, K=K, A=state_matrix(model),
                       info={"formulation": model.run.exudyn_formulation}, layout=model.layout)


def stability(model: Model) -> dict:
    """RK44 step limit from Exudyn's own linearisation (the same stability polynomial as RK4;
    :func:`mbsrail.engines.base.step_limit_over_speeds`)."""
    return step_limit_over_speeds(model, state_matrix)


class ExudynStepper:
    """Chunks of ``SolveDynamic`` with the state carried over; samples on the output grid."""

    def __init__(self, model: Model) -> None:
        self.model = model
        self.h, self.every, self.n_steps = steps_of(model)
        self.veh = build_vehicle(model)
        self.done = 0
        self.tree = tree_layout(model.layout)  # every formulation reports its samples in the tree layout

        self.info: dict = {"formulation": f"{self.veh.formulation}: {self.veh.description}",
                           "exudyn_module": "exudynFast" if getattr(sys, "exudynFast", False) else "exudyn"}

    def _samples(self, raw: dict) -> Samples:
        # Exudyn's sensor times accumulate step by step; put them on the exact output grid, the
        # reference engine's k * (1 / output_rate), so both engines' time columns are identical
        model = self.model
        dt_out = self.every * self.h
        t = np.rint(raw["q"][:, 0] / dt_out) * dt_out
        q_tree = raw["q"][:, 1:]
        qt_tree = raw["qt"][:, 1:]
        loads, zeta, floor = self.veh.history(t, raw)
        V = speed_evaluate(model.law, t)[1]
        return Samples(t=t, q=q_tree[:, self.tree.of_q], omega=qt_tree[:, self.tree.spin] - V[:, None] / model.contact.r0,
                       floor=floor, loads=loads, zeta=zeta, layout=model.layout)

    def advance(self, n_steps: int) -> tuple[Samples, Failure | None]:
        t0 = self.done * self.h
        try:
            with np.errstate(all="ignore"):
                raw = self.veh.run(t0, n_steps)
        except Exception as exc:  # Exudyn reports a failed step, or Ctrl-C inside a callback, as an exception
            if "KeyboardInterrupt" in repr(exc):
                raise KeyboardInterrupt from None
            return Samples.empty(self.model.layout), Failure(Status.DIVERGED, t0, detail=f"Exudyn: {exc}")
        if self.done:  # the first sample of a chunk repeats the last one of the previous chunk
            raw = {k: v[1:] for k, v in raw.items()}
        self.done += n_steps
        self.info["steps"] = self.done
        return self._samples(raw), None


def start(model: Model) -> ExudynStepper:
    return ExudynStepper(model)


ENGINE = EngineFunctions(NAME, check_supported, stability, start, linearize)
simulate = ENGINE.simulate
