"""Leaders chosen for robots with bodies: the limit's spacing, and the best rate among sets whose
rendezvous limit leaves room for every body.

With static leaders every follower's limit is a convex combination of the leaders' positions
(the network's ``positions``, metres), so the limit state packs the swarm together. Discs of
radius r can all sit at their limit positions only when no two of those positions, the leaders'
own included, are closer than 2 r: the test ``leaderlab.dynamics._physical.limit_feasible``
makes before a ``physical`` run. :func:`~leaderlab.selection._spacing.limit_spacing` is that closest distance (the ``spacing``
objective of :mod:`leaderlab.selection._objectives`), and :func:`feasible_rate_search` looks for
the best-rate leader set whose spacing is at least ``2 radius + margin``.

The search (a constrained local search by swaps of a leader for a follower, in the swap order
of ``local_search``) runs from each of two starts, the ascending greedy on the rate and the
ascending greedy on the spacing from the rate's first pick (and from ``restarts`` random
k-subsets, none by default):

1. *spread*: while the set is infeasible, take the swap of least *deficit* (the sum, over the
   pairs of limit positions closer than the threshold, of how much closer; then the largest
   spacing), while it improves, until the set is feasible or no swap improves it (no feasible
   set found from that start). The deficit counts every pair too close, so it guides the search
   where the closest pair alone would stall;
2. *rate*: from a feasible set, take the first swap that keeps the set feasible and raises the
   rate by more than the rate's tie tolerance, until none does (swaps whose Rayleigh-quotient
   bound proves no gain are skipped without scoring, as in ``local_search``).

The result is the best feasible set of all starts (the higher rate; a tie goes to the
lexicographically smallest set). It is a swap-local optimum of the rate among feasible sets, not
a proven optimum. Against every k-subset of 8 networks of 12 agents in a 1 m square (k = 1..11,
``tests/selection/test_feasible.py``) it found a feasible set in 43 of the 44 cases that have
one (the miss: a single feasible set of 924) and the best feasible rate in 34 of those 43; at
worst its rate was 26% of the best.
When no start reaches a feasible set the search says so (``found = False``, the most spread
of the sets the starts' spread phases ended at, and its spacing); the registered method ``feasible_rate`` then raises a one-line
LeaderlabError, so a sweep records the task as ``selection_failed`` with that reason, never a
silent substitute.
"""

from dataclasses import dataclass

import numpy as np

from .._jit import njit
from .._declare import Interval
from .._errors import LeaderlabError
from ..network._validation import check_k, check_network, check_seed
from ._spacing import limit_positions, limit_spacing, positions_of, spacing_tie_tol
from ._greedy import greedy_order
from ._registry import WORK_DAY, register_method
from ._scoring import (
    RayleighBounds,
    check_dense_size,
    covers_components,
    dense_laplacian,
    exact_rate,
    single_threaded,
    tie_tol,
)

__all__ = ["feasible_rate_search", "FeasibleRateResult",
           "feasible_rate_leaders", "BODY_RADIUS", "MAX_N"]

#: The e-puck2's body radius, m (Webots' E-puck PROTO, its bounding cylinder): the default of
#: ``feasible_rate``; the same as ``leaderlab.dynamics._physical.RADIUS`` (a test checks), which
#: selection may not import (dynamics is its sibling stage).
BODY_RADIUS = 0.037

#: Dense limit solves and eigenvalues per swap: the size limit of ``local_search``.
MAX_N = 2000

# The largest radius or margin: 2**22 m, the physical model's largest body (float64 resolves
# 1 nm at its centres' distances below 2**23 m).
_LENGTH_MAX = 2.0 ** 22


@dataclass(frozen=True)
class FeasibleRateResult:
    """What :func:`feasible_rate_search` found.

    Attributes
    ----------
    found : bool
        Whether a leader set with ``spacing >= threshold`` was found.
    leaders : ndarray of int64
        The best-rate feasible set found, or, when ``found`` is False, the most spread set seen.
    rate : float
        Its convergence rate, 1/s.
    spacing : float
        Its limit's closest pair, m.
    threshold : float
        ``2 radius + margin``, m.
    status : str
        ``"feasible"`` or ``"none_found"``.
    scored : int
        How many leader sets the search scored (spacing or rate).
    """

    found: bool
    leaders: np.ndarray
    rate: float
    spacing: float
    threshold: float
    status: str
    scored: int

    def to_dict(self):
        return {"found": self.found, "leaders": [int(v) for v in self.leaders], "rate": self.rate,
                "spacing": self.spacing, "threshold": self.threshold, "status": self.status,
                "scored": self.scored}


