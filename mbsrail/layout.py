"""The model's coordinates as data: one body table, from which the DOF names and indices, the
state vector, the wheelsets and their bogies, the body positions and the load columns derive.

Every engine, sink and analysis takes its indices from here (pure data, no imports of mbsrail).
Only :data:`BODY_TABLE` knows that the vehicle has a carbody, two bogies and four wheelsets:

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

BODIES: tuple[str, ...] = tuple(b.name for b in BODY_TABLE)
BODY = {b.name: b for b in BODY_TABLE}
DOF_NAMES: tuple[str, ...] = tuple(f"{b.name}/{d}" for b in BODY_TABLE for d in b.dofs)
DOF = {name: i for i, name in enumerate(DOF_NAMES)}
WHEELSETS: tuple[str, ...] = tuple(b.name for b in BODY_TABLE if b.kind == "wheelset")
BOGIES: tuple[str, ...] = tuple(b.name for b in BODY_TABLE if b.kind == "bogie")
SPIN_NAMES: tuple[str, ...] = tuple(f"{w}/omega" for w in WHEELSETS)
N_DOF = len(DOF_NAMES)
N_WHEELSETS = len(WHEELSETS)
N_STATE = 2 * N_DOF + N_WHEELSETS  # q, q', omega
YC, PC, AC = DOF["carbody/y"], DOF["carbody/phi"], DOF["carbody/alpha"]

# columns of the per-wheelset load array returned by physics.wheelrail.wheelset_loads
LOAD_COLUMNS: tuple[str, ...] = (
    "F_y", "M_z", "M_spin", "X1", "X2", "Y1", "Y2", "Q1", "Q2", "N1", "N2", "Y_sigma", "iterations", "not_converged",
)
N_LOAD = len(LOAD_COLUMNS)
LOAD = {name: i for i, name in enumerate(LOAD_COLUMNS)}


def bogie_index(i: int) -> tuple[int, int, int]:
    """(y, phi, alpha) indices in q of bogie i = 0, 1, ..."""
    b = BOGIES[i]
    return DOF[f"{b}/y"], DOF[f"{b}/phi"], DOF[f"{b}/alpha"]


def wheelset_index(j: int) -> tuple[int, int]:
    """(y, alpha) indices in q of wheelset j = 0, 1, ..."""
    w = WHEELSETS[j]
    return DOF[f"{w}/y"], DOF[f"{w}/alpha"]


def bogie_of(j: int) -> int:
    """The bogie (index into :data:`BOGIES`) carrying wheelset j."""
    return BOGIES.index(BODY[WHEELSETS[j]].parent or "")


def spin_state(j: int) -> int:
    """Index in the state x of wheelset j's spin-rate perturbation omega."""
    return 2 * N_DOF + j


WHEELSET_Y = tuple(wheelset_index(j)[0] for j in range(N_WHEELSETS))
WHEELSET_ALPHA = tuple(wheelset_index(j)[1] for j in range(N_WHEELSETS))
BOGIE_PHI = tuple(bogie_index(i)[1] for i in range(len(BOGIES)))


def body_x(a_c: float, a_b: float) -> dict[str, float]:
    """Longitudinal position of each body's centre relative to the carbody centre [m]
    (front bogie at +a_c, leading wheelset of each bogie at +a_b from its bogie)."""
    return {b.name: b.x_coef[0] * a_c + b.x_coef[1] * a_b for b in BODY_TABLE}


def relative_x(body: str, ref: str, a_c: float, a_b: float) -> float:
    """Longitudinal position of ``body`` ahead of ``ref`` [m], from the coefficient differences
    (exact where the seed's geometry is: a wheelset is a_b from its bogie, not (a_c + a_b) - a_c)."""
    c, r = BODY[body].x_coef, BODY[ref].x_coef
    return (c[0] - r[0]) * a_c + (c[1] - r[1]) * a_b


def wheelset_offsets(a_c: float, a_b: float) -> tuple[float, ...]:
    """Distance of each wheelset behind the first [m]: 0, 2a_b, 2a_c, 2a_c + 2a_b (seed eqs
    2.3-2.4 with erratum E2)."""
    return tuple(relative_x(WHEELSETS[0], w, a_c, a_b) for w in WHEELSETS)
