"""The statistics of a lift benchmark: how sure a success rate is, and whether two differ.

A lift either holds or it does not, so a method's lift success is a binomial proportion.
Watkins-Valls et al. 2019 (Table V) report it bare, over a handful of live grasps; with
tens of lifts per method a difference of ten points can be chance.  Two tools say how much
a benchmark's numbers carry:

* :func:`wilson_interval` - the Wilson score interval of a proportion (Wilson, "Probable
  inference, the law of succession, and statistical inference", JASA 22, 1927), which keeps
  its coverage near 0 % and 100 % where the normal approximation does not;
* :func:`mcnemar` - McNemar's test of two methods lifted on the same trials (McNemar, "Note
  on the sampling error of the difference between correlated proportions or percentages",
  Psychometrika 12, 1947), in its exact form: only the trials where the methods disagree
  tell them apart, and under the null hypothesis each of those goes either way with
  probability 1/2, a binomial test.

Both use :func:`scipy.stats.binomtest`.

>>> low, high = wilson_interval(8, 10)
>>> round(low, 3), round(high, 3)
(0.49, 0.943)
>>> test = mcnemar([True] * 10 + [False] * 2, [False] * 10 + [True] * 2)
>>> test.only_a, test.only_b, round(test.p_value, 4)
(10, 2, 0.0386)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError

__all__ = ["wilson_interval", "mcnemar", "McNemar"]


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple:
    """The Wilson score interval of a binomial proportion (Wilson 1927).

    Parameters
    ----------
    successes : int
        Successful trials, 0 to ``n``.
    n : int
        Trials, at least 1.
    confidence : float
        Confidence level, in (0, 1).

    Returns
    -------
    (low, high) : tuple of float
        The interval's ends, within [0, 1].

    Examples
    --------
    >>> [round(v, 3) for v in wilson_interval(0, 10)]
    [0.0, 0.278]
    """
    from scipy.stats import binomtest

    if not (isinstance(n, (int, np.integer)) and isinstance(successes, (int, np.integer))):
        raise InputError(f"successes and trials must be whole numbers; got {successes!r}, "
                         f"{n!r}")
    if n < 1 or not 0 <= successes <= n:
        raise InputError(f"need 0 <= successes <= trials and at least one trial; got "
                         f"{successes} of {n}")
    if not 0.0 < confidence < 1.0:
        raise InputError(f"confidence must lie strictly between 0 and 1; got {confidence}")
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=confidence,
                                                         method="wilson")
    return float(ci.low), float(ci.high)


@dataclass(frozen=True)
class McNemar:
    """McNemar's exact test of two methods on the same trials (McNemar 1947).

    Parameters
    ----------
    n : int
        Paired trials.
    only_a, only_b : int
        Trials only method ``a`` succeeded on, and only method ``b`` (the discordant pairs).
    p_value : float
        Exact two-sided p-value: a binomial test of ``only_a`` out of ``only_a + only_b`` at
        probability 1/2 (1 when the methods never disagree).
    """

    n: int
    only_a: int
    only_b: int
    p_value: float


def mcnemar(a, b) -> McNemar:
    """Compare two methods' paired outcomes with McNemar's exact test (McNemar 1947).

    Parameters
    ----------
    a, b : sequence of bool
        Outcomes of the two methods, one per trial, the same trials in the same order.

    Returns
    -------
    McNemar

    Examples
    --------
    >>> mcnemar([True, True, False], [True, True, False]).p_value
    1.0
    """
    from scipy.stats import binomtest

    a = np.asarray(a)
    b = np.asarray(b)
    if a.ndim != 1 or a.shape != b.shape:
        raise InputError(f"need two equally long 1-d sequences of paired outcomes; got "
                         f"shapes {a.shape} and {b.shape}")
    if a.size == 0:
        return McNemar(0, 0, 0, 1.0)
    if a.dtype != bool or b.dtype != bool:
        raise InputError(f"paired outcomes must be booleans; got {a.dtype} and {b.dtype}")
    only_a = int(np.count_nonzero(a & ~b))
    only_b = int(np.count_nonzero(b & ~a))
    discordant = only_a + only_b
    # with no disagreement there is no evidence of a difference at all
    p = 1.0 if discordant == 0 else float(binomtest(only_a, discordant, 0.5).pvalue)
    return McNemar(int(a.size), only_a, only_b, min(p, 1.0))
