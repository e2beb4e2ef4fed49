"""Root locus against speed, mode tracking by eigenvector continuity, linear critical speed.

Speed enters the linearised equations only through the creepages (terms in 1/V, seed eqs 3.9,
3.12) and the gyroscopic moment J_yw (V/r0) phi_w' (linear in V); Polach's tangent at zero
creepage does not depend on V. So A(V) = A0 + V A1 + A2 / V exactly, and three linearisations
through the engine (:func:`mbsrail.linearize`) give A at every speed. :class:`SpeedFamily` fits
the three matrices and checks the fit against a fourth linearisation; if the check fails (an
engine whose linearisation has other speed dependence), every speed is linearised directly.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from mbsrail import api
from mbsrail.analyses.modes import mode_table
from mbsrail.errors import InputError, RunFailed
from mbsrail.scene.schema import Scene

FIT_SPEEDS_KMH = (60.0, 180.0, 360.0)
CHECK_SPEED_KMH = 247.0
FIT_TOL = 1e-6  # relative Frobenius residual of the fitted A at the check speed
DAMPING_MARGIN = 0.05


class SpeedFamily:
    """A(V) of one scene on one engine: fitted from three linearisations (or direct)."""

    def __init__(self, scene: Scene, engine: str | None = None, check: bool = True) -> None:
        self.scene, self.engine = scene, engine or scene.simulation.engine
        self.calls = 0
        if scene.track.route is not None:
            # in a curve A(V) also moves with the quasi-static state (a_nc = V^2/R - g sin phi_t):
            # no fit, every speed is linearised about its own steady state
            self.lin0, self._A, self.fit_residual, self.fitted = None, [], None, False
            return
        lins = [self._lin(v) for v in FIT_SPEEDS_KMH]
        self.lin0 = lins[0]
        V = np.array(FIT_SPEEDS_KMH) / 3.6
        basis = np.stack([np.ones(3), V, 1.0 / V], axis=1)  # A = A0 + V A1 + A2/V
        coef = np.linalg.solve(basis, np.stack([lin.A.reshape(-1) for lin in lins]))
        self._A = [c.reshape(lins[0].A.shape) for c in coef]
        self.fit_residual = None
        self.fitted = True
        if check:
            ref = self._lin(CHECK_SPEED_KMH).A
            self.fit_residual = float(np.linalg.norm(self._fit(CHECK_SPEED_KMH) - ref) / np.linalg.norm(ref))
            self.fitted = self.fit_residual <= FIT_TOL

    def _lin(self, v_kmh: float):
        self.calls += 1
        return api.linearize(self.scene, engine=self.engine, speed_kmh=float(v_kmh))

    def _fit(self, v_kmh: float) -> np.ndarray:
        V = v_kmh / 3.6
        return self._A[0] + V * self._A[1] + self._A[2] / V

    def A(self, v_kmh: float) -> np.ndarray:
        return self._fit(v_kmh) if self.fitted else self._lin(v_kmh).A


def eig_all(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All eigenvalues (both of each conjugate pair) and unit eigenvectors of A."""
    lam, vec = np.linalg.eig(A)
    return lam, vec / np.linalg.norm(vec, axis=0, keepdims=True)


