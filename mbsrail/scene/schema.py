"""Scene files: the strict YAML schema of one run, overrides and hashing.

A scene fully describes one run. Vehicle parameters carry the seed paper's symbols and are
given **per element** (Table 1's ``2k_yc = 340 kN/m`` is ``k_yc = 170e3``). SI units throughout,
except ``track.speed_kmh``. Unknown keys, wrong types and non-physical values are errors that
name the key (:class:`SceneError`); the physics layer never sees YAML or dicts.
"""
from __future__ import annotations

import copy
import functools
import hashlib
import json
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import AfterValidator, BaseModel, BeforeValidator, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import PydanticCustomError

from mbsrail.core.version import __version__
from mbsrail.errors import InputError
from mbsrail.scene.limits import MIN_STAT_SAMPLES
from mbsrail.scene.limits import check as check_resources
from mbsrail.scene.yamlio import YamlInputError, clip, clip_repr, load_file, load_text

SCHEMA_VERSION = 1


def _not_bool(v: Any) -> Any:
    """pydantic reads true/false as 1/0 for a float; in a scene that is always a slip."""
    if isinstance(v, bool):
        raise PydanticCustomError("bool_for_number", "Input should be a number, not true/false")
    return v


# every float is finite (allow_inf_nan=False in Strict) and not a bool; fields state their ranges
Real = Annotated[float, BeforeValidator(_not_bool)]
Pos = Annotated[float, BeforeValidator(_not_bool), Field(gt=0)]
NonNeg = Annotated[float, BeforeValidator(_not_bool), Field(ge=0)]
Int = Annotated[int, BeforeValidator(_not_bool)]


class SceneError(InputError):
    """Invalid scene input (exit code 2, :mod:`mbsrail.errors`). The message names the file and key and what is accepted."""


def _slope(v: Any) -> Any:
    """A rail inclination as a number (0.025) or a ratio text '1:40' / '1/40'."""
    if isinstance(v, str):
        t = v.strip().replace(" ", "")
        for sep in (":", "/"):
            a, found, b = t.partition(sep)
            if found:
                try:
                    return float(a) / float(b)
                except (ValueError, ZeroDivisionError):
                    break
    return v


def _slope_range(v: float) -> float:
    if not 0.0 <= v <= 0.1:
        hint = ""
        if v >= 60 and float(v).is_integer():
            hint = (f"; an unquoted 1:{int(v) - 60} in YAML reads as the base-60 number {int(v)}: "
                    f"write '1:{int(v) - 60}' in quotes, or {1 / max(int(v) - 60, 1):g}")
        raise ValueError(f"contact.inclination must be tan(delta) from 0 to 0.1 (1:10), e.g. 0.025 or '1:40'; got {v:g}{hint}")
    return v


# rail inclination tan(delta): 0 (vertical rails) to 1:10
Inclination = Annotated[float, BeforeValidator(_slope), AfterValidator(_slope_range)]
STANDARD_WHEELS = ("S1002",)
STANDARD_RAILS = ("60E1", "UIC60")


class Strict(BaseModel):
    """The one strict base of every input schema (scenes, studies, designs): unknown keys are
    errors, values are frozen, defaults validated, floats finite."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)



class Vehicle(Strict):
    """Seed Table 1, per element. Defaults are the seed's reference vehicle."""

    type: Literal["bogie_coach", "two_axle"] = Field(
        "bogie_coach", description="'bogie_coach': the seed's carbody on two bogies, four wheelsets; 'two_axle': a "
        "carbody on two wheelsets through the primary suspension, no bogies (a_c is then the half wheelbase, "
        "h_c the carbody CoM above the axles; the bogie and secondary keys are not used)")
    m_c: Pos = Field(34000.0, ge=1, le=1e6, description="carbody mass [kg]")
    m_b: Pos = Field(3200.0, ge=1, le=1e6, description="bogie frame (suspended) mass [kg]")
    m_w: Pos = Field(1650.0, ge=1, le=1e6, description="wheelset mass [kg]")
    J_xc: Pos = Field(57460.0, ge=0.01, le=1e9, description="carbody roll inertia [kg m2]")
    J_zc: Pos = Field(2456500.0, ge=0.01, le=1e9, description="carbody yaw inertia [kg m2]")
    J_xb: Pos = Field(3200.0, ge=0.01, le=1e9, description="bogie roll inertia [kg m2]")
    J_zb: Pos = Field(5000.0, ge=0.01, le=1e9, description="bogie yaw inertia [kg m2]")
    J_xw: Pos = Field(928.125, ge=0.01, le=1e9, description="wheelset roll inertia [kg m2]")
    J_zw: Pos = Field(928.125, ge=0.01, le=1e9, description="wheelset yaw inertia [kg m2]")
    J_yw: Pos = Field(349.14, ge=0.01, le=1e9, description="wheelset spin inertia [kg m2]")
    a_c: Pos = Field(9.5, ge=0.1, le=50, description="half bogie-centre distance, 2a_c = 19 m [m]")
    a_b: Pos = Field(1.28, ge=0.1, le=10, description="half bogie wheelbase, 2a_b = 2.56 m [m]")
    h_c: Real = Field(1.3, ge=-10, le=10, description="secondary plane below carbody CoM [m]")
    h_b1: Real = Field(0.25, ge=-10, le=10, description="axle plane below bogie CoM [m]")
    h_b2: Real = Field(0.2, ge=-10, le=10, description="secondary plane above bogie CoM [m]")
    b_c: Pos = Field(1.0, ge=0.1, le=5, description="half lateral base of the secondary suspension [m]")
    b_b: Pos = Field(1.0, ge=0.1, le=5, description="half lateral base of the primary suspension [m]")
    k_xc: NonNeg = Field(170e3, le=1e10, description="secondary longitudinal stiffness per element [N/m]")
    k_yc: NonNeg = Field(170e3, le=1e10, description="secondary lateral stiffness per element [N/m]")
    k_zc: NonNeg = Field(600e3, le=1e10, description="secondary vertical stiffness per element [N/m]")
    k_phic: NonNeg = Field(10e3, le=1e10, description="anti-roll bar stiffness per bogie [N m/rad]")
    c_xc: NonNeg = Field(25e3, le=1e9, description="anti-yaw damper per element [N s/m]")
    c_yc: NonNeg = Field(15205.0, le=1e9, description="secondary lateral damper per bogie [N s/m]")
    c_zc: NonNeg = Field(17220.0, le=1e9, description="secondary vertical damper per element [N s/m]")
    k_xb: NonNeg = Field(35e6, le=1e10, description="primary longitudinal stiffness per axle box [N/m]")
    k_yb: NonNeg = Field(2.5e6, le=1e10, description="primary lateral stiffness per axle box [N/m]")
    k_zb: NonNeg = Field(1.1e6, le=1e10, description="primary vertical stiffness per axle box [N/m]")
    c_xb: NonNeg = Field(25e3, le=1e9, description="primary longitudinal damping per axle box [N s/m]")
    c_yb: NonNeg = Field(8942.5, le=1e9, description="primary lateral damping per axle box [N s/m]")
    c_zb: NonNeg = Field(13052.5, le=1e9, description="primary vertical damping per axle box [N s/m]")
    g: Pos = Field(9.81, ge=0.1, le=100, description="gravitational acceleration [m/s2]")
    flangeback: Annotated[Real, Field(ge=1.30, le=1.42)] = Field(
        1.360, description="flange-back distance of the wheelsets [m]"
    )


