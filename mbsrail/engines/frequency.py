"""The frequency-domain engine: exact r.m.s. and spectra of the linearised vehicle on the
scene's alignment spectrum (GENSYS FRESP / SIMPACK linear system response, for this model).

The vehicle is linearised about centred running at the scene's speed (the reference engine's
right-hand side, :func:`mbsrail.engines.reference.rhs_at`, by central differences, as
:func:`mbsrail.engines.reference.linearize` does):

    x' = A x + E0 zeta + E1 zeta' + E2 zeta''       zeta (4,) the alignment under each wheelset

The alignment enters wheelset j with its exact delay: zeta_j(t) = zeta(V t - x_j), so for a
harmonic alignment of temporal frequency omega, Zeta_j = exp(-i omega x_j / V) Z (x_j of
:func:`mbsrail.layout.wheelset_offsets`, erratum E2). Every output y (floor accelerations, DOFs,
y - zeta, creepages, wheel loads, sum Y) is linearised the same way, y = Cx x + Cxd x' + D0 zeta
+ D1 zeta' + D2 zeta'', which gives the transfer functions H_y(omega) from the alignment. With the
one-sided wavenumber PSD S(Omega) [m^2/(rad/m)] (DOMAIN.md sec. 1.1), Omega = omega / V:

    var(y) = int_band |H_y(V Omega)|^2 S(Omega) dOmega,   G_y(f) = |H_y(2 pi f)|^2 S(2 pi f/V) 2 pi/V

the one-sided PSD per Hz. The band is the scene's [2 pi/wavelength_max, 2 pi/wavelength_min],
the same as the time-domain synthesis (eq. 2.1 with E1). The quadrature grid is refined around
every lightly damped mode (Cauchy-spaced points omega_d + |Re lambda| tan(theta)), so that a
grid twice as fine changes no r.m.s. by more than 0.1 % (tests/test_frequency.py).

``simulation.linearisation: statistical`` replaces the creep-force slopes and the flange spring
by their Gaussian-equivalent gains under the response's own standard deviations (see
:mod:`mbsrail.engines._equivalent`) and iterates to a fixed point.
"""
from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from .._jit import njit
from ..channels import FLOOR_POINTS, floor_points
from ..layout import AC, DOF_NAMES, LOAD, N_DOF, N_LOAD, N_STATE, PC, SPIN_NAMES, WHEELSET_Y, YC, bogie_index
from ..physics.wheelrail import creepages
from ..scene import SceneError
from .reference import rhs_at

NAME = "frequency"
NQ = N_DOF
N_IN = 12  # zeta, zeta', zeta'' under the 4 wheelsets
N_COL = N_STATE + N_IN  # 50 columns of every Jacobian
N_NU = 3  # creepages per wheelset: nu_x1, nu_x2, nu_y
EPS = 1e-7  # central-difference step, as mbsrail.engines.reference.jacobian
# quadrature grid density (level 1); tests/test_frequency.py checks that level 2 changes < 0.1 %
GRID = {"log": 16, "linear": 24, "per_period": 3, "per_mode": 8}
_GL_X, _GL_W = np.polynomial.legendre.leggauss(3)  # 3 Gauss points per panel: error O(h^6)


class UnstableError(Exception):
    """The vehicle is unstable at the scene's speed: no stationary response (exit code 3)."""


# ------------------------------------------------------------------------------------------
# linearisation


@njit
def _jacobians(V, minv, K, C, cc, eps, J, LJ, NJ):
    """Central differences about centred running of x' (J, 38 x 50), the wheel loads (LJ,
    4 x N_LOAD x 50) and the creepages (NJ, 4 x 3 x 50) with respect to [x (38), zeta (4),
    zeta' (4), zeta'' (4)]."""
    x = np.zeros(N_STATE)
    z = np.zeros(3 * 4)
    xd = np.empty(N_STATE)
    loads = np.empty((4, N_LOAD))
    for col in range(N_COL):
        for side in range(2):
            s = eps if side == 0 else -eps
            w = 0.5 / eps if side == 0 else -0.5 / eps
            if col < N_STATE:
                x[col] = s
            else:
                z[col - N_STATE] = s
            zeta = z[0:4].copy()
            zetad = z[4:8].copy()
            zetadd = z[8:12].copy()
            rhs_at(x, V, minv, K, C, cc, zeta, zetad, zetadd, xd, loads)
            for i in range(N_STATE):
                J[i, col] += w * xd[i]
            for j in range(4):
                for k in range(N_LOAD):
                    LJ[j, k, col] += w * loads[j, k]
                iy = 9 + 2 * j
                u = x[iy] - zeta[j]
                nx1, nx2, ny, ns1, ns2, g1, g2 = creepages(u, x[NQ + iy], zetad[j], x[iy + 1], x[NQ + iy + 1],
                                                            x[2 * NQ + j], V, cc)
                NJ[j, 0, col] += w * nx1
                NJ[j, 1, col] += w * nx2
                NJ[j, 2, col] += w * ny
            if col < N_STATE:
                x[col] = 0.0
            else:
                z[col - N_STATE] = 0.0


