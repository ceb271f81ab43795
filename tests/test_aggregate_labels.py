"""aggregate.iqm_label / bootstrap_is_range / ci_label: what the IQM and its interval are at small n
(chapter 11)."""

import numpy as np
import pytest
from scipy.stats import trim_mean

import acbook.experiments.stats as agg


@pytest.mark.parametrize("n", range(1, 13))
def test_iqm_label_says_mean_exactly_where_the_trim_cuts_nothing(n):
    x = np.random.default_rng(n).normal(size=n) * 100
    cuts_nothing = np.isclose(agg.iqm(x), x.mean()) and np.isclose(trim_mean(x, 0.25), x.mean())
    assert (agg.iqm_label(n) == f"mean of {n}") == (n < 4)
    if n < 4:
        assert cuts_nothing
    elif n >= 4:
        assert agg.iqm_label(n) == "IQM" and not np.isclose(agg.iqm(x), x.mean())


@pytest.mark.parametrize("n", [2, 3, 4, 5, 8])
def test_the_percentile_interval_is_the_range_exactly_where_bootstrap_is_range_says(n):
    x = np.random.default_rng(10 + n).normal(size=n) * 100
    _, lo, hi = agg.iqm_ci(x)
    is_range = np.isclose(lo, x.min()) and np.isclose(hi, x.max())
    assert agg.bootstrap_is_range(n) == is_range == (n <= 4)
    assert agg.ci_label(n) == (f"range of the {n} seeds" if n <= 4 else "95% bootstrap CI")


def test_ci_label_for_one_seed_and_another_level():
    assert agg.ci_label(1) == "range of the 1 seed"
    assert agg.ci_label(3, alpha=0.1) == "90% bootstrap CI"   # 1/27 < 0.05
    assert agg.ci_label(3, alpha=0.01) == "range of the 3 seeds"
    assert agg.ci_label(5, alpha=0.01) == "range of the 5 seeds"   # 0.0067 ≥ 0.005
