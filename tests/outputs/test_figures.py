"""The figures say what the data say (issue 20, item 6): every mode on the axes, nearly equal
branches told apart, every legend entry visible, no label under a line, units on every axis.

The figure functions are called on a real root locus of the reference vehicle and on synthetic
data shaped like the commands' (rows, histories, spectra), with known overlaps and failures
built in. Each drawn figure is captured at ``savefig`` and inspected as matplotlib objects."""
from __future__ import annotations

import itertools
import json
import math
import re
from pathlib import Path
from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
from matplotlib.collections import PathCollection  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from mbsrail.core.channels import FLOOR_POINTS  # noqa: E402
from mbsrail.design import figures as DF  # noqa: E402
from mbsrail.outputs.plots import WHEELSET_STYLES, parameter_unit, psd_figure, render_floor_figure  # noqa: E402
from mbsrail.stability import figures as SF  # noqa: E402
from mbsrail.stability.locus import DAMPING_MARGIN, SpeedFamily, critical_speed, root_locus, speed_grid  # noqa: E402
from mbsrail.studies.figures import key_label, render_study_figure  # noqa: E402

README = Path(__file__).resolve().parents[2] / "README.md"
UNIT = re.compile(r"\[[^\[\]]+\]")


def _categorical(axis) -> bool:
    """An axis of named categories (design variables): its tick labels are words, not numbers."""
    texts = [t.get_text() for t in axis.get_ticklabels() if t.get_text()]
    return bool(texts) and not any(re.fullmatch(r"[−\-+0-9.e×^${}\\a-z ]*", t.split("\n")[0]) and
                                   re.search(r"[0-9]", t.split("\n")[0]) for t in texts)


def assert_units(fig: Figure) -> None:
    """Every axes with data has a unit in brackets on both axes' labels; an axis with no label
    shares its scale with a labelled one (stacked panels, twin axes), and an axis of named
    categories needs none."""
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        cbar = getattr(ax, "_colorbar", None)
        if cbar is not None:
            label = ax.get_ylabel() if cbar.orientation == "vertical" else ax.get_xlabel()
            assert UNIT.search(label), f"colour bar: {label!r}"
            continue
        if not (ax.lines or ax.collections or ax.patches or ax.images):
            continue
        for axis, label, shared in ((ax.xaxis, ax.get_xlabel(), ax.get_shared_x_axes()),
                                    (ax.yaxis, ax.get_ylabel(), ax.get_shared_y_axes())):
            if _categorical(axis):
                continue
            if not label:
                label = next((getattr(o, "get_xlabel" if axis is ax.xaxis else "get_ylabel")()
                              for o in shared.get_siblings(ax) if o is not ax
                              and getattr(o, "get_xlabel" if axis is ax.xaxis else "get_ylabel")()), "")
            assert UNIT.search(label), f"axes {fig.axes.index(ax)} ({ax.get_title()!r}): {label!r} has no unit"


@pytest.fixture(autouse=True)
def capture(monkeypatch):
    """The figures drawn by the test (matplotlib objects stay usable after plt.close); after the
    test, every one of them must have units on its axes (:func:`assert_units`)."""
    got: list[Figure] = []
    original = Figure.savefig

    def savefig(self, *args, **kwargs):
        got.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", savefig)
    yield got
    for fig in got:
        assert_units(fig)


def _legend_entries(ax):
    leg = ax.get_legend()
    if leg is None:
        return []
    return list(zip(leg.legend_handles, [t.get_text() for t in leg.get_texts()]))


def _figure_legend_entries(fig: Figure):
    out = []
    for leg in fig.legends:
        out += list(zip(leg.legend_handles, [t.get_text() for t in leg.get_texts()]))
    return out


def _visible_handle(h) -> bool:
    """A legend handle shows something: a line of non-zero width and a drawn style, or a marker."""
    if h is None or not h.get_visible() or h.get_alpha() == 0:
        return False
    if isinstance(h, Line2D):
        line = h.get_linestyle() not in ("None", "", " ", "none") and h.get_linewidth() > 0
        marker = h.get_marker() not in (None, "None", "", " ", "none") and h.get_markersize() > 0
        return bool(line or marker)
    if isinstance(h, PathCollection):
        return len(h.get_paths()) > 0 and bool((np.atleast_1d(h.get_sizes()) > 0).all())
    return True  # patches (bars), error-bar containers


