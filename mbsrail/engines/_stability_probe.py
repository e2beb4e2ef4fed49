"""A small private helper of the frequency engine: what an unstable vehicle's message needs (the
unstable mode, its frequency, the linear critical speed). Not the project's stability analysis,
which lives in its own module; this only bisects the largest real part of the linearised
vehicle's eigenvalues (the same Jacobian as the frequency engine) over the speed.
"""
from __future__ import annotations

import numpy as np

from mbsrail.engines._linearised import assemble


class UnstableError(Exception):
    """The vehicle is unstable at the scene's speed: no stationary response (exit code 3)."""


def stable_or_raise(model, lam: np.ndarray, ccs=None) -> None:
    """Raise :class:`UnstableError` naming the unstable mode and the linear critical speed if an
    eigenvalue ``lam`` of the linear vehicle (contact ``ccs`` per wheelset) has Re > 0."""
    re = lam.real
    k = int(np.argmax(re))
    if re[k] <= 1e-9 * max(1.0, abs(lam[k])):
        return
    what = describe_mode(model, lam[k], ccs)
    vc = critical_speed_kmh(model, ccs)
    vc_s = f"{vc:.1f} km/h" if vc is not None else "below 5 km/h"
    raise UnstableError(
        f"the linearised vehicle is unstable at {model.V * 3.6:g} km/h, so it has no stationary "
        f"response: {what} (lambda = {lam[k].real:.3g} {'+' if lam[k].imag >= 0 else '-'} {abs(lam[k].imag):.3g}i 1/s, "
        f"{abs(lam[k].imag) / (2 * np.pi):.2f} Hz). Linear critical speed {vc_s}: run below it, or use a "
        f"time-domain engine (simulation.engine: reference) for the limit cycle")


def _max_real(model, V: float, ccs=None) -> float:
    ccs = ccs or [model.contact] * model.layout.n_wheelsets
    J = assemble(model, ccs, V)[0]
    lam = np.linalg.eigvals(J[:, :model.layout.n_state])
    return float(np.max(lam.real))


def critical_speed_kmh(model, ccs=None, v_min_kmh: float = 5.0, tol_kmh: float = 0.05) -> float | None:
    """The lowest speed (below the scene's) at which the linearised vehicle becomes unstable,
    by bisection between ``v_min_kmh`` and the scene's speed; None if unstable at v_min_kmh."""
    lo, hi = v_min_kmh / 3.6, model.V
    if _max_real(model, hi, ccs) <= 0:
        return model.V * 3.6  # stable at the scene's speed: the critical speed is not below it
    if _max_real(model, lo, ccs) > 0:
        return None
    while (hi - lo) * 3.6 > tol_kmh:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _max_real(model, mid, ccs) <= 0 else (lo, mid)
    return 0.5 * (lo + hi) * 3.6


def describe_mode(model, lam: complex, ccs=None) -> str:
    """'mode dominated by wheelset1/y, bogie1/alpha' from the eigenvector of ``lam``."""
    lay = model.layout
    ccs = ccs or [model.contact] * lay.n_wheelsets
    A = assemble(model, ccs)[0][:, :lay.n_state]
    w, v = np.linalg.eig(A)
    k = int(np.argmin(np.abs(w - lam)))
    disp = np.abs(v[:lay.n_dof, k])
    # compare lateral displacements and yaw angles on a common scale: yaw x half wheelbase-ish 1 m
    order = np.argsort(disp)[::-1]
    top = [lay.dof_names[i] for i in order[:3] if disp[i] >= 0.3 * disp[order[0]]]
    return "the unstable mode (hunting) is dominated by " + ", ".join(top)
