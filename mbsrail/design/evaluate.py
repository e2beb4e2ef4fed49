"""The evaluation interface of the design machinery and its binding to the vehicle model.

An :class:`Evaluator` maps design-variable values to named quantities (objectives and constraint
quantities). It never raises for a bad design: a failed or unusable evaluation comes back as
data, ``{"status": "failed", "reason": ...}`` with the quantities it could compute (NaN else).

:class:`SceneEvaluator` builds the scene with the variables as overrides
(:func:`mbsrail.load_scene`) and computes

- the floor r.m.s. per point and their largest, the W_d-weighted r.m.s. (EN 12299) at the
  critical point, from ``mbsrail.simulate(scene).summary`` on the design's engine;
- the linear critical speed and the least damping ratio at the service speed, from
  :func:`mbsrail.linearize` through the stability module (:mod:`mbsrail.stability.locus`);
- the Prud'homme ratio max sum Y / (10 kN + 2 Q0/3) where the run reports sum Y;
- the packaging deflection: the quasi-static secondary lateral deflection under a steady lateral
  acceleration a_q, from the suspension stiffness matrix with the wheelsets held.
"""
from __future__ import annotations

import math
import time
import traceback
from typing import Any, Protocol, runtime_checkable

import numpy as np

from mbsrail import api
from mbsrail.analyses.curving_cases import CASE_QUANTITIES
from mbsrail.core.coordinates import AC, PC, YC, bogie_index
from mbsrail.design.synthetic import SYNTHETIC
from mbsrail.errors import InputError
from mbsrail.physics.suspension import stiffness_damping
from mbsrail.stability.locus import SpeedFamily, first_critical_speed, min_damping

SCENE_QUANTITIES = (
    "rms_centre", "rms_front", "rms_rear", "rms_max", "wd_rms_critical", "wd_rms_max",
    "critical_speed_kmh", "min_damping_ratio", "sigma_y_ratio", "packaging_deflection_m",
)


@runtime_checkable
class Evaluator(Protocol):
    """``evaluate(values) -> {quantity: float, ..., "status": "ok"|"failed", "reason": str}``."""

    quantities: tuple[str, ...]
    def evaluate(self, values: dict[str, float]) -> dict[str, Any]: ...


def curve_quantities(curves) -> tuple[str, ...]:
    """'<curve>.<quantity>' for every named curve case of a design."""
    return tuple(f"{name}.{q}" for name in curves for q in CASE_QUANTITIES)


def quantities_of(evaluator: str, curves=()) -> tuple[str, ...]:
    """The quantities an evaluator named in a design file provides (KeyError: unknown), with
    the curve cases' (scene evaluator)."""
    if evaluator == "scene":
        return SCENE_QUANTITIES + curve_quantities(curves)

    if not evaluator.startswith("synthetic."):
        raise KeyError(evaluator)
    return SYNTHETIC[evaluator.removeprefix("synthetic.")].quantities


def make_evaluator(loaded) -> Evaluator:
    d = loaded.design
    if d.evaluator == "scene":
        return SceneEvaluator(loaded.base_scene, stability=d.stability.model_dump(),
                              packaging=d.packaging.model_dump(), service_speed_kmh=loaded.service_speed_kmh,
                              curves={k: c.model_dump() for k, c in d.curves.items()})

    return SYNTHETIC[d.evaluator.removeprefix("synthetic.")]()


def safe_evaluate(evaluator: Evaluator, values: dict[str, float]) -> dict[str, Any]:
    """``evaluator.evaluate`` with any exception turned into a failed result (never raises)."""
    t0 = time.perf_counter()
    try:
        out = dict(evaluator.evaluate(values))
        out.setdefault("status", "ok")
        out.setdefault("reason", "")
    except Exception as exc:  # noqa: BLE001 - recorded in the journal, the optimisation goes on
        tb = traceback.extract_tb(exc.__traceback__)
        where = f" (at {tb[-1].filename.rsplit('/', 1)[-1]}:{tb[-1].lineno})" if tb else ""
        out = {"status": "failed", "reason": f"{type(exc).__name__}: {exc}{where}"}
    for q in evaluator.quantities:
        v = out.get(q)
        out[q] = float(v) if isinstance(v, (int, float, np.floating)) and v is not None else math.nan
    out["eval_time_s"] = time.perf_counter() - t0
    return out