def jacobians(model, V: float | None = None, cc=None):
    """(J, LJ, NJ) of :func:`_jacobians` for the model (or the speed ``V``, contact constants ``cc``)."""
    J = np.zeros((N_STATE, N_COL))
    LJ = np.zeros((4, N_LOAD, N_COL))
    NJ = np.zeros((4, N_NU, N_COL))
    _jacobians(float(model.V if V is None else V), model.minv, model.K, model.C,
               model.contact if cc is None else cc, EPS, J, LJ, NJ)
    return J, LJ, NJ


def wheelset_rows(j: int) -> list[int]:
    """Rows of x' that wheelset j's contact loads enter: y'', alpha'', omega'."""
    iy = WHEELSET_Y[j]
    return [NQ + iy, NQ + iy + 1, 2 * NQ + j]


def assemble(model, ccs, V: float | None = None):
    """Jacobians with wheelset j's contact described by ``ccs[j]`` (the suspension rows are the
    same for every j; the rows of wheelset j's accelerations and its loads come from ccs[j])."""
    if all(c is ccs[0] for c in ccs):
        return jacobians(model, V, ccs[0])
    J = np.zeros((N_STATE, N_COL))
    LJ = np.zeros((4, N_LOAD, N_COL))
    NJ = np.zeros((4, N_NU, N_COL))
    for j, c in enumerate(ccs):
        Jj, LJj, NJj = jacobians(model, V, c)
        if j == 0:
            J[:] = Jj
        rows = wheelset_rows(j)
        J[rows] = Jj[rows]
        LJ[j], NJ[j] = LJj[j], NJj[j]
    return J, LJ, NJ


# ------------------------------------------------------------------------------------------
# outputs


@dataclass(frozen=True)
class Outputs:
    """y = Cx x + Cxd x' + D0 zeta + D1 zeta' + D2 zeta'' for named outputs."""

    names: tuple[str, ...]
    Cx: np.ndarray  # (n, 38)
    Cxd: np.ndarray  # (n, 38)
    D: np.ndarray  # (3, n, 4)

    def index(self, name: str) -> int:
        return self.names.index(name)


WHEEL_OUT = ("X", "Y", "Q")
LOAD_OUT = {"X": ("X1", "X2"), "Y": ("Y1", "Y2"), "Q": ("Q1", "Q2")}


def output_matrices(scene, LJ: np.ndarray, NJ: np.ndarray) -> Outputs:
    names: list[str] = []
    Cx, Cxd, D = [], [], []

    def add(name, cx=None, cxd=None, d=None):
        names.append(name)
        Cx.append(np.zeros(N_STATE) if cx is None else cx)
        Cxd.append(np.zeros(N_STATE) if cxd is None else cxd)
        D.append(np.zeros((3, 4)) if d is None else d)

    def unit(i):
        e = np.zeros(N_STATE)
        e[i] = 1.0
        return e

    def lin(row):  # a (50,) Jacobian row -> (cx, d)
        return row[:N_STATE].copy(), row[N_STATE:].reshape(3, 4).copy()

    h = scene.output.floor_height
    for p, xp in floor_points(scene).items():
        # seed sign convention, results.floor_acceleration: y'' + x_p alpha'' - h phi''
        add(f"floor/{p}/a_y", cxd=unit(NQ + YC) + xp * unit(NQ + AC) - h * unit(NQ + PC))
    for i in range(2):
        add(f"bogie{i + 1}/a_y", cxd=unit(NQ + bogie_index(i)[0]))
    for i, n in enumerate(DOF_NAMES):
        add(n, cx=unit(i))
    for j, n in enumerate(SPIN_NAMES):
        add(n, cx=unit(2 * NQ + j))
    for j in range(4):
        w = f"wheelset{j + 1}"
        dz = np.zeros((3, 4))
        dz[0, j] = 1.0
        add(f"{w}/zeta", d=dz)
        add(f"{w}/y_rel", cx=unit(WHEELSET_Y[j]), d=-dz)
        for k in (1, 2):
            for q in WHEEL_OUT:
                add(f"{w}/wheel{k}/{q}", *_cx_d(lin(LJ[j, LOAD[LOAD_OUT[q][k - 1]]])))
        add(f"{w}/sum_Y", *_cx_d(lin(LJ[j, LOAD["F_y"]])))
        add(f"{w}/Y_sigma", *_cx_d(lin(LJ[j, LOAD["Y_sigma"]])))
        for m, q in enumerate(("nu_x1", "nu_x2", "nu_y")):
            add(f"{w}/{q}", *_cx_d(lin(NJ[j, m])))
    return Outputs(tuple(names), np.array(Cx), np.array(Cxd), np.transpose(np.array(D), (1, 0, 2)))