def _finite_within(line: Line2D, ax) -> bool:
    x, y = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    if x.size == 0:
        return False
    (x0, x1), (y0, y1) = sorted(ax.get_xlim()), sorted(ax.get_ylim())
    return bool((np.isfinite(x) & np.isfinite(y) & (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)).any())


def _renderer(fig: Figure):
    """A renderer for a figure pyplot has closed (its canvas went with it), the figure drawn."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def _dash_key(line: Line2D):
    return (line.get_linestyle(), round(float(line.get_linewidth()), 2))


# ---------------------------------------------------------------------------------------------
# root locus on the reference vehicle


@pytest.fixture(scope="module")
def family(make_scene):
    return SpeedFamily(make_scene({"simulation.engine": "reference"}))


@pytest.fixture(scope="module")
def locus(family):
    return root_locus(family, speed_grid(20.0, 400.0, 2.0))


@pytest.fixture(scope="module")
def crit(family):
    return critical_speed(family, 20.0, 400.0, 5.0)


def _locus_fig(tmp_path, capture, locus, crit):
    SF.locus_figure(tmp_path / "root_locus.png", locus, crit, "test locus")
    assert (tmp_path / "root_locus.png").stat().st_size > 10_000
    fig = capture[-1]
    ax_z, ax_f = fig.axes[:2]
    return fig, ax_z, ax_f


def _oscillating(locus):
    lam = locus.eigenvalues
    return np.abs(lam.imag) > SF.OSC_TOL * np.abs(lam)


def test_locus_axes_hold_every_mode(tmp_path, capture, locus, crit):
    """Every oscillating eigenvalue (the 27-49 Hz kinematic modes included) lies within both
    panels' limits: computed from the eigenvalues, not from what the figure drew."""
    _, ax_z, ax_f = _locus_fig(tmp_path, capture, locus, crit)
    lam = locus.eigenvalues[_oscillating(locus)]
    f = np.abs(lam.imag) / (2 * np.pi)
    z = -lam.real / np.abs(lam)
    assert f.max() > 40.0  # the kinematic modes the old 20 Hz axis cut off are in the data
    f0, f1 = ax_f.get_ylim()
    z0, z1 = ax_z.get_ylim()
    assert f0 <= f.min() and f.max() <= f1, (f0, f1, f.min(), f.max())
    assert z0 <= z.min() and z.max() <= z1, (z0, z1, z.min(), z.max())
    assert ax_f.get_xlim()[0] <= locus.speeds_kmh[0] and locus.speeds_kmh[-1] <= ax_f.get_xlim()[1]


def test_locus_draws_each_oscillating_pair_once_and_only_where_it_oscillates(tmp_path, capture, locus, crit):
    """At each speed the drawn frequencies are the oscillating eigenvalues' (one per conjugate
    pair), nothing where a mode is real: a 'real' mode is no arc unless its label says where it
    oscillates."""
    _, ax_z, ax_f = _locus_fig(tmp_path, capture, locus, crit)
    lam = locus.eigenvalues
    osc = _oscillating(locus)
    drawn = np.stack([np.asarray(line.get_ydata(), float) for line in ax_f.lines
                      if len(line.get_xdata()) == locus.speeds_kmh.size], axis=1)
    for k in range(locus.speeds_kmh.size):
        want = np.sort(np.abs(lam[k, osc[k]].imag) / (2 * np.pi))[::2]  # pairs: each frequency twice
        got = np.sort(drawn[k][np.isfinite(drawn[k])])
        np.testing.assert_allclose(got, want, rtol=1e-9)
    modes = [line for line in ax_z.lines if len(line.get_xdata()) == locus.speeds_kmh.size]
    assert any("creep" in line.get_label() for line in modes)  # real at the naming speed, oscillating elsewhere
    for line in modes:
        assert "(real)" not in line.get_label(), line.get_label()
        if not np.isfinite(np.asarray(line.get_ydata(), float)).all():  # an arc, not a line across the range
            assert "oscillating" in line.get_label(), line.get_label()


