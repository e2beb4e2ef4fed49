"""Figures of a design run: Pareto front, parallel coordinates, Sobol' bars and Morris screening,
convergence. Every axis carries a unit: the quantities' units are known here
(:data:`QUANTITY_UNITS`), the design variables' come from the scene schema
(:func:`mbsrail.outputs.plots.parameter_unit`).

Improvement over the reference vehicle, as everywhere in mbsrail (the design summary's
``improvement_percent``, the verification's paired improvement, the README):
100 (reference - design) / reference for a quantity that is minimised, so positive is better and
a negative improvement is a design worse than the reference (the front figure then says so)."""
from __future__ import annotations

import math
import re
from collections import Counter
from pathlib import Path

import numpy as np

from mbsrail.analyses.curving_cases import CASE_UNITS
from mbsrail.outputs.plots import parameter_unit, pyplot

QUANTITY_UNITS = {"rms_centre": "m/s²", "rms_front": "m/s²", "rms_rear": "m/s²", "rms_max": "m/s²",
                  "wd_rms_critical": "m/s²", "wd_rms_max": "m/s²", "critical_speed_kmh": "km/h",
                  "min_damping_ratio": "-", "sigma_y_ratio": "-", "packaging_deflection_m": "m"}


def quantity_unit(label: str) -> str:
    """The unit of an objective's label: a quantity's own; a weighted sum ``w*q+...`` that of its
    terms when they share one (weights taken as dimensionless), else ``mixed``; any other name
    (the synthetic evaluators' test functions) dimensionless, ``-``."""
    terms = [t.split("*", 1)[-1] for t in label.split("+")]
    units = {QUANTITY_UNITS.get(t) or CASE_UNITS.get(t.rsplit(".", 1)[-1], "-") for t in terms}
    return units.pop() if len(units) == 1 else "mixed: " + ", ".join(sorted(units))


def with_unit(label: str, unit: str | None = None) -> str:
    """``label [unit]``, unless the label carries a bracketed unit already."""
    if re.search(r"\[[^\]]*\]", label):
        return label
    return f"{label} [{unit if unit is not None else quantity_unit(label)}]"


def improvement_percent(reference: float, design: float, sense: str = "min") -> float:
    """100 (reference - design) / |reference| for a minimised quantity, the opposite sign for a
    maximised one: positive = better than the reference."""
    d = 100.0 * (reference - design) / abs(reference)
    return d if sense == "min" else -d


def _brief(reason: str) -> str:
    """A reason's gist: 'run failed: the linearised vehicle is unstable at 200 km/h, so ...' ->
    'run failed: the linearised vehicle is unstable at 200 km/h'."""
    return re.split(r"[,;(]", reason or "no reason given", maxsplit=1)[0].strip()[:70]


