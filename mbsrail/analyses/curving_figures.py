"""The figures of ``mbsrail curving`` (PNG, matplotlib Agg, the style of the stability figures:
lines without markers where a case has neighbours, grid, labelled axes with units): angle of
attack, lateral position, Y/Q towards the flange and T gamma of each wheelset against the radius
or the cant deficiency, one colour per speed (and cant), one line style per wheelset.

A bogie's leading wheelsets (1 and 3) nearly coincide, and so do its trailing ones: their styles
are a thick solid and a thin dashed line, so one shows through the other's gaps."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter  # noqa: E402

from mbsrail.analyses.curving_cases import CurvingCase, WheelsetCurving  # noqa: E402

WHEELSET_STYLES = (("-", 2.6), ((0, (4, 2)), 1.3), ((0, (1, 1.2)), 2.8), ((0, (6, 2, 1, 2)), 1.2))
MAX_LEGEND_GROUPS = 12
RADIUS_TICKS = (150, 200, 300, 400, 600, 800, 1000, 1500, 2000, 3000, 5000, 10000, 20000, 50000, 100000)
PANELS = (
    ("angle of attack [mrad]", lambda w: w.aoa * 1e3),
    ("lateral position y (track centreline) [mm]", lambda w: w.y * 1e3),
    ("Y/Q towards the flange, larger wheel [-]", lambda w: w.climbing_yq),
    ("wear number Tγ, larger wheel [N]", lambda w: max(w.tgamma_left, w.tgamma_right)),
)


def _groups(cases: list[CurvingCase]) -> dict[tuple[float, float], list[CurvingCase]]:
    """The cases by (speed, cant), each group in the order of its x (the radius descending)."""
    out: dict[tuple[float, float], list[CurvingCase]] = {}
    for c in cases:
        out.setdefault((c.speed_kmh, c.cant), []).append(c)
    return out


def curving_figure(path: Path, cases: list[CurvingCase], x: str, nadal: float, title: str) -> None:
    """Four panels against ``x`` = 'radius' [m, log scale] or 'deficiency' (cant deficiency [mm])."""
    groups = _groups(cases)
    colours = plt.cm.viridis(np.linspace(0.0, 0.9, max(len(groups), 1)))
    fig, axes = plt.subplots(2, 2, figsize=(14.5, 8.5), constrained_layout=True, sharex=True)
    names = [w.wheelset for w in cases[0].wheelsets]
    for (speed, cant), colour in zip(groups, colours):
        group = groups[(speed, cant)]
        xs = np.array([c.radius if x == "radius" else c.cant_deficiency * 1e3 for c in group])
        for j, _name in enumerate(names):
            ws: list[WheelsetCurving] = [c.wheelsets[j] for c in group]
            dashes, width = WHEELSET_STYLES[j % len(WHEELSET_STYLES)]
            for ax, (_, f) in zip(axes.flat, PANELS):
                ax.plot(xs, [f(w) for w in ws], color=colour, ls=dashes, lw=width, marker="." if len(xs) < 4 else None,
                        in_layout=False)  # the layout needs the axes, not the lines (1.9 s of 160 lines)
    for ax, (label, _) in zip(axes.flat, PANELS):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    yq = axes[1, 0]
    yq.axhline(nadal, color="tab:red", lw=1.0, ls="--")
    yq.set_ylim(top=max(yq.get_ylim()[1], nadal * 1.1))
    yq.text(0.01, nadal, f" Nadal limit {nadal:.2f}", transform=yq.get_yaxis_transform(), va="bottom", color="tab:red")
    for ax in axes[1]:
        if x == "radius":
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(FixedLocator(RADIUS_TICKS))
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel("curve radius R [m] (log scale)")
        else:
            ax.set_xlabel("cant deficiency a_nc·2l_r/g [mm] (along a line the radius falls)")
    keys = list(groups)
    step = max(1, int(np.ceil(len(keys) / MAX_LEGEND_GROUPS)))
    handles = [Line2D([], [], color=colours[i], lw=2.5) for i in range(0, len(keys), step)]
    labels = [f"{keys[i][0]:.4g} km/h, cant {keys[i][1] * 1e3:.4g} mm" for i in range(0, len(keys), step)]
    handles += [Line2D([], [], color="0.2", ls=d, lw=w) for d, w in WHEELSET_STYLES[:len(names)]]
    labels += names
    fig.legend(handles, labels, fontsize=8, loc="outside right upper")  # beside the panels: over none of the lines
    fig.suptitle(title)
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)
