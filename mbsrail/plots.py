"""PNG figures (matplotlib, Agg backend: no display needed)."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.signal import welch  # noqa: E402

from .results import FLOOR_POINTS, RunResult  # noqa: E402

COLOURS = {"centre": "tab:blue", "front": "tab:red", "rear": "tab:green"}


def floor_figure(path: Path, scene, result: RunResult, summary: dict) -> None:
    """Floor lateral accelerations at the three points and their spectra (after the transient)."""
    t = result.t
    transient = scene.simulation.transient
    m = t >= transient
    rms = summary.get("rms_lateral_acceleration") or {}
    fig, (ax_t, ax_f) = plt.subplots(2, 1, figsize=(10, 7.5), constrained_layout=True)
    for p in FLOOR_POINTS:
        a = result.channels[f"floor/{p}/a_y"]
        r = rms.get(p)
        label = f"{p}  (RMS {r:.3f} m/s²)" if r is not None else p
        ax_t.plot(t, a, lw=0.7, color=COLOURS[p], label=label)
        if m.sum() > 64:
            fs = 1.0 / (t[1] - t[0])
            f, pxx = welch(a[m], fs=fs, nperseg=min(4096, int(m.sum()) // 2))
            ax_f.semilogy(f, pxx, color=COLOURS[p], label=p)
    ax_t.axvspan(t[0], min(transient, t[-1]), color="0.9", label="transient (not in RMS)")
    ax_t.set(xlabel="time [s]", ylabel="lateral acceleration [m/s²]",
             title=f"{scene.name}: {scene.track.speed_kmh:g} km/h, {scene.simulation.engine} engine, "
                   f"seed {scene.track.irregularity.seed}" + ("" if result.ok else f"  [{result.status}]"))
    ax_t.legend(loc="upper right", fontsize=8)
    ax_t.grid(alpha=0.3)
    ax_f.set(xlabel="frequency [Hz]", ylabel="PSD [(m/s²)²/Hz]", xlim=(0, min(20.0, 0.5 / (t[1] - t[0]))),
             title="spectra after the transient (Welch)")
    if ax_f.lines:
        peak = max(float(np.max(line.get_ydata())) for line in ax_f.lines)
        ax_f.set_ylim(peak * 1e-8, peak * 3)  # eight decades below the peak: the rest is round-off
        ax_f.legend(fontsize=8)
    ax_f.grid(alpha=0.3, which="both")
    fig.savefig(path, dpi=110)
    plt.close(fig)
