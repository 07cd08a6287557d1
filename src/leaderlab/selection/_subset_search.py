"""Search over k-subsets: "huge random selection" (sampled) and the exhaustive optimum.

Subsets are numbered 0..C(n, k)-1 in lexicographic order of their sorted elements. A rank is
unranked by walking the positions: at position j, element x is skipped over as long as the rank
is at least the number of subsets that put x there, C(n - 1 - x, k - 1 - j). With the prefix sums
of those counts this is one binary search per position, vectorised over many ranks in int64 when
the counts fit, and in Python integers otherwise (C(100, 50) ~ 1e29 does not fit in 64 bits).

Scoring many subsets is made fast without changing the answer:

1. a cheap upper bound on every subset's rate, the Rayleigh quotient of a few fixed smooth test
   vectors zeroed on the leaders (``lambda_min(L_FF) <= x^T L_FF x / x^T x`` for any x), orders
   the subsets from most to least promising and ends the search once the bound is below the
   best rate found (every remaining subset is then certainly worse);
2. a subset that passes is rejected when the Cholesky factorisation of ``L_FF - s I`` fails at a
   shift s just below the best rate so far: that proves ``lambda_min(L_FF) < best`` in O(n^3 / 3)
   without an eigenvalue computation;
3. only the few that survive get their eigenvalue, by the same function a plain search uses.

Both the pruned and the plain search return the maximum rate with the tie rule of
:mod:`leaderlab.selection._scoring`: among sets within ``tie_tol`` of the best, the lexicographically
smallest. The rule does not depend on the order the sets are visited in, so pruning and
reordering cannot change the pick.

Another objective (``objective=``, a name from :mod:`leaderlab.selection._objectives`) is searched
over the same sets (the same draws for a seed) by :func:`search_subsets_objective`: every set
scored by the objective, the same tie rule on the objective's gains; the bounds and the Cholesky
test are the rate's alone.
"""

import bisect
import functools
import math
import time

import numpy as np

from .._jit import njit
from .._declare import Boolean, Interval
from .._errors import LeaderlabError
from .._paper import HUGE_RANDOM_SAMPLES
from ..network._validation import check_memory
from ._greedy import greedy_leaders
from ._large_search import MAX_SECONDS_OPTION, SearchResult, check_budget, deadline_of, huge_random_large
from ._objectives import OBJECTIVE_OPTION, oriented_scorer
from ._registry import PAPER, register_method
from ._scoring import (
    CHOLESKY_RTOL,
    RayleighBounds,
    check_dense_size,
    dense_laplacian,
    exact_rate,
    matrix_scale,
    single_threaded,
    tie_tol,
)

__all__ = [
    "unrank",
    "draw_ranks",
    "search_subsets",
    "search_subsets_plain",
    "search_subsets_objective",
    "huge_random_leaders",
    "huge_random",
    "exhaustive_leaders",
]

MAX_N = 2000
# Ranks are unranked in chunks of this many, so exhaustive search runs in bounded memory.
CHUNK = 1 << 15
_INT64_SAFE = 1 << 62
# Ranks beyond int64 are held as two 62-bit limbs (hi, lo), exact up to 2^124 > C(125, 62).
_LIMB_BITS = 62
_BOUND_VECTORS = 40
_BOUNDS_PAY = 12
_LIMB = 1 << _LIMB_BITS
_LIMB_MAX_TOTAL = 1 << (2 * _LIMB_BITS)
#: ``exhaustive``'s ``max_sets`` and ``huge_random``'s ``samples`` are work budgets
#: (``_registry.WORK_DAY``), not limits of the search: on the paper's network the pruned search
#: took 2.4 us per set (all 3.9 million sets of k = 4, load 4.5) and huge random 7.4 us per draw
#: (k = 10), so 10**10 sets are about 6.5 hours and 10**9 draws about 2 hours. The draws are
#: also held in memory (:func:`_rank_chunks`: 8 to 16 bytes each, and their unique copy),
#: checked against the machine before drawing.
MAX_SETS = 10**10
MAX_SAMPLES = 10**9


def _to_limbs(v):
    return v >> _LIMB_BITS, v & (_LIMB - 1)


_INT64_MAX = (1 << 63) - 1


