"""What the explorer shows for one design, computed through the public API only.

A design is the base scene with the slider values written over its ``vehicle.*`` keys and
``track.speed_kmh`` (:func:`design_scene`, the same dotted-key overrides as ``--set``). For it:

* the frequency engine's run (:func:`mbsrail.simulate` with ``engine="frequency"``): the floor
  r.m.s. at the three points, W_d (EN 12299) and Sperling's W_z, the floor PSDs;
* the speed family A(V) = A0 + V A1 + A2/V from :func:`mbsrail.linearize`
  (:class:`mbsrail.stability.locus.SpeedFamily`): the least damping ratio at the design's speed, the
  linear critical speed, and the eigenvalues over speeds around the design's (the root locus).

Speed does not change the family, so a speed-slider move reuses it (the cache holds the family
and the critical speed of the last few suspensions: a slider dragged back and forth hits it).
"""
from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from mbsrail import api
from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.scene.schema import Scene
from mbsrail.stability.locus import SpeedFamily, first_critical_speed, min_damping


@dataclass(frozen=True)
class Param:
    """One slider: the scene key, the paper's symbol, its unit and the range in that unit."""

    key: str
    symbol: str
    unit: str
    scale: float  # scene value [SI] = slider value * scale
    start: float
    end: float
    text: str


# Ranges bracket the seed's Table 1 values (per element, as the scene holds them) from about a tenth (zero
# for the dampers) to 3-4 times; a scene whose value lies outside widens its range (:func:`slider_range`).
PARAMS: tuple[Param, ...] = (
    Param("vehicle.k_yc", "k_yc", "kN/m", 1e3, 20.0, 600.0, "secondary lateral stiffness per element"),
    Param("vehicle.c_yc", "c_yc", "kN s/m", 1e3, 0.0, 60.0, "secondary lateral damper per bogie"),
    Param("vehicle.k_yb", "k_yb", "MN/m", 1e6, 0.2, 12.0, "primary lateral stiffness per axle box"),
    Param("vehicle.c_yb", "c_yb", "kN s/m", 1e3, 0.0, 40.0, "primary lateral damping per axle box"),
    Param("vehicle.k_xb", "k_xb", "MN/m", 1e6, 2.0, 80.0, "primary longitudinal stiffness per axle box"),
    Param("vehicle.c_xb", "c_xb", "kN s/m", 1e3, 0.0, 100.0, "primary longitudinal damping per axle box"),
    Param("track.speed_kmh", "V", "km/h", 1.0, 20.0, 400.0, "running speed"),
)
CRITICAL_RANGE_KMH = (20.0, 500.0)  # as a study point's report.stability (point_stability)
CRITICAL_STEP_KMH = 10.0
LOCUS_SPAN = (0.5, 1.5)  # the root locus over 0.5 V .. 1.5 V
LOCUS_SPEEDS = 7  # with the design's speed in the middle
CACHE_SIZE = 32


def scene_value(scene: Scene, key: str) -> float:
    section, name = key.split(".")
    return float(getattr(getattr(scene, section), name))


def slider_range(p: Param, value_si: float) -> tuple[float, float]:
    v = value_si / p.scale
    return min(p.start, v), max(p.end, v * 1.2 if v > 0 else p.end)


def initial_values(scene: Scene) -> dict[str, float]:
    """The slider values [slider units] of the scene itself."""
    return {p.key: scene_value(scene, p.key) / p.scale for p in PARAMS}


def design_scene(base: Scene, values: Mapping[str, float]) -> Scene:
    """The base scene with the slider values [slider units] as overrides: validated by the schema,
    so an out-of-range value raises :class:`mbsrail.SceneError` naming the key."""
    scale = {p.key: p.scale for p in PARAMS}
    return api.load_scene(base, {k: float(v) * scale[k] for k, v in values.items()})


@dataclass
class Response:
    """The frequency engine's panels for one design (plain numbers, ready to display)."""

    scene: Scene
    ok: bool
    message: str
    rms: dict[str, float | None]  # floor r.m.s. a_y [m/s2] per point
    wd: dict[str, float | None]  # EN 12299 W_d-weighted r.m.s. [m/s2]
    wz: dict[str, float | None]  # Sperling W_z [-]
    f: np.ndarray  # PSD frequencies [Hz]
    psd: dict[str, np.ndarray]  # floor a_y PSD [(m/s2)2/Hz] per point
    ms: float  # compute time


@dataclass
class Stability:
    """The linear stability panels for one design."""

    least_damping: float  # least damping ratio of the oscillating modes at the design's speed
    least_damped_hz: float  # that mode's damped frequency [Hz]
    critical_speed_kmh: float | None
    critical_state: str
    locus_speeds: np.ndarray  # (n,) km/h
    locus: np.ndarray  # (n, modes) eigenvalues, Im > 0, NaN-padded
    ms: float


@dataclass
class Evaluation:
    response: Response
    stability: Stability