class _Scorer:
    """Spacings and rates of leader sets on one network.

    ``added(base)`` gives the spacing of ``base + {b}`` for every follower b of ``base`` at once:
    with ``G = L_FF^{-1}`` and ``x0`` the limit of ``base``, making b a leader at its position
    ``p_b`` moves the other followers' limits by ``G[:, b] (p_b - x0_b) / G[b, b]`` (the
    Dirichlet problem with one more boundary node), so one factorisation serves every b. On a
    disconnected network, or from no leader, each set is scored by :func:`limit_spacing`.
    Sets the search keeps are always re-scored by :func:`limit_spacing` (``exact``).
    """

    def __init__(self, net):
        self.net = net
        self.pos = np.asarray(net.positions, dtype=np.float64)
        self.dense = dense_laplacian(net)
        self.fast = bool(net.is_connected)
        self.rates = {}
        self.exacts = {}
        self.scored = 0

    def _once(self, store, score, leaders):
        key = tuple(int(v) for v in np.sort(leaders))
        if key not in store:
            store[key] = score(self.net, np.array(key, dtype=np.int64))
            self.scored += 1
        return store[key]

    def exact(self, leaders):
        """The spacing by :func:`limit_spacing`."""
        return self._once(self.exacts, limit_spacing, leaders)

    def rate(self, leaders):
        return self._once(self.rates, exact_rate, leaders)

    def added(self, base, threshold):
        """``(cand, spacing, deficit)``: every follower b of ``base``, and the spacing of
        ``base + {b}`` and its deficit (the sum over pairs closer than ``threshold`` of how much
        closer)."""
        import scipy.linalg as sla

        n = self.net.n
        base = np.asarray(base, dtype=np.int64)
        mask = np.ones(n, dtype=bool)
        mask[base] = False
        f0 = np.flatnonzero(mask)
        self.scored += f0.size
        out = np.empty(f0.size)
        deficit = np.empty(f0.size)
        if not self.fast or base.size == 0:
            for j, b in enumerate(f0):
                out[j], deficit[j] = _spacing_deficit(limit_positions(self.net, np.append(base, b)), threshold)
            return f0, out, deficit
        a = self.dense[np.ix_(f0, f0)]
        rhs = np.concatenate([-self.dense[np.ix_(f0, base)] @ self.pos[base], np.eye(f0.size)], axis=1)
        sol = sla.solve(a, rhs, assume_a="pos", check_finite=False)
        x0, g = sol[:, :2], sol[:, 2:]
        c = (self.pos[f0] - x0) / np.diag(g)[:, None]               # (m, 2), one row per b
        full0 = self.pos.copy()
        full0[f0] = x0
        _added_spacings(full0, f0, np.ascontiguousarray(g), c, self.pos, float(threshold), out, deficit)
        return f0, out, deficit

    def swaps(self, current, threshold):
        """Every swap of ``current`` in ``local_search``'s scan order (leader position by
        position, followers in increasing id), its spacing and deficit."""
        trials, spacing, deficit = [], [], []
        for pos in range(current.size):
            cand, sp, de = self.added(np.delete(current, pos), threshold)
            keep = cand != current[pos]
            t = np.repeat(current[None, :], int(keep.sum()), axis=0)
            t[:, pos] = cand[keep]
            trials.append(t)
            spacing.append(sp[keep])
            deficit.append(de[keep])
        return np.concatenate(trials), np.concatenate(spacing), np.concatenate(deficit)


def _spacing_deficit(full, threshold):
    from scipy.spatial.distance import pdist

    d = pdist(full)
    return float(d.min()), float(np.sum(threshold - d[d < threshold]))


