"""From a validated :class:`~mbsrail.scene.schema.Scene` to the numbers both engines integrate.

Everything derived here (Q0, G, Hertz and Kalker coefficients, linearised contact geometry, the
suspension matrices, the alignment grid) is computed once per run and recorded in the run's
summary, so a reader can see every constant the seed leaves unstated.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from mbsrail.core.channels import floor_points
from mbsrail.core.coordinates import LAYOUTS, Layout
from mbsrail.model.route import build_route
from mbsrail.physics import suspension
from mbsrail.physics.contact_constants import contact_constants as _contact_constants
from mbsrail.physics.contact_constants import equivalent_conicity, static_wheel_load  # noqa: F401 (re-exported)
from mbsrail.physics.profile_contact import contact_from_table, equivalent_table
from mbsrail.physics.route import Route
from mbsrail.physics.speed import SpeedLaw, constant_speed, scene_law
from mbsrail.physics.speed import evaluate as speed_evaluate
from mbsrail.physics.track import (
    SPECTRUM_LEVELS,
    AlignmentGrid,
    apply_fade_in,
    grid_from_harmonics,
    grid_from_samples,
    harmonics,
)
from mbsrail.physics.wheelrail import ContactConstants
from mbsrail.scene.schema import Scene, SceneError
from mbsrail.scene.yamlio import clip

TRACK_DX = 0.1  # m; Hermite error ~ (2 pi dx / 3 m)^4 / 384 = 5e-6 relative at the 3 m band edge


@dataclass(frozen=True)
class RunSettings:
    """What an engine reads of a scene's simulation, output and track sections: its integration,
    its output grid, what a stationary response cannot represent (the assembled model keeps
    these, so no engine reads the scene back)."""

    engine: str
    integrator: str
    step: float
    duration: float
    output_rate: float
    rtol: float
    atol: float
    max_flange_excess: float
    exudyn_formulation: str
    floor_height: float
    speed_kmh: float  # track.speed_kmh, the speed a linearisation is labelled with
    linearisation: str  # the frequency engine's: tangent or statistical
    initial: tuple[str, ...]  # the DOFs simulation.initial sets (a stationary response has none)
    speed_law: bool  # the speed follows track.speed_law (not one constant speed)


def run_settings(scene: Scene) -> RunSettings:
    sim = scene.simulation
    return RunSettings(sim.engine, sim.integrator, sim.step, sim.duration, sim.output_rate, sim.rtol, sim.atol,
                       sim.max_flange_excess, sim.exudyn_formulation, scene.output.floor_height,
                       scene.track.speed_kmh, sim.linearisation, tuple(sim.initial),
                       scene.track.speed_law is not None)


@dataclass(frozen=True)
class AlignmentSpectrum:
    """The alignment as a linear analysis reads it (``track.irregularity``): its spectrum, in the
    band [2 pi / wavelength_max, 2 pi / wavelength_min] rad/m, times ``scale``."""

    spectrum: str  # ore_b176_low, ore_b176_high, custom, none or file
    A: float | None  # the custom spectrum's level [m rad]
    file: str | None  # a measured alignment (CSV)
    scale: float
    wavelength_min: float
    wavelength_max: float


def alignment_spectrum(scene: Scene) -> AlignmentSpectrum:
    irr = scene.track.irregularity
    return AlignmentSpectrum(irr.spectrum, irr.A, irr.file, irr.scale, irr.wavelength_min, irr.wavelength_max)


@dataclass(frozen=True)
class CriteriaSettings:
    """What the running-stability criteria (:mod:`mbsrail.analyses.criteria`) read: ``output.stability``,
    the statistics window's start, the static wheel load and the bogie mass m+ of the limits."""

    enabled: bool
    sum_y_limit_kN: float | None
    bogie_acc_limit: float | None
    hunting_frequency_hz: float | None
    window_m: float
    step_m: float
    transient: float  # simulation.transient [s]
    Q0: float  # static wheel load [N]
    m_plus_kg: float  # bogie frame and its two wheelsets (EN 14363's m+)


def criteria_settings(scene: Scene, Q0: float) -> CriteriaSettings:
    st, v = scene.output.stability, scene.vehicle
    return CriteriaSettings(st.enabled, st.sum_y_limit_kN, st.bogie_acc_limit, st.hunting_frequency_hz, st.window_m,
                            st.step_m, scene.simulation.transient, Q0, v.m_b + 2 * v.m_w)


