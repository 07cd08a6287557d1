"""Paired comparisons of methods by sign flips: one test of a ratio of means, its intervals, and
a simultaneous band over many comparisons.

Every method of a sweep runs on the same networks, so two methods are compared on pairs
``(x_i, y_i)``, one per network ``i``: their values of one measure (a time, a rate, a
deviation; non-negative numbers). The effect is the **ratio of means** ``R = sum(x) / sum(y)``;
``R > c`` is the same statement as ``mean(x - c y) > 0``, so one ratio answers every question
the report asks (``c = 1``: which is larger; ``c = 1.25``: within 25%; ``c = 0.75``: at least
75% of). Nothing here reads files, draws or prints.

The test
--------
The paired permutation test (Fisher's sign-flip test) of ``mean(x - c y)``: under the null the
differences ``z_i = x_i - c y_i`` are as likely to have either sign, so flipping the signs of
any subset of networks gives an equally likely data set. The p-value of "``R > c`` is shown" is
the share of flips whose flipped sum is at least the observed one, which is the share of
network subsets ``S`` (those flipped) with ``sum_S x <= c sum_S y``: the share of **subset
ratios** ``R_S = sum_S x / sum_S y`` at or below ``c`` (Hartigan 1969, for means). So one sorted
list of subset ratios gives the p-value at every ``c`` and the interval at every level, exactly:
"``R > c`` shown at level ``a``" is "``c`` below the lower end of the ``1 - 2a`` interval".
The statistic is the mean difference; its studentised form (the t-statistic) gives the same
p-values, because every flip keeps ``sum z^2``.

The flips are shared by every comparison of a study (:class:`SignFlips`): one row per flip, one
column per network, so two comparisons on the same networks are resampled together. Up to
:data:`EXACT_MAX` networks every one of the ``2^n`` flips is enumerated (an exact test); beyond,
the identity and :data:`RESAMPLES` random flips, drawn per network from
``SeedSequence(SEED, spawn_key=(repetition, network_seed))``, so that a network's flips do not
depend on which other networks, methods or models a table holds. The p-value counts the
identity, so it is never below ``1 / flips`` and the Monte Carlo test keeps its level (Phipson &
Smyth 2010). The test is exact when each network's difference is symmetric about its mean (the
flips are then exchangeable), and asymptotically exact for the mean whatever the shape (the flip
variance of the mean is ``sum z^2 / n^2``, which is its variance when the mean is 0): no
normality check and no second test to agree with.

The band
--------
:func:`max_t_band`: a simultaneous band for many comparisons at once (e.g. one pair at every k,
or several rivals at every k), from the same flips: max-t (Westfall & Young 1993). Each
comparison's statistic is ``tau = sum(x - r y) / ||x - r y||``, the self-normalised sum (a
monotone function of the t-statistic); its flips are taken on the centred residuals ``x - R y``,
where every flip has variance 1, so comparisons of different scales weigh alike. The critical
value ``q`` is the ``level`` quantile of the largest ``|tau|`` over the comparisons on each flip,
so it knows how the comparisons move together on the same networks, and comparison ``j``'s band
is every ``r`` with ``|tau_j(r)| <= q`` (a Fieller-type set: a ratio's band is not symmetric).
The band covers every true ratio at once with probability about ``level`` (measured on
synthetic data in ``tests/experiments/test_paired.py``; at 10 and 30 networks it is within a few
tenths of a point of it): what it excludes anywhere is shown at familywise error about
``1 - level`` over every comparison and both directions together.
"""

import math
from dataclasses import dataclass, field
from itertools import product

import numpy as np

from .._errors import LeaderlabError

__all__ = ["SignFlips", "RatioTest", "ratio_test", "Band", "max_t_band", "networks_needed", "RESAMPLES",
           "EXACT_MAX", "SEED", "POWER"]

#: Random flips beside the identity when the networks are too many to enumerate every flip.
RESAMPLES = 9_999
#: Up to this many networks every one of the 2^n flips is enumerated (an exact test).
EXACT_MAX = 13
#: The root seed of the random flips.
SEED = 20240501
#: The power at which :func:`networks_needed` plans.
POWER = 0.8


