"""Up-front resource estimates of a scene: memory of the output and of the track alignment, and
the number of integrator steps. A scene beyond them is refused before anything is allocated,
with the estimate in the message (instead of a MemoryError, an OverflowError or an hours-long run).
"""
from __future__ import annotations

import math

from mbsrail.core.channels import channel_names

MEMORY_LIMIT_BYTES = 2.0e9  # what one run may allocate for its arrays
MAX_STEPS = 1.0e9  # integrator steps of one run (about 1.5 h at the reference engine's ~2e5 steps/s)
TRACK_DX = 0.1  # m, as mbsrail.model.TRACK_DX (not imported: model pulls in the numba physics)
MIN_STAT_SAMPLES = 10  # output samples after the transient needed for an r.m.s. and its maxima


def _channels() -> int:
    return len(channel_names())


def _frequency_estimate(scene) -> dict:
    """The frequency engine builds no time series and no alignment, and takes no steps: its
    arrays are the transfer functions and spectra on the quadrature nodes (3 per panel between
    the grid points of engines/_linearised.frequency_grid: log, linear and 8 per mode) and, if the
    modal form is ill-conditioned, one (38 x 38) complex matrix per node."""
    irr, v = scene.track.irregularity, scene.vehicle
    longest = 2 * v.a_c + 2 * v.a_b
    n_lin = max(24.0, 3 * longest * (1 / irr.wavelength_min - 1 / irr.wavelength_max))
    nodes = 3 * (16 + n_lin + 8 * 38 + 2)
    return {"output_bytes": nodes * (3 * 16 * _channels() + 16 * 38 * 38), "track_bytes": 0.0, "steps": 0.0,
            "stat_samples": math.inf}


def estimate(scene) -> dict:
    """Bytes of the largest arrays of a run of ``scene`` and its number of steps."""
    if scene.simulation.engine == "frequency":
        return _frequency_estimate(scene)
    sim, irr, v = scene.simulation, scene.track.irregularity, scene.vehicle
    n_out = math.floor(sim.duration * sim.output_rate) + 1
    # the engine's output, the results table and the run folder's frame each hold one copy
    out_bytes = 3.0 * n_out * _channels() * 8
    # the alignment covers the distance travelled (mbsrail.model.track_length); under a speed
    # profile bounded by its highest speed (an estimate, without importing the compiled speed law)
    profile = scene.track.speed_law
    top = max(v_kmh for _, v_kmh in profile) / 3.6 if profile else scene.speed
    length = top * sim.duration + 2 * v.a_c + 2 * v.a_b + 1.0
    n_grid = length / TRACK_DX + 2
    track_bytes = 3 * 8 * n_grid * 2  # zeta, zeta', zeta'' and the fade-in's copies
    if irr.file is None and irr.spectrum != "none":
        # the inverse FFT of physics.track.grid_from_harmonics: M = 2 pi / (dOmega dx) points
        d_omega = (2 * math.pi / irr.wavelength_min - 2 * math.pi / irr.wavelength_max) / irr.harmonics
        m = max(2 * math.pi / (d_omega * TRACK_DX), irr.harmonics)
        track_bytes += 3 * 16 * m
    steps = sim.duration / sim.step
    return {"output_bytes": out_bytes, "track_bytes": track_bytes, "steps": steps,
            "stat_samples": (sim.duration - sim.transient) * sim.output_rate}


def check(scene) -> None:
    """Raise ValueError (the schema's cross-field error) naming the keys that make the run too big."""
    sim = scene.simulation
    e = estimate(scene)
    if e["steps"] > MAX_STEPS:
        raise ValueError(
            f"simulation.duration / simulation.step = {sim.duration:g} / {sim.step:g} = {e['steps']:.3g} steps; "
            f"at most {MAX_STEPS:.0e} are accepted (about 1.5 h of computing): shorten the run or enlarge the step")
    mem = e["output_bytes"] + e["track_bytes"]
    if mem > MEMORY_LIMIT_BYTES:
        what = ("the output (simulation.duration x simulation.output_rate)" if e["output_bytes"] >= e["track_bytes"]
                else "the track alignment (track.irregularity.harmonics and wavelength_min/max, "
                     "track.speed_kmh x simulation.duration)")
        raise ValueError(
            f"this run would need about {mem / 1e9:.3g} GB of memory, mostly for {what}; at most "
            f"{MEMORY_LIMIT_BYTES / 1e9:g} GB are accepted (output {e['output_bytes'] / 1e9:.3g} GB, "
            f"track {e['track_bytes'] / 1e9:.3g} GB)")