def test_locus_legend_entries_are_visible_and_distinct(tmp_path, capture, locus, crit):
    fig, ax_z, _ = _locus_fig(tmp_path, capture, locus, crit)
    entries = _figure_legend_entries(fig)
    assert len(entries) >= 15
    by_label = {" ".join(line.get_label().split()): line for line in ax_z.lines}
    keys = []
    for h, text in entries:
        assert _visible_handle(h), text
        keys.append((h.get_color() if isinstance(h, Line2D) else None, h.get_linestyle(), round(h.get_linewidth(), 2),
                     h.get_marker() if isinstance(h, Line2D) else None))
        source = by_label.get(" ".join(text.split()))
        if source is not None and len(source.get_xdata()) > 2:  # a mode (not a reference line): within the axes
            assert _finite_within(source, ax_z), text
    assert len(set(keys)) == len(keys), "two legend entries look alike"


def test_locus_overlapping_branches_are_told_apart(tmp_path, capture, locus, crit):
    """Two curves that lie on top of each other (the bogies' in-phase and antiphase hunting:
    the two unstable branches) differ in dashes or width, and the one drawn on top has gaps."""
    _, ax_z, ax_f = _locus_fig(tmp_path, capture, locus, crit)
    hunting = [line for line in ax_z.lines if "hunting" in line.get_label() and len(line.get_xdata()) > 2]
    assert len(hunting) == 2
    pairs = 0
    for ax in (ax_z, ax_f):
        lines = [line for line in ax.lines if len(line.get_xdata()) == locus.speeds_kmh.size]
        for a, b in itertools.combinations(lines, 2):
            ya, yb = np.asarray(a.get_ydata(), float), np.asarray(b.get_ydata(), float)
            both = np.isfinite(ya) & np.isfinite(yb)
            close = both & (np.abs(ya - yb) <= 0.01 * np.maximum(np.abs(ya), 1e-3))
            if close.sum() >= max(5, 0.5 * both.sum()):  # on top of each other, not merely crossing
                pairs += 1
                assert _dash_key(a) != _dash_key(b), (a.get_label(), b.get_label())
                top = b if b.get_zorder() >= a.get_zorder() else a  # same zorder: drawn later is on top
                assert top.get_linestyle() != "-", (a.get_label(), b.get_label())
    assert pairs >= 2  # the hunting pair in both panels at least


def test_locus_least_damping_text_follows_the_data(tmp_path, capture, family):
    """The spans where the least damping of all modes is at or below 5 %: from the range's start
    when the critical-speed report's note says it is below there already (the contradiction the
    issue reports), and each span start where an independent scan of the eigenvalues finds it."""
    loc = root_locus(family, speed_grid(100.0, 350.0, 1.0))
    crit100 = critical_speed(family, 100.0, 350.0, 5.0)
    assert "already at 100 km/h" in crit100["note"]
    _, ax_z, _ = _locus_fig(tmp_path, capture, loc, crit100)
    text = ax_z.get_legend().get_title().get_text()
    assert "100.0 (range start)" in text
    lam = loc.eigenvalues
    osc = _oscillating(loc)
    zmin = np.where(osc, -lam.real / np.abs(lam), np.inf).min(axis=1)
    below = zmin <= DAMPING_MARGIN
    starts = [loc.speeds_kmh[k] for k in range(1, below.size) if below[k] and not below[k - 1]]
    assert starts, "the reference vehicle's hunting falls below 5 % again after the carbody's sway"
    spans = SF.least_damping_spans(loc.speeds_kmh, SF.mode_lines(loc))
    assert spans[0][0] == 100.0
    for s, (lo, _hi, _names) in zip(starts, spans[1:]):
        assert s - 1.0 <= lo <= s, (s, lo)  # within the grid step before the first grid speed below
        assert f"{lo:.1f}" in text


def test_locus_critical_entry_names_the_branch_drawn(tmp_path, capture, locus, crit):
    """The critical-speed entry names the drawn branch whose damping crosses zero there."""
    fig, ax_z, _ = _locus_fig(tmp_path, capture, locus, crit)
    vc = crit["critical_speed_kmh"]
    k = int(np.searchsorted(locus.speeds_kmh, vc))
    modes = [line for line in ax_z.lines if len(line.get_xdata()) == locus.speeds_kmh.size]
    crossing = min(modes, key=lambda line: np.nan_to_num(np.asarray(line.get_ydata(), float)[k], nan=9.0))
    entry = next(t for _, t in _figure_legend_entries(fig) if t.startswith("linear critical speed"))
    assert " ".join(crossing.get_label().split()) in " ".join(entry.split())