class Explorer:
    """The computations of one base scene, with the per-suspension cache of speed families."""

    def __init__(self, base: Scene) -> None:
        self.base = base
        self._families: OrderedDict[str, tuple[SpeedFamily, float | None, str]] = OrderedDict()

    def _family(self, scene: Scene) -> tuple[SpeedFamily, float | None, str]:
        # keyed by the vehicle: the sliders change nothing else but the speed, which A(V)'s fit covers
        key = scene.vehicle.model_dump_json()
        hit = self._families.get(key)
        if hit is not None:
            self._families.move_to_end(key)
            return hit
        fam = SpeedFamily(api.load_scene(scene, {"simulation.engine": "frequency"}))
        vc, state = first_critical_speed(fam, *CRITICAL_RANGE_KMH, step=CRITICAL_STEP_KMH, xtol=0.05)
        self._families[key] = (fam, vc, state)
        while len(self._families) > CACHE_SIZE:
            self._families.popitem(last=False)
        return fam, vc, state

    def response(self, values: Mapping[str, float]) -> Response:
        """The frequency engine's run of the design (:func:`mbsrail.simulate`)."""
        t0 = time.perf_counter()
        scene = design_scene(self.base, values)
        run = api.simulate(scene, engine="frequency")
        s = run.summary.to_dict()
        resp = getattr(run, "response", None)
        comfort = s.get("comfort") or {}
        return Response(
            scene=scene, ok=run.ok, message=run.message,
            rms={p: _num(s["rms_lateral_acceleration"].get(p)) for p in FLOOR_POINTS},
            wd={p: _num((comfort.get(p) or {}).get("wd_rms")) for p in FLOOR_POINTS},
            wz={p: _num((comfort.get(p) or {}).get("sperling_wz")) for p in FLOOR_POINTS},
            f=np.asarray(resp.f) if resp is not None else np.zeros(0),
            psd={p: np.asarray(resp.psd[f"floor/{p}/a_y"]) if resp is not None else np.zeros(0) for p in FLOOR_POINTS},
            ms=(time.perf_counter() - t0) * 1e3)

    def stability(self, scene: Scene) -> Stability:
        """Least damping at the design's speed, linear critical speed, root locus around the speed."""
        t0 = time.perf_counter()
        fam, vc, state = self._family(scene)
        v = scene.track.speed_kmh
        speeds = np.unique(np.clip(np.linspace(LOCUS_SPAN[0] * v, LOCUS_SPAN[1] * v, LOCUS_SPEEDS), 1.0, None))
        locus = np.stack([_upper(np.linalg.eigvals(fam.A(s))) for s in speeds])
        zeta = min_damping(fam, v)
        here = locus[int(np.argmin(np.abs(speeds - v)))]  # the design's speed is a locus speed (odd count)
        here = here[np.isfinite(here)]
        # the mode min_damping found (none: no oscillating mode, min_damping's 1.0)
        mode = here[np.argmin(np.abs(-here.real / np.abs(here) - zeta))] if here.size else complex(math.nan, math.nan)
        return Stability(least_damping=zeta, least_damped_hz=float(mode.imag / (2 * np.pi)), critical_speed_kmh=vc,
                         critical_state=state, locus_speeds=speeds, locus=locus, ms=(time.perf_counter() - t0) * 1e3)

    def evaluate(self, values: Mapping[str, float]) -> Evaluation:
        r = self.response(values)
        return Evaluation(response=r, stability=self.stability(r.scene))


def _upper(lam: np.ndarray) -> np.ndarray:
    """One of each conjugate pair of the oscillating eigenvalues, sorted by frequency (fixed length:
    the 38-state A has the same number of oscillating pairs over the small speed span; NaN pads)."""
    osc = lam[lam.imag > 1e-3 * np.abs(lam)]
    out = np.full(lam.size // 2, complex(math.nan, math.nan))
    osc = osc[np.argsort(osc.imag)][: out.size]
    out[: osc.size] = osc
    return out


def _num(v: Any) -> float | None:
    return None if v is None or (isinstance(v, float) and not math.isfinite(v)) else float(v)


# ------------------------------------------------------------------------------------------
# the time-domain run, in a worker process (the reference engine holds the GIL while it steps)


def time_domain_worker(scene_data: dict, conn) -> None:
    """Run ``scene_data`` on the reference engine through :func:`mbsrail.simulate`; send
    ``("progress", fraction)`` now and then and ``("done", {...})`` (or ``("error", text)``)."""
    try:
        scene = api.load_scene(scene_data)
        T = scene.simulation.duration
        last = [-1.0]

        def progress(t: float) -> None:
            if t / T - last[0] >= 0.02:
                last[0] = t / T
                conn.send(("progress", min(t / T, 1.0)))

        t0 = time.perf_counter()
        run = api.simulate(scene, engine="reference", progress=progress)
        s = run.summary.to_dict()
        conn.send(("done", {"status": str(run.status), "message": run.message, "wall_s": time.perf_counter() - t0,
                            "rms": {p: _num(s["rms_lateral_acceleration"].get(p)) for p in FLOOR_POINTS},
                            "wd": {p: _num(((s.get("comfort") or {}).get(p) or {}).get("wd_rms")) for p in FLOOR_POINTS}}))
    except Exception as exc:  # reported in the page, not a traceback in the server's terminal
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()