@njit(nogil=True)
def _pascal_saturated(n, k, cap):
    """C(a, b) for a <= n, b <= k by Pascal's rule, int64, every entry at or above ``cap``
    stored as ``cap`` (the entries below it are exact: they are sums of exact smaller ones)."""
    out = np.zeros((n + 1, k + 1), dtype=np.int64)
    for a in range(n + 1):
        out[a, 0] = 1
        for b in range(1, min(a, k) + 1):
            x = out[a - 1, b - 1]
            y = out[a - 1, b]
            out[a, b] = cap if x >= cap - y else x + y
    return out


@functools.lru_cache(maxsize=256)
def _comb_saturated(n, k):
    """C(a, b) for a <= n, b <= k, int64, saturated at 2^63 - 1: an unranking walk compares a
    rank below 2^63 - 1 with these counts (a larger count compares the same) and subtracts only
    counts below the rank (exact)."""
    return _pascal_saturated(n, k, _INT64_MAX)


@njit(nogil=True)
def _unrank_int64(ranks, n, k, comb):
    m = ranks.size
    out = np.empty((m, k), dtype=np.int64)
    for i in range(m):
        r = ranks[i]
        x = 0
        for j in range(k):
            while True:
                c = comb[n - 1 - x, k - 1 - j]
                if r < c:  # rank < count: element j is x
                    out[i, j] = x
                    x += 1
                    break
                r -= c
                x += 1
    return out


@functools.lru_cache(maxsize=256)
def _comb_limbs(n, k):
    """C(a, b) for a <= n, b <= k as two limb tables (hi, lo), int64; a high limb of 2^63 or
    more is stored as 2^63 - 1 (such a count is above every rank an unranking compares it
    with, and is never subtracted)."""
    hi = np.zeros((n + 1, k + 1), dtype=np.int64)
    lo = np.zeros((n + 1, k + 1), dtype=np.int64)
    for a in range(n + 1):
        for b in range(min(a, k) + 1):
            h, lo[a, b] = _to_limbs(math.comb(a, b))
            hi[a, b] = min(h, _INT64_MAX)
    return hi, lo


@njit(nogil=True)
def _unrank_limbs(r_hi, r_lo, n, k, c_hi, c_lo):
    limb = np.int64(1) << np.int64(62)
    m = r_hi.size
    out = np.empty((m, k), dtype=np.int64)
    for i in range(m):
        hi, lo = r_hi[i], r_lo[i]
        x = 0
        for j in range(k):
            while True:
                ch, cl = c_hi[n - 1 - x, k - 1 - j], c_lo[n - 1 - x, k - 1 - j]
                # rank < count: element j is x
                if hi < ch or (hi == ch and lo < cl):
                    out[i, j] = x
                    x += 1
                    break
                hi -= ch
                lo -= cl
                if lo < 0:
                    lo += limb
                    hi -= 1
                x += 1
    return out


def _draw_limbs(total, samples, rng):
    """``samples`` uniform ranks in ``0..total - 1`` as an (samples, 2) limb array, for
    ``2^63 <= total <= 2^124``: rejection sampling on (hi, lo) with hi below the next power of
    two of total's high limb, so each draw is accepted with probability > 1/2."""
    t_hi, t_lo = _to_limbs(total)
    hi_bound = 1 << int(t_hi).bit_length()
    out_hi, out_lo, have = [], [], 0
    while have < samples:
        want = 2 * (samples - have) + 16
        hi = rng.integers(0, hi_bound, size=want, dtype=np.int64)
        lo = rng.integers(0, _LIMB, size=want, dtype=np.int64)
        ok = (hi < t_hi) | ((hi == t_hi) & (lo < t_lo))
        out_hi.append(hi[ok])
        out_lo.append(lo[ok])
        have += int(ok.sum())
    return np.column_stack([np.concatenate(out_hi)[:samples], np.concatenate(out_lo)[:samples]])


def _prefix_counts(n, k):
    """P[j][x] = number of subsets whose element at position j is < x given the previous element
    is before 0, i.e. sum_{y < x} C(n - 1 - y, k - 1 - j), for x = 0..n (Python ints)."""
    out = []
    for j in range(k):
        acc, row = 0, [0]
        for y in range(n):
            acc += math.comb(n - 1 - y, k - 1 - j)
            row.append(acc)
        out.append(row)
    return out


