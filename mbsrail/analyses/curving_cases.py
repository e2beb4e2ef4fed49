"""Quasi-static curving cases in the user's terms (issue 19 item 5): a case is a radius, a cant,
a speed and a direction; its result is the steady state of :mod:`.curving` read per wheelset
(:class:`WheelsetCurving`) and a verdict. ``mbsrail curving`` and :func:`mbsrail.steady_curving`
both go through :func:`solve_case` and :func:`sweep`.

Sign conventions (those of the model): y is positive to the left, towards the centre of a left
curve; wheel 1 is the left wheel; a lateral force is positive when it pushes the wheelset to +y.
A wheel's Y is the whole lateral force of the rail on it: the creep and normal-force components
(load column Y1/Y2) and, on the wheel whose flange touches, the flange force (wheel 1's flange
for Y_sigma > 0, acting on the wheelset as -Y_sigma; wheel 2's for Y_sigma < 0), so that
Y_left + Y_right = Sigma Y = Y1 + Y2 - Y_sigma (:func:`mbsrail.analyses.criteria.sum_y`) and Y/Q is the
channels' ``Y_Q`` (:func:`mbsrail.core.channels.build_channels`).

A case *fails* when it has no steady state (Newton did not converge, also after continuation),
when a wheel lifts (Q <= 0), or when a flanging wheel's Y/Q exceeds Nadal's limit
(tan beta - mu) / (1 + mu tan beta) (CURVING.md sec. 4): the wheel would climb the rail, so the
quasi-static state, which has no climbing, does not exist.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from mbsrail.analyses import curving
from mbsrail.analyses.safety import model_flange_angle_deg, nadal_limit
from mbsrail.core.channels import flange_share
from mbsrail.core.coordinates import LOAD
from mbsrail.errors import InputError
from mbsrail.model import Model
from mbsrail.scene.schema import MAX_CANT, MIN_RADIUS

MAX_RADIUS = 1e6  # m, as track.route's curves
MIN_SPEED_KMH, MAX_SPEED_KMH = 1.0, 600.0  # as track.speed_kmh

# a case's largest wear number, |angle of attack|, |Y/Q|, |Sigma Y| and flange force: the design
# quantities '<curve>.<quantity>' (mbsrail.design)
CASE_QUANTITIES = ("tgamma_max", "aoa_max", "yq_max", "sum_y_max", "flange_force_max")
CASE_UNITS = {"tgamma_max": "N", "aoa_max": "rad", "yq_max": "-", "sum_y_max": "N", "flange_force_max": "N"}

COLUMNS = ("radius_m", "cant_m", "speed_kmh", "cant_deficiency_mm", "a_nc_ms2", "wheelset", "y_mm", "aoa_mrad",
           "Y_left_kN", "Y_right_kN", "Q_left_kN", "Q_right_kN", "yq_left", "yq_right", "flange_force_kN",
           "tgamma_left_N", "tgamma_right_N", "sum_y_kN")


def check_value(name: str, value: float, low: float, high: float, unit: str, what: str, scale: float = 1.0) -> None:
    """Raise :class:`InputError` naming ``name`` unless low <= value <= high (values in SI,
    shown in ``unit`` = SI / ``scale``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputError(f"{name}: {what} (a number), got {type(value).__name__} {value!r:.60}")
    if not (math.isfinite(value) and low <= value <= high):
        raise InputError(f"{name}: {what} of {low * scale:g} to {high * scale:g} {unit}, got {value * scale:g}")


def check_case(radius: float, cant: float, speed_kmh: float, names: tuple[str, str, str] = ("radius", "cant", "speed_kmh"),
               cant_scale: float = 1.0, cant_unit: str = "m") -> None:
    """A case's radius [m], cant [m, >= 0: the outer rail's height] and speed [km/h] within the
    ranges a scene accepts for them (scene.MIN_RADIUS, scene.MAX_CANT, track.speed_kmh)."""
    check_value(names[0], radius, MIN_RADIUS, MAX_RADIUS, "m", "a curve radius")
    check_value(names[1], cant, 0.0, MAX_CANT, cant_unit, "a cant (the outer rail above the inner)", cant_scale)
    check_value(names[2], speed_kmh, MIN_SPEED_KMH, MAX_SPEED_KMH, "km/h", "a speed")


def check_direction(direction: str, name: str = "direction") -> None:
    if direction not in ("left", "right"):
        raise InputError(f"{name}: 'left' or 'right', got {direction!r:.40}")


@dataclass(frozen=True)
class WheelsetCurving:
    """One wheelset in steady curving, SI units (m, rad, N); see the module's sign conventions."""

    wheelset: str
    y: float  # lateral position relative to the track centreline [m]
    aoa: float  # angle of attack: the yaw from the local tangent [rad]
    Y_left: float  # lateral force of the rail on the left wheel (wheel 1), flange included [N]
    Y_right: float
    Q_left: float  # vertical wheel load [N]
    Q_right: float
    yq_left: float  # Y/Q [-] (NaN where Q <= 0)
    yq_right: float
    flange_force: float  # |Y_sigma| [N]
    tgamma_left: float  # wear number Fx nu_x + Fy nu_y [N]
    tgamma_right: float
    sum_y: float  # Y_left + Y_right [N]

    @property
    def climbing_yq(self) -> float:
        """Y/Q towards each wheel's flange (the left wheel's flange is pushed to -y), the larger."""
        return float(np.nanmax([-self.yq_left, self.yq_right]))


def wheelsets(model: Model, state: curving.Steady) -> tuple[WheelsetCurving, ...]:
    lay = model.layout
    out = []
    for j, name in enumerate(lay.wheelsets):
        ld = state.loads[j]
        ysig = float(ld[LOAD["Y_sigma"]])
        Y = (float(ld[LOAD["Y1"]] - flange_share(ysig, 1)), float(ld[LOAD["Y2"]] - flange_share(ysig, 2)))
        Q = (float(ld[LOAD["Q1"]]), float(ld[LOAD["Q2"]]))
        yq = tuple(y / q if q > 0 else math.nan for y, q in zip(Y, Q))
        out.append(WheelsetCurving(name, float(state.q[lay.wheelset_y[j]]), float(state.q[lay.wheelset_alpha[j]]),
                                   Y[0], Y[1], Q[0], Q[1], yq[0], yq[1], abs(ysig), float(ld[LOAD["Tgamma1"]]),
                                   float(ld[LOAD["Tgamma2"]]), Y[0] + Y[1]))
    return tuple(out)


@dataclass(frozen=True)
class CurvingCase:
    """One case: its inputs (radius and cant as magnitudes, the direction apart), the steady state
    (or the last iterate) and its wheelsets; ``failure`` says why the case failed (None: valid)."""

    radius: float  # m
    cant: float  # m
    speed_kmh: float
    direction: str  # 'left' | 'right'
    a_nc: float  # uncompensated lateral acceleration, outwards [m/s2]
    cant_deficiency: float  # a_nc 2 l_r / g [m]
    wheelsets: tuple[WheelsetCurving, ...]
    state: curving.Steady
    failure: str | None

    @property
    def ok(self) -> bool:
        return self.failure is None

    @property
    def quantities(self) -> dict[str, float]:
        """:data:`CASE_QUANTITIES` over the wheelsets (SI)."""
        ws = self.wheelsets
        yq = [abs(v) for w in ws for v in (w.yq_left, w.yq_right) if math.isfinite(v)]  # NaN: a lifted wheel
        return {"tgamma_max": max(max(w.tgamma_left, w.tgamma_right) for w in ws),
                "aoa_max": max(abs(w.aoa) for w in ws),
                "yq_max": max(yq) if yq else math.nan,
                "sum_y_max": max(abs(w.sum_y) for w in ws), "flange_force_max": max(w.flange_force for w in ws)}

    def rows(self) -> list[dict[str, float | str]]:
        """The case's rows of ``curving.csv`` (:data:`COLUMNS`, in their units)."""
        head = {"radius_m": self.radius, "cant_m": self.cant, "speed_kmh": self.speed_kmh,
                "cant_deficiency_mm": self.cant_deficiency * 1e3, "a_nc_ms2": self.a_nc}
        return [{**head, "wheelset": w.wheelset, "y_mm": w.y * 1e3, "aoa_mrad": w.aoa * 1e3,
                 "Y_left_kN": w.Y_left / 1e3, "Y_right_kN": w.Y_right / 1e3, "Q_left_kN": w.Q_left / 1e3,
                 "Q_right_kN": w.Q_right / 1e3, "yq_left": w.yq_left, "yq_right": w.yq_right,
                 "flange_force_kN": w.flange_force / 1e3, "tgamma_left_N": w.tgamma_left,
                 "tgamma_right_N": w.tgamma_right, "sum_y_kN": w.sum_y / 1e3} for w in self.wheelsets]

    def last_state(self) -> dict:
        """What summary.json keeps of a failed case: the reason, Newton's record, the wheelsets."""
        return {"radius_m": self.radius, "cant_m": self.cant, "speed_kmh": self.speed_kmh,
                "direction": self.direction, "reason": self.failure, "converged": self.state.converged,
                "iterations": self.state.iterations, "residual_N": self.state.residual,
                "wheelsets": self.rows()}


def verdict(ws: Sequence[WheelsetCurving], nadal: float) -> str | None:
    """Why a converged state is not a valid one (a wheel lifted, a flange climbing), or None."""
    for w in ws:
        for side, q in (("left", w.Q_left), ("right", w.Q_right)):
            if not q > 0:
                return f"the {side} wheel of {w.wheelset} lifts (Q = {q / 1e3:.1f} kN): no quasi-static state"
    worst = max(ws, key=lambda w: w.climbing_yq)
    if worst.climbing_yq > nadal:
        side = "right" if worst.yq_right >= -worst.yq_left else "left"
        return (f"flange climbing: Y/Q {worst.climbing_yq:.2f} on the {side} wheel of {worst.wheelset} is beyond the "
                f"Nadal limit {nadal:.2f}")
    return None


def solve_case(model: Model, radius: float, cant: float, speed_kmh: float, direction: str = "left",
               nadal: float | None = None, start: curving.Steady | None = None) -> CurvingCase:
    """One case (radius [m] and cant [m] as magnitudes, ``direction`` 'left' or 'right'), from
    ``start`` (a neighbouring case's state; else continuation, :func:`curving.solve`).
    ``nadal``: the Y/Q limit (default: :func:`mbsrail.analyses.safety.nadal_limit` at the model's
    flange angle, :func:`~mbsrail.analyses.safety.model_flange_angle_deg`, and the contact's mu)."""
    check_direction(direction)
    sign = 1.0 if direction == "left" else -1.0
    V = speed_kmh / 3.6
    where = f"R = {radius:g} m, cant {cant * 1e3:g} mm, {speed_kmh:g} km/h {direction}"
    if nadal is None:
        nadal = nadal_limit(math.radians(model_flange_angle_deg(model)[0]), float(model.contact.mu))
    try:
        state = curving.solve(model, sign * radius, sign * cant, V, start)
        unsolved = None
    except curving.CurvingError as exc:
        state, unsolved = exc.state, str(exc)
    ws = wheelsets(model, state)
    if unsolved is None:
        why = verdict(ws, nadal)
        failure = None if why is None else f"{where}: {why}"
    else:
        failure = f"{where}: {unsolved}; {last_iterate(ws, nadal, state)}"
    g, spacing = model.vehicle.g, model.route.spacing
    a_nc = curving.uncompensated(sign * radius, sign * cant, V, spacing, g)  # the case's, not the last iterate's
    return CurvingCase(float(radius), float(cant), float(speed_kmh), direction, a_nc, a_nc * spacing / g,
                       ws, state, failure)


def last_iterate(ws: Sequence[WheelsetCurving], nadal: float, state: curving.Steady) -> str:
    """What the last iterate of a case without a steady state says: is it near a limit of the
    vehicle (a flange climbing, a wheel lifting) or did the solver give up short of one?"""
    climb = max((w.climbing_yq for w in ws), default=math.nan)
    q_min = min(min(w.Q_left, w.Q_right) for w in ws)
    text = (f"at the last iterate (R = {abs(state.radius):.0f} m) the largest Y/Q towards a flange is {climb:.2f} "
            f"against Nadal's {nadal:.2f} and the smallest wheel load {q_min / 1e3:.1f} kN")
    if climb > nadal:
        return text + ": the wheel would climb the rail"
    if not q_min > 0:
        return text + ": a wheel lifts"
    return text + " (no limit reached: the solver did not settle)"


def sweep(model: Model, radii: Sequence[float], cants: Sequence[float], speeds_kmh: Sequence[float],
          direction: str = "left", nadal: float | None = None,
          should_stop: Callable[[], bool] = lambda: False) -> Iterator[CurvingCase]:
    """Every case of the grid: for each speed and cant, the radii from large to small, each case
    starting from the previous valid case's state (continuation through flange contact).
    Stops between cases when ``should_stop()``."""
    for v in speeds_kmh:
        for h in cants:
            prev = None
            for r in sorted(radii, reverse=True):
                if should_stop():
                    return
                case = solve_case(model, r, h, v, direction, nadal, prev)
                if case.ok:
                    prev = case.state
                yield case
