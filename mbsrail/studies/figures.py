"""Study figures (PNG, matplotlib Agg) in the style of the seed paper: R.M.S. lateral floor
acceleration versus the swept value at the carbody centre and above both bogies, a logarithmic
axis for logarithmic sweeps, confidence bands, the critical point marked at each value and the
interpolated minima with their intervals.

What a figure shows is gathered in the study's process (:func:`figure_data`, plain values) and
drawn by :func:`render_study_figure`, which needs numpy and matplotlib only: the background
:class:`mbsrail.outputs.plots.FigureWorker` that draws it imports nothing else (no pandas, no schema)."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mbsrail.outputs.plots import COLOURS, parameter_unit, pyplot
from mbsrail.studies.stats import _groups, has_figure

if TYPE_CHECKING:
    import pandas as pd

    from mbsrail.studies.schema import LoadedStudy

LABELS = {"centre": "carbody centre", "front": "above front bogie", "rear": "above rear bogie"}
MARKERS = {"centre": "o", "front": "s", "rear": "^"}


def key_label(key: str) -> str:
    """The swept key's axis label with its unit from the scene schema (``[-]`` for a key the
    schema gives none, e.g. a count or a ratio)."""
    sym = key.split(".")[-1]
    name = {"speed_kmh": "speed"}.get(sym, sym)
    return f"{name} [{parameter_unit(key) or '-'}]"


def _log_ticks(ax, x: np.ndarray) -> None:
    """Ticks at 1, 2 and 5 times the powers of ten within the swept range, labelled plainly
    (matplotlib's minor labels of a range of one or two decades run into each other)."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator  # lazy: 420 ms (import_costs)

    lo, hi = float(np.nanmin(x)), float(np.nanmax(x))
    ticks = [m * 10.0 ** e for e in range(int(np.floor(np.log10(lo))), int(np.ceil(np.log10(hi))) + 1)
             for m in (1, 2, 5) if lo / 1.05 <= m * 10.0 ** e <= hi * 1.05]
    if len(ticks) >= 2:
        ax.xaxis.set_major_locator(FixedLocator(ticks))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
        ax.xaxis.set_minor_locator(NullLocator())
        ax.xaxis.set_minor_formatter(NullFormatter())


def figure_data(loaded: LoadedStudy, pts: pd.DataFrame, summary: dict) -> dict | None:
    """Everything :func:`render_study_figure` draws, as plain values; None when the study has
    no figure (:func:`~.stats.has_figure`)."""

    if not has_figure(loaded):
        return None
    key = loaded.keys[0]
    rep = loaded.study.report
    base = loaded.base_scene
    pidx = pts.set_index("point")
    n_seeds = len(loaded.seeds)
    if base.simulation.engine == "frequency":
        band = f"exact ({base.simulation.linearisation} linearisation), no interval"
    elif n_seeds > 1:
        band = f"{int(rep.confidence * 100)} % CI over {n_seeds} realisations"
    else:
        band = f"{int(rep.confidence * 100)} % CI from {rep.blocks} time blocks of one realisation"
    title = (f"{loaded.name}: {base.track.speed_kmh:g} km/h" * (key != "track.speed_kmh")
             + (loaded.name + ":" if key == "track.speed_kmh" else "")
             + f" {base.simulation.engine} engine; band: {band}")
    groups = []
    for fixed, idx in _groups(loaded, key)[:6]:
        sub = pidx.loc[idx]
        series = {p: tuple(sub[f"rms_{p}_{c}"].to_numpy(dtype=float) for c in ("mean", "ci_low", "ci_high"))
                  for p in rep.points}
        crit = [(float(loaded.points[i][key]), float(r[f"rms_{c}_mean"]))
                for i, c, (_, r) in zip(idx, sub["critical_point"].to_numpy(), sub.iterrows()) if isinstance(c, str)]
        vc = None
        if "critical_speed_kmh" in sub.columns and np.isfinite(sub["critical_speed_kmh"].to_numpy(dtype=float)).any():
            vc = sub["critical_speed_kmh"].to_numpy(dtype=float)
        groups.append({
            "extra": ", ".join(f"{k.split('.')[-1]} = {v:g}" if isinstance(v, float) else f"{k} = {v}"
                               for k, v in fixed.items()),
            "x": np.array([loaded.points[i][key] for i in idx], dtype=float), "series": series, "crit": crit,
            "vc": vc,
            "migrations": [m for m in summary.get("critical_point", {}).get("migrations", [])
                           if m["key"] == key and m["fixed"] == fixed and m.get("at") is not None],
            "minima": [m for m in summary.get("minima") or [] if m["key"] == key and m["fixed"] == fixed
                       and m.get("value") is not None and not m.get("at_boundary")],
        })
    return {"key": key, "xlabel": key_label(key), "log": loaded.scales.get(key) == "log", "points": list(rep.points),
            "confidence": rep.confidence, "title": title, "speed_kmh": base.track.speed_kmh,
            "twin": "critical_speed_kmh" in pts.columns, "groups": groups}


def render_study_figure(path: Path, data: dict) -> None:
    """Draw :func:`figure_data`'s figure into ``path``."""
    plt = pyplot()
    groups = data["groups"]
    n = len(groups)
    # inches: each axes, the gap below it (tick labels, x label, the legend, the next title), the
    # margins; the legend sits below its axes, where no line (of either y axis) can cross it
    ax_h, gap, bottom, top = 4.1, 2.3, 1.4, 0.55
    height = n * ax_h + (n - 1) * gap + bottom + top
    fig, axes = plt.subplots(n, 1, figsize=(8.5, height), squeeze=False)
    # fixed margins, not constrained_layout: its pass measured every tick label again and was
    # half of a figure's render; the right margin holds the critical-speed axis when there is one
    fig.subplots_adjust(left=0.95 / 8.5, right=1 - (0.8 if data["twin"] else 0.25) / 8.5, bottom=bottom / height,
                        top=1 - top / height, hspace=gap / ax_h)
    for ax, g in zip(axes[:, 0], groups):
        x = g["x"]
        for p in data["points"]:
            m, lo, hi = g["series"][p]
            ax.plot(x, m, color=COLOURS[p], marker=MARKERS[p], ms=4.5, lw=1.4, label=LABELS[p])
            band = np.isfinite(lo) & np.isfinite(hi)
            if band.any():
                ax.fill_between(x, np.where(band, lo, np.nan), np.where(band, hi, np.nan), color=COLOURS[p],
                                alpha=0.18, lw=0)
        if g["crit"]:  # critical point: a ring around the largest RMS at each value
            cx, cy = zip(*g["crit"])
            ax.scatter(cx, cy, s=110, facecolors="none", edgecolors="k", lw=1.1, zorder=5,
                       label="critical point (largest RMS)")
        for mig in g["migrations"]:
            ax.axvline(mig["at"], color="0.45", ls=":", lw=1)
            ax.annotate(f"{mig['from']}→{mig['to']}", (mig["at"], 1.0), xycoords=("data", "axes fraction"),
                        xytext=(3, -12), textcoords="offset points", fontsize=7, color="0.3")
        for k, mn in enumerate(g["minima"]):
            err = None
            if mn.get("ci_low") is not None:
                err = [[max(mn["value"] - mn["ci_low"], 0)], [max(mn["ci_high"] - mn["value"], 0)]]
            ax.errorbar([mn["value"]], [mn["rms_min"]], xerr=err, fmt="v", color=COLOURS[mn["point"]], mec="k",
                        ms=7, capsize=3, lw=1, zorder=6,
                        label=None if k else "interpolated minimum" + (
                            f" ({int(data['confidence'] * 100)} % interval)" if err is not None else ""))
        if data["log"]:
            ax.set_xscale("log")
            _log_ticks(ax, x)
        ax.set_xlabel(data["xlabel"])
        ax.set_ylabel("R.M.S. lateral acceleration [m/s²]")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3, which="both")
        ax.set_title(data["title"] + (f"\n{g['extra']}" if g["extra"] else ""), fontsize=9)
        handles, labels = ax.get_legend_handles_labels()
        if g["vc"] is not None:  # issue 10: the comfort/stability trade-off on a twin axis
            ax2 = ax.twinx()
            h2 = ax2.plot(x, g["vc"], color="k", ls="--", marker="x", ms=5, lw=1.2, label="linear critical speed")
            h3 = ax2.axhline(data["speed_kmh"], color="0.5", lw=0.8, ls=":")
            ax2.set_ylabel("linear critical speed [km/h]")
            ax2.set_ylim(bottom=0)
            handles = handles + h2 + [h3]
            labels = labels + ["linear critical speed (right axis)", f"service speed {data['speed_kmh']:g} km/h (right axis)"]
        ax.legend(handles, labels, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.6 / ax_h), ncol=3,
                  frameon=False)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def study_figure(path: Path, loaded: LoadedStudy, pts: pd.DataFrame, summary: dict) -> Path | None:
    """The study's figure at ``path``, drawn here; None (nothing drawn) when it has none."""
    data = figure_data(loaded, pts, summary)
    if data is None:
        return None
    render_study_figure(path, data)
    return path