def unrank(ranks, n, k):
    """The subsets of the given lexicographic ranks, as a (len(ranks), k) int64 array.

    Parameters
    ----------
    ranks : sequence of int
        Ranks in ``0..C(n, k) - 1`` (Python ints of any size, or an int64 array).

    Examples
    --------
    >>> unrank([0, 1, 9], 5, 3).tolist()
    [[0, 1, 2], [0, 1, 3], [2, 3, 4]]
    """
    if isinstance(ranks, np.ndarray) and ranks.ndim == 2:  # (m, 2) limbs from _draw_limbs
        c_hi, c_lo = _comb_limbs(n, k)
        return _unrank_limbs(np.ascontiguousarray(ranks[:, 0]), np.ascontiguousarray(ranks[:, 1]),
                             n, k, c_hi, c_lo)
    total = math.comb(n, k)
    m = len(ranks)
    out = np.empty((m, k), dtype=np.int64)
    if m == 0:
        return out
    if total <= _INT64_MAX:
        r = np.asarray(ranks, dtype=np.int64)
        if r.min() < 0 or r.max() >= total:
            raise LeaderlabError(f"ranks must be in 0..{total - 1}")
        return _unrank_int64(np.ascontiguousarray(r), n, k, _comb_saturated(n, k))
    prefix = _prefix_counts(n, k)
    for i, rank in enumerate(ranks):
        rank = int(rank)
        if not 0 <= rank < total:
            raise LeaderlabError(f"ranks must be in 0..{total - 1}")
        lo = 0
        for j in range(k):
            p = prefix[j]
            base = p[lo]
            x = bisect.bisect_right(p, rank + base) - 1
            rank -= p[x] - base
            out[i, j] = x
            lo = x + 1
    return out


def draw_ranks(total, samples, rng):
    """``samples`` independent uniform integers in ``0..total - 1`` (``total`` a Python int).

    Uses ``rng.integers`` when ``total`` fits in int64; above, rejection sampling on random bytes
    (each draw accepted with probability > 1/2), so the result is exactly uniform.
    """
    if total < 2**63:
        return rng.integers(0, total, size=samples, dtype=np.int64)
    if total <= _LIMB_MAX_TOTAL:
        return [(int(h) << _LIMB_BITS) | int(lo) for h, lo in _draw_limbs(total, samples, rng)]
    bits = total.bit_length()
    nbytes = (bits + 7) // 8
    out = []
    while len(out) < samples:
        v = int.from_bytes(rng.bytes(nbytes), "little") >> (8 * nbytes - bits)
        if v < total:
            out.append(v)
    return out


def _rank_chunks(total, rng, samples):
    """Yield rank chunks: every rank when total <= samples, else the unique sampled ranks."""
    if samples is None or total <= samples:
        for start in range(0, total, CHUNK):
            yield np.arange(start, min(total, start + CHUNK), dtype=np.int64)
        return
    if 2**63 <= total <= _LIMB_MAX_TOTAL:  # the same draws as draw_ranks, kept as limbs
        ranks = _draw_limbs(total, samples, rng)
    else:
        ranks = draw_ranks(total, samples, rng)
    # Duplicate draws score the same set twice and cannot change the pick.
    if isinstance(ranks, np.ndarray):
        # Sorted by value: limb rows sort as (hi, lo), which is numeric order.
        ranks = np.unique(ranks, axis=0) if ranks.ndim == 2 else np.unique(ranks)
    else:
        ranks = sorted(set(ranks))
    for start in range(0, len(ranks), CHUNK):
        yield ranks[start:start + CHUNK]


