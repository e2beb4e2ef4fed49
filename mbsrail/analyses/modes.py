"""Modes of the linearised vehicle: energy shares per body and per DOF, and a plain name.

Shares are of the modal kinetic energy, T_i = 1/2 m_i |lambda v_i|^2 per DOF (the mass matrix is
diagonal in the seed's coordinates), plus 1/2 J_yw |omega_j|^2 for the spin-rate perturbations,
so a mode of the non-oscillating creep/spin kind is named too. The |lambda|^2 factor is common
to a mode, so the shares are m_i |v_i|^2 / sum. Names follow the usual vocabulary of GENSYS
MODAL/SIMPACK reports: carbody lower/upper sway by the roll centre's height (above the carbody
centre of mass for the lower sway: the carbody swings like a pendulum), yaw; bogie yaw/hunting,
lateral, roll; wheelset kinematic (oscillating), creep (real) and spin.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mbsrail.core.coordinates import SEED_LAYOUT, Layout
from mbsrail.model.linear import LinearModel, Modes


def body_dofs(lay: Layout) -> dict[str, list[int]]:
    """Each body's DOF indices in q."""
    return {b: [i for i, n in enumerate(lay.dof_names) if n.split("/")[0] == b] for b in lay.bodies}


BODY_DOFS = body_dofs(SEED_LAYOUT)  # the seed's


@dataclass(frozen=True)
class ModeInfo:
    index: int
    eigenvalue: complex
    frequency_hz: float
    damping_ratio: float
    name: str
    body_share: dict[str, float]
    dof_share: dict[str, float]  # the DOFs (17 for the seed) and the spin rates (4)

    def dominant_bodies(self, threshold: float = 0.15) -> list[str]:
        return [b for b, s in sorted(self.body_share.items(), key=lambda kv: -kv[1]) if s >= threshold]

    def dominant_dofs(self, n: int = 3, threshold: float = 0.05) -> list[str]:
        return [d for d, s in sorted(self.dof_share.items(), key=lambda kv: -kv[1])[:n] if s >= threshold]

    def to_dict(self) -> dict:
        return {"name": self.name, "eigenvalue": [self.eigenvalue.real, self.eigenvalue.imag],
                "frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "dominant_bodies": self.dominant_bodies(), "dominant_dofs": self.dominant_dofs(),
                "body_share": self.body_share, "dof_share": self.dof_share}


def energy_shares(lin: LinearModel, modes: Modes) -> np.ndarray:
    """(n_dof + wheelsets, n) kinetic-energy shares: the DOFs then the spin rates; columns sum to 1."""
    m = np.diag(lin.M)  # masses/inertias then J_yw per wheelset
    n, nw = lin.layout.n_dof, lin.layout.n_wheelsets
    vec = modes.vectors
    lam2 = np.abs(modes.eigenvalues) ** 2  # velocity = lambda * displacement
    e = np.vstack([m[:n, None] * np.abs(vec[:n]) ** 2 * lam2[None, :],
                   m[n:, None] * np.abs(vec[2 * n:2 * n + nw]) ** 2])
    return e / np.maximum(e.sum(axis=0, keepdims=True), 1e-300)


def _phase_sign(a: complex, b: complex) -> float:
    """+1 if a and b are in phase (within 90 degrees), -1 in antiphase."""
    return 1.0 if (a * np.conj(b)).real >= 0 else -1.0


def _list(js: list[int]) -> str:
    return "/".join(map(str, js))


