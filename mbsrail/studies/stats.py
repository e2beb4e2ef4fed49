"""Study statistics: per point the mean RMS over realisations with a confidence interval, the
critical point and where it migrates, and the interpolated RMS minimum along each swept key.

Confidence intervals (default 95 %), Student t, on the log of the mean so that the interval of
an R.M.S. (a positive quantity) stays positive: with the standard error se of the mean m and the
t quantile q, se(log m) = se / m (delta method) and the interval is [m / f, m f], f = exp(q se / m)
(issue 9: the symmetric m +- q se went below zero with 2 realisations). For se << m it is the
symmetric interval; its coverage for skewed RMS distributions is as close to nominal (tested).
The standard error:
- n >= 2 realisations: s / sqrt(n) over the realisations' RMS values, t(n-1);
- one realisation: the within-run standard error from ``report.blocks`` contiguous time blocks
  (batch means of the mean square), with blocks - 1 degrees of freedom. This only measures
  sampling scatter along one track; it underestimates the scatter between tracks when the
  longest wavelengths are not many times shorter than the distance run (low speeds).

Minimum: the grid point with the smallest mean and the parabola through it and its two
neighbours (in log10 x for logarithmic sweeps); the vertex is the interpolated minimiser. Its
uncertainty is a percentile interval over resampled curves: with >= 3 realisations a Gaussian
multiplier bootstrap over the seeds (the same seeds at every point, so the correlation of the
errors along the curve is kept; scaled by t(n-1)/z),
otherwise normal/Student-t draws from each point's standard error. A minimum on the first or last
grid point is reported as ``at_boundary`` (the sweep does not bracket it).
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from mbsrail.studies.schema import FLOOR_POINTS, LoadedStudy

OK = "ok"


def _t(conf: float, dof: float) -> float:
    # scipy.special here, not at the top (scipy.stats costs ~1.8 s to import, scipy.special 0.17 s,
    # and a study of exact frequency-domain points never needs a quantile)
    from scipy.special import stdtrit  # lazy: scipy.special 700 ms at import (tools/import_costs.py)

    return float(stdtrit(dof, 0.5 + conf / 2.0)) if dof >= 1 else math.nan


def _quantile_for(conf: float, dof: float, se: float) -> float:
    """The t quantile of :func:`positive_interval`, computed only where it changes the interval:
    se = 0 gives [m, m] with any finite quantile, an unknown se (a frequency-domain point, exact)
    gives no interval with any quantile."""
    return 0.0 if math.isnan(se) or (se == 0 and dof >= 1) else _t(conf, dof)


def positive_interval(mean, se, q):
    """(low, high) = (m / f, m f), f = exp(q se / m): the Student-t interval of log m mapped back,
    so low > 0 for every m > 0 (arrays or scalars; m = 0 with se = 0 gives [0, 0])."""
    m = np.asarray(mean, dtype=float)
    e = np.asarray(se, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        f = np.exp(q * e / m)
        lo = np.where(m > 0, m / f, np.where((m == 0) & (e == 0), 0.0, np.nan))
        hi = np.where(m > 0, m * f, np.where((m == 0) & (e == 0), 0.0, np.nan))
    if lo.ndim == 0:
        return float(lo), float(hi)
    return lo, hi


def point_table(rows: pd.DataFrame, loaded: LoadedStudy) -> pd.DataFrame:
    """One row per swept point: counts, mean / sd / se / CI per floor point, critical point."""
    rep = loaded.study.report
    conf = rep.confidence
    out = []
    n_runs = len(loaded.seeds)
    by_point = dict(iter(rows.groupby("point", sort=False))) if len(rows) else {}  # one pass, not one filter per point
    for i, values in enumerate(loaded.points):
        sub = by_point.get(i, rows.iloc[:0])
        ok = sub[sub["status"] == OK] if len(sub) else sub
        n = int(len(ok))
        rec: dict[str, Any] = {"point": i, **values, "n_runs": n_runs, "n_done": int(len(sub)), "n_ok": n,
                               "n_failed": int(len(sub)) - n}
        if n >= 2:
            method, dof = f"{n} realisations", n - 1
        elif n == 1:
            method, dof = f"time blocks ({rep.blocks}) of 1 realisation", rep.blocks - 1
        else:
            method, dof = "", 0
        for p in FLOOR_POINTS:
            vals = ok[f"rms_{p}"].to_numpy(dtype=float) if n else np.array([])
            mean = float(np.mean(vals)) if n else math.nan
            if n >= 2:
                sd = float(np.std(vals, ddof=1))
                se = sd / math.sqrt(n)
            elif n == 1:
                sd = math.nan
                se = float(ok[f"rms_{p}_se_run"].iloc[0])
            else:
                sd = se = math.nan
            lo, hi = positive_interval(mean, se, _quantile_for(conf, dof, se)) if n else (math.nan, math.nan)
            rec.update({f"rms_{p}_mean": mean, f"rms_{p}_sd": sd, f"rms_{p}_se": se,
                        f"rms_{p}_ci_low": lo, f"rms_{p}_ci_high": hi})
        for col in ("critical_speed_kmh", "min_damping"):  # issue 10: seed-independent, so the mean
            if col in rows.columns:
                rec[col] = float(np.nanmean(ok[col].to_numpy(dtype=float))) if n and ok[col].notna().any() else math.nan
        rec["ci_method"] = method
        rec["ci_dof"] = dof
        means = {p: rec[f"rms_{p}_mean"] for p in FLOOR_POINTS}
        if n:
            crit = max(FLOOR_POINTS, key=lambda p: means[p])
            rec["critical_point"] = crit
            rec["critical_share"] = float(np.mean(ok["critical_point"].to_numpy() == crit))
        else:
            rec["critical_point"] = None
            rec["critical_share"] = math.nan
        if n == len(sub) and len(sub) == n_runs:
            rec["status"] = "ok"
        elif n == 0 and len(sub):
            rec["status"] = "failed"
        elif len(sub) < n_runs:
            rec["status"] = "incomplete"
        else:
            rec["status"] = "partial"
        bad = sub[sub["status"] != OK] if len(sub) else sub
        rec["message"] = str(bad["message"].iloc[0]) if len(bad) else ""
        out.append(rec)
    return pd.DataFrame(out)


# --------------------------------------------------------------------------------------------
# minima


def _vertex(u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rows of y (B, n) over abscissae u (n,): (u*, y*, at_boundary) of the discrete minimum
    refined by the parabola through it and its neighbours (clamped to the neighbours)."""
    y = np.atleast_2d(y)
    B, n = y.shape
    j = np.nanargmin(y, axis=1)
    at_b = (j == 0) | (j == n - 1)
    jc = np.clip(j, 1, n - 2)
    rows = np.arange(B)
    u0, u1, u2 = u[jc - 1], u[jc], u[jc + 1]
    y0, y1, y2 = y[rows, jc - 1], y[rows, jc], y[rows, jc + 1]
    den = (u0 - u1) * (u0 - u2) * (u1 - u2)
    A = (u2 * (y1 - y0) + u1 * (y0 - y2) + u0 * (y2 - y1)) / den
    Bc = (u2**2 * (y0 - y1) + u1**2 * (y2 - y0) + u0**2 * (y1 - y2)) / den
    C = y1 - A * u1**2 - Bc * u1
    with np.errstate(divide="ignore", invalid="ignore"):
        us = np.where(A > 0, -Bc / (2 * A), u1)
    us = np.clip(us, u0, u2)
    ys = A * us**2 + Bc * us + C
    us = np.where(at_b, u[j], us)
    ys = np.where(at_b, y[rows, j], ys)
    return us, ys, at_b