def _cx_d(pair):
    cx, d = pair
    return cx, None, d


# ------------------------------------------------------------------------------------------
# spectra


def band_omega(scene) -> tuple[float, float]:
    """Temporal angular-frequency band [rad/s] of the scene's alignment."""
    irr = scene.track.irregularity
    return 2 * np.pi / irr.wavelength_max * scene.speed, 2 * np.pi / irr.wavelength_min * scene.speed


def frequency_grid(scene, eigenvalues: np.ndarray, offsets: np.ndarray, level: int = 1) -> np.ndarray:
    """Angular frequencies [rad/s] over the band: a log and a linear grid (the wheelbase filters
    exp(-i omega x_j/V) oscillate with period 2 pi V / x_j, resolved by >= 40 points), plus
    Cauchy-spaced points around every oscillatory mode, omega_d + |Re lambda| tan(theta), which
    put equal shares of a resonance's |H|^2 between neighbouring points."""
    lo, hi = band_omega(scene)
    V = scene.speed
    longest = max(float(np.max(offsets)), 1.0)
    n_lin = int(max(GRID["linear"], GRID["per_period"] * (hi - lo) / (2 * np.pi * V / longest))) * level
    parts = [np.geomspace(lo, hi, GRID["log"] * level), np.linspace(lo, hi, n_lin)]
    theta = np.linspace(-0.5 * np.pi, 0.5 * np.pi, GRID["per_mode"] * level + 2)[1:-1]
    for lam in eigenvalues:
        wd, s = abs(lam.imag), abs(lam.real)
        if wd <= 0 or s <= 0 or wd < lo - 20 * s or wd > hi + 20 * s:
            continue
        parts.append(wd + s * np.tan(theta))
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
    d = np.exp(-iw[:, None] * offsets[None, :] / V)  # (n, 4) delays
    pw = np.stack([np.ones_like(iw), iw, iw * iw])  # (3, n): zeta, zeta', zeta''
    direct = sum(pw[k][:, None] * (d @ out.D[k].T) for k in range(3))
    if modal:
        lam, P = np.linalg.eig(A) if eig is None else eig
        if np.linalg.cond(P) < 1e8:
            Pinv = np.linalg.inv(P)
            bm = sum(pw[k][:, None] * (d @ (Pinv @ E[k]).T) for k in range(3))  # modal inputs
            Xm = bm / (iw[:, None] - lam[None, :])
            return Xm @ (out.Cx @ P).T + (iw[:, None] * Xm) @ (out.Cxd @ P).T + direct
    b = cast(np.ndarray, sum(pw[k][:, None] * (d @ E[k].T) for k in range(3)))  # sum() starts at 0: an int to mypy
    M = iw[:, None, None] * np.eye(N_STATE)[None] - A[None]
    X = np.linalg.solve(M, b[..., None])[..., 0]  # (n, 38)
    return X @ out.Cx.T + (iw[:, None] * X) @ out.Cxd.T + direct


