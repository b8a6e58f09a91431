"""The statistics of a lift benchmark: Wilson intervals and McNemar's exact test."""
import numpy as np
import pytest

from visuotactile.errors import InputError
from visuotactile.grasping.statistics import mcnemar, wilson_interval


@pytest.mark.parametrize("k, n, low, high", [
    (8, 10, 0.490, 0.943),
    (0, 10, 0.0, 0.278),
    (10, 10, 0.722, 1.0),
    (22, 28, 0.605, 0.898),
])
def test_wilson_interval_known_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=5e-4) and hi == pytest.approx(high, abs=5e-4)


def test_wilson_interval_matches_the_closed_form_and_narrows_with_n():
    z = 1.959963984540054
    for k, n in [(3, 7), (50, 100), (99, 100)]:
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z / (1 + z * z / n) * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
        assert wilson_interval(k, n) == pytest.approx((centre - half, centre + half))
    assert np.diff(wilson_interval(80, 100)) < np.diff(wilson_interval(8, 10))
    assert np.diff(wilson_interval(8, 10, confidence=0.99)) > np.diff(wilson_interval(8, 10))


@pytest.mark.parametrize("k, n, confidence", [(1, 0, 0.95), (11, 10, 0.95), (-1, 10, 0.95),
                                              (5, 10, 1.0), (5, 10, 0.0), (0.5, 10, 0.95)])
def test_wilson_interval_bad_input(k, n, confidence):
    with pytest.raises(InputError):
        wilson_interval(k, n, confidence)


def test_mcnemar_known_table():
    # 20 trials: both hold 5, neither 3, only a 10, only b 2
    a = [True] * 5 + [False] * 3 + [True] * 10 + [False] * 2
    b = [True] * 5 + [False] * 3 + [False] * 10 + [True] * 2
    test = mcnemar(a, b)
    assert (test.n, test.only_a, test.only_b) == (20, 10, 2)
    # exact: 2 * P(X <= 2), X ~ Binomial(12, 1/2) = 2 * 79 / 4096
    assert test.p_value == pytest.approx(2 * 79 / 4096) == pytest.approx(0.0386, abs=1e-4)
    assert mcnemar(b, a).p_value == pytest.approx(test.p_value)
    assert (mcnemar(b, a).only_a, mcnemar(b, a).only_b) == (2, 10)


def test_mcnemar_concordant_trials_carry_no_evidence():
    assert mcnemar([True, False, True], [True, False, True]).p_value == 1.0
    assert mcnemar([], []).n == 0
    # one disagreement either way is as likely as not
    assert mcnemar([True, False], [False, True]).p_value == pytest.approx(1.0)


def test_mcnemar_bad_input():
    with pytest.raises(InputError, match="equally long"):
        mcnemar([True, False], [True])
    with pytest.raises(InputError, match="booleans"):
        mcnemar([1, 0], [0, 1])
