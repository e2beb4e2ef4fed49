"""The frequency-domain engine: exact r.m.s. and spectra of the linearised vehicle on the
scene's alignment spectrum (GENSYS FRESP / SIMPACK linear system response, for this model).

The vehicle is linearised about centred running at the scene's speed (the reference engine's
right-hand side, :func:`mbsrail.engines.reference.rhs_at`, by central differences, as
:func:`mbsrail.engines.reference.linearize` does):

    x' = A x + E0 zeta + E1 zeta' + E2 zeta''       zeta (4,) the alignment under each wheelset

The alignment enters wheelset j with its exact delay: zeta_j(t) = zeta(V t - x_j), so for a
harmonic alignment of temporal frequency omega, Zeta_j = exp(-i omega x_j / V) Z (x_j of
:func:`mbsrail.core.coordinates.wheelset_offsets`, erratum E2). Every output y (floor accelerations, DOFs,
y - zeta, creepages, wheel loads, sum Y) is linearised the same way, y = Cx x + Cxd x' + D0 zeta
+ D1 zeta' + D2 zeta'', which gives the transfer functions H_y(omega) from the alignment. With the
one-sided wavenumber PSD S(Omega) [m^2/(rad/m)] (DOMAIN.md sec. 1.1), Omega = omega / V:

    var(y) = int_band |H_y(V Omega)|^2 S(Omega) dOmega,   G_y(f) = |H_y(2 pi f)|^2 S(2 pi f/V) 2 pi/V

the one-sided PSD per Hz. The band is the scene's [2 pi/wavelength_max, 2 pi/wavelength_min],
the same as the time-domain synthesis (eq. 2.1 with E1). The quadrature grid is refined around
every lightly damped mode (Cauchy-spaced points omega_d + |Re lambda| tan(theta)), so that a
grid twice as fine changes no r.m.s. by more than 0.1 % (tests/engines/test_frequency.py).

``simulation.linearisation: statistical`` replaces the creep-force slopes and the flange spring
by their Gaussian-equivalent gains under the response's own standard deviations (see
:mod:`mbsrail.engines._equivalent`) and iterates to a fixed point.

On ``contact.geometry: profiles`` the model is the reference engine's on the contact-geometry
table linearised by its first harmonic at ``contact.equivalent_amplitude`` (default 3 mm,
:data:`EQUIVALENT_AMPLITUDE_M`): the equivalent conicity at that amplitude and the table's contact
constants (Hertz, Kalker per point), one contact point per wheel (so no flange contact).
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from mbsrail.analyses.comfort import sperling_lateral_gain, wd_gain
from mbsrail.core.channels import FLOOR_POINTS
from mbsrail.engines import reference
from mbsrail.engines._equivalent import statistical_solution
from mbsrail.engines._linearised import input_matrices_of, jacobians, output_matrices, spectral, table_conicity
from mbsrail.engines._stability_probe import UnstableError, stable_or_raise
from mbsrail.model import AlignmentSpectrum, Model, build_model
from mbsrail.physics.profile_contact import ProfileContact
from mbsrail.physics.track import SPECTRUM_LEVELS, ore_b176_psd
from mbsrail.scene.schema import SceneError

__all__ = ["ENGINE", "NAME", "FrequencyResponse", "UnstableError", "expected_max", "model_of", "respond"]

NAME = "frequency"
# On contact.geometry: profiles the linear vehicle needs the table linearised at an amplitude (its
# local slope at u = 0 changes abruptly near S1002/60E1's centre jump): contact.equivalent_amplitude,
# or EN 15302's reference amplitude, whose tan(gamma_e) the summary reports as gamma_e
EQUIVALENT_AMPLITUDE_M = 0.003


def linear_scene(scene):
    """``scene`` as the frequency engine linearises it: on profiles without
    ``contact.equivalent_amplitude``, the table at :data:`EQUIVALENT_AMPLITUDE_M`."""
    c = scene.contact
    if c.geometry != "profiles" or c.equivalent_amplitude is not None:
        return scene
    return scene.model_copy(update={"contact": c.model_copy(update={"equivalent_amplitude": EQUIVALENT_AMPLITUDE_M})})


def model_of(scene) -> Model:
    """The assembled model (:func:`mbsrail.model.build_model`, no alignment grid: the spectrum is
    the input) of :func:`linear_scene`."""
    return build_model(linear_scene(scene), alignment=False)


def input_psd(spectrum: AlignmentSpectrum):
    """The alignment's one-sided wavenumber PSD S(Omega) [m^2/(rad/m)] as a function, and a
    description. ORE B176 (low, high or custom A), or Welch's estimate from a measured file
    (``spectrum: file``); ``scale`` multiplies the alignment, so S by scale^2."""
    irr = spectrum
    s2 = irr.scale**2
    if irr.spectrum == "none":
        return (lambda Om: np.zeros_like(np.asarray(Om, dtype=float))), {"spectrum": "none"}
    if irr.spectrum == "file":
        assert irr.file is not None  # check_supported refuses 'file' without one
        return welch_psd(irr.file, s2)
    A = irr.A if irr.spectrum == "custom" else SPECTRUM_LEVELS[irr.spectrum]
    assert A is not None  # the scene's check: 'custom' without a file has A (with one, check_supported refuses)
    return (lambda Om: s2 * ore_b176_psd(Om, A)), {"spectrum": irr.spectrum, "A_m_rad": A}


def welch_psd(path: str, s2: float = 1.0):
    """Welch's estimate (Hann, 50 % overlap) of a measured alignment's one-sided PSD, converted
    to rad/m: S_Omega = S_f / (2 pi). Segments of 2^k samples, at least 8 averaged."""
    from scipy.signal import welch  # 0.3 s to import, for measured alignments only (tests/commands/test_time_to_result.py)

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


# ------------------------------------------------------------------------------------------
# the response


@dataclass
class FrequencyResponse:
    """Stationary response of the linearised vehicle: one-sided PSDs per Hz on ``f`` (the
    quadrature grid), the r.m.s. of every output, comfort indices of the floor points."""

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
    A: np.ndarray | None = None  # (n_state, n_state) the state matrix the response was computed with
    eigenvectors: np.ndarray | None = None  # of A, with ``eigenvalues`` its np.linalg.eig (None with A)
    names: tuple[str, ...] = ()
    wall_time_s: float = 0.0

    @property
    def wheelsets(self) -> list[str]:
        """The vehicle's wheelsets, in order (from the outputs' names)."""
        return [n[: -len("/y_rel")] for n in self.names if n.endswith("/y_rel")]

    @property
    def rms_floor(self) -> dict[str, float]:
        return {p: self.rms[f"floor/{p}/a_y"] for p in FLOOR_POINTS}

    @property
    def critical_point(self) -> str:
        r = self.rms_floor
        return max(r, key=lambda p: r[p])

    def spectra(self):
        """The one-sided PSDs as a DataFrame indexed by frequency f [Hz]."""
        import pandas as pd  # 0.14-0.8 s to import, for this accessor only (the run command never calls it)

        return pd.DataFrame(self.psd, index=pd.Index(self.f, name="f"))

    def transfer(self, name: str) -> np.ndarray:
        assert self.H is not None, "respond(..., keep_H=False) kept no transfer functions"
        return self.H[:, self.names.index(name)]


def comfort_from_psd(f: np.ndarray, wf: np.ndarray, G: np.ndarray) -> dict:
    """EN 12299 W_d-weighted r.m.s. and Sperling's W_z from a one-sided acceleration PSD G(f)
    [(m/s^2)^2/Hz], exact (no windowing): sqrt(int |W_d|^2 G df), (2 int B_y^2 G_cm df)^0.15."""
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


_BLAS = None


def _one_blas_thread():
    """BLAS threads cost more than they give on these small matrices (and on a shared machine
    they compete with every other process): 10x faster with one thread."""
    global _BLAS
    try:
        if _BLAS is None:
            from threadpoolctl import ThreadpoolController  # optional: without it, correct and slower

            _BLAS = ThreadpoolController()
        return _BLAS.limit(limits=1, user_api="blas")
    except Exception:  # noqa: BLE001 - no threadpoolctl: correct, only slower
        return contextlib.nullcontext()


def respond(model, level: int = 1, keep_H: bool = True) -> FrequencyResponse:
    """The stationary response of ``model`` by its ``simulation.linearisation`` (``model.run``)."""
    with _one_blas_thread():
        return _respond(model, level, keep_H)


def _respond(model, level: int, keep_H: bool) -> FrequencyResponse:
    t0 = time.perf_counter()
    check_supported(model)
    method = model.run.linearisation
    psd_fn, psd_info = input_psd(model.spectrum)
    if method == "statistical":
        sol = statistical_solution(model, psd_fn, level)
    else:
        J, LJ, NJ = jacobians(model)
        A, E = input_matrices_of(J)
        out = output_matrices(model, LJ, NJ)
        eig = np.linalg.eig(A)
        stable_or_raise(model, eig[0])
        f, wf, H, G, var, lam = spectral(model, A, E, out, psd_fn, level, eig)
        sol = {"f": f, "wf": wf, "H": H, "G": G, "var": var, "lam": lam, "out": out, "iterations": [], "gains": {},
               "A": A, "P": eig[1]}
    out, f, G, var = sol["out"], sol["f"], sol["G"], sol["var"]
    names = out.names
    psd = {n: G[:, i] for i, n in enumerate(names)}
    rms = {n: float(np.sqrt(max(var[i], 0.0))) for i, n in enumerate(names)}
    comfort = {p: comfort_from_psd(f, sol["wf"], psd[f"floor/{p}/a_y"]) for p in FLOOR_POINTS}
    info = {"band_rad_per_m": [2 * np.pi / model.spectrum.wavelength_max, 2 * np.pi / model.spectrum.wavelength_min],
            "band_hz": [float(f[0]), float(f[-1])], "frequencies": int(f.size), "quadrature": "Gauss-Legendre, 3 per panel",
            **psd_info}
    if isinstance(model.contact, ProfileContact):
        info.update(equivalent_amplitude_m=model.equivalent_amplitude,
                    tan_gamma_e_linearised=table_conicity(model.contact))
    resp = FrequencyResponse(method=method, f=f, weights=sol["wf"], psd=psd, rms=rms, comfort=comfort,
                             eigenvalues=sol["lam"], iterations=sol["iterations"], gains=sol["gains"], info=info,
                             H=sol["H"] if keep_H else None, names=names, A=sol.get("A"), eigenvectors=sol.get("P"))
    resp.wall_time_s = time.perf_counter() - t0
    return resp


# ------------------------------------------------------------------------------------------
# the engine object


def check_supported(model) -> None:
    """Raise SceneError for what a stationary linear response cannot represent, naming what to use."""
    sim, irr = model.run, model.spectrum
    if model.curved:
        raise SceneError("track.route: the frequency engine linearises about running on straight track; for a "
                         "curve use simulation.engine: reference (time domain), or mbsrail curving for the steady state")
    if sim.speed_law:
        raise SceneError("track.speed_law: the frequency engine needs one constant speed (a stationary "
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
    if isinstance(model.contact, ProfileContact) and model.equivalent_amplitude is None:
        raise SceneError("contact.geometry: profiles: the frequency engine linearises the table at an amplitude; "
                         "set contact.equivalent_amplitude (m), or build the model with "
                         "mbsrail.engines.frequency.model_of(scene) (3 mm by default)")
    if sim.integrator != "rk4":
        raise SceneError(f"simulation.integrator '{sim.integrator}': the frequency engine integrates nothing in time "
                         "(it solves for the stationary response); remove simulation.integrator, or use "
                         "simulation.engine: reference for solve_ivp")
    if sim.exudyn_formulation == "tree":
        raise SceneError("simulation.exudyn_formulation: 'tree' belongs to the exudyn engine; the frequency engine "
                         "linearises the reference equations. Remove the key, or use simulation.engine: exudyn")


def linearize(model):
    lin = reference.linearize(model)
    return dataclasses.replace(lin, engine=NAME)


def stability(model) -> dict:
    lam = np.linalg.eigvals(jacobians(model)[0][:, :model.layout.n_state])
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