def input_matrices_of(J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A (38, 38), E (3, 38, 4)) from the 50-column Jacobian."""
    return J[:, :N_STATE], J[:, N_STATE:].reshape(N_STATE, 3, 4).transpose(1, 0, 2)


def input_psd(scene, model=None):
    """The alignment's one-sided wavenumber PSD S(Omega) [m^2/(rad/m)] as a function, and a
    description. ORE B176 (low, high or custom A), or Welch's estimate from a measured file
    (``spectrum: file``); ``scale`` multiplies the alignment, so S by scale^2."""
    from ..physics.track import SPECTRUM_LEVELS, ore_b176_psd

    irr = scene.track.irregularity
    s2 = irr.scale**2
    if irr.spectrum == "none":
        return (lambda Om: np.zeros_like(np.asarray(Om, dtype=float))), {"spectrum": "none"}
    if irr.spectrum == "file":
        return welch_psd(irr.file, s2)
    A = irr.A if irr.spectrum == "custom" else SPECTRUM_LEVELS[irr.spectrum]
    return (lambda Om: s2 * ore_b176_psd(Om, A)), {"spectrum": irr.spectrum, "A_m_rad": A}


def welch_psd(path: str, s2: float = 1.0):
    """Welch's estimate (Hann, 50 % overlap) of a measured alignment's one-sided PSD, converted
    to rad/m: S_Omega = S_f / (2 pi). Segments of 2^k samples, at least 8 averaged."""
    from scipy.signal import welch

    data = np.loadtxt(path, delimiter=",", ndmin=2, comments="#")
    x, y = data[:, 0], data[:, 1]
    dx = float(np.median(np.diff(x)))
    xs = np.arange(x[0], x[-1], dx)
    ys = np.interp(xs, x, y)
    nseg = 2 ** int(math.floor(math.log2(max(16, xs.size / 4.5))))
    f, S = welch(ys - ys.mean(), fs=1.0 / dx, nperseg=nseg, window="hann")
    Om, S_om = 2 * np.pi * f, S / (2 * np.pi)
    info = {"spectrum": "file", "file": path, "welch_segment_m": nseg * dx,
            "welch_resolution_rad_per_m": 2 * np.pi / (nseg * dx), "welch_segments": int(2 * xs.size / nseg - 1),
            "sample_spacing_m": dx}
    return (lambda Om_q: s2 * np.interp(Om_q, Om, S_om, left=0.0, right=0.0)), info


def _trapz(y: np.ndarray, x: np.ndarray, axis: int = 0) -> np.ndarray:
    return np.trapezoid(y, x, axis=axis)


# ------------------------------------------------------------------------------------------
# the response


@dataclass
class FrequencyResponse:
    """Stationary response of the linearised vehicle: one-sided PSDs per Hz on ``f`` (the
    quadrature grid), the r.m.s. of every output, comfort indices of the floor points."""

    scene: object
    method: str
    f: np.ndarray  # Hz
    psd: dict[str, np.ndarray]  # name -> one-sided PSD [unit^2/Hz]
    rms: dict[str, float]
    comfort: dict[str, dict]
    eigenvalues: np.ndarray
    weights: np.ndarray | None = None  # quadrature weights in f: var = weights @ psd
    iterations: list[dict] = field(default_factory=list)
    gains: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    H: np.ndarray | None = None  # (n, outputs) transfer functions
    A: np.ndarray | None = None  # (38, 38) the state matrix the response was computed with
    names: tuple[str, ...] = ()
    wall_time_s: float = 0.0

    @property
    def rms_floor(self) -> dict[str, float]:
        return {p: self.rms[f"floor/{p}/a_y"] for p in FLOOR_POINTS}

    @property
    def critical_point(self) -> str:
        r = self.rms_floor
        return max(r, key=lambda p: r[p])

    def spectra(self):
        """The one-sided PSDs as a DataFrame indexed by frequency f [Hz]."""
        import pandas as pd

        return pd.DataFrame(self.psd, index=pd.Index(self.f, name="f"))

    def transfer(self, name: str) -> np.ndarray:
        assert self.H is not None, "respond(..., keep_H=False) kept no transfer functions"
        return self.H[:, self.names.index(name)]


def _spectral(scene, A, E, out, offsets, psd_fn, level: int = 1, eig=None):
    """(f, H, G (n, outputs) one-sided PSD per Hz, variance per output, eigenvalues)."""
    V = scene.speed
    lam, P = np.linalg.eig(A) if eig is None else eig
    w, wts = quadrature(frequency_grid(scene, lam, offsets, level))
    H = responses(A, E, out, w, offsets, V, eig=(lam, P))
    S = psd_fn(w / V) / V  # per rad/s
    G = np.abs(H) ** 2 * S[:, None] * 2 * np.pi  # per Hz
    f, wf = w / (2 * np.pi), wts / (2 * np.pi)
    var = wf @ G
    return f, wf, H, G, var, lam


def _stable_or_raise(model, lam: np.ndarray, cc_list=None) -> None:
    re = lam.real
    k = int(np.argmax(re))
    if re[k] <= 1e-9 * max(1.0, abs(lam[k])):
        return
    from ._stability_probe import critical_speed_kmh, describe_mode

    what = describe_mode(model, lam[k], cc_list)
    vc = critical_speed_kmh(model, cc_list)
    vc_s = f"{vc:.1f} km/h" if vc is not None else "below 5 km/h"
    raise UnstableError(
        f"the linearised vehicle is unstable at {model.scene.track.speed_kmh:g} km/h, so it has no stationary "
        f"response: {what} (lambda = {lam[k].real:.3g} {'+' if lam[k].imag >= 0 else '-'} {abs(lam[k].imag):.3g}i 1/s, "
        f"{abs(lam[k].imag) / (2 * np.pi):.2f} Hz). Linear critical speed {vc_s}: run below it, or use a "
        f"time-domain engine (simulation.engine: reference) for the limit cycle")


def comfort_from_psd(f: np.ndarray, wf: np.ndarray, G: np.ndarray) -> dict:
    """EN 12299 W_d-weighted r.m.s. and Sperling's W_z from a one-sided acceleration PSD G(f)
    [(m/s^2)^2/Hz], exact (no windowing): sqrt(int |W_d|^2 G df), (2 int B_y^2 G_cm df)^0.15."""
    from ..comfort import sperling_lateral_gain, wd_gain

    wd = float(np.sqrt(wf @ (wd_gain(f) ** 2 * G)))
    wz = float((2.0 * (wf @ (sperling_lateral_gain(f) ** 2 * G * 1e4))) ** 0.15)
    return {"wd_rms": wd, "continuous_comfort_p95": None, "continuous_comfort_windows": 0, "sperling_wz": wz}


def expected_max(sigma: float, sigma_rate: float, T: float) -> float:
    """Davenport's expected largest |y| of a stationary Gaussian process over T seconds:
    sigma (sqrt(2 ln(2 nu0 T)) + 0.5772 / sqrt(2 ln(2 nu0 T))), nu0 = sigma_rate / (2 pi sigma)
    the zero up-crossing rate (2 nu0 T extremes of either sign)."""
    if sigma <= 0 or T <= 0:
        return 0.0
    n = 2 * sigma_rate / (2 * np.pi * sigma) * T
    if n <= 1.0:
        return sigma
    r = math.sqrt(2 * math.log(n))
    return float(sigma * (r + 0.5772 / r))


def frequency_model(scene):
    """The model without an alignment grid (the frequency engine never synthesises one)."""
    from ..model import Model, contact_constants, initial_state
    from ..physics import suspension
    from ..physics.track import AlignmentGrid, wheelset_offsets

    v = scene.vehicle
    cc, derived = contact_constants(scene)
    K, C = suspension.stiffness_damping(v)
    z = np.zeros(4)
    return Model(scene=scene, V=scene.speed, mass=suspension.mass_diagonal(v), K=K, C=C, contact=cc,
                 track=AlignmentGrid(z, z, z, 1.0), offsets=wheelset_offsets(v.a_c, v.a_b),
                 x0=initial_state(scene), derived=derived)


_BLAS = None


def _one_blas_thread():
    """BLAS threads cost more than they give on these small matrices (and on a shared machine
    they compete with every other process): 10x faster with one thread."""
    global _BLAS
    try:
        if _BLAS is None:
            from threadpoolctl import ThreadpoolController

            _BLAS = ThreadpoolController()
        return _BLAS.limit(limits=1, user_api="blas")
    except Exception:  # noqa: BLE001 - no threadpoolctl: correct, only slower
        import contextlib

        return contextlib.nullcontext()


def respond(model, level: int = 1, keep_H: bool = True) -> FrequencyResponse:
    """The stationary response of ``model`` by its scene's ``simulation.linearisation``."""
    with _one_blas_thread():
        return _respond(model, level, keep_H)