class Kalker(Strict):
    """Kalker's creep coefficients. ``null`` entries are interpolated from Kalker's table
    (DOMAIN.md sec. 2) at the Hertz ellipse ratio a/b and Poisson's ratio nu."""

    C11: Annotated[Pos, Field(ge=1e-3, le=100)] | None = Field(
        None, description="longitudinal creep coefficient C11 [-]; null: from Kalker's table")
    C22: Annotated[Pos, Field(ge=1e-3, le=100)] | None = Field(
        None, description="lateral creep coefficient C22 [-]; null: from Kalker's table")
    C23: Annotated[Pos, Field(ge=1e-3, le=100)] | None = Field(
        None, description="lateral/spin creep coefficient C23 [-]; null: from Kalker's table")


class Contact(Strict):
    """Wheel/rail contact (seed sec. 4 for S78 / UIC 60 at 1/20; DOMAIN.md sec. 3, 7)."""

    r_0: Pos = Field(0.4598, ge=0.05, le=2, description="rolling radius, centred wheelset [m]")
    e_0: Pos = Field(0.754, ge=0.1, le=2, description="half lateral distance of the contact points [m]")
    gamma_0: NonNeg = Field(0.0495, le=1.5, description="contact angle, centred wheelset [rad]")
    rho_w: Pos = Field(0.5, ge=0.01, le=1e3, description="wheel profile radius (concave) [m]")
    rho_r: Pos = Field(0.3, ge=0.01, le=1e3, description="rail head radius [m]")
    gamma_e: Annotated[Pos, Field(ge=1e-4, le=1)] | Literal["derived"] = Field(
        0.1237,
        description="equivalent conicity: a number, or 'derived' for eq. 3.10 with erratum E3 "
        "(rho_w in the numerator, 0.1301 here). The default is the value the seed states [-]",
    )
    mu: Pos = Field(0.36, ge=0.01, le=2, description="friction coefficient [-]")
    E: Pos = Field(2.1e11, ge=1e6, le=1e13, description="Young's modulus of wheel and rail [Pa]")
    nu: Annotated[Real, Field(ge=0.0, le=0.5)] = Field(0.3, description="Poisson's ratio [-]")
    G: Annotated[Pos, Field(ge=1e6, le=1e13)] | None = Field(None, description="shear modulus [Pa]; null: E/(2(1+nu))")
    Q_0: Annotated[Pos, Field(ge=1, le=1e7)] | None = Field(
        None, description="static wheel load [N]; null: (m_c + 2 m_b + 4 m_w) g / 8 (DOMAIN sec. 7)"
    )
    sigma: Pos = Field(0.012, ge=1e-4, le=10.0, description="flange clearance sigma (Table 1), +-sigma/2 each side [m]; "
                       "a large value keeps the flange out of reach (linear analyses)")
    k_yr: Pos = Field(100e6, ge=1, le=1e12, description="rail lateral stiffness for the flange force, eq. 2.5 [N/m]")
    creep_law: Literal["polach", "linear", "fastsim"] = Field(
        "polach", description="'polach' (eqs 3.8-3.17, errata E5-E7), Kalker's 'linear' theory, or "
        "'fastsim' (Kalker's simplified theory, a second non-linear law for verification)"
    )
    fastsim_grid: Annotated[Int, Field(ge=4, le=200)] = Field(
        20, description="creep_law 'fastsim': n strips x n elements of the contact ellipse (>= 4; "
        "linear-limit error 1/(2 n^2): 0.13 % at 20) [-]"
    )
    spin: bool = Field(True, description="include spin creepage (eq. 3.12)")
    kalker: Kalker = Field(default_factory=Kalker)
    normal_force_tol: Pos = Field(1e-6, ge=1e-15, le=1,
                                  description="eq. 3.21 iteration stops when |dN1| + |dN2| <= tol Q0 (1e-6: 0.06 N) [-]")
    normal_force_max_iter: Annotated[Int, Field(ge=1, le=200)] = Field(
        50, description="most iterations of eq. 3.21; a run that needs more warns [-]")
    geometry: Literal["circular", "profiles"] = Field(
        "circular",
        description="'circular': the seed's linearised circle-on-circle contact (r_0, gamma_0, rho_w, "
        "rho_r); 'profiles': contact geometry from the wheel and rail profiles (mbsrail geometry)",
    )
    wheel: str = Field(
        "S1002", description="wheel profile: 'S1002' or a file (.prw, or .csv of y, z in mm), "
        "relative to the scene file"
    )
    rail: str = Field(
        "60E1", description="rail profile: '60E1' (= 'UIC60') or a file (.prr, or .csv of y, z in mm), "
        "relative to the scene file; a file is inclined by contact.inclination too"
    )
    inclination: Inclination = Field(
        0.025, description="rail inclination toward the track centre, tan(delta): 0.025, '1:40', '1/20'; 0 to 1:10 [-]"
    )
    nominal_radius: Annotated[Real, Field(ge=0.2, le=0.7)] = Field(
        0.460, description="wheel radius at the tape circle (y = 0 of the wheel profile) [m]"
    )
    equivalent_amplitude: Annotated[float, Field(gt=0.0, le=0.01)] | None = Field(
        None, description="geometry 'profiles' only: linearise the contact-geometry table at this lateral "
        "amplitude (first harmonic) for linear analyses at a chosen amplitude [m]; null: the table as it is"
    )