@njit(nogil=True)
def _added_spacings(full0, f0, g, c, pos, threshold, out, deficit):
    """``out[j]``: the closest pair of ``full0`` with follower ``f0[j]`` made a leader (the
    followers' limits moved by ``g[:, j] c[j]``, ``f0[j]`` put back at its position)."""
    n, m = full0.shape[0], f0.size
    x = np.empty((n, 2))
    for j in range(m):
        x[:, :] = full0
        for i in range(m):
            x[f0[i], 0] += g[i, j] * c[j, 0]
            x[f0[i], 1] += g[i, j] * c[j, 1]
        x[f0[j], 0] = pos[f0[j], 0]
        x[f0[j], 1] = pos[f0[j], 1]
        best = np.inf
        short = 0.0
        t2 = threshold * threshold
        for a in range(n):
            for b in range(a + 1, n):
                dx = x[a, 0] - x[b, 0]
                dy = x[a, 1] - x[b, 1]
                d2 = dx * dx + dy * dy
                if d2 < best:
                    best = d2
                if d2 < t2:
                    short += threshold - np.sqrt(d2)
        out[j] = np.sqrt(best)
        deficit[j] = short


# Fast spacings within this of the threshold are decided by the exact one.
_CHECK_RTOL = 1e-9


def _feasible(scorer, trial, spacing, threshold):
    if spacing < threshold * (1 - _CHECK_RTOL):
        return False
    return spacing >= threshold * (1 + _CHECK_RTOL) or scorer.exact(trial) >= threshold


def _spread(scorer, current, threshold, tol, max_passes):
    """Phase 1: steepest descent of the deficit by swaps (the best swap of each pass: the least
    deficit, then the largest spacing; ties: the first in scan order) until the set is feasible
    or no swap improves it."""
    full = limit_positions(scorer.net, current)
    spacing, deficit = _spacing_deficit(full, threshold)
    for _ in range(max_passes):
        if scorer.exact(current) >= threshold:
            break
        trials, sp, de = scorer.swaps(current, threshold)
        order = np.lexsort((-sp, de))
        best = int(order[0])
        if not (de[best] < deficit - tol or (de[best] <= deficit + tol and sp[best] > spacing + tol)):
            break
        current, spacing, deficit = np.sort(trials[best]), sp[best], de[best]
    return current


def _climb(scorer, current, threshold, bounds, max_passes):
    """Phase 2: first-improvement swaps that keep the set feasible and raise the rate."""
    net = scorer.net
    tol = tie_tol(net)
    rate = scorer.rate(current)
    for _ in range(max_passes):
        trials, spacing, _ = scorer.swaps(current, threshold)
        # A Rayleigh bound below rate + tol proves a swap cannot gain; the scan order is kept.
        ok = spacing >= threshold * (1 - _CHECK_RTOL)
        if rate > 0:
            ok &= bounds(trials) >= rate + tol
        for t in np.flatnonzero(ok):
            trial = trials[t]
            if not covers_components(net, trial):
                continue
            if scorer.rate(trial) > rate + tol and _feasible(scorer, trial, spacing[t], threshold):
                current, rate = np.sort(trial), scorer.rate(trial)
                break
        else:
            break
    return current


def _spacing_greedy(scorer, first, k, threshold, tol):
    """The ascending greedy on the spacing from the leader ``first`` (ties: the lowest id)."""
    order = [int(first)]
    while len(order) < k:
        cand, sp, _ = scorer.added(np.array(order, dtype=np.int64), threshold)
        order.append(int(cand[np.flatnonzero(sp >= sp.max() - tol)[0]]))
    return np.sort(np.array(order, dtype=np.int64))


