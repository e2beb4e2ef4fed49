"""The Exudyn formulations read a body's free coordinates from the body table (issue 18, "the
model as data"): the tree layout, the kinematic tree's joints, the rigid formulation's nodes and
locked coordinates all derive from ``Body.dofs`` through one canonical order.

The expected orders and sets are written out here by hand; the kinematic tree's joints are
checked against Exudyn's own mass matrix at rest, where a prismatic joint's generalised mass is
the mass of its body and a revolute joint's the body's moment of inertia about that axis.
"""
from __future__ import annotations

from dataclasses import replace

import exudyn as exu
import numpy as np
import pytest

from mbsrail.core.coordinates import SEED_LAYOUT, TWO_AXLE_LAYOUT, Body, Layout
from mbsrail.engines._exudyn_common import add_kinematic_tree
from mbsrail.engines._exudyn_loads import tree_dofs, tree_layout
from mbsrail.engines._exudyn_rigid import PLANAR_DOF, RIGID_DOF, is_planar, locked, node_dofs, wheelrail_coords
from mbsrail.engines._exudyn_route import base_joints, normal_coord, route_coords
from mbsrail.physics.suspension import seed_vehicle, two_axle_vehicle
from mbsrail.scene.schema import Scene

pytestmark = pytest.mark.exudyn

# a two-axle table with vertical DOFs, listed out of order: the carbody with heave and pitch,
# wheelset2 with heave and roll (3D), wheelset1 planar
VERTICAL = (
    Body("carbody", "carbody", ("alpha", "z", "phi", "y", "pitch"), None, (0.0, 0.0)),
    Body("wheelset1", "wheelset", ("alpha", "y"), "carbody", (1.0, 0.0)),
    Body("wheelset2", "wheelset", ("phi", "z", "alpha", "y"), "carbody", (-1.0, 0.0)),
)


def _locked_names(body: Body) -> set[str]:
    return {node_dofs(body)[c] for c in locked(body)}


def test_seed_tree_layout_is_the_former_fixed_order():
    """For the seed's table the canonical order gives [y, alpha, phi] per carbody and bogie and
    [y, alpha, theta] per wheelset, body by body: the order the formulations used to hard-code."""
    for lay in (SEED_LAYOUT, TWO_AXLE_LAYOUT):
        expected = tuple(f"{b.name}/{d}" for b in lay.table
                         for d in (("y", "alpha", "theta") if b.kind == "wheelset" else ("y", "alpha", "phi")))
        assert tree_layout(lay).coords == expected


def test_tree_layout_is_canonical_whatever_the_table_order():
    tree = tree_layout(Layout(VERTICAL))
    assert tree.coords == ("carbody/y", "carbody/z", "carbody/alpha", "carbody/pitch", "carbody/phi",
                           "wheelset1/y", "wheelset1/alpha", "wheelset1/theta",
                           "wheelset2/y", "wheelset2/z", "wheelset2/alpha", "wheelset2/theta", "wheelset2/phi")
    lay = Layout(VERTICAL)
    assert [tree.coords[i] for i in tree.of_q] == list(lay.dof_names)  # each DOF of q finds its own coordinate
    assert [tree.coords[i] for i in tree.spin] == ["wheelset1/theta", "wheelset2/theta"]


