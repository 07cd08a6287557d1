"""The paired sign-flip test and the simultaneous band, against enumeration, scipy's t-test and
synthetic data with known answers."""

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from leaderlab.experiments._paired import (EXACT_MAX, RESAMPLES, SignFlips, max_t_band, networks_needed,
                                           ratio_test)

NOISE = np.array([0.3, -0.2, 0.1, -0.4, 0.25, -0.1, 0.05, 0.2, -0.15, -0.05])


def flips_for(n):
    return SignFlips([(r, 1000 + r) for r in range(n)])


def brute_p_above(x, y, c):
    """The p-value of 'sum(x) / sum(y) > c' by its definition: the share of all 2^n sign flips of
    z = x - c y whose flipped sum is at least the observed one."""
    z = x - c * y
    sums = [float(np.dot(s, z)) for s in itertools.product((1.0, -1.0), repeat=len(z))]
    return sum(v >= z.sum() - 1e-12 for v in sums) / len(sums)


def test_the_test_is_the_sign_flip_test_enumerated():
    rng = np.random.default_rng(1)
    y = rng.uniform(5, 15, 8)
    x = 1.05 * y + rng.normal(0, 0.6, 8)
    t = ratio_test(x, y, flips_for(8))
    assert t.exact and t.flips == 256 and t.ratio == pytest.approx(x.sum() / y.sum())
    for c in (0.9, 1.0, 1.03, 1.05, 1.08, 1.2):
        assert t.p_above(c) == pytest.approx(brute_p_above(x, y, c), abs=1e-12)
        assert t.p_below(c) == pytest.approx(brute_p_above(-x, -y, c), abs=1e-12)
    # The interval is the inversion of the test: shown above c exactly below its lower end.
    lo, hi = t.interval(0.05)
    assert t.shown_above(lo * (1 - 1e-9), 0.05) and not t.shown_above(lo * (1 + 1e-9), 0.05)
    assert t.shown_below(hi * (1 + 1e-9), 0.05) and not t.shown_below(hi * (1 - 1e-9), 0.05)
    assert lo < t.ratio < hi


def test_identical_values_decide_nothing_and_proportional_values_everything():
    y = 10 + NOISE
    t = ratio_test(y.copy(), y, flips_for(10))
    assert t.interval(0.05) == (1.0, 1.0) and not t.shown_above(1.0, 0.05) and not t.shown_below(1.0, 0.05)
    t = ratio_test(2 * y, y, flips_for(10))
    assert t.interval(0.05) == pytest.approx((2.0, 2.0)) and t.shown_above(1.99, 0.05)
    # No pairs: nothing shown.
    empty = ratio_test(np.zeros(0), np.zeros(0), flips_for(10))
    assert empty.n == 0 and empty.interval(0.05) == (-math.inf, math.inf)


def test_flips_are_exact_up_to_13_networks_then_seeded_per_network():
    assert flips_for(EXACT_MAX).exact and flips_for(EXACT_MAX).flips == 2 ** EXACT_MAX
    a, b = flips_for(20), flips_for(21)
    assert not a.exact and a.flips == RESAMPLES + 1 and not a.subsets[0].any()  # row 0: the identity
    # A network's flips are its own: adding a network leaves the others' columns as they were.
    assert np.array_equal(a.subsets, b.subsets[:, :20])
    assert np.array_equal(a.subsets, flips_for(20).subsets)
    assert abs(a.subsets[1:].mean() - 0.5) < 0.01


@pytest.mark.parametrize("n", [10, 30])
def test_size_at_a_true_null_is_the_nominal_level(n):
    # 2,000 seeded replicates of a true null (equal means, normal differences): each one-sided
    # 5% test rejects within 1.5 points of 5%.
    rng = np.random.default_rng(2024 + n)
    flips = flips_for(n)
    up = down = 0
    reps = 2000
    for _ in range(reps):
        y = 10 + rng.standard_normal(n)
        x = 10 + rng.standard_normal(n)
        t = ratio_test(x, y, flips)
        up += t.shown_above(1.0, 0.05)
        down += t.shown_below(1.0, 0.05)
    assert abs(up / reps - 0.05) <= 0.015 and abs(down / reps - 0.05) <= 0.015, (up / reps, down / reps)


def test_power_at_a_known_effect_matches_scipys_t_test():
    # Normal differences with mean 0.8 standard deviations, n = 10: the sign-flip test's power
    # against scipy's one-sided paired t-test on the same 2,000 replicates, and the t-test's
    # against the noncentral t (about 0.75).
    rng = np.random.default_rng(7)
    flips = flips_for(10)
    perm = ttest = 0
    reps = 2000
    for _ in range(reps):
        y = 10 + rng.standard_normal(10)
        x = y + 0.8 + rng.standard_normal(10)
        perm += ratio_test(x, y, flips).shown_above(1.0, 0.05)
        ttest += stats.ttest_rel(x, y, alternative="greater").pvalue <= 0.05
    nct = 1 - stats.nct.cdf(stats.t.ppf(0.95, 9), 9, 0.8 * math.sqrt(10))
    assert abs(ttest / reps - nct) <= 0.03
    assert abs(perm / reps - ttest / reps) <= 0.04, (perm / reps, ttest / reps)