class SignFlips:
    """The sign flips shared by every comparison of a study.

    Parameters
    ----------
    keys : sequence of tuple of int
        One key per network, ``(repetition, network_seed)``; its flips are drawn from it.
    resamples : int
        Random flips beside the identity when ``2 ** len(keys) > resamples + 1``.
    seed : int
        Root seed of the random flips.

    Attributes
    ----------
    keys : list of tuple
        The networks, one column each.
    subsets : ndarray of float64, shape (flips, networks)
        1 where the flip changes the sign of that network's difference; row 0 is the identity.
    signs : ndarray of float64
        ``1 - 2 subsets``.
    exact : bool
        Whether every flip is enumerated.
    """

    def __init__(self, keys, *, resamples=RESAMPLES, seed=SEED):
        self.keys = [tuple(int(v) for v in k) for k in keys]
        self.column = {k: j for j, k in enumerate(self.keys)}
        n = len(self.keys)
        self.exact = n <= EXACT_MAX and 2 ** n <= resamples + 1
        if self.exact:
            # Row 0 (no network flipped) is the identity.
            self.subsets = np.array(list(product((0.0, 1.0), repeat=n)), dtype=float).reshape(2 ** n, n)
        else:
            cols = [np.random.default_rng(np.random.SeedSequence(seed, spawn_key=k)).integers(0, 2, resamples)
                    for k in self.keys]
            self.subsets = np.vstack([np.zeros((1, n)), np.column_stack(cols).astype(float)])
        self.signs = 1.0 - 2.0 * self.subsets
        self.resamples = self.subsets.shape[0] - 1
        self.seed = seed

    @property
    def flips(self):
        """How many flips (the identity included)."""
        return self.subsets.shape[0]

    def columns(self, keys):
        """The columns of ``keys`` (networks absent from the flips are an error)."""
        try:
            return np.array([self.column[tuple(int(v) for v in k)] for k in keys], dtype=np.intp)
        except KeyError as exc:
            raise LeaderlabError(f"network {exc.args[0]} has no sign flips in this study") from None

    def describe(self):
        """One phrase: how many flips, and how they were made."""
        n = len(self.keys)
        if self.exact:
            return f"all {self.flips:,} sign flips of {n} networks (exact)"
        return (f"the identity and {self.resamples:,} random sign flips of {n} networks (seed {self.seed}, "
                "drawn per network)")


def _sub(flips, columns, name):
    if columns is None:
        return getattr(flips, name)
    if len(columns) == len(flips.keys) and np.array_equal(columns, np.arange(len(flips.keys))):
        return getattr(flips, name)
    return getattr(flips, name)[:, columns]


@dataclass(frozen=True, eq=False)
class RatioTest:
    """The sign-flip test of ``R = sum(x) / sum(y)`` on paired values (:func:`ratio_test`).

    ``p_above(c)`` is the p-value of "``R > c`` is shown", ``p_below(c)`` of "``R < c``";
    ``lower(a)`` / ``upper(a)`` the one-sided bounds at level ``a`` (``R > c`` is shown at level
    ``a`` exactly when ``c < lower(a)``), ``interval(a)`` the ``1 - 2a`` interval. ``n`` pairs,
    ``flips`` flips (``exact``: every one enumerated).
    """

    n: int
    ratio: float
    flips: int
    exact: bool
    sorted_ratios: np.ndarray = field(repr=False)
    low_ties: int = 0
    high_ties: int = 0

    def p_above(self, c):
        """P-value of "``R > c``": the share of flips with a subset ratio at or below ``c``."""
        if self.n == 0:
            return 1.0
        return (self.low_ties + int(np.searchsorted(self.sorted_ratios, c, side="right"))) / self.flips

    def p_below(self, c):
        """P-value of "``R < c``": the share of flips with a subset ratio at or above ``c``."""
        if self.n == 0:
            return 1.0
        v = self.sorted_ratios
        return (self.high_ties + int(v.size - np.searchsorted(v, c, side="left"))) / self.flips

    def shown_above(self, c, level):
        """Whether ``R > c`` is shown at one-sided level ``level``."""
        return self.p_above(c) <= level * (1 + 1e-12)

    def shown_below(self, c, level):
        """Whether ``R < c`` is shown at one-sided level ``level``."""
        return self.p_below(c) <= level * (1 + 1e-12)

    def _allowed(self, level, ties):
        return int(math.floor(level * self.flips * (1 + 1e-12))) - ties

    def lower(self, level):
        """The lower bound at one-sided level ``level`` (``-inf`` when nothing can be shown)."""
        m = self._allowed(level, self.low_ties)
        v = self.sorted_ratios
        if self.n == 0 or m < 0:
            return -math.inf
        return float(v[m]) if m < v.size else math.inf

    def upper(self, level):
        """The upper bound at one-sided level ``level`` (``inf`` when nothing can be shown)."""
        m = self._allowed(level, self.high_ties)
        v = self.sorted_ratios
        if self.n == 0 or m < 0:
            return math.inf
        return float(v[v.size - 1 - m]) if m < v.size else -math.inf

    def interval(self, level):
        """``(lower(level), upper(level))``: the two-sided ``1 - 2 level`` interval."""
        return self.lower(level), self.upper(level)


