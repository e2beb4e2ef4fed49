"""The model's coordinates as data: one body table, from which the DOF names and indices, the
state vector, the wheelsets and their bogies, the body positions and the load columns derive.

Every engine, sink and analysis takes its indices from a :class:`Layout` (pure data, no imports
of mbsrail), the model's (``model.layout``): one per body table. :data:`BODY_TABLE` is the seed's
vehicle (a carbody, two bogies, four wheelsets; the default), :data:`TWO_AXLE_TABLE` a carbody on
two wheelsets; the module-level names (DOF_NAMES, N_DOF, ...) are the seed's layout's, for code
that is seed-only:

- ``q`` (:data:`DOF_NAMES`): each body's DOFs in table order, "<body>/<dof>" (carbody and bogies
  [y, phi, alpha], wheelsets [y, alpha]; bogie 1 is the front one, at +a_c; wheelset 1 leads
  bogie 1 at +a_b);
- state ``x`` = [q, q', omega], omega the spin-rate perturbation of each wheelset (eq. 3.3c);
- the per-wheelset load vector of :func:`mbsrail.physics.wheelrail.wheelset_loads`
  (:data:`LOAD_COLUMNS`).
"""
from __future__ import annotations

from typing import NamedTuple


class Body(NamedTuple):
    """A rigid body: its name, kind ('carbody', 'bogie', 'wheelset'), its DOFs in q, the body
    carrying it through a suspension (None: the top of the tree) and its longitudinal position
    x = x_ac a_c + x_ab a_b ahead of the carbody centre, as the coefficients (x_ac, x_ab)."""

    name: str
    kind: str
    dofs: tuple[str, ...]
    parent: str | None
    x_coef: tuple[float, float]


BODY_TABLE: tuple[Body, ...] = (
    Body("carbody", "carbody", ("y", "phi", "alpha"), None, (0.0, 0.0)),
    Body("bogie1", "bogie", ("y", "phi", "alpha"), "carbody", (1.0, 0.0)),
    Body("bogie2", "bogie", ("y", "phi", "alpha"), "carbody", (-1.0, 0.0)),
    Body("wheelset1", "wheelset", ("y", "alpha"), "bogie1", (1.0, 1.0)),
    Body("wheelset2", "wheelset", ("y", "alpha"), "bogie1", (1.0, -1.0)),
    Body("wheelset3", "wheelset", ("y", "alpha"), "bogie2", (-1.0, 1.0)),
    Body("wheelset4", "wheelset", ("y", "alpha"), "bogie2", (-1.0, -1.0)),
)

TWO_AXLE_TABLE: tuple[Body, ...] = (
    Body("carbody", "carbody", ("y", "phi", "alpha"), None, (0.0, 0.0)),
    Body("wheelset1", "wheelset", ("y", "alpha"), "carbody", (1.0, 0.0)),
    Body("wheelset2", "wheelset", ("y", "alpha"), "carbody", (-1.0, 0.0)),
)
"""A two-axle vehicle: the carbody on two wheelsets at +-a_c (a_c the half wheelbase) through
primary suspensions, no bogies; each wheelset's parent (whose roll its normal-force equation
reads) is the carbody."""


