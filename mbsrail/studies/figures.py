"""Study figures (PNG, matplotlib Agg) in the style of the seed paper: R.M.S. lateral floor
acceleration versus the swept value at the carbody centre and above both bogies, a logarithmic
axis for logarithmic sweeps, confidence bands, the critical point marked at each value and the
interpolated minima with their intervals."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..plots import COLOURS  # noqa: E402
from .schema import LoadedStudy  # noqa: E402
from .stats import _groups, has_figure  # noqa: E402

LABELS = {"centre": "carbody centre", "front": "above front bogie", "rear": "above rear bogie"}
UNITS = {"track.speed_kmh": "km/h", "vehicle.k_yc": "N/m", "vehicle.k_yb": "N/m", "vehicle.c_yc": "N s/m",
         "vehicle.c_yb": "N s/m"}
MARKERS = {"centre": "o", "front": "s", "rear": "^"}


def _xlabel(key: str) -> str:
    sym = key.split(".")[-1]
    name = {"speed_kmh": "speed"}.get(sym, sym)
    unit = UNITS.get(key)
    return f"{name} [{unit}]" if unit else key


def study_figure(path: Path, loaded: LoadedStudy, pts: pd.DataFrame, summary: dict) -> Path | None:
    """The study's figure at ``path``; None (nothing drawn) unless :func:`~.stats.has_figure`."""
    key = loaded.keys[0]
    if not has_figure(loaded):
        return None
    groups = _groups(loaded, key)[:6]
    n = len(groups)
    height = 5.2 * n
    fig, axes = plt.subplots(n, 1, figsize=(8.5, height), squeeze=False)
    # fixed margins (inches), not constrained_layout: its pass measured every tick label again and
    # was half of a figure's render; the right margin holds the critical-speed axis when there is one
    twin = "critical_speed_kmh" in pts.columns
    fig.subplots_adjust(left=0.95 / 8.5, right=1 - (0.8 if twin else 0.25) / 8.5, bottom=0.6 / height,
                        top=1 - 0.55 / height, hspace=1.1 / 5.2)
    rep = loaded.study.report
    pidx = pts.set_index("point")
    log = loaded.scales.get(key) == "log"
    minima = summary.get("minima") or []
    for ax, (fixed, idx) in zip(axes[:, 0], groups):
        sub = pidx.loc[idx]
        x = np.array([loaded.points[i][key] for i in idx], dtype=float)
        for p in rep.points:
            m = sub[f"rms_{p}_mean"].to_numpy(dtype=float)
            lo = sub[f"rms_{p}_ci_low"].to_numpy(dtype=float)
            hi = sub[f"rms_{p}_ci_high"].to_numpy(dtype=float)
            ax.plot(x, m, color=COLOURS[p], marker=MARKERS[p], ms=4.5, lw=1.4, label=LABELS[p])
            band = np.isfinite(lo) & np.isfinite(hi)
            if band.any():
                ax.fill_between(x, np.where(band, lo, np.nan), np.where(band, hi, np.nan), color=COLOURS[p],
                                alpha=0.18, lw=0)
        # critical point: a ring around the largest RMS at each value
        crit = sub["critical_point"].to_numpy()
        cx, cy = [], []
        for xi, c, (_, r) in zip(x, crit, sub.iterrows()):
            if isinstance(c, str):
                cx.append(xi)
                cy.append(r[f"rms_{c}_mean"])
        if cx:
            ax.scatter(cx, cy, s=110, facecolors="none", edgecolors="k", lw=1.1, zorder=5,
                       label="critical point (largest RMS)")
        for mig in summary.get("critical_point", {}).get("migrations", []):
            if mig["key"] == key and mig["fixed"] == fixed and mig.get("at") is not None:
                ax.axvline(mig["at"], color="0.45", ls=":", lw=1)
                ax.annotate(f"{mig['from']}→{mig['to']}", (mig["at"], 1.0), xycoords=("data", "axes fraction"),
                            xytext=(3, -12), textcoords="offset points", fontsize=7, color="0.3")
        first = True
        for mn in minima:
            if mn["key"] != key or mn["fixed"] != fixed or mn.get("value") is None or mn.get("at_boundary"):
                continue
            err = None
            if mn.get("ci_low") is not None:
                err = [[max(mn["value"] - mn["ci_low"], 0)], [max(mn["ci_high"] - mn["value"], 0)]]
            ax.errorbar([mn["value"]], [mn["rms_min"]], xerr=err, fmt="v", color=COLOURS[mn["point"]], mec="k",
                        ms=7, capsize=3, lw=1, zorder=6,
                        label=None if not first else "interpolated minimum" + (
                            f" ({int(rep.confidence * 100)} % interval)" if err is not None else ""))
            first = False
        if log:
            ax.set_xscale("log")
        ax.set_xlabel(_xlabel(key))
        ax.set_ylabel("R.M.S. lateral acceleration [m/s²]")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3, which="both")
        n_seeds = len(loaded.seeds)
        base = loaded.base_scene
        if base.simulation.engine == "frequency":
            band = f"exact ({base.simulation.linearisation} linearisation), no interval"
        elif n_seeds > 1:
            band = f"{int(rep.confidence * 100)} % CI over {n_seeds} realisations"
        else:
            band = f"{int(rep.confidence * 100)} % CI from {rep.blocks} time blocks of one realisation"
        extra = ", ".join(f"{k.split('.')[-1]} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                          for k, v in fixed.items())
        ax.set_title(f"{loaded.name}: {base.track.speed_kmh:g} km/h" * (key != "track.speed_kmh")
                     + (loaded.name + ":" if key == "track.speed_kmh" else "")
                     + f" {base.simulation.engine} engine; band: {band}" + (f"\n{extra}" if extra else ""),
                     fontsize=9)
        handles, labels = ax.get_legend_handles_labels()
        if "critical_speed_kmh" in sub.columns and np.isfinite(sub["critical_speed_kmh"].to_numpy(dtype=float)).any():
            # issue 10: the comfort/stability trade-off on a twin axis
            ax2 = ax.twinx()
            vc = sub["critical_speed_kmh"].to_numpy(dtype=float)
            h2 = ax2.plot(x, vc, color="k", ls="--", marker="x", ms=5, lw=1.2, label="linear critical speed")
            ax2.axhline(base.track.speed_kmh, color="0.5", lw=0.8, ls=":")
            ax2.set_ylabel("linear critical speed [km/h]")
            ax2.set_ylim(bottom=0)
            handles, labels = handles + h2, labels + ["linear critical speed (right axis)"]
        ax.legend(handles, labels, fontsize=8, loc="best")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