def _respond(model, level: int, keep_H: bool) -> FrequencyResponse:
    t0 = time.perf_counter()
    scene = model.scene
    check_supported(model)
    method = getattr(scene.simulation, "linearisation", "tangent")
    psd_fn, psd_info = input_psd(scene, model)
    if method == "statistical":
        from ._equivalent import statistical_solution

        sol = statistical_solution(model, psd_fn, level)
    else:
        J, LJ, NJ = jacobians(model)
        A, E = input_matrices_of(J)
        out = output_matrices(scene, LJ, NJ)
        eig = np.linalg.eig(A)
        _stable_or_raise(model, eig[0])
        f, wf, H, G, var, lam = _spectral(scene, A, E, out, model.offsets, psd_fn, level, eig)
        sol = {"f": f, "wf": wf, "H": H, "G": G, "var": var, "lam": lam, "out": out, "iterations": [], "gains": {},
               "A": A}
    out, f, G, var = sol["out"], sol["f"], sol["G"], sol["var"]
    names = out.names
    psd = {n: G[:, i] for i, n in enumerate(names)}
    rms = {n: float(np.sqrt(max(var[i], 0.0))) for i, n in enumerate(names)}
    comfort = {p: comfort_from_psd(f, sol["wf"], psd[f"floor/{p}/a_y"]) for p in FLOOR_POINTS}
    info = {"band_rad_per_m": [2 * np.pi / scene.track.irregularity.wavelength_max,
                               2 * np.pi / scene.track.irregularity.wavelength_min],
            "band_hz": [float(f[0]), float(f[-1])], "frequencies": int(f.size), "quadrature": "Gauss-Legendre, 3 per panel",
            **psd_info}
    resp = FrequencyResponse(scene=scene, method=method, f=f, weights=sol["wf"], psd=psd, rms=rms, comfort=comfort,
                             eigenvalues=sol["lam"], iterations=sol["iterations"], gains=sol["gains"], info=info,
                             H=sol["H"] if keep_H else None, names=names, A=sol.get("A"))
    resp.wall_time_s = time.perf_counter() - t0
    return resp