def test_rigid_nodes_and_locked_coordinates():
    """The seed: carbody and bogies on 3D nodes with x, z, pitch locked, the wheelsets planar with
    x locked (13 constraints, as test_exudyn counts on the assembled system). A body with z and
    pitch keeps only x locked; a wheelset with z and roll is 3D, its pitch (the spin) locked."""
    assert RIGID_DOF == ("x", "y", "z", "phi", "pitch", "alpha")  # NodeRigidBodyRxyz: position, Tait-Bryan xyz
    assert PLANAR_DOF == ("x", "y", "alpha")  # NodeRigidBody2D
    for body in SEED_LAYOUT.table:
        if body.kind == "wheelset":
            assert is_planar(body) and _locked_names(body) == {"x"}
        else:
            assert not is_planar(body) and _locked_names(body) == {"x", "z", "pitch"}
    assert sum(len(locked(b)) for b in SEED_LAYOUT.table) == 13
    car, ws1, ws2 = VERTICAL
    assert not is_planar(car) and _locked_names(car) == {"x"}
    assert is_planar(ws1) and _locked_names(ws1) == {"x"}
    assert not is_planar(ws2) and _locked_names(ws2) == {"x", "pitch"}
    wr = wheelrail_coords(Layout(VERTICAL))  # nodes: wheelsets, their parent, the spins
    assert list(wr) == ([f"wheelset1/{d}" for d in PLANAR_DOF] + [f"wheelset2/{d}" for d in RIGID_DOF]
                        + [f"carbody/{d}" for d in RIGID_DOF] + ["wheelset1/theta", "wheelset2/theta"])


def test_kinematic_tree_joints_from_the_table():
    """Exudyn's mass matrix of the tree built for VERTICAL, at rest: on each coordinate the
    generalised mass its joint type implies (prismatic: the body's mass; revolute about z, y, x:
    its J_z, J_y, J_x, a spinning wheelset's J_x replaced by J_z), no coupling between bodies, and
    each body's mass on its last link."""
    lay = Layout(VERTICAL)
    vd = replace(two_axle_vehicle(Scene().vehicle, z_axle=0.46), layout=lay)
    tree = tree_layout(lay)
    mbs = exu.SystemContainer().AddSystem()
    zero = np.zeros(tree.n)
    _, obj, last = add_kinematic_tree(mbs, vd, zero, zero, 0)
    assert last == (4, 7, 12)
    assert np.flatnonzero(mbs.GetObject(obj)["linkMasses"]).tolist() == [4, 7, 12]
    mbs.Assemble()
    solver = exu.MainSolverExplicit()
    settings = exu.SimulationSettings()
    settings.timeIntegration.solverType = exu.DynamicSolverType.RK44
    settings.solution.file.write = False  # else Exudyn writes solution/ into the working directory
    solver.InitializeSolver(mbs, settings)
    solver.ComputeMassMatrix(mbs)
    M = np.array(solver.GetSystemMassMatrix())
    expected = {}
    for b, body in enumerate(VERTICAL):
        m, (Jx, Jy, Jz) = vd.mass[b], vd.inertia[b]
        if body.kind == "wheelset":
            Jx = Jz
        for d, value in {"y": m, "z": m, "alpha": Jz, "pitch": Jy, "theta": Jy, "phi": Jx}.items():
            expected[f"{body.name}/{d}"] = value
    np.testing.assert_allclose(np.diag(M), [expected[c] for c in tree.coords], rtol=1e-12)
    blocks = np.zeros_like(M, dtype=bool)
    for body in VERTICAL:
        i = [tree.at[f"{body.name}/{d}"] for d in tree_dofs(body)]
        blocks[np.ix_(i, i)] = True
    assert np.all(M[~blocks] == 0.0)


@pytest.mark.parametrize("dofs, kind, match", [
    (("y", "phi", "alpha", "bounce"), "carbody", "'bounce'"),
    (("y", "theta", "alpha"), "carbody", "'theta'"),
    (("y", "alpha", "y"), "wheelset", "twice"),
    (("y", "alpha", "pitch"), "wheelset", "'pitch' is its spin"),
])
def test_unknown_or_conflicting_dof_is_a_clear_error(dofs, kind, match):
    body = Body("body1", kind, dofs, None, (0.0, 0.0))
    with pytest.raises(ValueError, match=match):
        tree_dofs(body)
    with pytest.raises(ValueError, match=match):
        is_planar(body)