class Irregularity(Strict):
    """Lateral alignment, eqs 2.1-2.4 with errata E1/E2 (DOMAIN.md sec. 1)."""

    spectrum: Literal["ore_b176_low", "ore_b176_high", "custom", "none", "file"] = Field(
        "ore_b176_low", description="'file': the PSD estimated by Welch from track.irregularity.file "
        "(frequency engine; the time-domain engines run the file itself)")
    A: Annotated[Pos, Field(ge=1e-12, le=1e-3)] | None = Field(
        None, description="ORE B176 level A_a for spectrum 'custom' [m rad]")
    wavelength_min: Pos = Field(3.0, ge=0.5, le=1e4, description="shortest wavelength synthesised [m]")
    wavelength_max: Pos = Field(150.0, ge=0.5, le=1e4, description="longest wavelength synthesised [m]")
    harmonics: Annotated[Int, Field(ge=1, le=200000)] = Field(
        1000, description="number of cosines N in eq. 2.1 [-]"
    )
    seed: Annotated[Int, Field(ge=0, le=2**63 - 1)] = Field(1, description="random phases: one realisation per seed [-]")
    file: str | None = Field(
        None, description="measured alignment: CSV of position [m], lateral deviation [m]; "
        "replaces the synthesis (path relative to the scene file)"
    )
    scale: Real = Field(1.0, ge=-1e3, le=1e3, description="multiplies the alignment (-1 mirrors it) [-]")
    ramp_length: NonNeg = Field(
        0.0, le=1e6, description="cosine fade-in over the first metres [m]; 0 = the seed's step at x = 0 (eq. 2.2)"
    )

    @model_validator(mode="after")
    def _check(self) -> Irregularity:
        if self.wavelength_min >= self.wavelength_max:
            raise ValueError(
                f"track.irregularity.wavelength_min ({self.wavelength_min}) must be below "
                f"wavelength_max ({self.wavelength_max})"
            )
        if self.spectrum == "file" and self.file is None:
            raise ValueError("track.irregularity.spectrum 'file' needs track.irregularity.file (CSV of position m, deviation m)")
        if self.spectrum == "custom" and self.A is None and self.file is None:
            raise ValueError("track.irregularity.spectrum 'custom' needs track.irregularity.A (ORE B176 level, m rad)")
        return self


MIN_RADIUS = 150.0  # m: below this the seed's lateral model (small angles, one contact per wheel) is out of range
MAX_CANT = 0.2  # m: above any line's cant (150-180 mm are common, CURVING.md sec. 4)


class Section(Strict):
    """One section of the route (CURVING.md sec. 1-2): a straight, a circular curve, or a
    transition whose curvature and cant run from the previous section's end values to the next
    one's start values."""

    type: Literal["straight", "curve", "transition"] = Field(description="'straight', 'curve' or 'transition'")
    length: Annotated[Real, Field(gt=0, le=1e6)] = Field(description="section length along the centreline [m]")
    radius: Annotated[Real, Field(ge=MIN_RADIUS, le=1e6)] | None = Field(
        None, description=f"curve radius [m] ('curve' only; at least {MIN_RADIUS:g} m)")
    cant: Annotated[Real, Field(ge=0, le=MAX_CANT)] = Field(
        0.0, description=f"cant, the outer rail's height above the inner one ('curve' only; at most {MAX_CANT:g} m) [m]")
    direction: Literal["left", "right"] = Field("left", description="which way a 'curve' turns (left: its centre on +y)")
    shape: Literal["clothoid", "bloss"] = Field(
        "clothoid", description="'transition' only: 'clothoid', curvature and cant linear in s (GENSYS type R); "
        "'bloss', the cubic 3 xi^2 - 2 xi^3 (no jump in the cant rate at its ends)")

    @model_validator(mode="after")
    def _check(self) -> Section:
        if self.type == "curve" and self.radius is None:
            raise ValueError("track.route.sections: a 'curve' needs a radius [m]")
        if self.type != "curve" and (self.radius is not None or self.cant != 0.0):
            raise ValueError(f"track.route.sections: a '{self.type}' takes no radius or cant (they belong to curves)")
        return self