def name_mode(lam: complex, v: np.ndarray, share: np.ndarray, lay: Layout = SEED_LAYOUT) -> str:
    """A plain name from the energy shares (DOFs + spins) and the phases of shape v (the state's)."""
    dof = dict(zip(list(lay.dof_names) + list(lay.spin_names), share))
    bd = BODY_DOFS if lay == SEED_LAYOUT else body_dofs(lay)
    body = {b: sum(dof[lay.dof_names[i]] for i in bd[b]) for b in lay.bodies}
    nums = range(1, lay.n_wheelsets + 1)  # wheelset j is "wheelset<j>"
    for j in nums:
        body[f"wheelset{j}"] += dof[f"wheelset{j}/omega"]
    # a (nearly) critically damped pair is named like a real mode
    oscillating = abs(lam.imag) > 1e-3 * max(1e-12, abs(lam))
    spin_total = sum(dof[f"wheelset{j}/omega"] for j in nums)
    top = max(body, key=body.__getitem__)
    bogies = sum(body[b] for b in lay.bogies)
    wheelsets = sum(body[f"wheelset{j}"] for j in nums)

    if spin_total > 0.5:
        js = [j for j in nums if dof[f"wheelset{j}/omega"] > 0.15]
        return f"wheelset {_list(js)} spin" + (" (oscillating)" if oscillating else "")
    if body["carbody"] > 0.4:
        y, phi, alpha = (dof[f"carbody/{k}"] for k in ("y", "phi", "alpha"))
        if not oscillating:
            return "carbody (real)"
        if alpha > y + phi:
            return "carbody yaw"
        if abs(v[1]) < 1e-12:
            return "carbody lateral"
        # a point h above the CoM moves y - h phi (seed convention): the roll centre is at h_r = y/phi.
        # Lower sway: roll centre below the CoM (bottom and top move in opposite directions or the
        # top more); upper sway: roll centre above it.
        h_r = (v[0] / v[1]).real
        return "carbody lower sway" if h_r < 0 else "carbody upper sway"
    if (wheelsets > 0.6 and bogies < 0.2 * wheelsets or top.startswith("wheelset") and bogies < 0.35
            or not lay.bogies):  # without bogies, what the carbody does not dominate is the wheelsets'
        js = [j for j in nums if body[f"wheelset{j}"] > 0.15 * wheelsets]
        what = "wheelset" if len(js) == 1 else "wheelsets"
        return f"{what} {_list(js)} {'kinematic' if oscillating else 'creep (real)'}"
    # a bogie with its wheelsets (the seed's: bogie i carries wheelsets 2i - 1 and 2i)
    group = {i: body[f"bogie{i}"] + body[f"wheelset{2 * i - 1}"] + body[f"wheelset{2 * i}"] for i in (1, 2)}
    which = [i for i in (1, 2) if group[i] > 0.25 * (group[1] + group[2])]
    rel = ""
    if len(which) == 2:
        b1, b2 = v[list(lay.bogie_index(0))], v[list(lay.bogie_index(1))]
        k = int(np.argmax(np.abs(b1) + np.abs(b2)))
        rel = " in phase" if _phase_sign(b1[k], b2[k]) > 0 else " in antiphase"
        who = "bogies"
    else:
        who = f"bogie {which[0]}"
    sub = {k: sum(dof[f"bogie{i}/{k}"] for i in which) for k in ("y", "phi", "alpha")}
    ws = sum(body[f"wheelset{2 * i - 1}"] + body[f"wheelset{2 * i}"] for i in which)
    if not oscillating:
        return f"{who} creep (real){rel}"
    if ws > 0.2 * (ws + sum(sub.values())):
        kind = "yaw/hunting"  # wheelsets take part: the bogie's kinematic (hunting) mode
    elif sub["alpha"] >= max(sub["y"], sub["phi"]):
        kind = "yaw"
    elif sub["phi"] > sub["y"]:
        kind = "roll/lateral"
    else:
        kind = "lateral"
    return f"{who} {kind}{rel}"


def mode_table(lin: LinearModel, modes: Modes | None = None) -> list[ModeInfo]:
    """Every mode of ``lin`` (one of each conjugate pair), sorted by frequency, with its shares and name."""
    modes = modes if modes is not None else lin.eigen()
    shares = energy_shares(lin, modes)
    lay = lin.layout
    bd = BODY_DOFS if lay == SEED_LAYOUT else body_dofs(lay)
    keys = list(lay.dof_names) + list(lay.spin_names)
    # the per-mode arrays once (the Modes properties recompute over all modes at every access)
    freq, zeta = modes.frequency_hz.tolist(), modes.damping_ratio.tolist()
    out = []
    for k in range(len(modes)):
        s = shares[:, k]
        sl = s.tolist()
        dof = dict(zip(keys, sl))
        body = {b: sum(sl[i] for i in bd[b]) for b in lay.bodies}
        for j in range(1, lay.n_wheelsets + 1):
            body[f"wheelset{j}"] += dof[f"wheelset{j}/omega"]
        lam = complex(modes.eigenvalues[k])
        out.append(ModeInfo(index=k, eigenvalue=lam, frequency_hz=freq[k], damping_ratio=zeta[k],
                            name=name_mode(lam, modes.vectors[:, k], s, lay), body_share=body, dof_share=dof))
    return out


def hunting_frequency(lin: LinearModel, modes: Modes | None = None) -> float:
    """The frequency [Hz] of the least damped oscillating bogie mode of ``lin`` above 0.5 Hz (the
    least damped oscillating mode if none is a bogie's, as on a vehicle without bogies): the
    centre f0 of EN 14363's band (:mod:`mbsrail.analyses.criteria`). ``modes``: ``lin``'s, if already
    computed (:func:`mbsrail.model.linear.modes_of` of an engine's eigen-decomposition), else
    ``lin.eigen()``. The modes are named (:func:`name_mode`) from the least damped up, until the
    first bogie mode: the same mode as the least damping ratio over :func:`mode_table`'s bogie modes."""
    modes = modes if modes is not None else lin.eigen()
    fast = modes.frequency_hz > 0.5  # only these are candidates: the others are not named at all
    modes = Modes(eigenvalues=modes.eigenvalues[fast], vectors=modes.vectors[:, fast], n_dof=modes.n_dof)
    shares = energy_shares(lin, modes)
    freq, zeta = modes.frequency_hz, modes.damping_ratio
    first = None  # the least damped oscillating mode, whatever its name
    for k in np.argsort(zeta, kind="stable"):  # ties in frequency order, as min() over the table
        name = name_mode(complex(modes.eigenvalues[k]), modes.vectors[:, k], shares[:, k], lin.layout)
        if "(real)" in name:
            continue
        if name.startswith("bogie"):
            return float(freq[k])
        first = k if first is None else first
    if first is None:
        raise ValueError("the linearised vehicle has no oscillating mode above 0.5 Hz to centre the band on")
    return float(freq[first])