@njit(nogil=True, fastmath={"reassoc", "contract"})
def _is_above(dense, f, shift, work):
    """True when ``dense[f][:, f] - shift I`` is positive definite (its Cholesky factorisation
    succeeds): the test :func:`leaderlab.selection._scoring.is_above` makes with LAPACK,
    compiled for the thousands of sets a search tests. Row by row (``L L^T``, each row's
    entries read from ``dense`` only when it is reached), stopping at the first pivot that is
    not positive: a matrix that is not positive definite usually fails within its first rows
    (see :func:`_next_candidate`), so it costs little more than those rows. Any order of the
    inner products' sums keeps the factorisation backward stable (they are reassociated, to be
    vectorised), so a failure at ``shift`` means ``lambda_min < shift + O(m eps ||A||)``, far
    inside the margin the callers leave (``CHOLESKY_RTOL``)."""
    m = f.size
    low = work[: m * m].reshape(m, m)
    for i in range(m):
        row = dense[f[i]]
        for j in range(i + 1):
            s = row[f[j]]
            for p in range(j):
                s -= low[i, p] * low[j, p]
            if j < i:
                low[i, j] = s / low[j, j]
            else:
                s -= shift
                if not s > 0.0:
                    return False
                low[i, i] = np.sqrt(s)
    return True


@njit(nogil=True)
def _next_candidate(dense, subsets, start, threshold, ub, by_degree, work):
    """``(i, below)``: the first set from ``start`` on that is not proved below ``threshold``;
    ``below`` when the sets' bounds ``ub`` (sorted, descending) prove every set from ``i`` on
    below it. ``i`` is the number of sets when none is left.

    A set is proved below by a follower whose diagonal ``L_ii`` (its weighted degree, the
    Rayleigh quotient of ``e_i``) is at most the threshold, else by a failed Cholesky test. The
    followers enter the factorisation by increasing degree (``order``): a permutation, which
    changes nothing about positive definiteness, but the factorisation of a matrix that is not
    positive definite then fails within its first few rows (the weakly connected followers
    come first) instead of near its end. ``by_degree`` must be a permutation of the nodes."""
    n = dense.shape[0]
    k = subsets.shape[1]
    mask = np.ones(n, np.bool_)
    f = np.empty(n - k, np.int64)
    for i in range(start, subsets.shape[0]):
        if ub is not None and ub[i] < threshold:
            return i, True
        if threshold > 0:
            for j in range(k):
                mask[subsets[i, j]] = False
            q = 0
            for v in by_degree:
                if mask[v]:
                    f[q] = v
                    q += 1
            for j in range(k):
                mask[subsets[i, j]] = True
            # By increasing diagonal: the first follower has the smallest.
            if q > 0 and dense[f[0], f[0]] <= threshold:
                continue
            if not _is_above(dense, f[:q], threshold, work):
                continue  # lambda_min <= threshold: certainly below the best
        return i, False
    return subsets.shape[0], False


class _Best:
    """The running maximum and every set within the tie tolerance of it."""

    def __init__(self, tol):
        self.tol = tol
        self.rate = -np.inf
        self.near = {}

    def offer(self, subset, rate):
        if rate > self.rate:
            self.rate = rate
            self.near = {s: r for s, r in self.near.items() if r >= rate - self.tol}
        if rate >= self.rate - self.tol:
            self.near[tuple(int(v) for v in subset)] = rate

    def pick(self):
        return np.array(min(self.near), dtype=np.int64), self.rate