class Route(Strict):
    """The design geometry under the irregularity: sections in order, or a CSV of (s, curvature,
    cant). Absent: straight, level track (the seed's)."""

    sections: Annotated[list[Section], Field(min_length=1, max_length=10000)] | None = Field(
        None, description="the route from s = 0 on, in order (straight / transition / curve)")
    file: str | None = Field(
        None, description="CSV of s [m], curvature [1/m, > 0 turning left], cant [m, > 0 banking a left curve], "
        "linear between rows, s increasing (path relative to the scene file); replaces sections")
    rail_spacing: Annotated[Real, Field(ge=1.0, le=2.0)] = Field(
        1.5, description="distance 2 l_r between the rails' contact points; the cant angle is asin(cant / 2 l_r) [m]")
    cant_pivot: Literal["centreline", "inner_rail"] = Field(
        "centreline", description="the axis the cant turns the track about: with 'inner_rail' the centreline "
        "moves l_r (1 - cos phi_t) towards the curve's centre (the lateral model has no vertical motion, so "
        "the centreline's rise is not modelled)")
    allow_jumps: bool = Field(
        False, description="allow a jump in curvature or cant between sections (e.g. a curve straight after a "
        "straight); false refuses it: insert a transition")

    @model_validator(mode="after")
    def _check(self) -> Route:
        if (self.sections is None) == (self.file is None):
            raise ValueError("track.route: give either sections or file (not both, not neither)")
        return self


class Track(Strict):
    speed_kmh: Annotated[Real, Field(ge=1, le=600)] = Field(200.0, description="running speed [km/h]")
    gauge: Annotated[Real, Field(ge=1.40, le=1.47)] = Field(
        1.435, description="track gauge between the gauge points, 14 mm below the top of the rails [m]"
    )
    irregularity: Irregularity = Field(default_factory=Irregularity)
    route: Route | None = Field(
        None, description="the design geometry (curves, transitions, cant); null: straight, level track")
    speed_law: Annotated[list[tuple[Real, Real]], Field(max_length=100000)] | None = Field(
        None,
        description="time-varying speed: [[t, speed_kmh], ...], piecewise linear in t, held beyond the last "
        "time; times increasing from 0, speeds positive. The travelled distance (the integral of V) drives the "
        "alignment lookup and V enters the creepages at every instant. null: constant track.speed_kmh [s, km/h]",
    )

    @model_validator(mode="before")
    @classmethod
    def _renamed(cls, data: Any) -> Any:
        # "profile" means the wheel/rail profiles (contact.geometry: profiles); the speed's key was renamed
        if isinstance(data, dict) and "speed_profile" in data:
            raise PydanticCustomError("renamed", "track.speed_profile is now track.speed_law (same format: "
                                      "[[t, speed_kmh], ...])")
        return data

    @model_validator(mode="after")
    def _check_law(self) -> Track:
        p = self.speed_law
        if p is None:
            return self
        if len(p) < 1:
            raise ValueError("track.speed_law: give at least one [t, speed_kmh] pair")
        if p[0][0] != 0.0:
            raise ValueError(f"track.speed_law: the first time must be 0 s, got {p[0][0]:g}")
        for (t0, _), (t1, _) in zip(p, p[1:]):
            if not t1 > t0:
                raise ValueError(f"track.speed_law: times must increase strictly, got {t0:g} then {t1:g}")
        for t, v in p:
            if not (math.isfinite(v) and 0 < v <= 600) or not math.isfinite(t):
                raise ValueError(f"track.speed_law: speeds must be positive km/h (at most 600), got {v:g} at t = {t:g} s")
        return self


