"""The statistics of the claims: per method the mean, the sample std and bootstrap confidence
intervals of the mean and the IQM; per comparison the difference of means, its bootstrap CI and
the p-value of an exact two-sided permutation test; Holm's correction across a family of tests; and
the verdict rule.

scipy does the resampling (``pip install -e ".[stats]"``): ``scipy.stats.bootstrap`` (percentile
intervals, 9,999 resamples, a fixed seed, so that a report is the same each time it is written) and
``scipy.stats.permutation_test`` over every split of the seeds (exact). Holm's step-down is not in
scipy, and is the few lines below.

With n_a and n_b seeds an exact permutation test cannot give a two-sided p below
2 / C(n_a + n_b, n_a): 0.10 for 3 against 3, 0.036 for 5 against 3, 0.0079 for 5 against 5. A
percentile bootstrap of 3 seeds spans little more than their range: it understates the
uncertainty of so few samples, and is shown as a description, not a test.
"""

from __future__ import annotations

import importlib.util
import math
from dataclasses import dataclass

import numpy as np

from lap_warp.errors import LapWarpError

ALPHA = 0.05
CONFIDENCE = 0.95
RESAMPLES = 9999
SEED = 0
EXACT_SPLITS = 200_000  # beyond this many splits of the seeds, the test samples them (seeded)
IQM_TRIM = 0.25  # the interquartile mean: the mean of the middle half (rliable's IQM)


MISSING = 'the claims\' statistics need scipy: pip install -e ".[stats]"'


def available() -> bool:
    """Whether scipy, which the tests and intervals need, is installed."""
    return importlib.util.find_spec("scipy") is not None


def _scipy_stats():
    try:
        from scipy import stats
    except ImportError:
        raise LapWarpError(MISSING) from None
    return stats


@dataclass(frozen=True)
class Summary:
    """One method's figure over its seeds."""

    n: int
    mean: float
    std: float  # sample std (ddof 1); nan with one seed
    ci: tuple[float, float]  # bootstrap CI of the mean; nan with one seed
    iqm: float
    iqm_ci: tuple[float, float]


@dataclass(frozen=True)
class Comparison:
    """a against b: the difference of their means, its bootstrap CI, the exact permutation test's
    two-sided p, and the smallest p the seeds could give."""

    a: Summary
    b: Summary
    diff: float
    ci: tuple[float, float]
    p: float
    p_min: float


NAN_CI = (float("nan"), float("nan"))


def clean(values) -> np.ndarray:
    v = np.asarray([np.nan if x is None else x for x in values], dtype=float)
    return v[~np.isnan(v)]


def _bootstrap(samples: tuple[np.ndarray, ...], statistic) -> tuple[float, float]:
    if min(len(s) for s in samples) < 2:
        return NAN_CI
    result = _scipy_stats().bootstrap(samples, statistic, n_resamples=RESAMPLES, confidence_level=CONFIDENCE,
                                      method="percentile", rng=np.random.default_rng(SEED), vectorized=True)
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def _mean(x, axis=-1):
    return np.mean(x, axis=axis)


def _iqm(x, axis=-1):
    return _scipy_stats().trim_mean(x, IQM_TRIM, axis=axis)


def _mean_diff(x, y, axis=-1):
    return np.mean(x, axis=axis) - np.mean(y, axis=axis)


def summarise(values) -> Summary | None:
    """The seeds' mean, sample std and bootstrap CIs of the mean and the IQM; None without a value."""
    v = clean(values)
    if not len(v):
        return None
    std = float(np.std(v, ddof=1)) if len(v) > 1 else float("nan")
    return Summary(len(v), float(v.mean()), std, _bootstrap((v,), _mean), float(_iqm(v)), _bootstrap((v,), _iqm))


def smallest_p(n_a: int, n_b: int) -> float:
    """The smallest two-sided p of an exact permutation test of n_a against n_b samples."""
    return min(1.0, 2.0 / math.comb(n_a + n_b, n_a))


def permutation_p(a, b) -> float:
    """Two-sided p of the exact permutation test of the difference of means (every split of the
    pooled samples into groups of a's and b's sizes; a seeded sample of EXACT_SPLITS of them where
    there are more, far beyond a grid's seeds); nan where either has a single sample (scipy tests
    two or more)."""
    a, b = clean(a), clean(b)
    if min(len(a), len(b)) < 2:
        return float("nan")
    splits = math.comb(len(a) + len(b), len(a))
    result = _scipy_stats().permutation_test((a, b), _mean_diff, permutation_type="independent",
                                             alternative="two-sided", vectorized=True,
                                             n_resamples=np.inf if splits <= EXACT_SPLITS else EXACT_SPLITS,
                                             rng=np.random.default_rng(SEED))
    return float(result.pvalue)


def compare(a, b) -> Comparison | None:
    """a's seeds against b's; None where either has none."""
    sa, sb = summarise(a), summarise(b)
    if sa is None or sb is None:
        return None
    a, b = clean(a), clean(b)
    return Comparison(sa, sb, sa.mean - sb.mean, _bootstrap((a, b), _mean_diff), permutation_p(a, b),
                      smallest_p(len(a), len(b)))


def _change_of_diff(a1, b1, a2, b2, axis=-1):
    return _mean_diff(a2, b2, axis) - _mean_diff(a1, b1, axis)


def change_of_difference(a1, b1, a2, b2) -> tuple[float, tuple[float, float]]:
    """How much a - b changes from one setting (a1, b1) to another (a2, b2): the change of the
    difference of means, and its 95 % bootstrap CI (each of the four resampled on its own); a
    description, not a test."""
    samples = tuple(clean(x) for x in (a1, b1, a2, b2))
    if min(len(x) for x in samples) < 1:
        return float("nan"), NAN_CI
    return float(_change_of_diff(*samples)), _bootstrap(samples, _change_of_diff)


def holm(pvalues) -> np.ndarray:
    """Holm's step-down adjustment: the k-th smallest of m p-values times (m - k + 1), kept
    monotone and at most 1; the adjusted p is below alpha exactly where Holm's test rejects."""
    p = np.asarray(pvalues, dtype=float)
    order = np.argsort(p, kind="stable")
    scaled = np.minimum(1.0, np.maximum.accumulate(p[order] * (len(p) - np.arange(len(p)))))
    adjusted = np.empty_like(p)
    adjusted[order] = scaled
    return adjusted


def verdict(diff: float, p_holm: float, claimed_sign: int = 1) -> str:
    """confirmed or contradicted where the Holm-adjusted p is below ALPHA, by the sign of the
    difference against the claimed one; otherwise inconclusive."""
    if not p_holm < ALPHA:
        return "inconclusive"
    return "confirmed" if np.sign(diff) == claimed_sign else "contradicted"


def fmt_summary(s: Summary | None, spec: str = ".1f") -> str:
    """mean ± sample std (n seeds), or the one seed's value."""
    if s is None:
        return "-"
    if s.n == 1:
        return f"{s.mean:{spec}} (1 seed)"
    return f"{s.mean:{spec}} ± {s.std:{spec}} ({s.n})"


def fmt_ci(ci: tuple[float, float], spec: str = ".1f") -> str:
    return "-" if any(math.isnan(x) for x in ci) else f"[{ci[0]:{spec}}, {ci[1]:{spec}}]"


def fmt_p(p: float) -> str:
    return "-" if math.isnan(p) else f"{p:.3f}" if p >= 0.001 else f"{p:.1e}"