@single_threaded
def search_subsets(net, chunks, k, *, prune=True, incumbent=None, deadline=None, stats=None):
    """The best leader set among the sets of the given rank chunks (see the module docstring).

    Returns ``(leaders, rate, n_eigenvalues)``; ``n_eigenvalues`` counts the eigenvalue
    computations that pruning did not avoid. With ``deadline`` (a ``time.perf_counter()``
    value) the search stops there with the best set so far; ``stats`` (a dict) then gets
    ``"stopped"`` (``"complete"`` or ``"max_seconds"``) and ``"scored"`` (sets looked at).
    """
    n = net.n
    tol = tie_tol(net)
    margin = CHOLESKY_RTOL * matrix_scale(net)
    best = _Best(tol)
    dense = dense_laplacian(net)
    comps = net.components
    ncomp = int(comps.max()) + 1
    # A set's bounds cost about (2 k + e) m flops for m test vectors and e edges among its k
    # leaders (e ~ k^2 times the density of L); a full Cholesky test (n-k)^3 / 3, but the
    # degree-ordered test of a set below the threshold stops early. Ordering by bound pays while
    # the bounds cost less than 1 / _BOUNDS_PAY of a full factorisation (measured on the
    # paper's networks: the switch is near k = 0.3 n).
    density = np.count_nonzero(dense) / max(n * n, 1)
    bound_cost = k * (2 + k * density) * (min(n, _BOUND_VECTORS) + 1)
    use_bounds = prune and bound_cost * _BOUNDS_PAY < (n - k) ** 3 / 3
    bounds = RayleighBounds(dense, m_max=_BOUND_VECTORS) if use_bounds else None
    work = np.empty((n - k) * (n - k) + n)
    by_degree = np.argsort(np.diagonal(dense), kind="stable").astype(np.int64)
    n_eig = 0
    stopped, scored = "complete", 0
    if incumbent is not None:
        best.offer(incumbent, exact_rate(net, incumbent))
        n_eig += 1
    for ranks in chunks:
        if deadline is not None and time.perf_counter() > deadline and np.isfinite(best.rate):
            stopped = "max_seconds"
            break
        subsets = unrank(ranks, n, k)
        scored += subsets.shape[0]
        if ncomp > 1:
            hit = np.zeros((subsets.shape[0], ncomp), dtype=bool)
            hit[np.arange(subsets.shape[0])[:, None], comps[subsets]] = True
            covered = hit.all(axis=1)
        else:
            covered = np.ones(subsets.shape[0], dtype=bool)
        if not covered.all():
            # A leaderless component: the rate is exactly 0. Ranks ascend within a chunk, so the
            # first such set is the lexicographically smallest, the only one the tie rule can keep.
            best.offer(subsets[np.argmin(covered)], 0.0)
        subsets = subsets[covered]
        if use_bounds and subsets.shape[0]:
            ub = bounds(subsets)
            order = np.argsort(-ub, kind="stable")
            subsets, ub = subsets[order], ub[order]
        i = 0
        while i < subsets.shape[0]:
            threshold = best.rate - tol - margin
            if prune and np.isfinite(best.rate):
                # The next set that neither its bound (sorted: every later set is below too) nor
                # a Cholesky test at the threshold proves below the best, compiled.
                i, below = _next_candidate(dense, subsets, i, threshold, ub if use_bounds else None,
                                           by_degree, work)
                if below or i == subsets.shape[0]:
                    break
            s = subsets[i]
            best.offer(s, exact_rate(net, s))
            n_eig += 1
            i += 1
            if deadline is not None and time.perf_counter() > deadline:
                stopped = "max_seconds"
                scored -= subsets.shape[0] - i
                break
        if stopped != "complete":
            break
    if stats is not None:
        stats.update(stopped=stopped, scored=scored)
    leaders, rate = best.pick()
    return leaders, rate, n_eig


def search_subsets_objective(net, chunks, k, objective, *, deadline=None, stats=None):
    """The best leader set for ``objective`` among the sets of the given rank chunks: every set
    scored, gains within the objective's tie tolerance tie, the lexicographically smallest set
    wins. Returns ``(leaders, score)``. ``deadline`` and ``stats`` as in :func:`search_subsets`
    (the search stops after the set being scored when the deadline passes)."""
    gain, tol = oriented_scorer(objective, net)
    best = _Best(tol)
    stopped, scored = "complete", 0
    for ranks in chunks:
        for s in unrank(ranks, net.n, k):
            best.offer(s, gain(s))
            scored += 1
            if deadline is not None and time.perf_counter() > deadline:
                stopped = "max_seconds"
                break
        if stopped != "complete":
            break
    if stats is not None:
        stats.update(stopped=stopped, scored=scored)
    leaders, value = best.pick()
    return leaders, value if gain(leaders) == value else -value


@single_threaded
def search_subsets_plain(net, chunks, k, *, eig=np.linalg.eigvalsh):
    """Reference search: one eigenvalue computation (``eig(L_FF)[0]`` by default, numpy's
    ``eigvalsh``) per set, the same tie rule. For tests and benchmarks."""
    best = _Best(tie_tol(net))

    def smallest(a):
        return eig(a)[0]

    for ranks in chunks:
        for s in unrank(ranks, net.n, k):
            best.offer(s, exact_rate(net, s, eig=smallest))
    return best.pick()