# ---------------------------------------------------------------------------------------------
# bifurcation


def _bif_rows(v, amp_mm, growth):
    return [{"speed_kmh": float(s), "amplitude_m": {"wheelset1": a * 1e-3, "wheelset2": 0.5 * a * 1e-3},
             "max_flange_force_N": 1e4 * a, "growth": g} for s, a, g in zip(v, amp_mm, growth)]


def test_bifurcation_labels_in_legend_and_hollow_markers_listed(tmp_path, capture):
    v = np.linspace(320, 200, 13)
    down = _bif_rows(v, np.where(v >= 262, 7.0, 0.0) + np.where(v == 250, 0.4, 0.0), np.where(v == 250, 0.5, 1.0))
    up = _bif_rows(v[::-1], np.where(v[::-1] >= 270, 7.0, 0.0) + np.where(v[::-1] == 260, 0.3, 0.0),
                   np.where(v[::-1] == 260, 2.0, 1.0))
    info = {"linear_critical_speed_kmh": 255.35, "fold_speed_kmh": 262.1, "hopf_speed_kmh": 264.0}
    SF.bifurcation_figure(tmp_path / "bif.png", down, up, info, "test")
    fig = capture[-1]
    ax_a, ax_f = fig.axes
    assert not ax_a.texts and not ax_f.texts  # no text where the branches run: the legend names the lines
    entries = _legend_entries(ax_a)
    texts = [t for _, t in entries]
    for key, ls, name in SF.VERTICALS:
        entry = next(t for t in texts if t.startswith(name))
        assert f"{info[key]:.1f} km/h" in entry
        handle = next(h for h, t in entries if t == entry)
        assert handle.get_linestyle() == ls
    hollow = [line for line in ax_a.lines if line.get_markerfacecolor() in ("white", "w", (1.0, 1.0, 1.0, 1.0))]
    assert len(hollow) == 2  # both branches have a not-steady point here
    for line in hollow:
        handle = next(h for h, t in entries if t == line.get_label())
        assert handle.get_markerfacecolor() == line.get_markerfacecolor()
        assert handle.get_markeredgecolor() == line.get_markeredgecolor()
    for h, t in entries:
        assert _visible_handle(h), t


# ---------------------------------------------------------------------------------------------
# ramp-down


def _ramp_history(fs=100.0, v_from=300.0, rate=2.0, v_c=258.0, hold=6.0):
    t = np.arange(0.0, hold + (v_from - 200.0) / rate, 1.0 / fs)
    v = np.where(t < hold, v_from, v_from - rate * (t - hold))
    amp = np.where(v > v_c, 6.5e-3, 6.5e-3 * np.exp(-(v_c - v)))  # collapses below v_c
    ys = {f"wheelset{j}": amp * np.sin(2 * np.pi * 5.0 * t + (0.1 if j > 2 else 0.0)) for j in range(1, 5)}
    env = np.array([np.max(np.abs(ys["wheelset1"][max(0, i - 25):i + 25])) for i in range(t.size)])
    below = np.flatnonzero((t >= hold) & (env < 0.5 * env[int(hold * fs)]))
    result = {"from_kmh": v_from, "to_kmh": 200.0, "rate_kmh_per_s": rate, "state": "limit cycle dies",
              "critical_speed_kmh": float(v[below[0]]) if below.size else None,
              "limit_cycle_amplitude_at_start_mm": float(env[int(hold * fs)] * 1e3)}
    return {"t_s": t, "speed_kmh": v, "y_rel_m": ys, "envelope_m": env}, result