def mac(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Modal assurance criterion |a_i^H b_j|^2 / (|a_i|^2 |b_j|^2) between the columns."""
    num = np.abs(a.conj().T @ b) ** 2
    return num / np.outer(np.sum(np.abs(a) ** 2, 0), np.sum(np.abs(b) ** 2, 0))


def track(eigs: list[tuple[np.ndarray, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Order the eigenpairs of successive speeds into branches by eigenvector continuity: at each
    step the assignment that maximises the total MAC with the previous step (Hungarian
    algorithm on 1 - MAC). A small eigenvalue-distance term only breaks ties between nearly
    equal shapes (conjugate pairs: v and conj(v) have equal MAC with a real-ish previous shape).
    Returns (lambda (n_speeds, n), MAC with the previous step (n_speeds, n))."""
    from scipy.optimize import linear_sum_assignment  # here: scipy.optimize is 0.3 s to import

    lam0, vec0 = eigs[0]
    n = lam0.size
    out = np.empty((len(eigs), n), dtype=complex)
    quality = np.ones((len(eigs), n))
    out[0] = lam0
    prev_vec, prev_lam = vec0, lam0
    for k in range(1, len(eigs)):
        lam, vec = eigs[k]
        M = mac(prev_vec, vec)
        scale = np.maximum(np.abs(prev_lam)[:, None], 1.0)
        cost = (1.0 - M) + 1e-3 * np.abs(prev_lam[:, None] - lam[None, :]) / scale
        rows, cols = linear_sum_assignment(cost)
        perm = np.empty(n, dtype=int)
        perm[rows] = cols
        out[k] = lam[perm]
        quality[k] = M[rows, cols][np.argsort(rows)]
        prev_vec, prev_lam = vec[:, perm], lam[perm]
    return out, quality


@dataclass
class Locus:
    speeds_kmh: np.ndarray
    eigenvalues: np.ndarray  # (n_speeds, n_branches), tracked
    names: list[str]  # name of each branch at the first speed
    min_mac: np.ndarray  # (n_branches,) worst step-to-step MAC along each branch
    info: dict = field(default_factory=dict)

    @property
    def damping_ratio(self) -> np.ndarray:
        lam = self.eigenvalues
        return -lam.real / np.maximum(np.abs(lam), 1e-300)

    @property
    def frequency_hz(self) -> np.ndarray:
        return np.abs(self.eigenvalues.imag) / (2 * np.pi)

    def oscillatory(self) -> np.ndarray:
        """Branches shown in the figures: one of each conjugate pair (Im >= 0 on average),
        oscillating somewhere in the range."""
        im = self.eigenvalues.imag
        return np.flatnonzero((im.mean(axis=0) >= 0) & (np.abs(im).max(axis=0) > 1e-6))


def validate_range(v_from: float, v_to: float, step: float) -> None:
    for name, v in (("--from", v_from), ("--to", v_to), ("--step", step)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating, np.integer)):
            raise InputError(f"{name}: must be a speed in km/h (a number), got {v!r}")
        if not math.isfinite(v) or v <= 0:
            raise InputError(f"{name}: must be a positive speed in km/h, got {v:g}")
    if v_to <= v_from:
        raise InputError(f"--from {v_from:g} --to {v_to:g}: the speed range is empty or reversed "
                         f"(--to must be above --from)")
    if step > v_to - v_from:
        raise InputError(f"--step {step:g}: larger than the range --from {v_from:g} --to {v_to:g}")


def speed_grid_size(v_from: float, v_to: float, step: float) -> float:
    """The number of speeds of :func:`speed_grid` (a float: asked before the grid is built)."""
    return math.floor((v_to - v_from) / step + 1e-9) + 2.0


def speed_grid(v_from: float, v_to: float, step: float) -> np.ndarray:
    validate_range(v_from, v_to, step)
    n = int(math.floor((v_to - v_from) / step + 1e-9))
    grid = v_from + step * np.arange(n + 1)
    return grid if grid[-1] >= v_to - 1e-9 else np.append(grid, v_to)


