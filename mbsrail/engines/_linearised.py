"""The frequency engine's linear vehicle: the Jacobians of the assembled model's right-hand side
(:func:`mbsrail.model.rhs.rhs_at`'s, the reference engine's, with its straight-track System built once
per Jacobian: :func:`mbsrail.model.rhs.straight_system`), the output
matrices, the quadrature grid and the transfer functions (the equations are in
:mod:`mbsrail.engines.frequency`). Shared by the engine, its statistical linearisation
(:mod:`._equivalent`) and its instability message (:mod:`._stability_probe`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbsrail.core.channels import floor_terms
from mbsrail.core.coordinates import LOAD, N_LOAD, SEED_LAYOUT, Layout
from mbsrail.core.jit import njit
from mbsrail.model.rhs import R_A, R_AD, R_SPIN, R_Y, R_YD, make_work, reference_table, rhs_given, straight_system
from mbsrail.physics.profile_contact import NPT, PT_R, ProfileContact
from mbsrail.physics.wheelrail import ContactConstants, creepages

# the Jacobians' columns: the state (n_state, 38 for the seed), then zeta, zeta', zeta'' under
# each wheelset (3 x 4 for the seed): 50 columns for the seed
N_NU = 3  # creepages per wheelset: nu_x1, nu_x2, nu_y
EPS = 1e-7  # central-difference step, as mbsrail.engines.reference.jacobian
# quadrature grid density (level 1); tests/engines/test_frequency.py checks that level 2 changes < 0.1 %
GRID = {"log": 16, "linear": 24, "per_period": 3, "per_mode": 8}
_GL_X, _GL_W = np.polynomial.legendre.leggauss(3)  # 3 Gauss points per panel: error O(h^6)


@njit
def _jacobians(V, minv, K, C, cc, cn, eps, J, LJ, NJ, tab):
    """Central differences about centred running of x' (J, 38 x 50), the wheel loads (LJ,
    4 x N_LOAD x 50) and the creepages (NJ, 4 x 3 x 50, seed eqs 3.7-3.13 with the circular
    constants ``cn`` of the contact ``cc``) with respect to [x (38), zeta (4), zeta' (4), zeta'' (4)]
    (the seed's sizes; any layout's from the arrays, ``tab`` the state's index table)."""
    n_state, nw = J.shape[0], tab.shape[0]
    sy, work = straight_system(minv, K, C, cc, tab), make_work(n_state, nw, 1, 0)  # rhs_at's, built once
    x = np.zeros(n_state)
    z = np.zeros(3 * nw)
    xd = np.empty(n_state)
    loads = np.empty((nw, N_LOAD))
    for col in range(J.shape[1]):
        for side in range(2):
            s = eps if side == 0 else -eps
            w = 0.5 / eps if side == 0 else -0.5 / eps
            if col < n_state:
                x[col] = s
            else:
                z[col - n_state] = s
            zeta = z[0:nw].copy()
            zetad = z[nw:2 * nw].copy()
            zetadd = z[2 * nw:3 * nw].copy()
            rhs_given(0.0, V, 0.0, x, sy, zeta, zetad, zetadd, xd, loads, work)  # rhs_at(x, V, ...)
            for i in range(n_state):
                J[i, col] += w * xd[i]
            for j in range(nw):
                for k in range(N_LOAD):
                    LJ[j, k, col] += w * loads[j, k]
                u = x[tab[j, R_Y]] - zeta[j]
                nx1, nx2, ny, ns1, ns2, g1, g2 = creepages(u, x[tab[j, R_YD]], zetad[j], x[tab[j, R_A]],
                                                            x[tab[j, R_AD]], x[tab[j, R_SPIN]], V, cn)
                NJ[j, 0, col] += w * nx1
                NJ[j, 1, col] += w * nx2
                NJ[j, 2, col] += w * ny
            if col < n_state:
                x[col] = 0.0
            else:
                z[col - n_state] = 0.0


def _empty(lay: Layout) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n_col = lay.n_state + 3 * lay.n_wheelsets
    nw = lay.n_wheelsets
    return np.zeros((lay.n_state, n_col)), np.zeros((nw, N_LOAD, n_col)), np.zeros((nw, N_NU, n_col))


def jacobians(model, V: float | None = None, cc=None):
    """(J, LJ, NJ) of :func:`_jacobians` for the model (or the speed ``V``, contact constants ``cc``)."""
    J, LJ, NJ = _empty(model.layout)
    cc = model.contact if cc is None else cc
    _jacobians(float(model.V if V is None else V), model.minv, model.K, model.C, cc, creepage_constants(cc), EPS,
               J, LJ, NJ, reference_table(model.layout))
    return J, LJ, NJ


def table_conicity(cc) -> float:
    """The rolling-radius difference's slope d(r_L - r_R)/du / 2 at u = 0 of a contact-geometry
    table (:data:`~mbsrail.physics.profile_contact.ProfileContact`): for the table linearised at an
    amplitude (``contact.equivalent_amplitude``) the equivalent conicity tan(gamma_e) there."""
    i0 = int(round(-cc.u0 / cc.du))
    tab = cc.tab
    r_l, r_r = tab[:, PT_R], tab[:, 2 * NPT + PT_R]
    return float(((r_l[i0 + 1] - r_l[i0 - 1]) - (r_r[i0 + 1] - r_r[i0 - 1])) / (4.0 * cc.du))


def creepage_constants(cc) -> ContactConstants:
    """The circular constants whose seed creepages (3.7-3.13) linearise those of ``cc``: ``cc``
    itself, or for a table its centred values with the table's conicity (the rolling-radius
    difference's slope enters nu_x as the conicity does)."""
    if isinstance(cc, ProfileContact):
        return ContactConstants(*cc[:len(ContactConstants._fields)])._replace(gamma_e=table_conicity(cc))
    return cc


def wheelset_rows(j: int, lay: Layout = SEED_LAYOUT) -> list[int]:
    """Rows of x' that wheelset j's contact loads enter: y'', alpha'', omega'."""
    iy, ia = lay.wheelset_index(j)
    return [lay.n_dof + iy, lay.n_dof + ia, lay.spin_state(j)]


def assemble(model, ccs, V: float | None = None):
    """Jacobians with wheelset j's contact described by ``ccs[j]`` (the suspension rows are the
    same for every j; the rows of wheelset j's accelerations and its loads come from ccs[j])."""
    if all(c is ccs[0] for c in ccs):
        return jacobians(model, V, ccs[0])
    J, LJ, NJ = _empty(model.layout)
    for j, c in enumerate(ccs):
        Jj, LJj, NJj = jacobians(model, V, c)
        if j == 0:
            J[:] = Jj
        rows = wheelset_rows(j, model.layout)
        J[rows] = Jj[rows]
        LJ[j], NJ[j] = LJj[j], NJj[j]
    return J, LJ, NJ


# ------------------------------------------------------------------------------------------
# outputs


@dataclass(frozen=True)
class Outputs:
    """y = Cx x + Cxd x' + D0 zeta + D1 zeta' + D2 zeta'' for named outputs."""

    names: tuple[str, ...]
    Cx: np.ndarray  # (n, n_state)
    Cxd: np.ndarray  # (n, n_state)
    D: np.ndarray  # (3, n, wheelsets)

    def index(self, name: str) -> int:
        return self.names.index(name)


WHEEL_OUT = ("X", "Y", "Q")
LOAD_OUT = {"X": ("X1", "X2"), "Y": ("Y1", "Y2"), "Q": ("Q1", "Q2")}


def output_matrices(model, LJ: np.ndarray, NJ: np.ndarray) -> Outputs:
    """Every output of the model's vehicle (floor points, bogie frames, DOFs, spins, per wheelset
    the alignment, y - zeta, the wheel loads, Sigma Y, the flange force and the creepages): rows
    of unit vectors and of the Jacobians of the loads ``LJ`` and creepages ``NJ``."""
    lay = model.layout
    n_state, nq, nw = lay.n_state, lay.n_dof, lay.n_wheelsets
    per_wheelset = ["zeta", "y_rel", *(f"wheel{k}/{q}" for k in (1, 2) for q in WHEEL_OUT), "sum_Y", "Y_sigma",
                    "nu_x1", "nu_x2", "nu_y"]
    h = model.run.floor_height
    floor = [(f"floor/{p}/{q}", terms) for p, xp in model.floor.items() for q, terms in floor_terms(xp, h, lay).items()]
    names = ([name for name, _ in floor] + [f"{b}/a_y" for b in lay.bogies] + list(lay.dof_names)
             + list(lay.spin_names) + [f"{w}/{q}" for w in lay.wheelsets for q in per_wheelset])
    n = len(names)
    Cx, Cxd, D = np.zeros((n, n_state)), np.zeros((n, n_state)), np.zeros((n, 3, nw))
    k = 0
    for _, terms in floor:
        for i, c in terms:
            Cxd[k, nq + i] += c
        k += 1
    for i in range(len(lay.bogies)):
        Cxd[k, nq + lay.bogie_index(i)[0]] = 1.0
        k += 1
    Cx[k:k + nq, :nq] = np.eye(nq)
    k += nq
    for j in range(len(lay.spin_names)):
        Cx[k, lay.spin_state(j)] = 1.0
        k += 1
    load_rows = [LOAD[LOAD_OUT[q][kk - 1]] for kk in (1, 2) for q in WHEEL_OUT] + [LOAD["F_y"], LOAD["Y_sigma"]]
    for j in range(nw):
        D[k, 0, j] = 1.0  # zeta
        Cx[k + 1, lay.wheelset_y[j]] = 1.0  # y - zeta
        D[k + 1] = -0.0  # minus the zeta row, its zeros negative too: bit for bit as before
        D[k + 1, 0, j] = -1.0
        k += 2
        rows = np.concatenate([LJ[j, load_rows], NJ[j, :N_NU]])  # (8 + 3, n_state + 3 nw)
        m = rows.shape[0]
        Cx[k:k + m] = rows[:, :n_state]
        D[k:k + m] = rows[:, n_state:].reshape(m, 3, nw)
        k += m
    assert k == n
    return Outputs(tuple(names), Cx, Cxd, np.transpose(D, (1, 0, 2)))


# ------------------------------------------------------------------------------------------
# spectra


def band_omega(model) -> tuple[float, float]:
    """Temporal angular-frequency band [rad/s] of the model's alignment spectrum at its speed."""
    sp = model.spectrum
    return 2 * np.pi / sp.wavelength_max * model.V, 2 * np.pi / sp.wavelength_min * model.V


def frequency_grid(model, eigenvalues: np.ndarray, level: int = 1) -> np.ndarray:
    """Angular frequencies [rad/s] over the band: a log and a linear grid (the wheelbase filters
    exp(-i omega x_j/V) oscillate with period 2 pi V / x_j, resolved by >= 40 points), plus
    Cauchy-spaced points around every oscillatory mode, omega_d + |Re lambda| tan(theta), which
    put equal shares of a resonance's |H|^2 between neighbouring points."""
    lo, hi = band_omega(model)
    V = model.V
    longest = max(float(np.max(model.offsets)), 1.0)
    n_lin = int(max(GRID["linear"], GRID["per_period"] * (hi - lo) / (2 * np.pi * V / longest))) * level
    parts = [np.geomspace(lo, hi, GRID["log"] * level), np.linspace(lo, hi, n_lin)]
    theta = np.linspace(-0.5 * np.pi, 0.5 * np.pi, GRID["per_mode"] * level + 2)[1:-1]
    wd, s = np.abs(eigenvalues.imag), np.abs(eigenvalues.real)
    near = (wd > 0) & (s > 0) & (wd >= lo - 20 * s) & (wd <= hi + 20 * s)  # oscillatory, near the band
    parts.append((wd[near, None] + s[near, None] * np.tan(theta)[None, :]).ravel())
    w = np.concatenate(parts + [np.array([lo, hi])])
    w = np.unique(w[(w >= lo) & (w <= hi)])
    return w


def quadrature(breaks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of 3-point Gauss-Legendre on every panel between the breakpoints."""
    a, b = breaks[:-1], breaks[1:]
    mid, half = 0.5 * (a + b), 0.5 * (b - a)
    nodes = (mid[:, None] + half[:, None] * _GL_X[None, :]).ravel()
    weights = (half[:, None] * _GL_W[None, :]).ravel()
    return nodes, weights


def responses(A: np.ndarray, E: np.ndarray, out: Outputs, omega: np.ndarray, offsets: np.ndarray, V: float,
              modal: bool = True, eig: tuple | None = None) -> np.ndarray:
    """H (n_omega, n_outputs): complex response of each output to a unit harmonic alignment
    Z e^{i omega t} at the first wheelset, the others delayed by x_j / V.

    Modal form (A = P diag(lambda) P^-1, a few matrix products for all frequencies) unless the
    eigenvectors are ill-conditioned; then, or with ``modal=False``, one complex solve per
    frequency of (i omega I - A) X = b."""
    iw = 1j * omega
    d = np.exp(-iw[:, None] * offsets[None, :] / V)  # (n, wheelsets) delays
    # (n, 12): zeta, zeta', zeta'' under the 4 wheelsets, (i omega)^k times the delays
    z = np.concatenate([d, iw[:, None] * d, (iw * iw)[:, None] * d], axis=1)
    direct = z @ _stacked(out.D).T
    if modal:
        lam, P = np.linalg.eig(A) if eig is None else eig
        if np.linalg.cond(P) < 1e8:
            Pinv = np.linalg.inv(P)
            Xm = (z @ _stacked(Pinv @ E).T) / (iw[:, None] - lam[None, :])  # modal inputs over the poles
            return Xm @ (out.Cx @ P).T + (iw[:, None] * Xm) @ (out.Cxd @ P).T + direct
    M = iw[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    X = np.linalg.solve(M, (z @ _stacked(E).T)[..., None])[..., 0]  # (n, 38)
    return X @ out.Cx.T + (iw[:, None] * X) @ out.Cxd.T + direct


def _stacked(B: np.ndarray) -> np.ndarray:
    """(rows, 12) = [B[0] B[1] B[2]] of input matrices B (3, rows, 4) for zeta, zeta', zeta''."""
    return np.concatenate([B[0], B[1], B[2]], axis=1)


def input_matrices_of(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A (38, 38), E (3, 38, 4)) from the 50-column Jacobian (the seed's sizes)."""
    n = J.shape[0]
    return J[:, :n], J[:, n:].reshape(n, 3, (J.shape[1] - n) // 3).transpose(1, 0, 2)


def spectral(model, A, E, out, psd_fn, level: int = 1, eig=None):
    """(f [Hz], quadrature weights in f, H, G (n, outputs) one-sided PSD per Hz, variance per
    output, eigenvalues) of the linear vehicle (A, E) of ``model`` on the alignment PSD ``psd_fn``."""
    V = model.V
    lam, P = np.linalg.eig(A) if eig is None else eig
    w, wts = quadrature(frequency_grid(model, lam, level))
    H = responses(A, E, out, w, model.offsets, V, eig=(lam, P))
    S = psd_fn(w / V) / V  # per rad/s
    G = np.abs(H) ** 2 * S[:, None] * 2 * np.pi  # per Hz
    f, wf = w / (2 * np.pi), wts / (2 * np.pi)
    var = wf @ G
    return f, wf, H, G, var, lam