def _check(net, k, method):
    check_dense_size(net, method, MAX_N)


def _check_draws(options, *, n, ks):
    """The draws of huge_random fit in memory: ``samples`` ranks of 8 bytes (16 as two limbs
    above 2^63, about 100 as Python integers above 2^124) and their sorted unique copy."""
    samples = options["samples"]
    for k in ks or ():
        total = math.comb(n, k)
        if total > samples:
            each = 8 if total < 2**63 else 16 if total <= _LIMB_MAX_TOTAL else 100
            check_memory(2 * each * samples, f"huge_random's {samples} draws of C({n}, {k}) subsets")


def _check_huge_random(options, *, n, ks):
    """The draws fit in memory; above ``MAX_N`` nodes only the rate is scored (the sparse
    evaluator is the rate's)."""
    _check_draws(options, n=n, ks=ks)
    if n > MAX_N and options["objective"] != "rate":
        raise LeaderlabError(f"method 'huge_random' option objective == {options['objective']!r}: above "
                             f"{MAX_N} nodes (n == {n}) only objective 'rate' is scored (by sparse LOBPCG)")


@register_method(
    "huge_random",
    description="best of `samples` uniform k-subsets (all subsets when C(n,k) <= samples), pruned; "
    "above 2000 nodes scored by AMG-LOBPCG within max_seconds",
    source=PAPER + ": huge random selection",
    complexity="O(samples n^3) worst case; O(samples k^2 n) bounds + few O(n^3) checks; "
    "sparse: O(samples m) LOBPCG steps", max_n=None,
    options={"samples": [Interval(int, 1, MAX_SAMPLES)], "prune": [Boolean()],
             "objective": OBJECTIVE_OPTION, "max_seconds": MAX_SECONDS_OPTION},
    check=_check_huge_random)
def huge_random_leaders(net, k, *, rng, samples=HUGE_RANDOM_SAMPLES, prune=True, objective="rate",
                        max_seconds=None):
    """The paper's "huge random selection": the best of ``samples`` uniformly drawn k-subsets.

    Each draw is a uniform index in ``0..C(n, k) - 1`` (Python integers, exact for any n, k),
    unranked in lexicographic order; the subset of largest convergence rate is kept (ties: the
    lexicographically smallest). When ``C(n, k) <= samples`` every subset is scored, so the
    answer is the exact optimum. Above 2000 nodes (``MAX_N``) the rate of each draw is scored
    by AMG-preconditioned LOBPCG instead (:mod:`leaderlab.selection._large_search`).

    Parameters
    ----------
    samples : int
        Subsets drawn, 1 to 10**9 (:data:`MAX_SAMPLES`, a work budget; the draws must also fit
        in memory).
    prune : bool
        True (default): skip the sets that a bound or a Cholesky test proves worse than the best
        so far (the rate only). False: score every draw by an eigenvalue (same pick, slower).
    objective : str
        The registered objective to maximise (default ``"rate"``); any other is scored on every
        draw (the same draws for a seed), on networks of at most 2000 nodes.
    max_seconds : float or None
        Wall-time budget: the search stops with the best set so far (:func:`huge_random` says
        whether it did). None (default): no budget.

    Notes
    -----
    O(samples n^3) in the worst case; pruning (module docstring) computes only a few eigenvalues.
    Above ``MAX_N`` nodes the draws are scored by the certified sparse evaluator
    (:mod:`leaderlab.selection._large_search`).

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import path_network
    >>> huge_random_leaders(path_network(9), 3, rng=np.random.default_rng(0)).tolist()
    [1, 4, 7]
    """
    return _huge_random(net, k, rng, samples, prune, max_seconds, objective)[0]