def test_ramp_figure_marks_the_crossing_and_tells_wheelsets_apart(tmp_path, capture):
    hist, result = _ramp_history()
    SF.ramp_figure(tmp_path / "ramp.png", hist, result, "test ramp")
    fig = capture[-1]
    ax_e, ax_y, ax_v = fig.axes
    k = int(np.argmin(np.abs(hist["speed_kmh"] - result["critical_speed_kmh"])))
    marks = [line for line in ax_e.lines if line.get_label().startswith("limit cycle dies")]
    assert len(marks) == 1 and marks[0].get_xdata()[0] == pytest.approx(hist["t_s"][k])
    # where the envelope crosses half its start value, as the threshold line drawn says
    half = next(line for line in ax_e.lines if line.get_label().startswith("half the amplitude"))
    assert half.get_ydata()[0] == pytest.approx(0.5 * result["limit_cycle_amplitude_at_start_mm"])
    assert hist["envelope_m"][k] * 1e3 < half.get_ydata()[0] <= hist["envelope_m"][k - 1] * 1e3
    wheelsets = [line for line in ax_y.lines if "wheelset" in line.get_label()]
    assert len(wheelsets) == 4
    assert len({(line.get_color(), line.get_linestyle()) for line in wheelsets}) == 4
    t_win = np.asarray(wheelsets[0].get_xdata(), float)
    assert t_win.min() <= hist["t_s"][k] <= t_win.max() and t_win.max() - t_win.min() <= 4.0 + 1e-9


def test_ramp_figure_when_the_cycle_survives(tmp_path, capture):
    """No crossing (the limit cycle survives the ramp): no critical-speed mark, the wheelsets
    shown at the end of the run."""
    hist, result = _ramp_history(v_c=150.0)
    result.update(critical_speed_kmh=None, state="the limit cycle survives down to 200 km/h")
    SF.ramp_figure(tmp_path / "ramp.png", hist, result, "test ramp")
    ax_e, ax_y, ax_v = capture[-1].axes
    assert not [line for line in ax_e.lines + ax_v.lines if "critical" in line.get_label() or "dies" in line.get_label()]
    assert "end of the run" in ax_y.get_xlabel()
    assert max(ax_y.lines[0].get_xdata()) == pytest.approx(hist["t_s"][-1])


def test_ramp_history_round_trip(tmp_path):
    import pyarrow.parquet as pq

    hist, result = _ramp_history()
    SF.write_ramp_history(tmp_path / "ramp.parquet", hist, result)
    tab = pq.read_table(tmp_path / "ramp.parquet")
    meta = json.loads(tab.schema.metadata[b"mbsrail"])
    assert meta["ramp_down"]["critical_speed_kmh"] == result["critical_speed_kmh"]
    assert meta["units"]["speed_kmh"] == "km/h" and meta["units"]["wheelset3/y_rel_m"] == "m"
    np.testing.assert_array_equal(tab.column("t_s").to_numpy(), hist["t_s"])
    np.testing.assert_array_equal(tab.column("wheelset4/y_rel_m").to_numpy(), hist["y_rel_m"]["wheelset4"])


# ---------------------------------------------------------------------------------------------
# spectra


def _fake_response():
    f = np.linspace(0.3, 20.0, 200)
    peak = 1.0 / (1.0 + ((f - 4.0) / 0.8) ** 2)
    psd = {f"floor/{p}/a_y": 1e-3 * peak * (1 + i) for i, p in enumerate(FLOOR_POINTS)}
    psd.update({f"bogie{i}/a_y": 0.5 * peak for i in (1, 2)})
    psd.update({f"wheelset{j}/y_rel": 1e-6 * peak * (1.0 if j in (1, 3) else 0.4) for j in range(1, 5)})  # 1 = 3
    psd["wheelset1/zeta"] = 1e-6 / f ** 2
    rms = {k: float(np.sqrt(np.trapezoid(v, f))) for k, v in psd.items()}
    comfort = {p: {"wd_rms": 0.05 + 0.01 * i, "sperling_wz": 2.0 + 0.1 * i} for i, p in enumerate(FLOOR_POINTS)}
    return SimpleNamespace(f=f, psd=psd, rms=rms, comfort=comfort, method="tangent")