def _groups(loaded: LoadedStudy, key: str) -> list[tuple[dict, list[int]]]:
    """Points that differ only in ``key``: (fixed values of the other keys, point indices by x)."""
    others = [k for k in loaded.keys if k != key]
    groups: dict[tuple, list[int]] = {}
    for i, v in enumerate(loaded.points):
        groups.setdefault(tuple(repr(v[k]) for k in others), []).append(i)
    out = []
    for idx in groups.values():
        idx = sorted(idx, key=lambda i: loaded.points[i][key])
        out.append(({k: loaded.points[idx[0]][k] for k in others}, idx))
    return out


def _numeric(values: list) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def minima(rows: pd.DataFrame, pts: pd.DataFrame, loaded: LoadedStudy, rng_seed: int = 12345) -> list[dict]:
    rep = loaded.study.report
    conf = rep.confidence
    rng = np.random.default_rng(rng_seed)
    out: list[dict] = []
    for key in loaded.keys:
        if not _numeric([p[key] for p in loaded.points]):
            continue
        log = loaded.scales.get(key) == "log"
        for fixed, idx in _groups(loaded, key):
            sub = pts.set_index("point").loc[idx]
            for p in rep.points:
                y = sub[f"rms_{p}_mean"].to_numpy(dtype=float)
                good = np.isfinite(y)
                rec: dict[str, Any] = {"key": key, "fixed": fixed, "point": p, "scale": "log" if log else "linear"}
                if good.sum() < 3:
                    rec.update(value=None, note="fewer than 3 points with results")
                    out.append(rec)
                    continue
                x = np.array([loaded.points[i][key] for i in idx], dtype=float)[good]
                u = np.log10(x) if log else x
                yy = y[good]
                se = sub[f"rms_{p}_se"].to_numpy(dtype=float)[good]
                dof = sub["ci_dof"].to_numpy(dtype=float)[good]
                us, ys, at_b = _vertex(u, yy[None, :])
                draws, method = _draws(rows, loaded, [i for i, g in zip(idx, good) if g], p, yy, se, dof,
                                       rep.bootstrap, rng, conf)
                lo = hi = None
                p_b = None
                if draws is not None:
                    ub, _, bb = _vertex(u, draws)
                    q = np.nanpercentile(ub, [50 * (1 - conf), 50 * (1 + conf)])
                    lo, hi = (10 ** q if log else q).tolist()
                    p_b = float(np.mean(bb))
                val = float(10 ** us[0] if log else us[0])
                j = int(np.nanargmin(yy))
                rec.update(
                    value=val, ci_low=lo, ci_high=hi, rms_min=float(ys[0]), grid_value=float(x[j]),
                    grid_rms=float(yy[j]), at_boundary=bool(at_b[0]), boundary_share=p_b, ci_method=method,
                    note=("minimum at the end of the sweep: widen the range" if at_b[0] else ""),
                )
                out.append(rec)
    return out