# ------------------------------------------------------------------------------------------
# the engine object


def check_supported(model) -> None:
    """Raise SceneError for what a stationary linear response cannot represent, naming what to use."""
    scene = model.scene
    track, sim, irr = scene.track, scene.simulation, scene.track.irregularity
    profile = getattr(track, "speed_profile", None)
    if profile:
        raise SceneError("track.speed_profile: the frequency engine needs one constant speed (a stationary "
                         "response); remove the profile and set track.speed_kmh, or use simulation.engine: reference")
    if irr.file is not None and irr.spectrum != "file":
        raise SceneError(
            f"track.irregularity.file '{irr.file}': a measured alignment has no PSD of its own; set "
            "track.irregularity.spectrum: file to use its Welch estimate (resolution stated in the summary), "
            "or run it in the time domain with simulation.engine: reference")
    if irr.spectrum == "file" and irr.file is None:
        raise SceneError("track.irregularity.spectrum 'file' needs track.irregularity.file (CSV of position m, deviation m)")
    if sim.initial:
        raise SceneError("simulation.initial: the frequency engine computes the stationary response, which has no "
                         "initial condition; remove simulation.initial, or use simulation.engine: reference for a transient")
    if sim.exudyn_formulation == "tree":
        raise SceneError("simulation.exudyn_formulation: 'tree' belongs to the exudyn engine; the frequency engine "
                         "linearises the reference equations. Remove the key, or use simulation.engine: exudyn")


def linearize(model):
    from .reference import linearize as _lin

    lin = _lin(model)
    return dataclasses.replace(lin, engine=NAME)


def stability(model) -> dict:
    lam = np.linalg.eigvals(jacobians(model)[0][:, :N_STATE])
    return {"rk4_step_limit_s": math.inf, "max_abs_eigenvalue_1_s": float(np.max(np.abs(lam)))}


class FrequencyEngine:
    """The frequency-domain engine: ``respond(model) -> FrequencyResponse`` instead of ``start``."""

    name = NAME
    check_supported = staticmethod(check_supported)
    linearize = staticmethod(linearize)
    stability = staticmethod(stability)
    respond = staticmethod(respond)

    def start(self, model):  # noqa: ARG002
        raise SceneError("the frequency engine has no time stepping; call respond(model) (mbsrail.simulate does)")


ENGINE = FrequencyEngine()