# --------------------------------------------------------------------------------------------
# stability: the stability module's linear critical speed and least damping ratio


def _lin_engine(scene) -> str | None:
    """The time-domain engines linearise themselves; a frequency-domain run is linearised by the
    reference engine (the same model)."""
    return None if scene.simulation.engine in ("reference", "exudyn") else "reference"


def stability_quantities(scene, v_min: float, v_max: float, scan: float, tol: float,
                         speed_kmh: float) -> tuple[float, float]:
    """(linear critical speed [km/h], least damping ratio of the oscillating modes at
    ``speed_kmh``) from :mod:`mbsrail.stability.locus` (modes tracked over speed, Brent's method).
    The critical speed is ``inf`` when stable up to ``v_max``, ``v_min`` when already unstable there."""

    family = SpeedFamily(scene, engine=_lin_engine(scene))
    vc, state = first_critical_speed(family, v_min, v_max, step=scan, xtol=tol)
    if vc is None:
        vc = v_min if state.startswith("unstable") else math.inf
    return float(vc), float(min_damping(family, speed_kmh))


def _sigma_y_ratio(inst: dict) -> float | None:
    """max over the wheelsets of the Sigma Y r.m.s. over its limit (<= 1: below the criterion)."""
    if not inst.get("evaluated") or not inst.get("sum_y"):
        return None
    worst = max(d.get("max_sliding_rms_N", d.get("band_rms_N", math.nan)) for d in inst["sum_y"].values())
    return float(worst) / float(inst["sum_y_rms_limit_N"])


# --------------------------------------------------------------------------------------------
# packaging


def secondary_deflection(vehicle, a_q: float) -> dict[str, float]:
    """Quasi-static response to a steady lateral acceleration ``a_q`` [m/s2]: inertia loads
    m_c a_q on the carbody and m_b a_q on each bogie (at their centres of mass), the wheelsets
    held; K_sub q = F over the carbody and bogie DOFs with K_sub the carbody/bogie block of the
    suspension stiffness matrix (seed eqs 3.1-3.2, E4; gravity roll terms included). Returns the
    lateral relative displacement of the secondary suspension at the secondary plane of each bogie
    y_c + h_c phi_c +- a_c alpha_c - y_b + h_b2 phi_b (the model's sign convention, read off the
    secondary spring terms of K) and the largest magnitude."""

    if getattr(vehicle, "type", "bogie_coach") != "bogie_coach":  # the seed's secondary suspension only
        raise ValueError(f"vehicle.type '{vehicle.type}' has no secondary suspension: set packaging.enabled: false")
    K, _ = stiffness_damping(vehicle)
    n = 9  # carbody (3) + two bogies (3 each)
    F = np.zeros(n)
    F[YC] = vehicle.m_c * a_q
    for i in range(2):
        F[bogie_index(i)[0]] = vehicle.m_b * a_q
    Ks = K[:n, :n]
    if not np.all(np.isfinite(Ks)) or np.linalg.cond(Ks) > 1e14:
        raise ValueError("the carbody/bogie suspension has no quasi-static equilibrium (singular stiffness)")
    q = np.linalg.solve(Ks, F)
    # the secondary lateral spring of bogie i stretches by d_i with 2 k_yc d_i the force on the
    # carbody: its carbody-row coefficients (K[YC, .] / 4k_yc per bogie pair) give the geometry
    out = {}
    for i in range(2):
        s = 1.0 if i == 0 else -1.0
        yb, pb, _ab = bogie_index(i)
        # from K[YC, YC] = 4k_yc, K[YC, PC] = 4k_yc h_c, K[YC, yb] = -2k_yc, K[YC, pb] = 2k_yc h_b2
        d = q[YC] + vehicle.h_c * q[PC] + s * vehicle.a_c * q[AC] - q[yb] + vehicle.h_b2 * q[pb]
        out[f"bogie{i + 1}"] = float(d)
    out["max"] = max(abs(out["bogie1"]), abs(out["bogie2"]))
    out["carbody_y"] = float(q[YC])
    out["bogie_y"] = float(q[bogie_index(0)[0]])
    if not math.isfinite(out["max"]) or (np.linalg.eigvalsh(0.5 * (Ks + Ks.T)) <= 0).any():
        raise ValueError("the carbody/bogie suspension is not stable quasi-statically (gravity roll exceeds the roll stiffness)")
    return out