def ratio_test(x, y, flips, columns=None):
    """The sign-flip test of the ratio of means of paired non-negative values (module notes).

    Parameters
    ----------
    x, y : array_like
        Paired values, one per network, in the order of ``columns``.
    flips : SignFlips
        The study's flips.
    columns : array of int, optional
        The flips' columns of the pairs' networks (default: every column, in order).

    Returns
    -------
    RatioTest

    Examples
    --------
    Ten networks where x is about 10% above y: shown above 1 at the 5% level, not above 1.2.

    >>> import numpy as np
    >>> y = np.array([10.0, 12, 9, 11, 10, 13, 8, 10, 11, 12])
    >>> x = 1.1 * y + np.array([0.3, -0.2, 0.1, -0.4, 0.25, -0.1, 0.05, 0.2, -0.15, -0.05])
    >>> t = ratio_test(x, y, SignFlips([(r, r) for r in range(10)]))
    >>> round(t.ratio, 3), t.flips, t.shown_above(1.0, 0.05), t.shown_above(1.2, 0.05)
    (1.1, 1024, True, False)
    >>> lo, hi = t.interval(0.05)
    >>> bool(1.0 < lo < t.ratio < hi < 1.2)
    True
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise LeaderlabError(f"ratio_test: x and y must be paired 1-d arrays, got shapes {x.shape} and {y.shape}")
    if (y < 0).any() or not np.isfinite(x).all() or not np.isfinite(y).all():
        raise LeaderlabError("ratio_test: y must be non-negative and every value finite")
    n = int(x.size)
    sy_all = float(y.sum())
    ratio = float(x.sum()) / sy_all if sy_all > 0 else math.nan
    if n == 0:
        return RatioTest(n=0, ratio=math.nan, flips=flips.flips, exact=flips.exact, sorted_ratios=np.zeros(0))
    S = _sub(flips, columns, "subsets")
    # Two matrix-vector products, not one product with two columns: identical x and y then give
    # bitwise identical sums, so identical methods have every subset ratio exactly 1.
    sx, sy = S @ x, S @ y
    ok = sy > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        r = sx[ok] / sy[ok]
    # A subset with sum_S y = 0 (the identity, or only networks where y is 0) says sum_S x <= c sum_S y
    # for every c when sum_S x <= 0, and >= for every c when sum_S x >= 0.
    low = int(np.count_nonzero(~ok & (sx <= 0)))
    high = int(np.count_nonzero(~ok & (sx >= 0)))
    return RatioTest(n=n, ratio=ratio, flips=flips.flips, exact=flips.exact, sorted_ratios=np.sort(r),
                     low_ties=low, high_ties=high)


@dataclass(frozen=True)
class Band:
    """A simultaneous band (:func:`max_t_band`): ``low[j], high[j]`` for comparison ``j``; the
    critical value ``q`` of the largest ``|tau|``; its ``level``; how many comparisons."""

    low: np.ndarray
    high: np.ndarray
    q: float
    level: float
    comparisons: int

    def to_dict(self):
        return {"low": self.low.tolist(), "high": self.high.tolist(), "q": self.q, "level": self.level,
                "comparisons": self.comparisons}


def _t_scale(q, n):
    """``|tau| <= q`` as ``|t| <= q_t`` for n pairs (``tau = sqrt(n) t / sqrt(n - 1 + t^2)``)."""
    n = np.asarray(n, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(q * q < n, q * np.sqrt(np.maximum(n - 1, 0)) / np.sqrt(np.maximum(n - q * q, 1e-300)),
                        np.inf)


def _tau_set(sx, sy, sxx, syy, sxy, q):
    """Every r >= 0 with ``(sum x - r sum y)^2 <= q^2 sum (x - r y)^2``."""
    a = sy * sy - q * q * syy
    b = -2.0 * (sx * sy - q * q * sxy)
    c = sx * sx - q * q * sxx
    if a <= 0:
        return 0.0, math.inf
    root = math.sqrt(max(b * b - 4 * a * c, 0.0))
    # A ratio of non-negative means is not negative: the set is cut at 0.
    return max((-b - root) / (2 * a), 0.0), (-b + root) / (2 * a)


def max_t_band(pairs, flips, *, level=0.95):
    """A simultaneous ``level`` band for the ratios of means of several paired comparisons.

    Parameters
    ----------
    pairs : sequence of (x, y, columns)
        Each comparison's paired non-negative values and the flips' columns of their networks
        (None: every column, in order).
    flips : SignFlips
        The study's flips, the same for every comparison (module notes).
    level : float
        Simultaneous coverage.

    Returns
    -------
    Band
        Comparison ``j``'s band is every ratio ``r >= 0`` with ``|sum(x - r y)| <= q ||x - r y||``:
        ``[r, r]`` when ``x = r y`` exactly on two or more pairs, ``[0, inf)`` when unbounded
        (``sum(y)`` not away from 0 at this level, or a single pair), NaN without pairs.

    Examples
    --------
    Three comparisons on the same ten networks; the band is wider than one comparison's own.

    >>> import numpy as np
    >>> y = np.array([10.0, 12, 9, 11, 10, 13, 8, 10, 11, 12])
    >>> e = np.array([0.3, -0.2, 0.1, -0.4, 0.25, -0.1, 0.05, 0.2, -0.15, -0.05])
    >>> flips = SignFlips([(r, r) for r in range(10)])
    >>> band = max_t_band([(f * y + e, y, None) for f in (0.9, 1.0, 1.1)], flips)
    >>> one = max_t_band([(0.9 * y + e, y, None)], flips)
    >>> bool(band.q > one.q and band.low[0] < one.low[0] and one.high[0] < band.high[0])
    True
    >>> [bool(lo < f < hi) for lo, hi, f in zip(band.low, band.high, (0.9, 1.0, 1.1))]
    [True, True, True]
    """
    m = len(pairs)
    n_net = len(flips.keys)
    E = np.zeros((n_net, m))
    stats = np.full((m, 6), np.nan)  # n, Sx, Sy, Sxx, Syy, Sxy
    live = np.zeros(m, dtype=bool)
    for j, (x, y, cols) in enumerate(pairs):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.size == 0:
            continue
        cols = np.arange(n_net) if cols is None else np.asarray(cols, dtype=np.intp)
        sx, sy = float(x.sum()), float(y.sum())
        stats[j] = (x.size, sx, sy, float(x @ x), float(y @ y), float(x @ y))
        if sy <= 0 or x.size < 2:
            # One pair is always "x = r y exactly": it says nothing about the ratio of means.
            continue
        e = x - (sx / sy) * y
        norm = float(np.sqrt(e @ e))
        if norm > 0:
            E[cols, j] = e / norm
            live[j] = True
    q = 0.0
    if live.any():
        worst = np.sort(np.abs(flips.signs @ E[:, live]).max(axis=1))
        # The smallest q with at most (1 - level) of the flips above it.
        q = float(worst[min(int(math.ceil(level * worst.size * (1 - 1e-12))), worst.size) - 1])
    low, high = np.full(m, np.nan), np.full(m, np.nan)
    for j in range(m):
        n, sx, sy, sxx, syy, sxy = stats[j]
        if not np.isfinite(n):
            continue
        if n < 2:
            low[j], high[j] = 0.0, math.inf
        elif not live[j]:
            low[j] = high[j] = sx / sy if sy > 0 else math.nan
        else:
            low[j], high[j] = _tau_set(sx, sy, sxx, syy, sxy, q)
    return Band(low=low, high=high, q=q, level=level, comparisons=m)


def networks_needed(x, y, c, q, *, power=POWER):
    """About how many networks would show ``R`` away from ``c`` on the side of the observed
    ratio with probability ``power``, at the band's critical value ``q`` (of ``|tau|``), taking
    the observed ``mean(x - c y)`` and its standard deviation as the truth:
    ``n = ((q_t(n) + z_power) sd / |mean|)^2``, with ``q_t(n)`` the critical value on the t scale
    at n pairs. ``inf`` when the mean is 0; a planning figure, not a promise.

    >>> import numpy as np
    >>> z = np.array([1.0, -0.5, 0.8, 0.2, -0.1, 0.6, 0.3, -0.4, 0.9, 0.1])
    >>> round(networks_needed(z, np.zeros(10), 1.0, 2.0))
    29
    """
    from scipy import stats

    z = np.asarray(x, dtype=float) - c * np.asarray(y, dtype=float)
    if z.size < 2:
        return math.inf
    mean, sd = float(z.mean()), float(z.std(ddof=1))
    if mean == 0 or not np.isfinite(q):
        return math.inf
    if sd == 0:
        return float(z.size)
    zp = float(stats.norm.ppf(power))
    n = ((q + zp) * sd / mean) ** 2
    for _ in range(20):  # q_t(n) falls towards q as n grows: a few steps settle it
        n_next = ((float(_t_scale(q, max(n, q * q + 1.0))) + zp) * sd / mean) ** 2
        if abs(n_next - n) <= 1e-9 * n:
            break
        n = n_next
    return float(n)