class Simulation(Strict):
    engine: Literal["reference", "exudyn", "frequency"] = Field(
        "reference", description="'frequency': the stationary response of the linearised vehicle (no time history)")
    linearisation: Literal["tangent", "statistical"] = Field(
        "tangent", description="frequency engine: 'tangent' (about centred running) or 'statistical' (Gaussian-"
        "equivalent creep and flange gains, iterated on the response's standard deviations)")
    duration: Pos = Field(25.0, ge=1e-3, le=86400, description="simulated time [s]")
    transient: NonNeg = Field(5.0, le=86400, description="discarded before statistics [s]")
    step: Pos = Field(0.001, ge=1e-7, le=1, description="integrator step (fixed for rk4, max for adaptive) [s]")
    output_rate: Pos = Field(200.0, ge=1e-3, le=1e6, description="output samples per second [Hz]")
    integrator: Literal["rk4", "RK45", "DOP853", "LSODA", "Radau", "BDF"] = Field(
        "rk4", description="fixed-step RK4, or a scipy.integrate.solve_ivp method"
    )
    exudyn_formulation: Literal["tree", "rigid"] = Field(
        "rigid",
        description="Exudyn engine only: 'rigid' (rigid bodies and planar wheelsets, the unmodelled "
        "coordinates locked by force-free constraints; about 20x faster) or 'tree' (one kinematic tree, "
        "21 minimal coordinates, the exact reference). Both meet the cross-check tolerances at a 5 ms step",
    )
    rtol: Annotated[Pos, Field(ge=1e-14, le=1)] = Field(
        1e-6, description="relative tolerance of a solve_ivp integrator (not rk4) [-]")
    atol: Annotated[Pos, Field(ge=1e-20, le=1)] = Field(
        1e-9, description="absolute tolerance of a solve_ivp integrator (not rk4), in each state's unit [m, rad, m/s, rad/s]")
    max_flange_excess: Pos = Field(
        0.010, ge=1e-6, le=1,
        description="derailment bound: |y_w - zeta| beyond sigma/2 by more than this stops the run [m]",
    )
    initial: dict[str, Annotated[Real, Field(ge=-10, le=10)]] = Field(
        default_factory=dict,
        description="initial values of DOFs by channel name, e.g. {wheelset1/y: 0.003} [m, rad], each within +-10",
    )

    @model_validator(mode="after")
    def _check(self) -> Simulation:
        if self.transient >= self.duration:
            raise ValueError(
                f"simulation.transient ({self.transient} s) must be shorter than simulation.duration ({self.duration} s)"
            )
        if self.step * self.output_rate > 1.0 + 1e-9:
            raise ValueError(
                f"simulation.step ({self.step} s) must not exceed the output interval 1/simulation.output_rate "
                f"({1 / self.output_rate:g} s)"
            )
        n_stat = (self.duration - self.transient) * self.output_rate
        if n_stat < MIN_STAT_SAMPLES:  # else exit 0 with no statistics
            raise ValueError(
                f"simulation.output_rate ({self.output_rate:g} Hz) gives {math.floor(n_stat) + 1 if n_stat >= 0 else 0} "
                f"output samples after the transient (simulation.duration - simulation.transient = "
                f"{self.duration - self.transient:g} s); the statistics need at least {MIN_STAT_SAMPLES}: use "
                f"simulation.output_rate >= {MIN_STAT_SAMPLES / (self.duration - self.transient):.3g} Hz"
            )
        ratio = 1.0 / (self.step * self.output_rate)
        if self.integrator == "rk4" and abs(ratio - round(ratio)) > 1e-6:
            raise ValueError(
                f"simulation.step ({self.step:g} s) must divide the output interval 1/simulation.output_rate "
                f"({1 / self.output_rate:g} s) a whole number of times, e.g. step = "
                f"{1 / (self.output_rate * math.ceil(ratio)):g} s"
            )
        return self


class StabilityCriteria(Strict):
    """EN 14363 / UIC 518 running-stability criteria evaluated on every run (mbsrail/analyses/criteria.py;
    DOMAIN.md sec. 5.4, the commonly cited forms)."""

    sum_y_limit_kN: Annotated[Pos, Field(le=1e4)] | None = Field(
        None, description="limit of the sliding r.m.s. of Sigma Y per wheelset [kN]; null: half the Prud'homme "
        "limit, (10 + 2 Q0/3 [kN]) / 2 (24.2 kN for Table 1)")
    bogie_acc_limit: Annotated[Pos, Field(le=1e3)] | None = Field(
        None, description="limit of the sliding r.m.s. of the bogie-frame lateral acceleration [m/s2]; null: "
        "(12 - m+/5) / 2, m+ = m_b + 2 m_w in t")
    hunting_frequency_hz: Annotated[Pos, Field(le=100)] | None = Field(
        None, description="centre f0 of the f0 +- 2 Hz band-pass [Hz]; null: the least damped bogie mode of "
        "the linearised vehicle at track.speed_kmh")
    window_m: Pos = Field(100.0, ge=1.0, le=1e5, description="sliding r.m.s. window [m]")
    step_m: Pos = Field(10.0, ge=0.1, le=1e4, description="sliding r.m.s. step [m]")
    enabled: bool = Field(True, description="evaluate the criteria on every run")


class SafetyLimits(Strict):
    """EN 14363 / UIC 518 running safety and track loading on every time-domain run, from the
    processed wheel/rail forces (mbsrail/analyses/safety.py; CURVING.md sec. 4 gives the sources)."""

    yq_2m_max: Annotated[Pos, Field(le=10)] = Field(
        0.8, description="limit of (Y/Q)2m per wheel, EN 14363 (CURVING.md sec. 4) [-]")
    sum_y_alpha: Annotated[Pos, Field(ge=0.1, le=2)] = Field(
        1.0, description="alpha of the (Sigma Y)2m limit alpha (10 kN + 2 Q0/3) per wheelset: 1 for passenger "
        "vehicles, 0.85 for freight (EN 14363 as CURVING.md sec. 4 gives it; both *unverified*) [-]")
    y_qst_max: Annotated[Pos, Field(le=1e7)] = Field(
        60e3, description="limit of the quasi-static lateral wheel force Y_qst (EN 14363 as CURVING.md sec. 4 "
        "gives it, *unverified*) [N]")
    q_qst_max: Annotated[Pos, Field(le=1e7)] = Field(
        145e3, description="limit of the quasi-static vertical wheel force Q_qst (EN 14363 as CURVING.md sec. 4 "
        "gives it, *unverified*) [N]")
    unloading_max: Annotated[Pos, Field(le=1)] = Field(
        0.6, description="limit of the relative wheel unloading (Q0 - Q)/Q0, the commonly cited EN 14363 "
        "twisted-track limit (*unverified*: not in CURVING.md) [-]")
    flange_angle_deg: Annotated[Pos, Field(ge=30, le=89)] | None = Field(
        None, description="flange angle beta of Nadal's limit (tan beta - mu)/(1 + mu tan beta) (CURVING.md "
        "sec. 4); null: the steepest contact angle of the contact table with contact.geometry: profiles, "
        "70 deg otherwise [deg]")
    nadal_mu: Annotated[Pos, Field(ge=0.01, le=2)] | None = Field(
        None, description="friction coefficient mu of Nadal's limit; null: contact.mu (0.36 gives 1.20 at "
        "70 deg) [-]")
    enabled: bool = Field(True, description="evaluate the safety checks on every run")