@dataclass(frozen=True)
class RcfSettings:
    """Burstow's WLRM function of the wear number (``output.curving``): onset, peak and wear
    thresholds [N] and the index at the peak [-] (:func:`mbsrail.analyses.curving_outputs.rcf_index`)."""

    onset_N: float
    peak_N: float
    wear_N: float
    peak_index: float


def rcf_settings(scene: Scene) -> RcfSettings:
    c = scene.output.curving
    return RcfSettings(c.rcf_onset_N, c.rcf_peak_N, c.rcf_wear_N, c.rcf_peak_index)


@dataclass(frozen=True)
class Model:
    """Everything the engines, the linearisations and the criteria read of a run, assembled from a
    scene by :func:`build_model` (it keeps no reference to the scene)."""

    V: float  # track.speed_kmh [m/s] (the speed law's speed when it is constant)
    mass: np.ndarray  # (N_DOF,) diagonal mass matrix
    K: np.ndarray  # (N_DOF, N_DOF)
    C: np.ndarray  # (N_DOF, N_DOF)
    contact: ContactConstants
    track: AlignmentGrid
    offsets: np.ndarray  # (wheelsets,) wheelset distance behind the first [m]
    x0: np.ndarray  # (N_STATE,) initial state
    law: SpeedLaw  # V(t), X(t), dV/dt of the run
    vehicle: suspension.VehicleData  # bodies and suspension elements
    run: RunSettings  # integration and output settings
    floor: dict  # floor point -> x ahead of the carbody centre [m]
    spectrum: AlignmentSpectrum  # the alignment's spectrum (the frequency engine's input)
    criteria: CriteriaSettings
    equivalent_amplitude: float | None  # contact.equivalent_amplitude: the table linearised there, or None
    route: Route  # the design geometry (straight, level track: physics.route.straight())
    rcf: RcfSettings  # the RCF damage index's thresholds (output.curving)
    cant_pivot: str = "centreline"  # track.route.cant_pivot
    derived: dict = field(default_factory=dict)

    @property
    def layout(self) -> Layout:
        """The vehicle's body table and everything derived from it (DOF names, indices, sizes)."""
        return self.vehicle.layout

    @property
    def curved(self) -> bool:
        """Whether the route has any curvature or cant."""
        return self.route.curved != 0.0

    @property
    def minv(self) -> np.ndarray:
        return 1.0 / self.mass

    @property
    def s_body(self) -> np.ndarray:
        """Arc length of each wheelset relative to the leading one [m] (-offsets)."""
        return -self.offsets

    @property
    def speed_range(self) -> tuple[float, float]:
        """(lowest, highest) speed of the run [m/s]."""
        return float(self.law.v.min()), float(self.law.v.max())

    def distance(self, t: float) -> float:
        """Distance travelled at time t [m]."""
        return float(speed_evaluate(self.law, t)[0][0])

    def at_speed(self, V: float) -> Model:
        """The same model at the constant speed V [m/s] (linearisations, step limits)."""
        return replace(self, V=float(V), law=constant_speed(V))


def contact_constants(scene: Scene) -> tuple[ContactConstants, dict]:
    """:func:`mbsrail.physics.contact_constants.contact_constants` with errors naming the scene keys."""
    c = scene.contact
    if c.rho_r >= c.rho_w:
        raise SceneError(f"contact.rho_r ({c.rho_r}) must be smaller than contact.rho_w ({c.rho_w}) (concave wheel)")
    if c.e_0 - c.r_0 * c.gamma_0 <= 0:
        raise SceneError("contact: e_0 - r_0 gamma_0 must be positive")
    try:
        return _contact_constants(c, scene.vehicle)
    except ValueError as exc:  # Kalker's table range
        raise SceneError(f"contact: {exc}") from None


def track_length(scene: Scene) -> float:
    """The alignment a run needs [m]: the distance travelled under the speed law over the run,
    plus the vehicle's length, plus a metre."""
    v = scene.vehicle
    run = float(speed_evaluate(scene_law(scene.speed, scene.track.speed_law), scene.simulation.duration)[0][0])
    return run + 2 * v.a_c + 2 * v.a_b + 1.0