def test_spectra_units_and_coinciding_wheelsets(tmp_path, capture):
    scene = SimpleNamespace(name="t", track=SimpleNamespace(speed_kmh=200.0, irregularity=SimpleNamespace(spectrum="x")))
    psd_figure(tmp_path / "psd.png", scene, _fake_response())
    fig = capture[-1]
    floor_ax, _bogie_ax, ws_ax = fig.axes
    for _, text in _legend_entries(floor_ax):
        assert re.search(r"W_d[^,]* \d+\.\d+ m/s²", text), text
        assert re.search(r"W_z \d+\.\d+ \[-\]", text), text
    lines = {line.get_label().split(" y")[0]: line for line in ws_ax.lines if line.get_label().startswith("wheelset")}
    assert len(lines) == 4
    np.testing.assert_array_equal(lines["wheelset 1"].get_ydata(), lines["wheelset 3"].get_ydata())  # they coincide
    for a, b in (("wheelset 1", "wheelset 3"), ("wheelset 2", "wheelset 4")):
        la, lb = lines[a], lines[b]
        assert la.get_linestyle() != lb.get_linestyle() and la.get_color() != lb.get_color()
        assert lb.get_linewidth() < la.get_linewidth()  # the rear one drawn thinner, over the front one
    assert [(line.get_color(), line.get_linestyle()) for line in lines.values()] == [
        (matplotlib.colors.to_hex(c) if c.startswith("#") else c, line.get_linestyle())
        for (c, _), line in zip(WHEELSET_STYLES, lines.values())]


@pytest.mark.parametrize("limits", [(1e-8, 3.0), (2e-3, 7e-3), (0.05, 40.0)])
def test_log_axes_say_what_matplotlib_says_in_plain_text(limits):
    """log_y_axes: the same ticks labelled as matplotlib's own log formatter labels them (over six
    decades, within one, across a few), written without mathtext (10⁻³, 2×10⁻³)."""
    from mbsrail.outputs.plots import log_y_axes, plain_power

    assert plain_power(r"$\mathdefault{2\times10^{-3}}$") == "2×10⁻³"
    assert plain_power(r"$\mathdefault{10^{12}}$") == "10¹²"
    fig = Figure()
    ours, theirs = fig.add_subplot(211), fig.add_subplot(212)
    for ax in (ours, theirs):
        ax.semilogy([0.0, 1.0], limits)
        ax.set_ylim(*limits)
    log_y_axes(ours)
    theirs.yaxis.set_minor_locator(ours.yaxis.get_minor_locator())
    fig.canvas.draw()
    for which in ("major", "minor"):
        got = [t.get_text() for t in ours.get_yticklabels(which=which)]
        want = [plain_power(t.get_text()) for t in theirs.get_yticklabels(which=which)]
        assert got == want
        assert not any("$" in t for t in got)
    assert any(t.get_text() for t in ours.get_yticklabels(which="both"))  # something is labelled


# ---------------------------------------------------------------------------------------------
# design


class _Var(SimpleNamespace):
    pass


def _design_rows(rng):
    rows = []
    for i in range(60):
        vc = float(rng.uniform(200, 320))
        rms = float(0.08 + 0.0004 * (vc - 200) + rng.uniform(0, 0.05))
        status = "ok" if i % 3 else "infeasible"
        rows.append({"status": status, "critical_speed_kmh": vc, "wd_rms_critical": rms, "objectives": [rms, vc],
                     "u": list(rng.uniform(0, 1, 3)), "reason": "" if status == "ok" else "packaging: too soft"})
    for vc in (150.0, 165.0, 180.0):  # unstable at the service speed: no ride value
        rows.append({"status": "failed", "critical_speed_kmh": vc, "wd_rms_critical": math.nan, "objectives": [],
                     "reason": "run failed: the linearised vehicle is unstable at 200 km/h, so it has none"})
    rows.append({"status": "failed", "reason": "evaluation raised: boom"})  # no coordinates at all
    return rows