class Curving(Strict):
    """Curving outputs of every run (issue 19 item 4; mbsrail/analyses/curving_outputs.py): the RCF damage
    index per wheel from Burstow's WLRM function of the wear number T gamma, a triangle rising from
    the onset to the peak and falling to zero where wear removes the cracks. The defaults are
    those of one implementation, aliSaleh123/railway_project crack_initiation/create_di_df.py
    (CURVING.md sec. 4): 2.22e-7 T - 4.44e-6 from 20 to 65 N, -9.09e-8 T + 1.59e-5 from 65 to 175 N."""

    rcf_onset_N: Annotated[NonNeg, Field(le=1e4)] = Field(
        20.0, description="T gamma below which the RCF index is 0 (20 N as the cited implementation; Burstow's "
        "original 15 N is unverified) [N]")
    rcf_peak_N: Annotated[Pos, Field(le=1e4)] = Field(65.0, description="T gamma of the index's peak [N]")
    rcf_wear_N: Annotated[Pos, Field(le=1e4)] = Field(
        175.0, description="T gamma from which wear removes the cracks: the index is 0 again [N]")
    rcf_peak_index: Annotated[Pos, Field(le=1.0)] = Field(
        1.0e-5, description="the index at the peak, damage per axle passage [-]")

    @model_validator(mode="after")
    def _check(self) -> Curving:
        if not self.rcf_onset_N < self.rcf_peak_N < self.rcf_wear_N:
            raise ValueError(f"output.curving: need rcf_onset_N < rcf_peak_N < rcf_wear_N, got {self.rcf_onset_N:g}, "
                             f"{self.rcf_peak_N:g}, {self.rcf_wear_N:g}")
        return self


class Output(Strict):
    curving: Curving = Field(default_factory=Curving)
    floor_height: Real = Field(
        -0.96, ge=-10, le=10,
        description="height of the three floor points above the carbody CoM [m]. Default: floor "
        "1.25 m above rail, CoM at r_0 + h_b1 + h_b2 + h_c = 2.21 m above rail",
    )
    y_q_limit: Pos = Field(
        0.8, ge=1e-3, le=100, description="derailment quotient |Y/Q| above which the run warns (EN 14363's limit "
        "0.8), applied to the largest sample where there is no time series to process (the frequency engine's "
        "expected extreme, or output.safety.enabled: false); time-domain runs judge the processed (Y/Q)2m "
        "against output.safety.yq_2m_max [-]"
    )
    figure: bool = Field(True, description="write the PNG figure of the floor accelerations")
    mcap: bool = Field(True, description="write logs/<run>/run.mcap")
    log_rate: Pos = Field(100.0, ge=1e-3, le=1e5, description="sample rate of the MCAP log / live view [Hz]")
    stability: StabilityCriteria = Field(default_factory=StabilityCriteria)
    safety: SafetyLimits = Field(default_factory=SafetyLimits)


class Scene(Strict):
    schema_version: Literal[1] = Field(1, description="version of the scene format; 1 is the only one")
    name: Annotated[str, Field(min_length=1, max_length=200)] = Field(
        "scene", description="names the run and its folder logs/<name>-<UTC time>")
    description: Annotated[str, Field(max_length=100_000)] = Field(
        "", description="free text about the scene (mbsrail examples lists it)")
    vehicle: Vehicle = Field(default_factory=Vehicle)
    contact: Contact = Field(default_factory=Contact)
    track: Track = Field(default_factory=Track)
    simulation: Simulation = Field(default_factory=Simulation)
    output: Output = Field(default_factory=Output)

    @model_validator(mode="after")
    def _resources(self) -> Scene:
        check_resources(self)  # memory and steps, before anything is allocated
        return self

    @property
    def speed(self) -> float:
        """Running speed V [m/s]."""
        return self.track.speed_kmh / 3.6


# --------------------------------------------------------------------------------------------
# loading, overrides, hashing


def accepted_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """Field names accepted at the parent of ``loc`` (for 'unknown key' messages)."""
    cls: Any = model
    for part in loc[:-1]:
        field = getattr(cls, "model_fields", {}).get(part)
        if field is None:
            return None
        ann = field.annotation
        cls = next((a for a in getattr(ann, "__args__", (ann,)) if isinstance(a, type) and issubclass(a, BaseModel)), ann)
    fields = getattr(cls, "model_fields", None)
    return sorted(fields) if fields else None


def is_pydantic_tag(part: Any) -> bool:
    """pydantic's names for union branches and validators, e.g. 'constrained-float',
    "literal['derived']", 'function-after[...]': not keys the user wrote."""
    return isinstance(part, str) and ("[" in part or part.startswith(("function-", "constrained-")))