class Layout:
    """Everything derived from one body table: DOF names and indices, the wheelsets and their
    parents, the state's size and the body positions. Immutable; compared by its table."""

    def __init__(self, table: tuple[Body, ...]) -> None:
        self.table = tuple(table)
        self.bodies: tuple[str, ...] = tuple(b.name for b in self.table)
        self.body = {b.name: b for b in self.table}
        self.dof_names: tuple[str, ...] = tuple(f"{b.name}/{d}" for b in self.table for d in b.dofs)
        self.dof = {name: i for i, name in enumerate(self.dof_names)}
        self.wheelsets: tuple[str, ...] = tuple(b.name for b in self.table if b.kind == "wheelset")
        self.bogies: tuple[str, ...] = tuple(b.name for b in self.table if b.kind == "bogie")
        self.spin_names: tuple[str, ...] = tuple(f"{w}/omega" for w in self.wheelsets)
        self.n_dof = len(self.dof_names)
        self.n_wheelsets = len(self.wheelsets)
        self.n_state = 2 * self.n_dof + self.n_wheelsets  # q, q', omega
        self.yc, self.pc, self.ac = self.dof["carbody/y"], self.dof["carbody/phi"], self.dof["carbody/alpha"]
        self.wheelset_y = tuple(self.wheelset_index(j)[0] for j in range(self.n_wheelsets))
        self.wheelset_alpha = tuple(self.wheelset_index(j)[1] for j in range(self.n_wheelsets))
        self.bogie_phi = tuple(self.bogie_index(i)[1] for i in range(len(self.bogies)))

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Layout) and other.table == self.table

    def __hash__(self) -> int:
        return hash(self.table)

    def __repr__(self) -> str:
        return f"Layout({', '.join(self.bodies)})"

    def bogie_index(self, i: int) -> tuple[int, int, int]:
        """(y, phi, alpha) indices in q of bogie i = 0, 1, ..."""
        b = self.bogies[i]
        return self.dof[f"{b}/y"], self.dof[f"{b}/phi"], self.dof[f"{b}/alpha"]

    def wheelset_index(self, j: int) -> tuple[int, int]:
        """(y, alpha) indices in q of wheelset j = 0, 1, ..."""
        w = self.wheelsets[j]
        return self.dof[f"{w}/y"], self.dof[f"{w}/alpha"]

    def parent_of(self, j: int) -> str:
        """The body carrying wheelset j (a bogie, or the carbody of a two-axle vehicle)."""
        return self.body[self.wheelsets[j]].parent or ""

    def bogie_of(self, j: int) -> int:
        """The bogie (index into :attr:`bogies`) carrying wheelset j."""
        return self.bogies.index(self.parent_of(j))

    def spin_state(self, j: int) -> int:
        """Index in the state x of wheelset j's spin-rate perturbation omega."""
        return 2 * self.n_dof + j

    def body_x(self, a_c: float, a_b: float) -> dict[str, float]:
        """Longitudinal position of each body's centre relative to the carbody centre [m]."""
        return {b.name: b.x_coef[0] * a_c + b.x_coef[1] * a_b for b in self.table}

    def relative_x(self, body: str, ref: str, a_c: float, a_b: float) -> float:
        """Longitudinal position of ``body`` ahead of ``ref`` [m], from the coefficient differences
        (exact where the seed's geometry is: a wheelset is a_b from its bogie, not (a_c + a_b) - a_c)."""
        c, r = self.body[body].x_coef, self.body[ref].x_coef
        return (c[0] - r[0]) * a_c + (c[1] - r[1]) * a_b

    def wheelset_offsets(self, a_c: float, a_b: float) -> tuple[float, ...]:
        """Distance of each wheelset behind the first [m] (seed: 0, 2a_b, 2a_c, 2a_c + 2a_b, seed
        eqs 2.3-2.4 with erratum E2; two-axle: 0, 2a_c)."""
        return tuple(self.relative_x(self.wheelsets[0], w, a_c, a_b) for w in self.wheelsets)


SEED_LAYOUT = Layout(BODY_TABLE)
TWO_AXLE_LAYOUT = Layout(TWO_AXLE_TABLE)
LAYOUTS = {"bogie_coach": SEED_LAYOUT, "two_axle": TWO_AXLE_LAYOUT}  # by scene key vehicle.type

# the seed's layout under module-level names, for code that is seed-only (its tests, the design)
BODIES = SEED_LAYOUT.bodies
BODY = SEED_LAYOUT.body
DOF_NAMES = SEED_LAYOUT.dof_names
DOF = SEED_LAYOUT.dof
WHEELSETS = SEED_LAYOUT.wheelsets
BOGIES = SEED_LAYOUT.bogies
SPIN_NAMES = SEED_LAYOUT.spin_names
N_DOF = SEED_LAYOUT.n_dof
N_WHEELSETS = SEED_LAYOUT.n_wheelsets
N_STATE = SEED_LAYOUT.n_state
YC, PC, AC = SEED_LAYOUT.yc, SEED_LAYOUT.pc, SEED_LAYOUT.ac

# columns of the per-wheelset load array returned by physics.wheelrail.wheelset_loads
LOAD_COLUMNS: tuple[str, ...] = (
    "F_y", "M_z", "M_spin", "X1", "X2", "Y1", "Y2", "Q1", "Q2", "N1", "N2", "Y_sigma", "iterations", "not_converged",
    "Tgamma1", "Tgamma2",
)
N_LOAD = len(LOAD_COLUMNS)
LOAD = {name: i for i, name in enumerate(LOAD_COLUMNS)}


bogie_index = SEED_LAYOUT.bogie_index
wheelset_index = SEED_LAYOUT.wheelset_index
bogie_of = SEED_LAYOUT.bogie_of
spin_state = SEED_LAYOUT.spin_state
WHEELSET_Y = SEED_LAYOUT.wheelset_y
WHEELSET_ALPHA = SEED_LAYOUT.wheelset_alpha
BOGIE_PHI = SEED_LAYOUT.bogie_phi
body_x = SEED_LAYOUT.body_x
relative_x = SEED_LAYOUT.relative_x
wheelset_offsets = SEED_LAYOUT.wheelset_offsets