def root_locus(family: SpeedFamily, speeds_kmh: np.ndarray, name_at_kmh: float | None = None,
               on_speed: Callable[[int], None] | None = None) -> Locus:
    """Tracked eigenvalues at every speed; each branch named from the modes at ``name_at_kmh``
    (default: the scene's speed if in the range, else the middle of it), where it is matched by
    eigenvalue to :func:`mbsrail.analyses.modes.mode_table`. ``on_speed(k)`` after the k-th
    speed (a progress bar; it may raise to stop)."""

    speeds_kmh = np.asarray(speeds_kmh, float)
    eigs, limit = eigs_while_steady(family, speeds_kmh, on_speed)
    speeds_kmh = speeds_kmh[:len(eigs)]
    lam, quality = track(eigs)
    v_name = name_at_kmh if name_at_kmh is not None else family.scene.track.speed_kmh
    if not speeds_kmh[0] <= v_name <= speeds_kmh[-1]:
        v_name = 0.5 * (speeds_kmh[0] + speeds_kmh[-1])
    k_ref = int(np.argmin(np.abs(speeds_kmh - v_name)))
    lin = _lin_like(family, speeds_kmh[k_ref]) if family.fitted else family._lin(speeds_kmh[k_ref])
    table = mode_table(lin)
    names = []
    for lam_b in lam[k_ref]:
        target = complex(lam_b.real, abs(lam_b.imag))
        names.append(min(table, key=lambda m: abs(m.eigenvalue - target)).name)
    return Locus(speeds_kmh=speeds_kmh, eigenvalues=lam, names=names,
                 min_mac=quality[1:].min(axis=0) if len(speeds_kmh) > 1 else np.ones(lam.shape[1]),
                 info={"names_at_kmh": float(speeds_kmh[k_ref])} | limit)


def eigs_while_steady(family: SpeedFamily, speeds_kmh: np.ndarray,
                      on_speed: Callable[[int], None] | None = None) -> tuple[list, dict]:
    """:func:`eig_all` at each speed, up to the first speed at which a curved scene's vehicle has
    no quasi-static state to linearise about (it would be in flange contact beyond Nadal, or
    off the rail): the eigen-decompositions below it, and that speed and the reason (none on
    straight track, where every speed has one)."""
    eigs: list = []
    for k, v in enumerate(speeds_kmh):
        try:
            eigs.append(eig_all(family.A(v)))
        except RunFailed as exc:
            if family.scene.track.route is None or k < 2:
                raise
            return eigs, {"no_steady_state_from_kmh": float(v), "no_steady_state_reason": str(exc)}
        if on_speed is not None:
            on_speed(k + 1)
    return eigs, {}


def _lin_like(family: SpeedFamily, v_kmh: float):
    """A LinearModel carrying the fitted A at v (M from the first fit linearisation: the mass
    matrix does not depend on speed), for naming."""

    if family.lin0 is None:  # not fitted (a curve): the linearisation itself
        return family._lin(v_kmh)
    return replace(family.lin0, A=family.A(v_kmh), speed_kmh=float(v_kmh))


def max_real(family: SpeedFamily, v_kmh: float) -> float:
    return float(np.max(np.linalg.eigvals(family.A(v_kmh)).real))


def min_damping(family: SpeedFamily, v_kmh: float) -> float:
    """Least damping ratio of the oscillating modes at v (negative: unstable)."""
    lam = np.linalg.eigvals(family.A(v_kmh))
    osc = lam[np.abs(lam.imag) > 1e-3 * np.abs(lam)]
    if not osc.size:
        return 1.0
    return float(np.min(-osc.real / np.abs(osc)))


def _branch_value(family: SpeedFamily, ref_vec: np.ndarray, what: str):
    """f(v): the real part or the damping ratio of the eigenvalue at v whose eigenvector is
    closest (MAC) to ``ref_vec``: one tracked branch between two grid speeds."""
    def f(v: float) -> float:
        lam, vec = eig_all(family.A(v))
        k = int(np.argmax(mac(ref_vec[:, None], vec)[0]))
        return float(lam[k].real if what == "real" else -lam[k].real / abs(lam[k]))
    return f