def build_alignment(scene: Scene) -> tuple[AlignmentGrid, dict]:
    irr = scene.track.irregularity
    L = track_length(scene)
    info: dict = {"track_length_m": L}
    if irr.file is not None:
        try:
            with warnings.catch_warnings():  # an empty file: numpy warns, the row check below says it
                warnings.simplefilter("ignore")
                data = np.loadtxt(irr.file, delimiter=",", ndmin=2, comments="#")
        except UnicodeDecodeError:  # a ValueError too, but its text is no help
            raise SceneError(f"track.irregularity.file '{irr.file}' is not a text (CSV) file") from None
        except ValueError as exc:
            raise SceneError(
                f"track.irregularity.file '{irr.file}': expected two numeric CSV columns "
                f"(position m, lateral deviation m; header lines start with #): {clip(str(exc))}"
            ) from None
        except OSError as exc:
            raise SceneError(f"track.irregularity.file '{irr.file}': cannot read it: {exc.strerror or exc}") from None
        if data.shape[1] < 2 or data.shape[0] < 4:
            raise SceneError(f"track.irregularity.file '{irr.file}': need >= 4 rows of 'position, deviation'")
        x, y = data[:, 0], data[:, 1]
        if not (np.isfinite(x).all() and np.isfinite(y).all()):
            raise SceneError(f"track.irregularity.file '{irr.file}': contains NaN or infinite values")
        if np.abs(y).max() > 1.0:  # alignment errors are millimetres; metres are a unit slip
            raise SceneError(f"track.irregularity.file '{irr.file}': a lateral deviation of "
                             f"{np.abs(y).max():.3g} m; deviations are in metres and at most 1 m")
        if np.any(np.diff(x) <= 0):
            raise SceneError(f"track.irregularity.file '{irr.file}': positions must increase strictly")
        if x[0] > 0 or x[-1] < L:
            raise SceneError(
                f"track.irregularity.file '{irr.file}' covers {x[0]:.1f}..{x[-1]:.1f} m; this run needs 0..{L:.1f} m"
            )
        grid = grid_from_samples(x, y, L, TRACK_DX)
        info["alignment"] = "file"
    elif irr.spectrum == "none":
        n = int(math.ceil(L / TRACK_DX)) + 2
        grid = AlignmentGrid(np.zeros(n), np.zeros(n), np.zeros(n), TRACK_DX)
        info["alignment"] = "none"
    else:
        A = irr.A if irr.spectrum == "custom" else SPECTRUM_LEVELS[irr.spectrum]
        assert A is not None  # the scene's check: 'custom' without a file has A
        h = harmonics(A, irr.wavelength_min, irr.wavelength_max, irr.harmonics, irr.seed)
        if h.period < L:
            raise SceneError(
                f"track.irregularity.harmonics = {irr.harmonics}: the alignment would repeat every "
                f"{h.period:.0f} m but this run covers {L:.0f} m; use at least "
                f"{math.ceil(irr.harmonics * L / h.period)} harmonics"
            )
        grid = grid_from_harmonics(h, L, TRACK_DX)
        info.update(alignment=irr.spectrum, A_m_rad=A, period_m=h.period)
    grid = apply_fade_in(grid, irr.ramp_length, irr.scale)
    return grid, info


def initial_state(scene: Scene, lay: Layout | None = None) -> np.ndarray:
    lay = LAYOUTS[scene.vehicle.type] if lay is None else lay
    x0 = np.zeros(lay.n_state)
    names = lay.dof_names + lay.spin_names
    for key, value in scene.simulation.initial.items():
        if key not in names:
            raise SceneError(
                f"simulation.initial: unknown DOF '{clip(key)}'; accepted: {', '.join(names)}"
            )
        idx = names.index(key)
        x0[idx if idx < lay.n_dof else lay.n_dof + idx] = value
    return x0


