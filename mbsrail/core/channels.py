"""Named channels shared by every engine: ``"<body>/<quantity>"`` strings (SI units), the same in
the columnar file, the MCAP topics and the rerun entity paths. Engines fill them through
:func:`build_channels`; the floor points and their accelerations are defined here too."""
from __future__ import annotations

import numpy as np

from mbsrail.core.coordinates import LOAD, SEED_LAYOUT, Layout

FLOOR_POINTS = ("centre", "front", "rear")
WHEEL_QUANTITIES = ("X", "Y", "Q", "N", "flange", "Y_Q", "Tgamma")
L = LOAD

UNITS = {
    "y": "m", "phi": "rad", "alpha": "rad", "omega": "rad/s", "a_y": "m/s^2", "zeta": "m", "y_rel": "m",
    "X": "N", "Y": "N", "Q": "N", "N": "N", "flange": "N", "Y_Q": "-", "Y_sigma": "N", "Tgamma": "N",
    "iterations": "-", "not_converged": "-",
    "s": "m", "kappa": "1/m", "cant": "m", "a_nc": "m/s^2", "rcf": "-",  # mbsrail/analyses/curving_outputs.py
}


def unit_of(channel: str) -> str:
    return UNITS.get(channel.rsplit("/", 1)[-1], "")


def floor_points(scene) -> dict[str, float]:
    """Longitudinal position x_p of the three floor points [m]: the carbody centre and +-a_c,
    above the bogie centres of the seed's vehicle, above the axles of a two-axle vehicle (whose
    a_c is the half wheelbase)."""
    a_c = scene.vehicle.a_c
    return {"centre": 0.0, "front": a_c, "rear": -a_c}


def floor_terms(x_p: float, h_floor: float, lay: Layout = SEED_LAYOUT) -> dict[str, tuple[tuple[int, float], ...]]:
    """Each floor channel of a carbody point at x_p ahead of, h_floor above the CoM, as terms
    (DOF index, coefficient) of the DOFs' accelerations in the track frame: the lateral
    a_y = y'' + x_p alpha'' - h_floor phi'' (seed sign convention; DOMAIN.md sec. 6.3). Like the
    seed, it leaves out the g phi_c that a carbody-fixed accelerometer would add. The one place
    that says what the floor channels are: the time-domain engines (:func:`floor_channels`), the
    frequency engine's output rows and the Exudyn sensors (:func:`floor_from_sensor`) read it."""
    return {"a_y": ((lay.yc, 1.0), (lay.ac, x_p), (lay.pc, -h_floor))}


FLOOR_QUANTITIES = tuple(floor_terms(0.0, 0.0))
# each floor quantity's column in an acceleration sensor's samples [t, a_x, a_y, a_z] (global axes)
SENSOR_COLUMN = {"a_y": 2}


def floor_channel_names() -> list[str]:
    return [f"floor/{p}/{q}" for p in FLOOR_POINTS for q in FLOOR_QUANTITIES]


def floor_channels(qdd: np.ndarray, points: dict[str, float], h_floor: float,
                   lay: Layout = SEED_LAYOUT) -> dict[str, np.ndarray]:
    """``"floor/<point>/<quantity>"`` -> its samples, from the DOFs' accelerations qdd (n, n_dof)
    and the points' x_p (:func:`floor_terms`)."""
    out = {}
    for p, x_p in points.items():
        for q, terms in floor_terms(x_p, h_floor, lay).items():
            (i, c), *rest = terms
            a = c * qdd[:, i]
            for i, c in rest:
                a = a + c * qdd[:, i]
            out[f"floor/{p}/{q}"] = a
    return out


def floor_from_sensor(point: str, samples: np.ndarray) -> dict[str, np.ndarray]:
    """The floor channels of an acceleration sensor's samples [t, a_x, a_y, a_z] at the point
    (global axes, the Exudyn engine's straight-track formulations)."""
    return {f"floor/{point}/{q}": samples[:, c] for q, c in SENSOR_COLUMN.items()}