def critical_speed(family: SpeedFamily, v_from: float = 20.0, v_to: float = 400.0, step: float = 5.0,
                   xtol: float = 0.01) -> dict:
    """The linear critical speed (lowest speed where a real part crosses zero), bracketed on a grid
    of ``step`` km/h (modes tracked by :func:`track`) and solved to ``xtol`` km/h on the largest
    real part (on the crossing branch's own real part, by Brent's method, if another mode is
    unstable already); the mode that goes unstable and its frequency;
    the speed where that branch's damping ratio falls to 5 % (and where the least damping of all
    modes does); the least damping ratio found."""
    from scipy.optimize import brentq  # lazy: scipy.optimize 1.2 s at import (tools/import_costs.py)


    grid = speed_grid(v_from, v_to, step)
    eigs, limit = eigs_while_steady(family, grid)
    grid = grid[:len(eigs)]
    lam, _q = track(eigs)
    # the tracked branch's eigenvectors, in branch order, at every grid speed
    vecs = []
    for (l_k, v_k), row in zip(eigs, lam):
        order = [int(np.flatnonzero(l_k == x)[0]) for x in row]
        vecs.append(v_k[:, order])
    re = lam.real
    osc = np.abs(lam.imag) > 1e-3 * np.abs(lam)
    zeta_all = np.where(osc, -re / np.maximum(np.abs(lam), 1e-300), np.inf)
    zmin = zeta_all.min(axis=1)
    out: dict = limit | {"range_kmh": [float(grid[0]), float(grid[-1])], "least_damping_ratio": float(zmin.min()),
                 "least_damping_at_kmh": float(grid[int(np.argmin(zmin))])}
    mr = re.max(axis=1)
    branch = None
    if np.all(mr >= 0):
        out.update(state="unstable at every speed of the range", critical_speed_kmh=None)
    elif np.all(mr < 0):
        out.update(state="stable at every speed of the range", critical_speed_kmh=None)
    else:
        hits = [(k, b) for k in range(len(grid) - 1) for b in range(lam.shape[1]) if re[k, b] < 0 <= re[k + 1, b]]
        if not hits or mr[0] >= 0:
            out.update(state="unstable at the lowest speed of the range", critical_speed_kmh=None)
        if hits:
            k = min(h[0] for h in hits)
            crossing = [b for kk, b in hits if kk == k]
            if mr[k] < 0:
                # every mode stable at grid[k]: the lowest crossing is the largest real part's root.
                # Not the root of the first branch in index order: two nearly equal modes (the bogies'
                # in-phase and antiphase hunting, 0.03 rad/s apart) can both cross in one interval.
                vc = _bisect_max_real(family, float(grid[k]), float(grid[k + 1]), xtol)
                lam_v, vec_v = eig_all(family.A(vc))
                top = vec_v[:, int(np.argmax(lam_v.real))]
                branch = max(crossing, key=lambda b: float(mac(vecs[k + 1][:, b:b + 1], top[:, None])[0, 0]))
            else:  # another mode is unstable already: follow the crossing branch by its shape
                branch = crossing[0]
                f = _branch_value(family, vecs[k][:, branch], "real")
                try:
                    vc = float(brentq(f, grid[k], grid[k + 1], xtol=xtol))
                except ValueError:  # the MAC-followed branch does not change sign at the grid ends
                    vc = float(grid[k] - re[k, branch] * (grid[k + 1] - grid[k]) / (re[k + 1, branch] - re[k, branch]))
            if mr[0] < 0:
                out.update(state="critical speed found")
            out["critical_speed_kmh"] = round(vc, 2)
            lam_c = complex(lam[k + 1, branch].real, abs(lam[k + 1, branch].imag))
            out["unstable_frequency_hz"] = round(abs(lam_c.imag) / (2 * np.pi), 4)
            if isinstance(family, SpeedFamily):  # a vehicle: name the mode
                lin = _lin_like(family, vc) if family.fitted else family._lin(vc)
                m = min(mode_table(lin), key=lambda m: abs(m.eigenvalue - lam_c))
                out["unstable_mode"] = m.name
                out["unstable_frequency_hz"] = round(m.frequency_hz, 4)
                out["unstable_dominant_dofs"] = m.dominant_dofs()
    if branch is not None:
        zb = -re[:, branch] / np.maximum(np.abs(lam[:, branch]), 1e-300)
        idx = np.flatnonzero((zb[:-1] > DAMPING_MARGIN) & (zb[1:] <= DAMPING_MARGIN))
        if idx.size:
            k = int(idx[0])
            f = _branch_value(family, vecs[k][:, branch], "zeta")
            out["speed_at_5pct_damping_kmh"] = round(float(brentq(lambda v: f(v) - DAMPING_MARGIN, grid[k], grid[k + 1],
                                                               xtol=xtol)), 2)
        else:
            out["speed_at_5pct_damping_kmh"] = None
    else:
        out["speed_at_5pct_damping_kmh"] = None
    idx = np.flatnonzero((zmin[:-1] > DAMPING_MARGIN) & (zmin[1:] <= DAMPING_MARGIN))
    if zmin[0] <= DAMPING_MARGIN:  # at or below 5 % from the range's start: that speed, not a later crossing
        out["speed_least_damping_all_modes_at_5pct_kmh"] = round(float(grid[0]), 2)
    else:
        out["speed_least_damping_all_modes_at_5pct_kmh"] = (
            None if not idx.size else round(float(brentq(lambda v: min_damping(family, v) - DAMPING_MARGIN,
                                                         grid[idx[0]], grid[idx[0] + 1], xtol=xtol)), 2))
    if zmin[0] <= DAMPING_MARGIN:
        out["note"] = (f"the least damped mode of all is at or below 5 % already at {grid[0]:g} km/h "
                       f"(zeta = {zmin[0]:.3f}); the 5 % speed above is that of the branch that goes unstable")
    if isinstance(family, SpeedFamily):
        out["fit"] = {"A(V) = A0 + V A1 + A2/V": family.fitted, "relative_residual": family.fit_residual,
                      "linearisations": family.calls}
    return out