@functools.lru_cache(maxsize=1)
def _schema() -> dict:
    return Scene.model_json_schema()


def accepted_range(loc: tuple[Any, ...]) -> str | None:
    """The numeric range the schema states for the key at ``loc``, e.g. '1 to 1e+06', or None."""
    schema = _schema()
    defs, node = schema.get("$defs", {}), schema
    for part in loc:
        node = defs.get(node.get("$ref", "").rpartition("/")[2], node)
        node = node.get("properties", {}).get(part) or node.get("additionalProperties") or {}
    node = defs.get(node.get("$ref", "").rpartition("/")[2], node)
    for branch in node.get("anyOf", [node]):
        if branch.get("type") in ("number", "integer"):
            # constraints after a validator appear as 'ge'/'le' rather than 'minimum'/'maximum'
            lows = [(branch[k], k in ("ge", "minimum")) for k in ("ge", "minimum", "gt", "exclusiveMinimum") if k in branch]
            highs = [(branch[k], k in ("le", "maximum")) for k in ("le", "maximum", "lt", "exclusiveMaximum") if k in branch]
            if not lows and not highs:
                return None
            lo = max(lows, key=lambda x: (x[0], x[1] is False)) if lows else None
            hi = min(highs, key=lambda x: (x[0], x[1])) if highs else None
            lo_s = "-inf" if lo is None else f"{lo[0]:g}" + ("" if lo[1] else " (excluded)")
            hi_s = "inf" if hi is None else f"{hi[0]:g}" + ("" if hi[1] else " (excluded)")
            return f"{lo_s} to {hi_s}"
    return None


def _format_errors(err: ValidationError, source: str, sources: dict[str, str] | None = None) -> str:
    """One line per key: 'SOURCE: key: what is wrong (got value)'. The alternatives of a union
    (e.g. a number or 'derived') are merged; ``sources`` maps override keys to their --set text,
    so an error caused on the command line names the command line, not the file."""
    merged: dict[str, list[str]] = {}
    got_of: dict[str, Any] = {}
    lines: list[str] = []

    def where(key: str, msg: str | None = None) -> str:
        for k, text in (sources or {}).items():
            if msg is not None:  # a cross-field check names its keys in its message
                if k in msg or k.rsplit(".", 1)[-1] in msg.split():
                    return f"--set {clip(text)}"
            elif key == k or key.startswith(k + ".") or k.startswith(key + "."):
                return f"--set {clip(text)}"
        return source

    for e in err.errors():
        loc = tuple(x for x in e["loc"] if not is_pydantic_tag(x))
        key = ".".join(str(x) for x in loc) or "(top level)"
        if e["type"] == "extra_forbidden":
            acc = accepted_keys(Scene, loc)
            hint = f"; accepted here: {', '.join(acc)}" if acc else ""
            lines.append(f"{where(key)}: unknown key '{clip(key)}'{hint}")
        elif e["type"] == "value_error":  # a cross-field check: its message names the keys
            msg = e["msg"].removeprefix("Value error, ")
            lines.append(f"{where(key, msg)}: {msg}")
        else:
            merged.setdefault(key, []).append(e["msg"])
            got_of[key] = e.get("input")
    for key, msgs in merged.items():
        got = got_of[key]
        got_s = "" if isinstance(got, dict) else f" (got {clip_repr(got)})"  # never echo a huge value
        text = msgs[0] if len(msgs) == 1 else "either " + ", or ".join(dict.fromkeys(msgs))
        rng = accepted_range(tuple(key.split(".")))
        if rng is not None and ("than" in text or "finite" in text):
            text += f"; accepted: {rng}"
        lines.append(f"{where(key)}: {clip(key)}: {text}{got_s}")
    return cap_lines(lines)


def cap_lines(lines: list[str], n: int = 20) -> str:
    """At most ``n`` error lines (a mapping with thousands of wrong values gives one line each)."""
    more = len(lines) - n
    return "\n".join(lines[:n] + ([f"... and {more} more errors"] if more > 0 else []))


def parse_override(text: str, error: type[InputError] | None = None,
                   example: str = "track.speed_kmh=120") -> tuple[list[str], Any]:
    """``'track.speed_kmh=120'`` -> (['track', 'speed_kmh'], 120); the value is read as YAML
    (safely: :mod:`mbsrail.scene.yamlio`). The one ``--set`` parser of scenes, studies and designs;
    ``error`` is the exception class to raise (default :class:`SceneError`)."""
    err = error or SceneError
    if "=" not in text:
        raise err(f"--set {clip(text)!r}: expected KEY.PATH=VALUE, e.g. {example}")
    key, _, raw = text.partition("=")
    path = [p for p in key.strip().split(".") if p]
    if not path:
        raise err(f"--set {clip(text)!r}: empty key")
    try:
        value = load_text(raw, f"--set {clip(text)!r}") if raw.strip() else None
    except YamlInputError as exc:
        raise err(str(exc)) from None
    return path, value


