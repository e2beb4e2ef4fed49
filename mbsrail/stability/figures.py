"""Stability figures (PNG, matplotlib Agg) in the seed's figure style (one quantity against
speed, markers-free lines, grid, labelled axes with units): damping ratio and frequency of the
tracked modes against speed (:func:`locus_figure`), the bifurcation diagram
(:func:`bifurcation_figure`) and the speed ramp-down (:func:`ramp_figure`, its time history
written by :func:`write_ramp_history`).

Nearly equal modes (the bogies' in-phase and antiphase hunting, 0.03 rad/s apart; the front and
rear bogies' kinematic modes) lie on top of each other: the second of each family is drawn
dashed and thinner over the first, so both stay visible where they coincide."""
from __future__ import annotations

import json
import textwrap
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from mbsrail.outputs.plots import WHEELSET_STYLES  # noqa: E402
from mbsrail.stability.locus import DAMPING_MARGIN, Locus  # noqa: E402

OSC_TOL = 1e-3  # |Im| / |lambda| above which an eigenvalue oscillates (as the locus module counts it)
# (dashes, width) of a family's modes: a light dashed line over a dark thick one stays visible
STYLES = (("-", 2.8), ((0, (5, 3)), 1.4), ((0, (1, 1.2)), 3.0), ((0, (6, 2, 1, 2)), 1.2))
FAMILY_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink",
                  "tab:olive", "tab:cyan", "0.35")


@dataclass
class ModeLine:
    """One physical mode of the locus: its branches (a branch and its conjugate partner: each
    speed's oscillating eigenvalue is drawn once, from the upper half-plane) and how it is drawn."""

    name: str
    branches: list[int]
    label: str
    colour: str
    dashes: object
    width: float
    zeta: np.ndarray  # (n_speeds,) NaN where the mode does not oscillate
    freq: np.ndarray


def _family(name: str) -> str:
    return name.replace(" in antiphase", "").replace(" in phase", "")


