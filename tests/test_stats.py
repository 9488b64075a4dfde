"""landsim.stats.chi2_quantile: one spelling of the chi-square quantile for every gate."""

import pytest
from scipy.stats import chi2

from landsim.nav.evaluation import chi2_interval
from landsim.stats import chi2_quantile


@pytest.mark.parametrize("dof", [1, 2, 3, 6, 15, 33])
@pytest.mark.parametrize("p", [0.025, 0.5, 0.975, 0.9999, 1.0 - 1e-6])
def test_chi2_quantile_is_the_lower_tail_quantile(p, dof):
    assert chi2_quantile(p, dof) == pytest.approx(chi2.ppf(p, dof), rel=1e-9)


def test_chi2_interval_brackets_the_mean_of_n_samples():
    lo, hi = chi2_interval(3, n_samples=100)
    assert lo == pytest.approx(chi2.ppf(0.025, 300) / 100, rel=1e-9)
    assert hi == pytest.approx(chi2.ppf(0.975, 300) / 100, rel=1e-9)
    assert lo < 3.0 < hi


@pytest.mark.parametrize("bad", [0.0, 1.0, 1.5, -0.1, 1])
def test_chi2_quantile_rejects_probabilities_outside_0_1(bad):
    with pytest.raises(ValueError, match="probability"):
        chi2_quantile(bad, 3)