def test_front_reference_infeasible_failed_shown_and_worse_design_warned(tmp_path, capture):
    rows = _design_rows(np.random.default_rng(1))
    ref = {"status": "infeasible", "reason": "stability.min_damping: 0.04996 < 0.05", "critical_speed_kmh": 255.4,
           "wd_rms_critical": 0.118}
    best = {"status": "ok", "critical_speed_kmh": 310.0, "wd_rms_critical": 0.2313}  # worse ride than the reference
    DF.front_figure(tmp_path / "front.png", rows, [], "critical_speed_kmh", "wd_rms_critical", ref, best,
                    "linear critical speed [km/h]", "wd_rms_critical")
    fig = capture[-1]
    ax = fig.axes[0]
    entries = _legend_entries(ax)
    star = next(h for h, t in entries if t.startswith("reference vehicle"))
    feasible = next(h for h, t in entries if t.startswith("feasible"))
    infeasible_text = next(t for _, t in entries if t.startswith("reference vehicle"))
    assert "infeasible" in infeasible_text and "min_damping" in infeasible_text
    assert tuple(star.get_facecolor()[0][:3]) == (1.0, 1.0, 1.0)  # hollow: not drawn like a feasible design
    assert tuple(star.get_edgecolor()[0][:3]) != tuple(feasible.get_facecolor()[0][:3])
    failed = next(t for _, t in entries if t.startswith("failed"))
    assert failed.startswith("failed (4)") and "1 without either value" in failed and "unstable at 200 km/h" in failed
    edge = [c for c in ax.collections if c.get_offsets().shape[0] == 3]
    assert len(edge) == 1  # the three failed designs with a critical speed, on the top edge (axes fraction 1)
    np.testing.assert_array_equal(np.sort(np.asarray(edge[0].get_offsets())[:, 0]), [150.0, 165.0, 180.0])
    np.testing.assert_array_equal(np.asarray(edge[0].get_offsets())[:, 1], 1.0)
    assert ax.get_xlim()[0] < 150.0  # within the axes
    imp = DF.improvement_percent(0.118, 0.2313)
    assert imp == pytest.approx(-96.0, abs=0.1)
    title = ax.get_title(loc="left")
    assert title.startswith("WORSE than the reference") and f"{imp:+.1f} %" in title
    assert matplotlib.colors.to_hex(ax._left_title.get_color()) == matplotlib.colors.to_hex("tab:red")


def _design_docs() -> list[Path]:
    root = README.parent
    return [README, *sorted((root / "docs").rglob("*.md"))] if (root / "docs").is_dir() else [README]


def test_improvement_sign_convention_matches_readme():
    """improvement = (reference - design)/reference, positive = better: the design table of the
    README (and of any docs page holding it: Table 1 row, a design's row, its improvement row)
    follows it, and no page states the improvement as a negative change."""
    assert DF.improvement_percent(0.1, 0.08) == pytest.approx(20.0)
    assert DF.improvement_percent(250.0, 300.0, "max") == pytest.approx(20.0)

    def cells(line):
        return [c.strip() for c in line.strip("|").split("|")]

    checked, prose = 0, 0
    for page in _design_docs():
        text = page.read_text()
        flat = " ".join(text.split())
        assert not re.search(r"floor r\.m\.s\. −\d[^%]*% \(centre / front / rear\) against Table 1", flat), page
        prose += "improvement over Table 1 +20.5 / +21.6 / +23.5 %" in flat
        rows = [ln for ln in text.splitlines() if ln.startswith("| ")]
        ref = next((cells(r) for r in rows if cells(r)[0] == "Table 1"), None)
        for i, r in enumerate(rows[:-1]):
            c = cells(r)
            if ref is not None and c[0] in ("lateral.yaml", "pareto.yaml (chosen)") and cells(rows[i + 1])[0] == "improvement":
                imp = cells(rows[i + 1])
                for j in range(6, 10):  # centre, front, rear, W_d crit.
                    stated = float(imp[j].replace("%", "").replace("−", "-"))
                    assert DF.improvement_percent(float(ref[j]), float(c[j])) == pytest.approx(stated, abs=0.15), (page, j)
                    checked += 1
    assert checked >= 8 and prose >= 1