def _draws(rows, loaded, idx, p, y, se, dof, B, rng, conf=0.95):
    """(B, n) resampled mean curves, and the method used."""
    ok = rows[(rows["status"] == OK) & rows["point"].isin(idx)]
    mat = None
    if ok["seed"].nunique() >= 3:  # (the pivot is most of a small study's statistics time)
        mat = ok.pivot_table(index="point", columns="seed", values=f"rms_{p}", aggfunc="first").reindex(index=idx)
    if mat is not None and mat.shape[1] >= 3 and not mat.isna().any().any():
        # Gaussian multiplier bootstrap over the seeds: curves ybar + sum_s g_s (R_s - ybar) / sqrt(n (n-1))
        # have exactly the sample covariance / n of the mean curve (the same track at every point makes
        # the errors along the curve correlated); scaled by t(n-1)/z for the estimated covariance.
        R = mat.to_numpy(dtype=float)  # (n points, n seeds)
        n = R.shape[1]
        ybar = R.mean(axis=1)
        dev = R - ybar[:, None]
        g = rng.standard_normal((B, n))
        from scipy.special import ndtri  # lazy: scipy.special 700 ms at import (tools/import_costs.py)

        c = _t(conf, n - 1) / float(ndtri(0.5 + conf / 2))
        return ybar[None, :] + c * (g @ dev.T) / math.sqrt(n * (n - 1)), f"multiplier bootstrap over {n} seeds"
    if not np.all(np.isfinite(se)) or not np.all(dof >= 1):
        return None, "no uncertainty estimate"
    z = rng.standard_t(np.maximum(dof, 1)[None, :], size=(B, len(y)))
    return y[None, :] + se[None, :] * z, "Student-t draws from per-point standard errors"


# --------------------------------------------------------------------------------------------
# critical point


def has_figure(loaded: LoadedStudy) -> bool:
    """A study has a figure (:func:`mbsrail.studies.figures.study_figure`) when its first swept
    key is numeric."""
    return _numeric([p[loaded.keys[0]] for p in loaded.points])


def migrations(pts: pd.DataFrame, loaded: LoadedStudy) -> list[dict]:
    """Where the critical point changes along each swept key (crossing interpolated linearly, in
    log10 x for logarithmic sweeps)."""
    out: list[dict] = []
    for key in loaded.keys:
        numeric = _numeric([p[key] for p in loaded.points])
        log = loaded.scales.get(key) == "log" and numeric
        for fixed, idx in _groups(loaded, key):
            sub = pts.set_index("point").loc[idx]
            sub = sub[sub["critical_point"].notna()]
            crit = sub["critical_point"].tolist()
            for a in range(len(crit) - 1):
                if crit[a] == crit[a + 1]:
                    continue
                ia, ib = sub.index[a], sub.index[a + 1]
                xa, xb = loaded.points[ia][key], loaded.points[ib][key]
                rec = {"key": key, "fixed": fixed, "from": crit[a], "to": crit[a + 1], "between": [xa, xb]}
                if numeric:
                    pa, pb = crit[a], crit[a + 1]
                    da = sub.loc[ia, f"rms_{pa}_mean"] - sub.loc[ia, f"rms_{pb}_mean"]
                    db = sub.loc[ib, f"rms_{pa}_mean"] - sub.loc[ib, f"rms_{pb}_mean"]
                    ua, ub = (math.log10(xa), math.log10(xb)) if log else (float(xa), float(xb))
                    f = da / (da - db) if da != db else 0.5
                    uc = ua + min(max(f, 0.0), 1.0) * (ub - ua)
                    rec["at"] = 10**uc if log else uc
                out.append(rec)
    return out


def summarise(rows: pd.DataFrame, pts: pd.DataFrame, loaded: LoadedStudy) -> dict:
    counts = rows["status"].value_counts().to_dict() if len(rows) else {}
    crit = pts["critical_point"].dropna()
    summary = {
        "study": loaded.name,
        "description": loaded.study.description,
        "swept_keys": loaded.keys,
        "scales": loaded.scales,
        "n_points": len(loaded.points),
        "seeds": loaded.seeds,
        "runs_total": len(loaded.tasks),
        "runs_done": int(len(rows)),
        "runs_by_status": {str(k): int(v) for k, v in counts.items()},
        "confidence": loaded.study.report.confidence,
        "critical_point": {
            "most_often": crit.mode().iloc[0] if len(crit) else None,
            "by_point": pts["critical_point"].tolist(),
            "migrations": migrations(pts, loaded),
        },
    }
    if loaded.study.report.minimum:
        summary["minima"] = minima(rows, pts, loaded)
    return summary