def apply_overrides(data: dict[str, Any], overrides: list[str] | dict[str, Any]) -> dict[str, Any]:
    """Return a copy of ``data`` with dotted-key overrides applied (strings or a dict)."""
    out = copy.deepcopy(data)
    items = (
        [parse_override(o) for o in overrides]
        if isinstance(overrides, list)
        else [(k.split("."), v) for k, v in overrides.items()]
    )
    for path, value in items:
        node: Any = out
        for part in path[:-1]:
            if isinstance(node, list):  # a list entry by its index (track.route.sections.2.radius)
                node = _list_entry(node, part, path)
                continue
            nxt = node.get(part)
            if nxt is None:
                nxt = node[part] = {}
            if not isinstance(nxt, (dict, list)):
                raise SceneError(f"--set {clip('.'.join(path))}: '{clip(str(part))}' is a value, not a section")
            node = nxt
        if isinstance(node, list):
            raise SceneError(f"--set {clip('.'.join(path))}: '{clip(str(path[-2]))}' is a list; set a key of one of "
                             "its entries, e.g. " + clip(".".join([*path[:-1], "0", "radius"])))
        node[path[-1]] = value
    return out


def _list_entry(node: list, part: str, path: list[str]) -> dict:
    """The entry ``part`` (an index from 0) of a list of sections, for a dotted override."""
    if not str(part).isdigit() or int(part) >= len(node):
        raise SceneError(f"--set {clip('.'.join(path))}: '{clip(str(part))}' is not an index of the "
                         f"{len(node)} entries (0 to {len(node) - 1})")
    entry = node[int(part)]
    if not isinstance(entry, dict):
        raise SceneError(f"--set {clip('.'.join(path))}: entry {part} is a value, not a section")
    return entry


def _data_file(name: str, key: str, source: str, base_dir: Path | None) -> str:
    """The absolute path of the CSV file a scene key names (relative to the scene file)."""
    try:
        p = Path(name)
        if not p.is_absolute() and base_dir is not None:
            p = (base_dir / p).resolve()
        is_dir, is_file = p.is_dir(), p.is_file()
    except (OSError, ValueError) as exc:  # a name too long for the file system, a NUL byte in it
        raise SceneError(f"{source}: {key}: '{clip(name)}': {getattr(exc, 'strerror', None) or exc}") from None
    if is_dir:
        raise SceneError(f"{source}: {key}: '{clip(name)}' is a directory, not a CSV file")
    if not is_file:
        raise SceneError(f"{source}: {key}: no such file '{clip(name)}' (looked at {clip(str(p))})")
    return str(p)


def scene_from_dict(
    data: Any, source: str = "scene", base_dir: Path | None = None, sources: dict[str, str] | None = None
) -> Scene:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SceneError(f"{source}: a scene must be a YAML mapping, got {type(data).__name__}")
    try:
        scene = Scene.model_validate(data)
    except ValidationError as err:
        raise SceneError(_format_errors(err, source, sources)) from None
    irr = scene.track.irregularity
    if irr.file is not None:
        scene = scene.model_copy(update={"track": scene.track.model_copy(update={"irregularity": irr.model_copy(
            update={"file": _data_file(irr.file, "track.irregularity.file", source, base_dir)})})})
    route = scene.track.route
    if route is not None and route.file is not None:
        scene = scene.model_copy(update={"track": scene.track.model_copy(update={"route": route.model_copy(
            update={"file": _data_file(route.file, "track.route.file", source, base_dir)})})})
    for key, standard in (("wheel", STANDARD_WHEELS), ("rail", STANDARD_RAILS)):
        value = getattr(scene.contact, key)
        if value in standard:
            continue
        p = Path(value)
        if not p.is_absolute() and base_dir is not None:
            p = (base_dir / p).resolve()
        if not p.is_file():
            raise SceneError(
                f"{source}: contact.{key}: no such profile file '{value}' (looked at {p}); "
                f"accepted: {', '.join(standard)} or a profile file"
            )
        scene = scene.model_copy(update={"contact": scene.contact.model_copy(update={key: str(p)})})
    return scene


def read_yaml(path: str | Path, what: str = "scene file") -> dict[str, Any]:
    """Parse a scene (or study) file with bounded size, nesting and aliases, no duplicate keys."""
    try:
        data = load_file(path, what)
    except YamlInputError as exc:
        raise SceneError(str(exc)) from None
    return data if data is not None else {}


def load_scene(path: str | Path, overrides: list[str] | dict[str, Any] | None = None) -> Scene:
    """Read, override and validate a scene file. Raises :class:`SceneError` on bad input."""
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise SceneError(f"{path}: a scene must be a YAML mapping")
    sources = None
    if overrides:
        data = apply_overrides(data, overrides)
        if isinstance(overrides, list):
            sources = {".".join(parse_override(o)[0]): o for o in overrides}
    return scene_from_dict(data, source=str(path), base_dir=Path(path).resolve().parent, sources=sources)


def scene_dict(scene: Scene) -> dict[str, Any]:
    """The fully resolved scene as plain data (every default filled in)."""
    return scene.model_dump(mode="json")


def dump_scene(scene: Scene) -> str:
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)  # libyaml when present: ~10x faster
    return yaml.dump(scene_dict(scene), Dumper=dumper, sort_keys=False)


def scene_hash(scene: Scene) -> str:
    """SHA-256 of the resolved scene's canonical JSON: equal hashes, equal inputs."""
    blob = json.dumps(scene_dict(scene), sort_keys=True, separators=(",", ":")).encode()
    return hashlib.sha256(blob).hexdigest()


def provenance(scene: Scene) -> dict[str, Any]:
    return {
        "scene_name": scene.name,
        "scene_hash": scene_hash(scene),
        "seed": scene.track.irregularity.seed,
        "mbsrail_version": __version__,
        "engine": scene.simulation.engine,
    }