def front_figure(path: Path, rows: list[dict], front: list[dict], x_q: str, y_q: str, ref: dict | None,
                 best: dict | None, x_label: str, y_label: str, y_sense: str = "min") -> Path:
    """All evaluated designs in the (x_q, y_q) plane: feasible, infeasible, failed (at the
    coordinate they have, on the axes' edge for the one they lack; counted in the legend); the
    front joined; the reference vehicle (filled star if feasible, hollow red-edged star if not)
    and the chosen design marked, with its improvement over the reference in y_q (``y_sense``:
    whether y_q is minimised) and a warning when that is negative."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 6), dpi=110)
    x_label, y_label = with_unit(x_label), with_unit(y_label)

    def xy(rs):
        return (np.array([r.get(x_q, math.nan) for r in rs], float), np.array([r.get(y_q, math.nan) for r in rs], float))

    inf = [r for r in rows if r["status"] == "infeasible"]
    fea = [r for r in rows if r["status"] == "ok"]
    failed = [r for r in rows if r["status"] not in ("ok", "infeasible")]
    if inf:
        ax.scatter(*xy(inf), s=12, c="tab:red", alpha=0.45, marker="x", label=f"infeasible ({len(inf)})")
    if fea:
        ax.scatter(*xy(fea), s=12, c="tab:blue", alpha=0.5, label=f"feasible ({len(fea)})")
    if front:
        fx, fy = xy(front)
        o = np.argsort(fx)
        ax.plot(fx[o], fy[o], "-o", c="k", ms=4, lw=1.2, label=f"non-dominated ({len(front)})")
    ys_all = np.array([r.get(y_q, math.nan) for r in rows + ([ref] if ref else [])], float)
    ys = ys_all[np.isfinite(ys_all)]
    if ys.size > 20:  # a few wild designs (near instability) would squash the interesting part
        lo_, hi_ = np.percentile(ys, [0, 95])
        y_top = hi_ + 0.3 * (hi_ - lo_)
        ax.set_ylim(max(0.0, lo_ - 0.1 * (hi_ - lo_)), y_top)
        if (ys > y_top).any():
            ax.text(0.99, 0.99, f"{int((ys > y_top).sum())} designs above the upper edge, not shown",
                    transform=ax.transAxes, ha="right", va="top", fontsize=7.5, color="0.3")
    xs_all = np.array([r.get(x_q, math.nan) for r in rows + ([ref] if ref else [])], float)
    xs = xs_all[np.isfinite(xs_all)]
    if xs.size:  # every design's x, the failed ones' too (drawn on the edge, outside the data limits)
        pad = 0.03 * (xs.max() - xs.min()) if xs.max() > xs.min() else 1.0
        ax.set_xlim(xs.min() - pad, xs.max() + pad)
    if failed:
        fx, fy = xy(failed)
        kinds = Counter(_brief(r.get("reason", "")) for r in failed).most_common()
        why = kinds[0][0] if len(kinds) == 1 else "; ".join(f"{k} ({n})" for k, n in kinds[:2]) + (
            f"; {len(kinds) - 2} other reasons" if len(kinds) > 2 else "")
        top = np.isfinite(fx) & ~np.isfinite(fy)
        both = np.isfinite(fx) & np.isfinite(fy)
        if both.any():
            ax.scatter(fx[both], fy[both], s=22, marker="s", facecolors="none", edgecolors="0.2", lw=0.8)
        if top.any():  # no y (e.g. no stationary response): at its x on the upper edge
            ax.scatter(fx[top], np.ones(int(top.sum())), s=30, marker="v", c="0.2", clip_on=False, zorder=6,
                       transform=ax.get_xaxis_transform())
        n_none = int((~np.isfinite(fx)).sum())
        ax.scatter([], [], s=30, marker="v", c="0.2",
                   label=f"failed ({len(failed)}): {why}; ▼ at the top edge: no {y_label.split(' [')[0]}"
                         + (f"; {n_none} without either value, not drawn" if n_none else ""))
    if ref is not None:
        ok = ref.get("status") == "ok"
        ax.scatter([ref.get(x_q)], [ref.get(y_q)], marker="*", s=260, zorder=5, lw=1.6,
                   c="gold" if ok else "white", edgecolors="k" if ok else "tab:red",
                   label="reference vehicle (Table 1)" + ("" if ok else f", infeasible: {ref.get('reason', '')}"))
    if best is not None:
        ax.scatter([best.get(x_q)], [best.get(y_q)], marker="D", s=70, c="tab:green", edgecolor="k", zorder=6,
                   label="chosen design")
    note = _improvement_note(ref, best, y_q, y_label, y_sense)
    if note:
        worse = note.startswith("WORSE")
        ax.set_title(note, fontsize=8.5, color="tab:red" if worse else "k", loc="left")
    ax.set_xlabel(x_label)
    ax.set_ylabel(y_label)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(0.0, -0.12), ncol=1, frameon=False)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def _improvement_note(ref: dict | None, best: dict | None, y_q: str, y_label: str, y_sense: str) -> str:
    if ref is None or best is None:
        return ""
    a, b = ref.get(y_q), best.get(y_q)
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or a == 0:
        return ""
    imp = improvement_percent(a, b, y_sense)
    name = y_label.split(" [")[0]
    text = (f"chosen design: {name} {b:.4g}, reference {a:.4g}: improvement {imp:+.1f} %\n"
            f"(improvement = (reference − design)/reference for a minimised quantity: positive = better)")
    if imp < 0:
        return f"WORSE than the reference in {name} ({imp:+.1f} %)\n" + text
    return text


def _variable_tick(key: str, variables: dict) -> str:
    v = variables[key]
    unit = parameter_unit(key)
    return (f"{key.rsplit('.', 1)[-1]}\n[{v.low:.3g}, {v.high:.3g}]" + (f" {unit}" if unit else "")
            + f"\n{v.scale} scale")


def parallel_figure(path: Path, rows: list[dict], keys: list[str], variables: dict, label: str,
                    frac: float = 0.2) -> Path:
    """Parallel coordinates (unit-cube axes, labelled with the bounds and their units) of the
    best ``frac`` of the feasible designs, coloured by objective."""
    plt = pyplot()
    fea = sorted([r for r in rows if r["status"] == "ok"], key=lambda r: r["objectives"][0])
    good = fea[: max(3, int(len(fea) * frac))]
    fig, ax = plt.subplots(figsize=(9, 5), dpi=110)
    if good:
        obj = np.array([r["objectives"][0] for r in good])
        norm = plt.Normalize(obj.min(), obj.max() if obj.max() > obj.min() else obj.min() + 1)
        cmap = plt.get_cmap("viridis")
        for r, o in sorted(zip(good, obj), key=lambda t: -t[1]):
            ax.plot(range(len(keys)), r["u"], c=cmap(norm(o)), alpha=0.6, lw=1)
        sm = plt.cm.ScalarMappable(norm=norm, cmap=cmap)
        fig.colorbar(sm, ax=ax, label=with_unit(label))
    ax.set_xticks(range(len(keys)))
    ax.set_xticklabels([_variable_tick(k, variables) for k in keys], fontsize=8)
    ax.set_xlabel("design variable: its bounds and unit, its scale")
    ax.set_ylim(-0.02, 1.02)
    ax.set_ylabel("position within bounds [-]\n(0 low, 1 high, on the variable's scale)")
    ax.set_title(f"best {len(good)} feasible designs (of {len(fea)})", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def sobol_figure(path: Path, sens: dict, keys: list[str]) -> Path:
    """Per output: Sobol' first-order and total indices with their confidence intervals, and the
    Morris screening (mu* against sigma, one marker and legend entry per variable: no text
    labels to overlap or run off the axes)."""
    plt = pyplot()
    sob = sens.get("sobol", {})
    mor = sens.get("morris", {})
    outs = [o for o in (sob or mor) if "note" not in (sob or mor)[o] or len((sob or mor)[o]) > 1]
    n = max(len(outs), 1)
    fig, axes = plt.subplots(n, 2 if mor and sob else 1, figsize=(12 if mor and sob else 6.5, 3.3 * n), dpi=110,
                             squeeze=False)
    names = [k.rsplit(".", 1)[-1] for k in keys]
    x = np.arange(len(keys))
    rotate = len(keys) > 6 or max((len(nm) for nm in names), default=0) > 8
    colours = [plt.cm.tab10(i % 10) for i in range(len(keys))]
    markers = "osD^vP*Xh<>"
    for i, o in enumerate(outs):
        col = 0
        if sob and o in sob and "S1" in sob[o]:
            ax = axes[i, col]
            s1 = [sob[o]["S1"][k] for k in keys]
            st = [sob[o]["ST"][k] for k in keys]
            ax.bar(x - 0.2, s1, 0.4, yerr=[sob[o]["S1_conf"][k] for k in keys], label="first order S1", capsize=2)
            ax.bar(x + 0.2, st, 0.4, yerr=[sob[o]["ST_conf"][k] for k in keys], label="total ST", capsize=2)
            ax.set_xticks(x)
            ax.set_xticklabels(names, rotation=30 if rotate else 0, ha="right" if rotate else "center")
            ax.set_xlabel("design variable")
            ax.set_ylabel("Sobol' index [-]")
            ax.set_title(f"Sobol' indices of {o} (95 % intervals)", fontsize=10)
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3, axis="y")
            col += 1
        if mor and o in mor and "mu_star" in mor[o]:
            ax = axes[i, col]
            unit = quantity_unit(o)
            mu = np.array([mor[o]["mu_star"][k] for k in keys], float)
            sg = np.array([mor[o]["sigma"][k] for k in keys], float)
            conf = mor[o].get("mu_star_conf")
            for j, nm in enumerate(names):
                ax.errorbar([mu[j]], [sg[j]], xerr=None if conf is None else [[conf[keys[j]]]], fmt=markers[j % 11],
                            color=colours[j], ms=7, capsize=2, lw=1, label=nm)
            top_x = float(np.nanmax(mu + (np.array([conf[k] for k in keys]) if conf else 0.0))) if mu.size else 1.0
            ax.set_xlim(0, 1.1 * top_x if top_x > 0 else 1.0)
            ax.set_ylim(0, 1.15 * float(np.nanmax(sg)) if sg.size and np.nanmax(sg) > 0 else 1.0)
            ax.set_xlabel(f"Morris μ* [{unit}]")
            ax.set_ylabel(f"Morris σ [{unit}]")
            ax.set_title(f"Morris screening of {o}\n(elementary effects of a bound-to-bound change)", fontsize=9)
            ax.legend(fontsize=7.5, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def convergence_figure(path: Path, history: list, label: str, pop: int | None) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    if history:
        n = np.array([h[0] for h in history])
        b = np.array([h[1] for h in history], float)
        ax.step(n, b, where="post")
    ax.set_xlabel("evaluations [-]")
    ax.set_ylabel(with_unit(f"best feasible {label}", quantity_unit(label)))
    if pop:
        ax.set_title(f"convergence (generation = {pop} evaluations)", fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