def _correlated_cells(rng, n, cells=9, rho=0.7):
    """Nine cells (k = 1..9) on the same n networks: each network's difficulty is shared by both
    methods at every k; the true ratio of means goes from 0.9 to 1.1 across k."""
    net = rng.standard_normal((n, 1))
    mu = np.linspace(20, 8, cells)
    truth = np.linspace(0.9, 1.1, cells)
    ey = math.sqrt(rho) * net + math.sqrt(1 - rho) * rng.standard_normal((n, cells))
    ex = math.sqrt(rho) * net + math.sqrt(1 - rho) * rng.standard_normal((n, cells))
    return truth * mu * (1 + 0.15 * ex), mu * (1 + 0.15 * ey), truth


def _coverage(n, reps, seed):
    rng = np.random.default_rng(seed)
    flips = flips_for(n)
    hits = 0
    for _ in range(reps):
        x, y, truth = _correlated_cells(rng, n)
        band = max_t_band([(x[:, k], y[:, k], None) for k in range(x.shape[1])], flips)
        hits += bool(np.all((band.low <= truth) & (truth <= band.high)))
    return hits / reps


# A band of nominal coverage 95% covers in 1,000 replicates at least 95% minus two Monte Carlo
# standard errors (1.4 points) of the time, whatever the seed; "at least 95%" itself would hold
# for about half the seeds. Measured on 10,000 replicates: 94.8% at 10 networks, 94.6% at 30.
MC_ALLOWANCE = 2 * math.sqrt(0.95 * 0.05 / 1000)


def test_the_band_covers_the_true_curve_at_9_correlated_cells():
    assert _coverage(10, 1000, seed=0) >= 0.95 - MC_ALLOWANCE


@pytest.mark.slow
def test_the_band_covers_the_true_curve_with_random_flips():
    assert _coverage(30, 1000, seed=0) >= 0.95 - MC_ALLOWANCE


def test_the_band_is_the_max_t_set_and_widens_with_more_comparisons():
    rng = np.random.default_rng(3)
    flips = flips_for(10)
    x, y, _ = _correlated_cells(rng, 10)
    one = max_t_band([(x[:, 0], y[:, 0], None)], flips)
    # q is the 95% quantile of |tau| over the flips of the centred residuals ...
    e = x[:, 0] - x[:, 0].sum() / y[:, 0].sum() * y[:, 0]
    tau = np.sort(np.abs(flips.signs @ (e / np.linalg.norm(e))))
    assert one.q == tau[int(math.ceil(0.95 * tau.size)) - 1]
    # ... and the band's ends are where |tau(r)| = q.
    for r in (one.low[0], one.high[0]):
        z = x[:, 0] - r * y[:, 0]
        assert abs(z.sum()) / np.linalg.norm(z) == pytest.approx(one.q, rel=1e-9)
    nine = max_t_band([(x[:, k], y[:, k], None) for k in range(9)], flips)
    assert nine.q > one.q and nine.low[0] < one.low[0] and nine.high[0] > one.high[0]
    # Perfectly dependent comparisons (the same data twice) cost nothing.
    twice = max_t_band([(x[:, 0], y[:, 0], None)] * 2, flips)
    assert twice.q == one.q and twice.low[0] == one.low[0]


def test_band_of_degenerate_and_missing_comparisons():
    flips = flips_for(10)
    y = 10 + NOISE
    band = max_t_band([(y, y, None), (2 * y, y, None), (np.zeros(0), np.zeros(0), np.zeros(0, int)),
                       (1.1 * y + NOISE[::-1], y, None)], flips)
    assert (band.low[0], band.high[0]) == (1.0, 1.0)
    assert band.low[1] == pytest.approx(2.0) and band.high[1] == pytest.approx(2.0)
    assert np.isnan(band.low[2]) and band.low[3] < 1.1 < band.high[3]
    # One network is always "x = r y exactly" and says nothing: the band is unbounded, not the
    # point it would otherwise collapse to.
    one = max_t_band([(y[:1] * 1.01, y[:1], np.array([0])), (y, y, None)], flips)
    assert (one.low[0], one.high[0]) == (0.0, np.inf) and (one.low[1], one.high[1]) == (1.0, 1.0)
    # A comparison on a subset of the networks uses those networks' flips: the same as a study of
    # those networks alone.
    cols = np.arange(2, 10)
    sub = max_t_band([(1.1 * y[cols] + NOISE[cols], y[cols], cols)], flips)
    alone = max_t_band([(1.1 * y[cols] + NOISE[cols], y[cols], None)],
                       SignFlips([flips.keys[c] for c in cols]))
    assert sub.q == pytest.approx(alone.q, rel=1e-12)
    assert (sub.low[0], sub.high[0]) == pytest.approx((alone.low[0], alone.high[0]), rel=1e-9)


def test_networks_needed_is_the_normal_approximation_of_the_band():
    rng = np.random.default_rng(9)
    z = 0.3 + rng.standard_normal(10)
    n = networks_needed(z, np.zeros(10), 1.0, 2.5)
    q_t = 2.5 * math.sqrt(n - 1) / math.sqrt(n - 2.5 ** 2)
    assert n == pytest.approx(((q_t + stats.norm.ppf(0.8)) * z.std(ddof=1) / z.mean()) ** 2, rel=1e-6)
    assert networks_needed(np.ones(10), np.ones(10), 1.0, 2.5) == math.inf  # exactly on the threshold
