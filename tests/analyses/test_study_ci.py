"""The 95 % interval of a study's mean R.M.S. respects positivity (issue 9, defect 10).

Checked against things independent of the implementation: the issue's own example (0.0580 with
a symmetric half-width 0.0586 from 2 realisations), the interval's definition on log(mean), and
the coverage for a known distribution: the R.M.S. of N independent N(0, s^2) samples is
s sqrt(chi2_N / N), whose mean is s sqrt(2/N) Gamma((N+1)/2) / Gamma(N/2).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from scipy.special import gammaln, stdtrit

from mbsrail.studies import stats


class _Loaded:
    """The attributes of a LoadedStudy that stats.point_table reads."""

    def __init__(self, n_points: int, seeds: list[int], blocks: int = 4):
        self.keys = ["vehicle.c_yc"]
        self.points = [{"vehicle.c_yc": 1000.0 + i} for i in range(n_points)]
        self.seeds = seeds

        class report:
            confidence = 0.95

        report.blocks = blocks
        self.study = type("S", (), {"report": report})


def _rows(values: np.ndarray) -> pd.DataFrame:
    """values (points, seeds) of rms_centre (front and rear scaled copies)."""
    out = []
    for i, row in enumerate(values):
        for s, v in enumerate(row):
            out.append({"point": i, "seed": s + 1, "status": "ok", "message": "", "critical_point": "centre",
                        "rms_centre": v, "rms_front": 0.5 * v, "rms_rear": 0.25 * v,
                        "rms_centre_se_run": math.nan, "rms_front_se_run": math.nan, "rms_rear_se_run": math.nan})
    return pd.DataFrame(out)


def test_two_realisations_interval_stays_positive():
    # the case: mean 0.0580, symmetric 95 % half-width t(1) s / sqrt(2) = 0.0586
    t1 = 12.706204736174705  # t(0.975, 1 dof), tables
    half = 0.0586 / t1  # s / sqrt(2) = |a - b| / 2
    a, b = 0.0580 - half, 0.0580 + half
    pts = stats.point_table(_rows(np.array([[a, b]])), _Loaded(1, [1, 2]))
    lo, hi, m = pts.loc[0, "rms_centre_ci_low"], pts.loc[0, "rms_centre_ci_high"], pts.loc[0, "rms_centre_mean"]
    assert m == pytest.approx(0.0580)
    assert m - 0.0586 < 0 < lo < m < hi  # the symmetric interval went below zero, this one does not
    # the definition: Student t on log(mean), se(log m) = (s / sqrt(n)) / m
    np.testing.assert_allclose([math.log(m / lo), math.log(hi / m)], [0.0586 / m] * 2, rtol=1e-3)


def test_one_realisation_block_interval_stays_positive():
    rows = _rows(np.array([[0.05]]))
    rows["rms_centre_se_run"] = 0.04  # a large within-run standard error
    pts = stats.point_table(rows, _Loaded(1, [1], blocks=4))
    assert 0 < pts.loc[0, "rms_centre_ci_low"] < 0.05 < pts.loc[0, "rms_centre_ci_high"]
    q = float(stdtrit(3, 0.975))
    assert pts.loc[0, "rms_centre_ci_high"] == pytest.approx(0.05 * math.exp(q * 0.04 / 0.05))


@pytest.mark.parametrize("n_samples, n_seeds", [(4, 2), (8, 5), (8, 20)])
def test_coverage_for_a_known_distribution(n_samples, n_seeds):
    """Many studies of the same point: the 95 % interval holds the true mean R.M.S. in 95 % of
    them, for skewed (N = 4 samples per R.M.S.) and milder cases, with few and many seeds."""
    rng = np.random.default_rng(20261215 + n_samples * 100 + n_seeds)
    true_mean = math.exp(0.5 * math.log(2 / n_samples) + gammaln((n_samples + 1) / 2) - gammaln(n_samples / 2))
    reps = 20000
    values = np.sqrt(rng.chisquare(n_samples, size=(reps, n_seeds)) / n_samples)
    m, se = values.mean(axis=1), values.std(axis=1, ddof=1) / math.sqrt(n_seeds)
    lo, hi = stats.positive_interval(m, se, float(stdtrit(n_seeds - 1, 0.975)))
    assert (lo > 0).all()
    cover = float(np.mean((lo <= true_mean) & (true_mean <= hi)))
    assert abs(cover - 0.95) < 0.006, cover  # binomial sd at 20000 draws: 0.0015
    # point_table computes exactly these intervals (on the first 150 repetitions)
    pts = stats.point_table(_rows(values[:150]), _Loaded(150, list(range(1, n_seeds + 1))))
    np.testing.assert_allclose(pts["rms_centre_ci_low"], lo[:150], rtol=1e-12)
    np.testing.assert_allclose(pts["rms_centre_ci_high"], hi[:150], rtol=1e-12)