def huge_random(net, k, *, samples=HUGE_RANDOM_SAMPLES, prune=True, max_seconds=None, seed=None):
    """``huge_random`` with what it did: a :class:`~leaderlab.selection._large_search.SearchResult`
    (the leaders, their certified rate, whether the draws were all scored or ``max_seconds``
    stopped the search, how many were scored).

    Parameters
    ----------
    net : Network
    k : int
    samples : int
        Draws (all k-subsets when there are fewer).
    prune : bool
        The dense search's bounds (``False``: an eigenvalue per draw; same pick).
    max_seconds : float or None
        Wall-time budget; None for none. Too small to score one set: ``LeaderlabError``.
    seed : None, int, SeedSequence or Generator

    Examples
    --------
    >>> from leaderlab import path_network
    >>> res = huge_random(path_network(9), 3, seed=0)
    >>> res.leaders.tolist(), res.stopped, res.path
    ([1, 4, 7], 'complete', 'dense')
    """
    from ..network._validation import check_k, check_network, check_seed
    from ..spectral._certified_rate import certified_rate
    from ._registry import check_method_options

    net = check_network(net)
    k = check_k(k, net.n)
    check_method_options("huge_random", {"samples": samples, "prune": prune, "max_seconds": max_seconds},
                         n=net.n, ks=[k])
    rng = check_seed(seed)
    t0 = time.perf_counter()
    leaders, result, stats = _huge_random(net, k, rng, samples, prune, max_seconds, "rate")
    if result is not None:
        return result
    return SearchResult(leaders, certified_rate(net, leaders), "huge_random", "dense", stats["stopped"],
                        stats["scored"], 0, time.perf_counter() - t0, max_seconds)


def _huge_random(net, k, rng, samples, prune, max_seconds, objective):
    """``(leaders, SearchResult or None, stats)``: the sparse search's result above ``MAX_N``
    nodes, else the dense search's leaders and stats (its rate is certified by the caller that
    wants it)."""
    max_seconds = check_budget(max_seconds, owner="method 'huge_random'")
    if net.n > MAX_N and objective != "rate":
        _check(net, k, "huge_random")
    t0 = time.perf_counter()
    chunks = _rank_chunks(math.comb(net.n, k), rng, samples)
    if net.n > MAX_N:
        res = huge_random_large(net, (unrank(r, net.n, k) for r in chunks), max_seconds=max_seconds)
        return res.leaders, res, None
    stats = {}
    deadline = deadline_of(max_seconds, t0)
    if objective != "rate":
        leaders = search_subsets_objective(net, chunks, k, objective, deadline=deadline, stats=stats)[0]
    else:
        leaders = search_subsets(net, chunks, k, prune=bool(prune), deadline=deadline, stats=stats)[0]
    return leaders, None, stats


@register_method(
    "exhaustive", description="exact optimum over all C(n,k) subsets (refuses above max_sets), pruned",
    source="reference optimum (beyond the paper)",
    complexity="O(C(n,k) k^2 n) bounds + pruned O(n^3) checks", max_n=MAX_N,
    options={"max_sets": [Interval(int, 1, MAX_SETS)], "prune": [Boolean()],
             "objective": OBJECTIVE_OPTION})
def exhaustive_leaders(net, k, *, rng, max_sets=10_000_000, prune=True, objective="rate"):
    """The exact optimum: the k-subset of largest convergence rate among all C(n, k).

    Ties go to the lexicographically smallest set. The greedy set is scored first, so that
    pruning bites from the start.

    Parameters
    ----------
    max_sets : int
        Refuse (``LeaderlabError``) when ``C(n, k) > max_sets``; 1 to 10**10 (:data:`MAX_SETS`,
        a work budget).
    prune : bool
        True (default): prune by bounds and Cholesky tests (the rate only; same pick).
    objective : str
        The registered objective to maximise (default ``"rate"``); any other is scored on every
        set, with the same tie rule.

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import ring_network
    >>> exhaustive_leaders(ring_network(12), 3, rng=np.random.default_rng(0)).tolist()
    [0, 4, 8]
    """
    _check(net, k, "exhaustive")
    total = math.comb(net.n, k)
    if total > max_sets:
        raise LeaderlabError(
            f"exhaustive search over C({net.n}, {k}) == {total:.3g} sets is above "
            f"max_sets == {max_sets:.3g}; raise max_sets or use huge_random, greedy or local_search"
        )
    if objective != "rate":
        return search_subsets_objective(net, _rank_chunks(total, rng, None), k, objective)[0]
    incumbent = greedy_leaders(net, k, rng=rng) if prune else None
    return search_subsets(net, _rank_chunks(total, rng, None), k, prune=bool(prune), incumbent=incumbent)[0]