def test_sobol_morris_labels_neither_overlap_nor_run_off(tmp_path, capture):
    keys = [f"vehicle.{k}" for k in ("k_yc", "c_yc", "k_yb", "c_yb", "k_xb", "k_xc", "c_xc", "k_zc", "m_c")]
    rng = np.random.default_rng(3)

    def ind():
        return {k: float(rng.uniform(0, 0.5)) for k in keys}

    outs = ("rms_max", "critical_speed_kmh")
    sens = {"sobol": {o: {"S1": ind(), "ST": ind(), "S1_conf": ind(), "ST_conf": ind()} for o in outs},
            "morris": {o: {"mu_star": {k: 0.01 for k in keys}, "sigma": {k: 0.02 for k in keys},  # all on one spot
                           "mu_star_conf": ind()} for o in outs}}
    DF.sobol_figure(tmp_path / "s.png", sens, keys)
    fig = capture[-1]
    renderer = _renderer(fig)
    for ax in fig.axes:
        assert not ax.texts  # Morris points named by the legend, not by text over each other
        boxes = [t.get_window_extent(renderer) for t in ax.get_xticklabels() if t.get_text()]
        for a, b in itertools.combinations(boxes, 2):
            assert not a.overlaps(b)
        entries = _legend_entries(ax)
        if "Morris" in ax.get_title():
            assert sorted(t for _, t in entries) == sorted(k.rsplit(".", 1)[-1] for k in keys)
            points = [c.lines[0] for c in ax.containers]
            assert len({(p.get_color(), p.get_marker()) for p in points}) == 9
            assert ("km/h" if "critical_speed" in ax.get_title() else "m/s²") in ax.get_xlabel()
    # bbox_inches="tight": the PNG holds every label (the figure canvas may be smaller)
    tight = fig.get_tightbbox(renderer)
    from PIL import Image

    w, h = Image.open(tmp_path / "s.png").size
    assert w >= tight.width * fig.dpi * 0.99 and h >= tight.height * fig.dpi * 0.99


def test_parallel_and_convergence_units(tmp_path, capture):
    rows = _design_rows(np.random.default_rng(2))
    variables = {k: _Var(low=1e5, high=1e6, scale="log") for k in ("vehicle.k_yc", "vehicle.c_yc", "vehicle.k_yb")}
    DF.parallel_figure(tmp_path / "p.png", rows, list(variables), variables, "wd_rms_critical")
    fig = capture[-1]
    ticks = [t.get_text() for t in fig.axes[0].get_xticklabels()]
    assert "N/m" in ticks[0] and "N s/m" in ticks[1]
    assert fig.axes[1].get_ylabel() == "wd_rms_critical [m/s²]"  # the colour bar
    DF.convergence_figure(tmp_path / "c.png", [(10, 0.2), (50, 0.15)], "0.5*rms_max+0.5*wd_rms_critical", 10)
    assert capture[-1].axes[0].get_ylabel().endswith("[m/s²]")
    assert DF.quantity_unit("1*rms_max+2*critical_speed_kmh") == "mixed: km/h, m/s²"
    assert parameter_unit("vehicle.c_yc") == "N s/m" and parameter_unit("no.such") is None


# ---------------------------------------------------------------------------------------------
# study and run figures, and units on every axis of every figure drawn here


def test_study_figure_units_and_legend_clear_of_the_lines(tmp_path, capture):
    x = np.geomspace(1.25e6, 5e7, 8)
    series = {p: (0.1 + 0.01 * i + 0 * x, 0.09 + 0 * x, 0.12 + 0 * x) for i, p in enumerate(FLOOR_POINTS)}
    data = {"key": "vehicle.k_xb", "xlabel": key_label("vehicle.k_xb"), "log": True, "points": list(FLOOR_POINTS),
            "confidence": 0.95, "title": "t", "speed_kmh": 200.0, "twin": True,
            "groups": [{"extra": "", "x": x, "series": series, "crit": [(float(v), 0.12) for v in x], "vc": 200 + 0 * x + x / 1e6,
                        "migrations": [], "minima": []}]}
    assert data["xlabel"] == "k_xb [N/m]"
    render_study_figure(tmp_path / "s.png", data)
    fig = capture[-1]
    renderer = _renderer(fig)
    ax = fig.axes[0]
    legend = ax.get_legend().get_window_extent(renderer)
    for a in fig.axes:
        assert not legend.overlaps(a.get_window_extent(renderer))  # below the axes: no line crosses it
    assert not legend.overlaps(ax.xaxis.label.get_window_extent(renderer))
    boxes = [t.get_window_extent(renderer) for t in ax.get_xticklabels() if t.get_text() and t.get_visible()]
    assert len(boxes) >= 3
    for a, b in itertools.combinations(boxes, 2):
        assert not a.overlaps(b)


def test_floor_figure_units(tmp_path, capture):
    t = np.arange(0, 4, 0.005)
    data = {"t": t, "a": {p: np.sin(2 * np.pi * 3 * t) * (1 + i) for i, p in enumerate(FLOOR_POINTS)},
            "rms": {p: 0.1 for p in FLOOR_POINTS}, "transient": 1.0, "title": "t"}
    render_floor_figure(tmp_path / "f.png", data)
    assert len(capture) == 1