def flange_share(y_sigma, k: int):
    """The flange force on wheel k's side, signed as Y (wheel 1's flange, on the +y side, touches
    for Y_sigma > 0, wheel 2's for Y_sigma < 0): the wheel's whole lateral force is Y_k minus it,
    so the two wheels' add up to Sigma Y = Y_1 + Y_2 - Y_sigma (seed eq. 3.3a)."""
    return np.maximum(y_sigma, 0.0) if k == 1 else np.minimum(y_sigma, 0.0)


def channel_names(lay: Layout = SEED_LAYOUT) -> list[str]:
    names = list(lay.dof_names) + list(lay.spin_names)
    names += floor_channel_names()
    for w in lay.wheelsets:
        names += [f"{w}/zeta", f"{w}/y_rel", f"{w}/Y_sigma", f"{w}/iterations", f"{w}/not_converged"]
        for k in (1, 2):
            names += [f"{w}/wheel{k}/{q}" for q in WHEEL_QUANTITIES]
    return names + curving_channel_names(lay)


def curving_channel_names(lay: Layout = SEED_LAYOUT) -> list[str]:
    """The channels of :func:`mbsrail.analyses.curving_outputs.curving_channels` (every time-domain run)."""
    names = [f"{w}/{q}" for w in lay.wheelsets for q in ("s", "kappa", "cant")]
    names += [f"{w}/wheel{k}/rcf" for w in lay.wheelsets for k in (1, 2)]
    return names + ["carbody/a_nc"]


def build_channels(
    q: np.ndarray, omega: np.ndarray, floor: dict[str, np.ndarray], loads: np.ndarray, zeta: np.ndarray,
    lay: Layout = SEED_LAYOUT,
) -> dict[str, np.ndarray]:
    """Named channels from engine arrays: q (n, n_dof), omega (n, wheelsets), the floor channels
    (:func:`floor_channels`), loads (n, wheelsets, N_LOAD) as :data:`LOAD_COLUMNS`, zeta (n, wheelsets)."""
    ch: dict[str, np.ndarray] = {}
    for i, name in enumerate(lay.dof_names):
        ch[name] = q[:, i]
    for j, name in enumerate(lay.spin_names):
        ch[name] = omega[:, j]
    for name in floor_channel_names():
        ch[name] = floor[name]
    for j, w in enumerate(lay.wheelsets):
        ysig = loads[:, j, L["Y_sigma"]]
        ch[f"{w}/zeta"] = zeta[:, j]
        ch[f"{w}/y_rel"] = q[:, lay.wheelset_y[j]] - zeta[:, j]
        ch[f"{w}/Y_sigma"] = ysig
        # the normal-force iteration (eq. 3.21): creep-force evaluations, 1.0 if cut at max_iter
        ch[f"{w}/iterations"] = loads[:, j, L["iterations"]]
        ch[f"{w}/not_converged"] = loads[:, j, L["not_converged"]]
        flange = {k: flange_share(ysig, k) for k in (1, 2)}
        for k in (1, 2):
            Y = loads[:, j, L[f"Y{k}"]]
            Q = loads[:, j, L[f"Q{k}"]]
            ch[f"{w}/wheel{k}/X"] = loads[:, j, L[f"X{k}"]]
            ch[f"{w}/wheel{k}/Y"] = Y
            ch[f"{w}/wheel{k}/Q"] = Q
            ch[f"{w}/wheel{k}/N"] = loads[:, j, L[f"N{k}"]]
            ch[f"{w}/wheel{k}/flange"] = np.abs(flange[k])
            ch[f"{w}/wheel{k}/Tgamma"] = loads[:, j, L[f"Tgamma{k}"]]
            with np.errstate(divide="ignore", invalid="ignore"):
                ch[f"{w}/wheel{k}/Y_Q"] = np.where(Q > 0, (Y - flange[k]) / np.where(Q > 0, Q, 1.0), np.nan)
    return ch