def _spans(v: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """The speed intervals where ``mask`` holds, as (first, last) speeds."""
    out, start = [], None
    for k, m in enumerate(mask):
        if m and start is None:
            start = k
        if start is not None and (not m or k == len(mask) - 1):
            out.append((float(v[start]), float(v[k if m else k - 1])))
            start = None
    return out


def _fmt_spans(spans: list[tuple[float, float]]) -> str:
    return ", ".join(f"{a:.0f}" if a == b else f"{a:.0f}–{b:.0f}" for a, b in spans) + " km/h"


def mode_lines(locus: Locus) -> list[ModeLine]:
    """The modes drawn by :func:`locus_figure`: each tracked branch where its eigenvalue
    oscillates in the upper half-plane (so each oscillating pair is drawn once at each speed),
    a branch that is only its partner's conjugate where the partner crossed to the lower half
    drawn with it. Colour: the tab20 pair of the family (a name without "in phase"/"in
    antiphase"), dark for its first mode, light for the second, and so on; line style: solid
    and thick for a family's first mode, dashed for its second, dotted for its third...; a line
    that coincides with one drawn before it (:func:`coincide`) is never solid and never in the
    style of the one below, so a thin broken line runs over a thick one."""
    lam = locus.eigenvalues
    upper = lam.imag > OSC_TOL * np.abs(lam)
    groups: list[list[int]] = []
    for b in np.flatnonzero(upper.any(axis=0)):
        ub = upper[:, b]
        for g in groups:
            c = g[0]
            if (locus.names[c] == locus.names[b] and not (upper[:, g].any(axis=1) & ub).any()
                    and np.allclose(lam[ub, b], lam[ub, c].conj(), rtol=1e-6)):
                g.append(int(b))  # where c went to the lower half-plane, b is its conjugate: one mode
                break
        else:
            groups.append([int(b)])
    families: dict[str, int] = {}
    count = {n: sum(locus.names[g[0]] == n for g in groups) for n in {locus.names[g[0]] for g in groups}}
    seen: dict[str, int] = {}
    lines: list[ModeLine] = []
    v_name = locus.info.get("names_at_kmh")
    for g in groups:
        name = locus.names[g[0]]
        fam = _family(name)
        hue = list(families).index(fam) if fam in families else len(families)
        member = families.get(fam, 0)
        families[fam] = member + 1
        mask = upper[:, g].any(axis=1)
        zeta = np.full(lam.shape[0], np.nan)
        freq = np.full(lam.shape[0], np.nan)
        for br in g:
            m = upper[:, br]
            zeta[m] = -lam[m, br].real / np.abs(lam[m, br])
            freq[m] = lam[m, br].imag / (2 * np.pi)
        label = name
        where = _fmt_spans(_spans(locus.speeds_kmh, mask))
        if "(real)" in name:  # named where it does not oscillate: say where it does (what is drawn)
            at = f" at {v_name:g} km/h" if v_name is not None else ""
            label = name.replace(" (real)", "") + f" (real{at}; oscillating {where})"
        elif not mask.all():  # real somewhere in the range: say where it is drawn
            label += f" (oscillating {where})"
        if count[name] > 1:  # nearly equal modes of one name (front and rear bogie): tell them apart
            seen[name] = seen.get(name, 0) + 1
            label += f" [{seen[name]}]"
        ln = ModeLine(name, g, label, plt.cm.tab20((2 * hue + member % 2) % 20), "-", 0.0, zeta, freq)
        # the family member's style; a line over one drawn before it (it is drawn on top) takes
        # a broken style none of those has, so the line below shows through its gaps; never the
        # style of a line of the same colour (the legend tells them apart)
        avoid = {other.dashes for other in lines if other.colour == ln.colour}
        under = [other for other in lines if coincide(ln, other)]
        if under:
            avoid |= {other.dashes for other in under} | {"-"}
        ln.dashes, ln.width = next((st for st in (STYLES[member % len(STYLES)], *STYLES) if st[0] not in avoid),
                                   STYLES[member % len(STYLES)])
        lines.append(ln)
    return lines


def coincide(a: ModeLine, b: ModeLine) -> bool:
    """Whether two drawn modes lie on top of each other in either panel (within 1 % in
    frequency, or within 0.005 in damping ratio) over a fifth of the speeds where both are drawn
    and three speeds at least: the second would hide the first there if drawn alike (two
    curves that merely cross are not)."""
    both = np.isfinite(a.freq) & np.isfinite(b.freq)
    n = int(both.sum())
    close_f = int((both & (np.abs(a.freq - b.freq) <= 0.01 * np.abs(a.freq))).sum())
    close_z = int((both & (np.abs(a.zeta - b.zeta) <= 0.005)).sum())
    return max(close_f, close_z) >= max(3, 0.2 * n)


def least_damping_spans(speeds: np.ndarray, lines: list[ModeLine],
                        margin: float = DAMPING_MARGIN) -> list[tuple[float, float, list[str]]]:
    """Where the least damping ratio of all drawn modes is at or below ``margin``: (from, to,
    the modes least damped there). Each end is the crossing of the mode that causes it,
    interpolated linearly on that mode's own curve (the least damping has kinks where the
    least damped mode changes); a span that starts at the lowest speed starts there (already
    at or below the margin)."""
    z = np.stack([ln.zeta for ln in lines], axis=1)
    zf = np.where(np.isfinite(z), z, np.inf)
    zmin = zf.min(axis=1)
    arg = zf.argmin(axis=1)
    below = zmin <= margin
    n = len(speeds)

    def cross(a: int, b: int, falling: bool) -> float:
        """The speed in [speeds[a], speeds[b]] where the least damping crosses ``margin``."""
        found = []
        for i in range(z.shape[1]):
            za, zb = zf[a, i], zf[b, i]
            if np.isfinite(za) and np.isfinite(zb) and za != zb and ((za > margin >= zb) if falling
                                                                      else (za <= margin < zb)):
                found.append(speeds[a] + (margin - za) / (zb - za) * (speeds[b] - speeds[a]))
        if not found:  # a mode that starts or stops oscillating there
            return float(speeds[b] if falling else speeds[a])
        return float(min(found) if falling else max(found))

    out = []
    k = 0
    while k < n:
        if not below[k]:
            k += 1
            continue
        j = k
        while j + 1 < n and below[j + 1]:
            j += 1
        lo = float(speeds[0]) if k == 0 else cross(k - 1, k, True)
        hi = float(speeds[-1]) if j == n - 1 else cross(j, j + 1, False)
        out.append((lo, hi, list(dict.fromkeys(lines[int(a)].label for a in arg[k:j + 1]))))
        k = j + 1
    return out


def _damping_text(speeds: np.ndarray, lines: list[ModeLine]) -> str:
    spans = least_damping_spans(speeds, lines)
    if not spans:
        return f"least damping of all modes above {DAMPING_MARGIN * 100:g} % over the whole range"
    parts = []
    for lo, hi, names in spans:
        start = f"{lo:.1f} (range start)" if lo == speeds[0] else f"{lo:.1f}"
        parts.append(f"{start}–{hi:.1f} km/h: {' / '.join(names)}")
    return f"least damping of all modes ≤ {DAMPING_MARGIN * 100:g} %:\n  " + "\n  ".join(parts)


def _critical_label(v: np.ndarray, lines: list[ModeLine], crit: dict) -> str:
    """The critical speed's legend entry, naming the drawn branch that crosses there: the
    locus names its branches at one speed, the critical-speed report at the critical speed,
    and two nearly equal modes (the bogies' in-phase and antiphase hunting) may be named the
    other way round there."""
    vc = crit["critical_speed_kmh"]
    text = f"linear critical speed {vc:.1f} km/h, {crit.get('unstable_frequency_hz', float('nan')):.2f} Hz"
    k = int(np.searchsorted(v, vc))
    if not lines or k >= v.size:
        return text
    z = np.array([ln.zeta[k] for ln in lines])
    if not np.isfinite(z).any():
        return text
    drawn = lines[int(np.nanargmin(z))]
    named = crit.get("unstable_mode")
    if named and named != drawn.name:
        return f"{text}: the branch drawn as {drawn.label} ({named} by its shape at {vc:.0f} km/h)"
    return f"{text}: {drawn.label}"


def locus_figure(path: Path, locus: Locus, crit: dict, title: str) -> Path:
    """Two panels: damping ratio vs speed and frequency (log axis) vs speed of every
    oscillating mode, drawn only where it oscillates, both axes spanning every mode drawn; the
    critical speed, the 5 % margin, the speed where the unstable mode reaches it and the spans
    where the least damping of all modes is at or below it. The legend below the panels."""
    v = locus.speeds_kmh
    lines = mode_lines(locus)
    fig, (ax_z, ax_f) = plt.subplots(2, 1, figsize=(12, 13), sharex=True)
    fig.subplots_adjust(left=0.07, right=0.98, top=0.965, bottom=0.28, hspace=0.06)
    for ln in lines:
        for ax, y in ((ax_z, ln.zeta), (ax_f, ln.freq)):
            ax.plot(v, y, color=ln.colour, ls=ln.dashes, lw=ln.width, label=ln.label if ax is ax_z else None)
    vc = crit.get("critical_speed_kmh")
    ax_z.axhline(0.0, color="k", lw=0.8)
    ax_z.axhline(DAMPING_MARGIN, color="0.3", lw=0.9, ls=(0, (2, 2)), label=f"{DAMPING_MARGIN * 100:g} % damping")
    for ax in (ax_z, ax_f):
        if vc is not None:
            ax.axvline(vc, color="k", ls=":", lw=1.2, label=_critical_label(v, lines, crit) if ax is ax_z else None)
        ax.grid(alpha=0.3, which="both")
    v5 = crit.get("speed_at_5pct_damping_kmh")
    if v5 is not None:
        ax_z.plot([v5], [DAMPING_MARGIN], "kv", ms=7, ls="none",
                  label=f"the unstable mode's damping ratio reaches {DAMPING_MARGIN * 100:g} % at {v5:.1f} km/h")
    # a legend without entries, for its placement: "best" keeps the box off the curves
    note = ax_z.legend([], [], title=_damping_text(v, lines), loc="best", title_fontsize=8, alignment="left",
                       framealpha=0.9, edgecolor="0.6")
    note.set_zorder(10)
    zs = np.concatenate([ln.zeta for ln in lines]) if lines else np.zeros(1)
    fs = np.concatenate([ln.freq for ln in lines]) if lines else np.ones(1)
    z_lo, z_hi = float(np.nanmin(zs)), float(np.nanmax(zs))
    f_lo, f_hi = float(np.nanmin(fs)), float(np.nanmax(fs))
    ax_z.set(ylabel="damping ratio ζ [-]", title=title, ylim=(min(-0.05, z_lo - 0.03), max(0.2, z_hi + 0.03)))
    ax_f.set_yscale("log")
    ax_f.set(xlabel="speed [km/h]", ylabel="damped frequency [Hz]", ylim=(f_lo / 1.3, f_hi * 1.3),
             xlim=(v[0], v[-1]))
    handles, labels = ax_z.get_legend_handles_labels()
    fig.legend(handles, [textwrap.fill(t, 75, subsequent_indent="  ") for t in labels], loc="upper center", ncol=2,
               fontsize=8, handlelength=4, bbox_to_anchor=(0.5, 0.245), frameon=False,
               title=f"modes, named by their shapes at {locus.info.get('names_at_kmh', float('nan')):g} km/h and "
                     "drawn where they oscillate", title_fontsize=8)
    fig.savefig(path, dpi=110, bbox_inches="tight")  # tight: the legend below is never cut off
    plt.close(fig)
    return path


VERTICALS = (("linear_critical_speed_kmh", ":", "linear critical speed"),
             ("fold_speed_kmh", "--", "fold (non-linear critical speed)"),
             ("hopf_speed_kmh", "-.", "Hopf point (upward sweep)"))


def bifurcation_figure(path: Path, down: list[dict], up: list[dict], info: dict, title: str) -> Path:
    """Limit-cycle amplitude of y - zeta (largest wheelset) and the largest flange force against
    speed: the downward continuation and the upward sweep, the linear critical speed, the fold
    and the Hopf point marked by vertical lines named (with their speeds) in the legend, never
    by text in the plot where the branches run."""
    fig, (ax_a, ax_f) = plt.subplots(2, 1, figsize=(9, 8), sharex=True, constrained_layout=True)
    for rows, style, label, colour in ((down, "o-", "downward continuation (from the limit cycle)", "tab:blue"),
                                       (up, "s--", "upward sweep (from a small disturbance)", "tab:orange")):
        if not rows:
            continue
        v = np.array([r["speed_kmh"] for r in rows])
        amp = np.array([max(r["amplitude_m"].values()) for r in rows]) * 1e3
        fl = np.array([r["max_flange_force_N"] for r in rows]) / 1e3
        ax_a.plot(v, amp, style, ms=4, lw=1.2, label=label, color=colour)
        ax_f.plot(v, fl, style, ms=4, lw=1.2, label=label, color=colour)
        # still growing or decaying at the end of the run: not (yet) a steady state, hollow marker
        g = np.array([r.get("growth") or 1.0 for r in rows])
        moving = (np.abs(np.log(np.maximum(g, 1e-12))) > 0.2) & (amp > 0.01)  # > 20 % change in 2 s
        if moving.any():
            ax_a.plot(v[moving], amp[moving], "o", ms=9, mfc="white", mec=colour, mew=1.5, ls="none", zorder=5,
                      label=f"{label.split(' (')[0]}: not steady at the end of the run")
    for key, ls, text in VERTICALS:
        if info.get(key) is not None:
            for ax in (ax_a, ax_f):
                ax.axvline(info[key], color="k", ls=ls, lw=1,
                           label=f"{text} {info[key]:.1f} km/h" if ax is ax_a else None)
    ax_a.set(ylabel="limit-cycle amplitude of y − ζ [mm]", title=title)
    ax_f.set(xlabel="speed [km/h]", ylabel="largest flange force [kN]")
    for ax in (ax_a, ax_f):
        ax.grid(alpha=0.3)
    ax_a.legend(fontsize=8, loc="best", handlelength=3)
    ax_f.legend(fontsize=8, loc="best")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


RAMP_COLUMNS = {"t_s": "s", "speed_kmh": "km/h", "envelope_m": "m"}


def write_ramp_history(path: Path, history: dict, result: dict) -> Path:
    """The ramp-down's time history as Parquet: time, speed, y - zeta of every wheelset and
    their envelope (the quantities :func:`ramp_figure` draws), the units and the ramp's result
    in the metadata (``mbsrail`` key, JSON)."""
    import pyarrow as pa  # here: pyarrow costs 0.2 s to import and only this writer needs it
    import pyarrow.parquet as pq  # lazy: pyarrow.parquet 370 ms at import (tools/import_costs.py)

    cols = {k: np.asarray(history[k], dtype=np.float64) for k in RAMP_COLUMNS}
    units = dict(RAMP_COLUMNS)
    for w, y in history["y_rel_m"].items():
        cols[f"{w}/y_rel_m"] = np.asarray(y, dtype=np.float64)
        units[f"{w}/y_rel_m"] = "m"
    meta = {"mbsrail": json.dumps({"units": units, "ramp_down": {k: v for k, v in result.items() if k != "history"},
                                   "note": "envelope: running maximum over one hunting period (0.5 s) of the "
                                           "largest |y - zeta| of the four wheelsets"})}
    pq.write_table(pa.table(cols).replace_schema_metadata(meta), path, compression="zstd")
    return path


def ramp_figure(path: Path, history: dict, result: dict, title: str, window_s: float = 2.0) -> Path:
    """The ramp-down against time: the envelope of y - zeta and the half-amplitude threshold
    whose crossing is the non-linear critical speed (top); y - zeta of the four wheelsets
    within ``window_s`` of that crossing (middle: at the scale of the whole ramp the hunting
    cycles would fill the panel); the speed with the critical speed marked (bottom)."""
    t = np.asarray(history["t_s"], float)
    v = np.asarray(history["speed_kmh"], float)
    env = np.asarray(history["envelope_m"], float) * 1e3
    fig, (ax_e, ax_y, ax_v) = plt.subplots(3, 1, figsize=(10, 10), constrained_layout=True,
                                           gridspec_kw={"height_ratios": (1.2, 1.0, 0.9)})
    ax_e.plot(t, env, color="k", lw=1.6, label="envelope: largest |y − ζ| of the 4 wheelsets over 0.5 s")
    a0 = result.get("limit_cycle_amplitude_at_start_mm")
    if a0:
        ax_e.axhline(0.5 * a0, color="tab:purple", ls="--", lw=1.1,
                     label=f"half the amplitude at the ramp's start ({0.5 * a0:.2f} mm)")
    vc = result.get("critical_speed_kmh")
    k = int(np.argmin(np.abs(v - vc))) if vc is not None and v.size else None
    if k is not None:
        assert vc is not None  # k is set only with vc
        for ax in (ax_e, ax_v):
            ax.axvline(t[k], color="k", ls=":", lw=1.1,
                       label=f"limit cycle dies: {vc:.1f} km/h at t = {t[k]:.1f} s" if ax is ax_e else None)
        ax_v.plot([t[k]], [vc], "kv", ms=8, ls="none", label=f"non-linear critical speed {vc:.1f} km/h")
    centre = t[k] if k is not None else (t[-1] if t.size else 0.0)
    win = (t >= centre - window_s) & (t <= centre + window_s)
    for j, (w, y) in enumerate(history["y_rel_m"].items(), start=1):
        colour, ls = WHEELSET_STYLES[(j - 1) % len(WHEELSET_STYLES)]
        ax_y.plot(t[win], np.asarray(y, float)[win] * 1e3, color=colour, ls=ls, lw=2.0 if j <= 2 else 1.2,
                  label=f"{w} y − ζ")
    if k is not None:
        ax_y.axvline(t[k], color="k", ls=":", lw=1.1)
    ax_v.plot(t, v, color="tab:blue", lw=1.4, label=f"speed: {result.get('from_kmh', v[0] if v.size else 0):g} → "
                                                      f"{result.get('to_kmh', v[-1] if v.size else 0):g} km/h at "
                                                      f"{result.get('rate_kmh_per_s', float('nan')):g} km/h/s")
    state = f"  [{result['state']}]" if "state" in result else ""
    ax_e.set(xlabel="time [s]", ylabel="envelope of y − ζ [mm]", title=title + state)
    ax_y.set(xlabel=f"time [s]: the four wheelsets within {window_s:g} s of the "
                    f"{'crossing' if k is not None else 'end of the run'}", ylabel="y − ζ [mm]")
    ax_v.set(xlabel="time [s]", ylabel="speed [km/h]")
    for ax in (ax_e, ax_y, ax_v):
        ax.grid(alpha=0.3)
    ax_e.legend(fontsize=8, loc="best")
    ax_y.legend(fontsize=8, loc="lower center", bbox_to_anchor=(0.5, 1.0), ncol=4, frameon=False)  # cycles fill it
    ax_v.legend(fontsize=8, loc="best")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