def profile_contact_constants(scene: Scene, cc: ContactConstants, derived: dict) -> tuple:
    """The table-based contact constants (:mod:`mbsrail.physics.profile_contact`) of a scene with
    ``contact.geometry: profiles``; the geometry table is built or read from the cache, and the
    EN 15302 equivalent conicity joins ``derived``."""
    # lazy: the profile tables need scipy.interpolate/optimize and pandas (1.3 s, 1.2 s and 0.5 s at
    # import, tools/import_costs.py), which a scene on the seed's circular contact never uses
    from mbsrail.profiles.conicity import AMPLITUDES_MM, ConicityError, conicity_en15302
    from mbsrail.profiles.contact_table import GeometryError, default_cache, geometry_table, setup_from_scene

    c = scene.contact
    try:
        df, info = geometry_table(setup_from_scene(scene), cache_dir=default_cache())
    except GeometryError as exc:
        if "track.gauge" in str(exc):
            raise
        raise SceneError(
            f"contact.geometry = profiles: the contact-geometry table of contact.wheel = {c.wheel}, contact.rail = "
            f"{c.rail}, contact.inclination = {c.inclination:g}, track.gauge = {scene.track.gauge:g} m, "
            f"vehicle.flangeback = {scene.vehicle.flangeback:g} m cannot be built: {exc}") from None
    table = df
    if c.equivalent_amplitude is not None:  # linear analyses at a chosen amplitude

        table = equivalent_table(df, c.equivalent_amplitude)
    pc, d = contact_from_table(cc, table, c.E, c.nu, (c.kalker.C11, c.kalker.C22, c.kalker.C23))
    y_mm, dr_mm = df["y"].to_numpy() * 1e3, df["dr"].to_numpy() * 1e3
    try:  # EN 15302 Annex B in one call (the quadrature is set up once); None where Delta r runs out
        con: dict[str, float | None] = dict(zip((f"{a:g}mm" for a in AMPLITUDES_MM),
                                                map(float, conicity_en15302(y_mm, dr_mm, AMPLITUDES_MM))))
    except ConicityError:
        con = {}
        for a in AMPLITUDES_MM:
            try:
                con[f"{a:g}mm"] = float(conicity_en15302(y_mm, dr_mm, [a])[0])
            except ConicityError:
                con[f"{a:g}mm"] = None
    e3 = con["3mm"]
    out = {k: v for k, v in derived.items() if k in ("Q_0_N", "G_Pa")} | d | {
        "geometry_table_hash": info["hash"], "geometry_table_cached": info["cached"],
        **({"geometry_table_cache_error": info["cache_error"]} if "cache_error" in info else {}),
        "tan_gamma_e_en15302": con,
        "tan_gamma_e_3mm": e3, "gamma_e": e3, "equivalent_amplitude_m": c.equivalent_amplitude,
        "hertz_a_m_at_Q0": pc.ca * pc.cbrt_Q0, "hertz_b_m_at_Q0": pc.cb * pc.cbrt_Q0, "a_over_b": pc.ca / pc.cb,
        "C11": pc.C11, "C22": pc.C22, "C23": pc.C23, "K_S": pc.K_S,
    }
    if e3:
        out["klingel_wavelength_m"] = 2 * math.pi * math.sqrt(pc.r0 * pc.e0 / e3)
    return pc._replace(gamma_e=e3 or 0.0), out


def build_model(scene: Scene, alignment: bool = True) -> Model:
    """The numbers the engines integrate. ``alignment=False``: a zero alignment grid (a
    linearisation is about the design alignment and never looks the track up)."""
    v = scene.vehicle
    cc, derived = contact_constants(scene)
    if scene.contact.equivalent_amplitude is not None and scene.contact.geometry != "profiles":
        raise SceneError("contact.equivalent_amplitude: needs contact.geometry: profiles (it linearises the "
                         "contact-geometry table); remove it or set contact.geometry to profiles")
    if scene.contact.geometry == "profiles":  # issue 13: the contact from the geometry table
        cc, derived = profile_contact_constants(scene, cc, derived)
    if alignment:
        grid, info = build_alignment(scene)
        derived.update(info)
    else:
        z = np.zeros(4)  # the smallest grid the Hermite look-up accepts
        grid = AlignmentGrid(z, z, z, 1.0)
    vehicle = suspension.vehicle_data(v, cc.r0)
    K, C = suspension.assemble(vehicle)
    offsets = np.array(vehicle.layout.wheelset_offsets(v.a_c, v.a_b))
    route, info = build_route(scene, float(offsets[-1]))
    derived.update(info)
    if route.curved:  # the normal-force iteration starts nearer a curve's wheel loads (wheelrail.normal_forces)
        cc = cc._replace(start_balance=1.0)
    return Model(
        V=scene.speed, law=scene_law(scene.speed, scene.track.speed_law), vehicle=vehicle,
        run=run_settings(scene), floor=floor_points(scene), spectrum=alignment_spectrum(scene),
        criteria=criteria_settings(scene, cc.Q0), equivalent_amplitude=scene.contact.equivalent_amplitude,
        rcf=rcf_settings(scene),
        mass=suspension.mass_matrix(vehicle), K=K, C=C, contact=cc, track=grid,
        offsets=offsets, x0=initial_state(scene, vehicle.layout), derived=derived, route=route,
        cant_pivot=scene.track.route.cant_pivot if scene.track.route is not None else "centreline",
    )