# --------------------------------------------------------------------------------------------


class SceneEvaluator:
    """The vehicle model as an :class:`Evaluator` (see the module docstring)."""

    quantities: tuple[str, ...] = SCENE_QUANTITIES

    def __init__(self, base_scene: dict, stability: dict, packaging: dict, service_speed_kmh: float,
                 seed: int | None = None, curves: dict | None = None):
        self.base_scene = base_scene
        self.curves = dict(curves or {})
        self.quantities = SCENE_QUANTITIES + curve_quantities(self.curves)
        self.stab = stability
        self.pack = packaging
        self.speed = float(service_speed_kmh)
        self.seed = seed

    def scene(self, values: dict[str, float]):
        over = dict(values)
        if self.seed is not None:
            over["track.irregularity.seed"] = int(self.seed)
        return api.load_scene(self.base_scene, over)

    def evaluate(self, values: dict[str, float]) -> dict[str, Any]:
        out: dict[str, Any] = {"status": "ok", "reason": ""}
        try:
            scene = self.scene(values)
        except InputError as exc:  # a scene or profile file error
            return {"status": "failed", "reason": f"invalid scene: {exc}"}
        reasons = []
        # stability first: it is cheap, and an unstable design's ride run may diverge
        lin_scene = api.load_scene(scene, {"track.irregularity.spectrum": "none"})
        st = self.stab
        try:
            out["critical_speed_kmh"], out["min_damping_ratio"] = stability_quantities(
                lin_scene, st["v_min_kmh"], st["v_max_kmh"], st["scan_kmh"], st["tol_kmh"], self.speed)
        except Exception as exc:  # noqa: BLE001
            reasons.append(f"stability analysis failed: {type(exc).__name__}: {exc}")
        for name, case in self.curves.items():
            try:
                res = api.steady_curving(lin_scene, radius=case["radius"], cant=case["cant"],
                                             speed_kmh=case["speed_kmh"], direction=case["direction"])
                if not res.ok:
                    reasons.append(f"curve {name}: {res.failure}")
                out.update({f"{name}.{k}": v for k, v in res.quantities.items()})
            except Exception as exc:  # noqa: BLE001  (a case that has no steady state fails the design)
                reasons.append(f"curve {name}: {exc}")
        try:
            out["packaging_deflection_m"] = secondary_deflection(scene.vehicle, self.pack["a_q"])["max"]
        except Exception as exc:  # noqa: BLE001
            reasons.append(f"packaging: {exc}")
        run = api.simulate(scene)
        s = run.summary.to_dict()
        if run.status != "ok":
            reasons.append(f"run {run.status}: {run.message}")
        rms = s.get("rms_lateral_acceleration") or {}
        for p in ("centre", "front", "rear"):
            out[f"rms_{p}"] = rms.get(p)
        vals = [v for v in rms.values() if v is not None and math.isfinite(v)]
        out["rms_max"] = max(vals) if len(vals) == 3 else math.nan
        comfort = s.get("comfort") or {}
        crit = s.get("critical_point")
        if crit and crit in comfort:
            out["wd_rms_critical"] = comfort[crit].get("wd_rms")
        wds = [c.get("wd_rms") for c in comfort.values() if c.get("wd_rms") is not None]
        out["wd_rms_max"] = max(wds) if wds else math.nan
        out["critical_point"] = crit
        # Sigma Y: the EN 14363 running-stability quantity every run reports (mbsrail/analyses/criteria.py),
        # the worst wheelset's r.m.s. of Sigma Y in f0 +- 2 Hz (sliding over 100 m in the time domain,
        # the stationary band r.m.s. from the spectra) over its limit, half Prud'homme's
        ratio = _sigma_y_ratio(s.get("instability") or {})
        if ratio is not None:
            out["sigma_y_ratio"] = ratio
        else:
            out["unavailable"] = "sigma_y_ratio"
        out["engine"] = s.get("engine", scene.simulation.engine)
        if reasons:
            out["status"] = "failed"
            out["reason"] = "; ".join(reasons)
        return out