def test_route_tree_free_part_from_the_table():
    """The route tree: per body its base, a sprung body's heave, then the body's tree coordinates.
    A body with a z of its own has no heave: its z takes the heave's place (its load and settling
    go to the coordinate normal_coord names), a wheelset without z has none."""
    assert route_coords(SEED_LAYOUT)[:8] == ("carbody/track_x", "carbody/track_y", "carbody/track_psi",
                                             "carbody/track_roll", "carbody/heave", "carbody/y", "carbody/alpha",
                                             "carbody/phi")
    flat = (Body("carbody", "carbody", ("phi", "alpha", "y"), None, (0.0, 0.0)),) + VERTICAL[1:2]
    assert route_coords(Layout(flat))[5:] == ("carbody/y", "carbody/alpha", "carbody/phi", "wheelset1/track_x",
                                              "wheelset1/track_y", "wheelset1/track_psi", "wheelset1/track_roll",
                                              "wheelset1/y", "wheelset1/alpha", "wheelset1/theta")
    base = ["track_x", "track_y", "track_psi", "track_roll"]
    assert route_coords(Layout(VERTICAL)) == tuple(
        [f"carbody/{d}" for d in base + ["y", "z", "alpha", "pitch", "phi"]]
        + [f"wheelset1/{d}" for d in base + ["y", "alpha", "theta"]]
        + [f"wheelset2/{d}" for d in base + ["y", "z", "alpha", "theta", "phi"]])
    assert [normal_coord(b) for b in SEED_LAYOUT.table] == [
        f"{b.name}/heave" if b.kind != "wheelset" else None for b in SEED_LAYOUT.table]
    assert [normal_coord(b) for b in VERTICAL] == ["carbody/z", None, "wheelset2/z"]


@pytest.mark.parametrize("table", [SEED_LAYOUT.table, VERTICAL], ids=["seed", "vertical"])
def test_route_tree_mass_matrix_has_the_body_mass_on_each_normal_coordinate(table):
    """The route tree's links (base_joints, then the body's own) built for the seed's table and for
    VERTICAL, at rest: Exudyn's mass matrix is positive definite, its least eigenvalue no less than
    half the least body inertia (a heave beside a body's own z, two PrismaticZ in a row, would make
    it singular), and each body's normal coordinate carries
    its whole mass and nothing else's (generalised mass m, no coupling to another body's)."""
    lay = Layout(table)
    vehicle = two_axle_vehicle(Scene().vehicle, z_axle=0.46) if table is VERTICAL else seed_vehicle(Scene().vehicle, z_axle=0.46)
    vd = replace(vehicle, layout=lay)
    names = route_coords(lay)
    mbs = exu.SystemContainer().AddSystem()
    zero = np.zeros(len(names))
    add_kinematic_tree(mbs, vd, zero, zero, 0, lambda b: base_joints(table[b]), lambda b: [0.0, 0.0, vd.com[b][2]])
    mbs.Assemble()
    solver = exu.MainSolverExplicit()
    settings = exu.SimulationSettings()
    settings.timeIntegration.solverType = exu.DynamicSolverType.RK44
    settings.solution.file.write = False
    solver.InitializeSolver(mbs, settings)
    solver.ComputeMassMatrix(mbs)
    M = np.array(solver.GetSystemMassMatrix())
    assert M.shape == (len(names), len(names))
    # the least eigenvalue is the least body inertia (349 kg m2 for VERTICAL); two PrismaticZ in a row give 5e-10
    assert np.linalg.eigvalsh(M).min() > 0.5 * min(np.min(vd.mass), np.min(vd.inertia))
    for b, body in enumerate(table):
        name = normal_coord(body)
        if name is None:
            continue
        i = names.index(name)
        assert M[i, i] == pytest.approx(vd.mass[b], rel=1e-12)
        others = [j for j, n in enumerate(names) if not n.startswith(f"{body.name}/")]
        assert np.all(M[i, others] == 0.0)