@single_threaded
def feasible_rate_search(net, k, *, radius=BODY_RADIUS, margin=0.0, restarts=0, seed=None, max_passes=1000):
    """The best-rate leader set whose rendezvous limit is feasible for bodies, where one is found.

    A constrained local search (see the module's description) from the ascending greedy on the
    rate and from the ascending greedy on the spacing. Deterministic: no random draws.

    Parameters
    ----------
    net : Network
        A network with positions, metres.
    k : int
        Number of leaders.
    radius : float
        The bodies' radius, m (default 0.037, the e-puck2's).
    margin : float
        Room to spare between two bodies at their limit positions, m (default 0): a set is
        feasible when its :func:`limit_spacing` is at least ``2 radius + margin``.
    restarts : int
        Uniformly random k-subsets (from ``seed``) to start from besides the two greedy sets
        (default 0: deterministic). Each costs up to about 2 s at k = 9 on the paper's network.
    seed : None, int, SeedSequence or Generator
        For the random starts.
    max_passes : int
        At most this many accepted swaps in each phase, from each start.

    Returns
    -------
    FeasibleRateResult

    Examples
    --------
    >>> import leaderlab as ll
    >>> net = ll.random_geometric_network(12, side=1.0, radius=0.5, seed=0)  # 1 m square
    >>> res = feasible_rate_search(net, 5)
    >>> res.status, res.leaders.tolist(), round(res.spacing, 4)  # two bodies need 0.074 m
    ('feasible', [1, 4, 5, 7, 8], 0.0768)
    >>> feasible_rate_search(net, 2).status  # 10 followers on one segment: no room
    'none_found'
    """
    net = check_network(net)
    check_k(k, net.n)
    check_dense_size(net, "feasible_rate", MAX_N)
    positions_of(net, "method 'feasible_rate'")
    threshold = 2.0 * float(radius) + float(margin)
    scorer = _Scorer(net)
    stol = spacing_tie_tol(net)
    rtol = tie_tol(net)
    bounds = RayleighBounds(dense_laplacian(net))
    by_rate = greedy_order(net, k)
    starts = [np.sort(by_rate), _spacing_greedy(scorer, by_rate[0], k, threshold, stol)]
    if restarts:
        rng = check_seed(seed)
        starts += [np.sort(rng.choice(net.n, size=k, replace=False)) for _ in range(int(restarts))]
    best = spread_best = None
    for start in starts:
        spread = _spread(scorer, start, threshold, stol, max_passes)
        s = scorer.exact(spread)
        if spread_best is None or s > spread_best[0] + stol:
            spread_best = (s, spread)
        if s < threshold:
            continue
        found = _climb(scorer, spread, threshold, bounds, max_passes)
        r = scorer.rate(found)
        if best is None or r > best[0] + rtol or (r >= best[0] - rtol and tuple(found) < tuple(best[1])):
            best = (r, found)
    if best is None:
        leaders = spread_best[1]
        return FeasibleRateResult(False, leaders, scorer.rate(leaders), scorer.exact(leaders),
                                  threshold, "none_found", scorer.scored)
    return FeasibleRateResult(True, best[1], best[0], scorer.exact(best[1]), threshold, "feasible",
                              scorer.scored)


@register_method(
    "feasible_rate",
    description="best rate among leader sets whose rendezvous limit leaves room for every body "
                "(closest pair >= 2 radius + margin); fails when none is found",
    source="beyond the paper (robots with bodies)",
    complexity="O(k n) spacings per pass of the spread phase, O(k n^4 / 3) per pass of the rate phase",
    max_n=MAX_N,
    options={
        "radius": [Interval(float, 0, _LENGTH_MAX, closed="neither")],
        "margin": [Interval(float, 0, _LENGTH_MAX)],
        # Each accepted swap raises the spacing or the rate by more than its tie tolerance, so
        # each phase ends by itself; max_passes needs no limit beyond being a count.
        "max_passes": [Interval(int, 1, None)],
        # Restarts only repeat work: a day's budget at about 2 s a restart (k = 9, n = 100).
        "restarts": [Interval(int, 0, WORK_DAY // 2)],
    })
def feasible_rate_leaders(net, k, *, rng, radius=BODY_RADIUS, margin=0.0, restarts=0, max_passes=1000):
    """The best-rate leaders whose rendezvous limit is feasible for bodies of ``radius``.

    :func:`feasible_rate_search`'s set; when it finds no feasible set, a LeaderlabError naming
    the closest pair it reached (a sweep records ``selection_failed`` with that reason).

    Parameters
    ----------
    radius : float
        The bodies' radius, m, greater than 0 (default 0.037, the e-puck2's).
    margin : float
        Room to spare between two bodies at their limit positions, m, at least 0 (default 0).
    restarts : int
        Random starts (drawn from the method's generator) besides the two greedy sets, 0 to
        43,200 (a day of work at about 2 s each); default 0.
    max_passes : int
        At most this many accepted swaps per phase and start, at least 1.

    Examples
    --------
    >>> import leaderlab as ll
    >>> net = ll.random_geometric_network(12, side=1.0, radius=0.5, seed=1)  # 1 m square
    >>> ll.select_leaders(net, 5, "feasible_rate").tolist()
    [0, 1, 4, 8, 10]
    """
    res = feasible_rate_search(net, k, radius=radius, margin=margin, restarts=restarts, seed=rng,
                               max_passes=max_passes)
    if not res.found:
        raise LeaderlabError(
            f"method 'feasible_rate': no leader set found with k == {k} whose limit keeps bodies "
            f"apart (closest pair {res.spacing:.4g} m, needs 2 radius + margin == {res.threshold:.4g} m)")
    return res.leaders