def first_critical_speed(family: SpeedFamily, v_from: float, v_to: float, step: float,
                         xtol: float = 0.01) -> tuple[float | None, str]:
    """(linear critical speed [km/h] or None, state): the lowest speed where the largest real part
    of all eigenvalues crosses zero, bracketed on a ``step`` grid of eigenvalues only (no
    eigenvectors, no mode tracking, no naming) and solved by bisection on that largest real
    part, which is continuous in V (:func:`_bisect_max_real`). While every mode is stable at ``v_from`` this is the
    crossing :func:`critical_speed` finds by tracking branches (the first branch to cross makes
    the largest real part cross; tests/analyses/test_stability.py compares the two); a vehicle already
    unstable at ``v_from`` goes to :func:`critical_speed` for its full verdict. The scan stops at
    the first unstable grid speed. What a study point and a design evaluation need, at a fraction
    of the cost of the full report."""
    grid = speed_grid(v_from, v_to, step)
    if max_real(family, grid[0]) >= 0:
        res = critical_speed(family, v_from, v_to, step, xtol)
        return res.get("critical_speed_kmh"), res["state"]
    k = next((k for k in range(1, grid.size) if max_real(family, grid[k]) >= 0), None)  # upwards
    if k is None:
        return None, "stable at every speed of the range"
    return round(_bisect_max_real(family, float(grid[k - 1]), float(grid[k]), xtol), 2), "critical speed found"


def _bisect_max_real(family: SpeedFamily, lo: float, hi: float, xtol: float) -> float:
    """The root of the largest real part in [lo, hi] (negative at lo, not at hi) by halving the
    bracket to ``xtol`` km/h: robust where two modes cross together, and no scipy.optimize import."""
    while hi - lo > xtol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if max_real(family, mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)


def point_stability(scene: Scene, which: list[str] | tuple[str, ...] = ("critical_speed", "min_damping"),
                    v_from: float = 20.0, v_to: float = 500.0) -> dict:
    """What a study point reports (``report.stability``): the linear critical speed over
    ``v_from``..``v_to`` km/h (NaN if stable over all of it) and the least damping ratio of the
    oscillating modes at the scene's speed."""
    fam = SpeedFamily(scene)
    out: dict = {}
    if "critical_speed" in which:
        vc, _state = first_critical_speed(fam, v_from, v_to, step=10.0)
        out["critical_speed_kmh"] = math.nan if vc is None else float(vc)
    if "min_damping" in which:
        out["min_damping"] = min_damping(fam, scene.track.speed_kmh)
    return out
