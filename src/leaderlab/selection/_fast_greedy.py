"""``fast_greedy``: the ascending greedy on the convergence rate for large sparse networks.

Each step promotes the follower whose promotion maximises ``lambda_min(L_FF)``, as ``greedy``
does, but without scoring every candidate by an eigenvalue. With ``v`` the lowest eigenvector of
the current grounded Laplacian ``A`` of the slowest piece of followers (``theta`` its eigenvalue)
and ``mu_j`` the rate once follower j leads too:

1. **Filter** (every follower, O(n)): the Rayleigh quotient of ``v`` with entry j zeroed,
   ``(v^T A v - 2 v_j (A v)_j + v_j^2 A_jj) / (1 - v_j^2)``, an upper bound on ``mu_j``.
2. **Screen** (the ``screen`` best by the filter, one AMG V-cycle each): the Rayleigh-Ritz bound
   on ``span{v, M e_j}`` with entry j zeroed, ``M`` the AMG V-cycle of ``A``; ``M e_j``
   approximates the Green's function of j, the dip a new leader makes in the slowest mode, so
   this bound is close to ``mu_j`` (on the paper's networks at n = 2000 it ranked greedy's pick
   first at 10 of 11 steps, second at the other). Still an upper bound.
3. **Race** (at most ``candidates`` of them): one-vector LOBPCG on ``A`` with entry j held at
   zero, preconditioned by ``M`` and started from the screen's Ritz vector, stepped best-first
   (the candidate with the highest upper bound next) until one candidate's lower bound (the
   Collatz-Wielandt quotient of its vector, :mod:`leaderlab.spectral._certified_rate`) is above
   every other candidate's upper bound, ties within ``tol`` going to the lowest id as in
   ``greedy``.

The winner's eigenvector is the next step's ``v``: it is refined with the next step's
preconditioner until its bracket is ``rtol`` wide, which also certifies the rate after every
pick. Pieces of at most ``dense_max`` followers are scored exactly, by one dense
eigendecomposition and the secular equation as in ``greedy`` (whole networks of at most
``dense_max`` nodes are ``greedy``'s own pick order). Followers in pieces other than the slowest
cannot raise the rate; a network with leaderless components gets greedy's rule (the rate is 0,
every candidate ties, the lowest id wins, until one component is left to cover).

Guarantee. The rate after each pick is certified: ``lower <= lambda_min(L_FF) <= upper`` with
rounding errors bounded, ``upper - lower <= rtol * lower`` unless the rounding floor stops it
(then ``certified`` is False and the bracket still holds). A pick is *exact* (the pick of the
exact ascending greedy, same tie rule) when its lower bound is above the upper bound of every
other follower: the filter's bound for those not screened. Otherwise it is the best of those
raced. The objective is monotone but not submodular (Wang, Zhou & Zhang, arXiv:2110.12576), so
neither greedy has an approximation guarantee against the optimum.

Cost per step: the AMG set-up of the slowest piece, O(m); ``screen`` V-cycles; the race's
LOBPCG steps (one V-cycle and one sparse product each, about 10 to 40 per raced candidate); the
refinement of the winner. Every part is linear in the piece's size m (edges and nodes), so a run
is O(k (screen + race steps) m); memory O(m + candidates * 4 m floats) plus the AMG hierarchy.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .._declare import ArrayLike, Interval, validate_options
from .._errors import LeaderlabError
from ..spectral._certified_rate import (
    DEFAULT_RTOL,
    CertifiedRate,
    FollowerPieces,
    certified_rate,
    Lobpcg1,
    piece_matrix,
    piece_rate,
    rate_bounds,
    refine,
)
from ..spectral._convergence_rate import amg_preconditioner, smallest_eigenvalue_dense
from ._greedy import greedy_order, secular_smallest
from ._registry import pick_clock, register_method, register_order
from ._scoring import dense_laplacian, matrix_scale, single_threaded, submatrix, tie_tol

__all__ = ["fast_greedy", "fast_greedy_leaders", "fast_greedy_order", "FastGreedyResult",
           "GreedyStep", "OPTIONS"]

#: Declared options of ``fast_greedy`` (checked by :func:`leaderlab._declare.validate_options`).
OPTIONS = {
    "screen": [Interval(int, 1, 10**6)],
    "candidates": [Interval(int, 1, 10**4)],
    "rtol": [Interval(float, 1e-13, 1e-3)],
    "dense_max": [Interval(int, 32, 3000)],
    "max_iterations": [Interval(int, 4, 10**5)],
    "max_seconds": [None, Interval(float, 0, math.inf, closed="neither", inf=True)],
    "start": [None, ArrayLike(1, what="a sequence of node ids")],
}
DEFAULTS = {"screen": 128, "candidates": 32, "rtol": DEFAULT_RTOL, "dense_max": 400,
            "max_iterations": 400, "max_seconds": None, "start": None}

# Rates within this fraction of each other also tie (besides greedy's tie_tol): greedy's
# tolerance is relative to the matrix scale (2 max degree), which at a million agents is 0.1%
# of the rate; 1e-7 of the rate is above every certified bracket's width (rtol <= 1e-8 by
# default) and below the gaps between candidates (1e-5 to 1e-2 of the rate, measured).
TIE_RATE_RTOL = 1e-7
# Secular roots within this much of the best (times the matrix scale) are re-scored exactly.
VERIFY_RTOL = 1e-7
# Steps per race turn, between bound checks.
_TURN = 1


@dataclass(frozen=True)
class GreedyStep:
    """One pick of ``fast_greedy``.

    Attributes
    ----------
    pick : int
        The node made a leader.
    rate : CertifiedRate
        The rate once it leads (with the leaders before it), certified.
    rule : str
        How it was chosen: ``"race"`` (bounds and LOBPCG on the slowest piece), ``"dense"``
        (exact scores of a small piece), ``"no gain"`` (no follower raises the rate: the lowest
        id, greedy's tie rule), ``"uncovered"`` (two or more components without a leader: the
        rate stays 0 whatever the pick, so the lowest id), ``"greedy"`` (a network of at most
        ``dense_max`` nodes: greedy's own order).
    exact : bool
        Whether the pick is certainly the exact greedy's (module docstring).
    screened, raced, iterations : int
        Candidates bounded by the screen, raced by LOBPCG, and LOBPCG steps spent on them.
    seconds : float
        Wall time of the step.
    """

    pick: int
    rate: CertifiedRate
    rule: str
    exact: bool
    screened: int
    raced: int
    iterations: int
    seconds: float

    def to_dict(self):
        return {"pick": self.pick, "rate": self.rate.to_dict(), "rule": self.rule,
                "exact": self.exact, "screened": self.screened, "raced": self.raced,
                "iterations": self.iterations, "seconds": self.seconds}


@dataclass(frozen=True)
class FastGreedyResult:
    """What :func:`fast_greedy` returns.

    Attributes
    ----------
    leaders : ndarray of int64
        The k leaders, sorted.
    order : ndarray of int64
        The same in the order they were picked (``order[:j]`` are the picks for j leaders).
    rate : CertifiedRate
        The certified rate of ``leaders``.
    steps : tuple of GreedyStep
        One per pick.
    exact_steps : int
        How many picks are certainly the exact greedy's.
    seconds : float
        Wall time.
    options : dict
        The options used (defaults filled in).
    """

    leaders: np.ndarray
    order: np.ndarray
    rate: CertifiedRate
    steps: tuple
    exact_steps: int
    seconds: float
    options: dict

    def to_dict(self):
        return {"leaders": self.leaders.tolist(), "order": self.order.tolist(),
                "rate": self.rate.to_dict(), "steps": [s.to_dict() for s in self.steps],
                "exact_steps": self.exact_steps, "seconds": self.seconds,
                "options": dict(self.options)}


class _Piece:
    """A connected set of followers: network ids, weights, weight to the leaders, certified
    rate and eigenvector; for pieces above ``dense_max``, its matrix and preconditioner."""

    def __init__(self, ids, weights, ground, rate, vector, a=None, precond=None):
        self.ids, self.weights, self.ground = ids, weights, ground
        self.rate, self.vector, self.a, self.precond = rate, vector, a, precond
        self.leaderless = not ground.any()


def _certified(lower, upper, rho, residual, rtol, iterations, method, pieces=1):
    return CertifiedRate(float(rho), float(lower), float(upper), rtol,
                         bool(upper - lower <= rtol * lower), float(residual), pieces, False,
                         int(iterations), method)


_LEADERLESS = CertifiedRate(0.0, 0.0, 0.0, DEFAULT_RTOL, True, 0.0, 1, True, 0, "connectivity")


class _Run:
    """The state of one fast_greedy run (see the module docstring)."""

    def __init__(self, net, opts, deadline):
        self.net, self.opts, self.deadline = net, opts, deadline
        self.n = net.n
        self.is_leader = np.zeros(self.n, dtype=bool)
        self.order = []
        self.comps = net.components
        self.ncomp = int(self.comps.max()) + 1
        self.covered = np.zeros(self.ncomp, dtype=bool)
        self.pieces = []  # grounded pieces (each has a leader neighbour)
        self.scale_tol = tie_tol(net)
        self.margin = VERIFY_RTOL * matrix_scale(net)

    def begin(self, leaders):
        """Start from ``leaders`` (in pick order): their pieces found and certified once."""
        leaders = [int(v) for v in leaders]
        if not leaders:
            return
        self.order = list(leaders)
        self.is_leader[leaders] = True
        self.covered[self.comps[leaders]] = True
        pieces = FollowerPieces(self.net, np.sort(np.array(leaders, dtype=np.int64)))
        for c in range(pieces.count):
            ids, w, ground = pieces.piece(c)
            if ground.any():  # followers of a component without leaders are handled per step
                self.pieces.append(self._certify_piece(ids, w, ground, None))

    # -- helpers ----------------------------------------------------------------------------
    def _check_time(self):
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise LeaderlabError(
                f"fast_greedy: max_seconds == {self.opts['max_seconds']:g} ran out after "
                f"{len(self.order)} picks; raise max_seconds or ask for fewer leaders")

    def _tol(self, value):
        return min(self.scale_tol, TIE_RATE_RTOL * max(value, 0.0))

    def _lowest_follower(self, exclude=None):
        mask = ~self.is_leader
        if exclude is not None:
            mask = mask.copy()
            mask[exclude] = False
        hits = np.flatnonzero(mask)
        return int(hits[0]) if hits.size else None

    def _component_piece(self, c):
        """The leaderless component c as a piece (every node a follower, no ground)."""
        ids = np.flatnonzero(self.comps == c)
        w = sp.csr_array(self.net.weights[ids][:, ids])
        return _Piece(ids, w, np.zeros(ids.size), _LEADERLESS, np.full(ids.size, 1 / np.sqrt(ids.size)))

    def _rate(self):
        if not self.covered.all():
            return _LEADERLESS
        rates = [p.rate for p in self.pieces]
        slow = min(rates, key=lambda r: r.rate)
        lower = min(r.lower for r in rates)
        upper = min(r.upper for r in rates)
        return CertifiedRate(slow.rate, lower, upper, self.opts["rtol"],
                             bool(upper - lower <= self.opts["rtol"] * lower), slow.residual,
                             len(rates), False, int(sum(r.iterations for r in rates)), slow.method)

    # -- one step ---------------------------------------------------------------------------
    def step(self):
        self._check_time()
        t0 = time.perf_counter()
        uncovered = np.flatnonzero(~self.covered)
        info = {"screened": 0, "raced": 0, "iterations": 0}
        if uncovered.size >= 2:
            # Whatever the pick, a component stays leaderless: every rate is 0, the lowest id wins.
            pick, rule, exact, solver, target = self._lowest_follower(), "uncovered", True, None, None
        else:
            if uncovered.size == 1:
                target = self._component_piece(int(uncovered[0]))
                base = 0.0
                cap = min((p.rate.rate for p in self.pieces), default=np.inf)
            else:
                ranked = sorted(self.pieces, key=lambda p: (p.rate.rate, int(p.ids[0])))
                target = ranked[0]
                base = target.rate.rate
                cap = ranked[1].rate.rate if len(ranked) > 1 else np.inf
                if cap <= base + self._tol(base):
                    target = None  # two bottlenecks tie: no single pick raises the rate
            if target is None:
                pick, rule, exact, solver = self._lowest_follower(), "no gain", True, None
            else:
                pick, rule, exact, solver = self._choose(target, base, cap, info)
        self._promote(pick, target, solver)
        return GreedyStep(int(pick), self._rate(), rule, bool(exact), info["screened"],
                          info["raced"], info["iterations"], time.perf_counter() - t0)

    def _choose(self, target, base, cap, info):
        """``(pick, rule, exact, solver)``: the best follower to promote, given that followers
        outside ``target`` leave the rate at ``base`` and none can lift it above ``cap``."""
        outside = self._lowest_follower(exclude=target.ids)
        if target.ids.size <= self.opts["dense_max"]:
            values = self._dense_values(target)
            pick, exact = self._decide_dense(target, values, base, cap, outside)
            return pick, "dense", exact, None
        return self._race(target, base, cap, outside, info)

    def _dense_values(self, target):
        """Exact ``mu_j`` of every follower j of a small piece (secular roots, near-ties re-scored
        by LAPACK, as greedy does)."""
        ids = target.ids
        # Sliced from the network's Laplacian as greedy slices it, so that a connected network's
        # numbers are greedy's own.
        a = submatrix(dense_laplacian(self.net), ids) if self.n <= 4 * self.opts["dense_max"] \
            else self.net.laplacian[ids][:, ids].toarray()
        if ids.size == 1:
            return np.zeros(1)  # the piece disappears: its rate no longer limits
        lam, vec = la.eigh(a, driver="evd", check_finite=False)
        values = secular_smallest(lam, vec ** 2)
        near = np.flatnonzero(values >= values.max() - self.scale_tol - self.margin)
        if near.size > 1:
            for j in near:
                keep = np.flatnonzero(np.arange(ids.size) != j)
                values[j] = smallest_eigenvalue_dense(submatrix(a, keep)) if keep.size else np.inf
        return values

    def _decide_dense(self, target, values, base, cap, outside):
        # A follower whose removal empties the piece leaves the rate to the other pieces.
        values = np.where(np.isfinite(values), values, cap)
        if target.ids.size == 1:
            values = np.array([cap])
        vals = np.minimum(values, cap)
        best = vals.max()
        tol = self.scale_tol  # exact values: greedy's own tie rule
        if best <= base + tol:
            return self._lowest_follower(), True
        tied = target.ids[vals >= best - tol]
        pick = int(tied[0])
        if outside is not None and base >= best - tol and outside < pick:
            pick = outside
        return pick, True

    # -- the race ---------------------------------------------------------------------------
    def _race(self, target, base, cap, outside, info):
        """Filter, screen and race the followers of a large piece (module docstring).

        Every candidate j carries a rigorous bracket ``lower[j] <= min(mu_j, cap) <= upper[j]``:
        the filter's bound first, the screen's once screened, the LOBPCG vector's bounds once
        raced. The lowest-id contender (upper bound within ``tol`` of the best lower bound) wins
        once its lower bound is within ``tol`` of every contender's upper bound; until then the
        contender with the highest upper bound is refined (screened, or stepped), within the
        budgets. Candidates are screened in the filter's order, so those not yet screened are
        a suffix of it and each pass costs O(screened), not O(n)."""
        opts = self.opts
        if target.a is None:
            target.a = piece_matrix(target.weights, target.ground)
            # The Laplacian of a leaderless component is singular: its preconditioner is built
            # on a shift near the single-leader rates (the mean degree over the size).
            shift = float(target.weights.sum() / target.ids.size ** 2) if target.leaderless else 0.0
            target.precond = amg_preconditioner(
                piece_matrix(target.weights, target.ground, shift) if shift else target.a)
        a, m, v = target.a, target.precond, target.vector
        size = v.size
        av = a @ v
        with np.errstate(divide="ignore", invalid="ignore"):
            filt = (float(v @ av) - 2 * v * av + v * v * a.diagonal()) / (1 - v * v)
        filt[~np.isfinite(filt)] = np.inf
        filt = np.minimum(filt * (1 + 1e-12), cap)
        by_filter = np.lexsort((np.arange(size), -filt))  # best bound first, ties by id
        ptr = 0  # by_filter[ptr:] are not screened yet
        ids = target.ids
        known = []  # screened or raced, in screening order
        upper = {}
        lower = {}
        raced = set()
        final = set()
        solvers = {}
        while True:
            self._check_time()
            best = max(max(lower.values(), default=0.0), base)
            tol = self._tol(best)
            top_filter = float(filt[by_filter[ptr]]) if ptr < size else -np.inf
            unscreened = top_filter >= best - tol
            kc = [j for j in known if upper[j] >= best - tol]
            max_upper = max([upper[j] for j in kc] + ([top_filter] if unscreened else []), default=base)
            if max_upper <= base + self._tol(base):
                return self._lowest_follower(), "no gain", True, None
            if kc:
                first = min(kc, key=lambda j: ids[j])
                if not unscreened and lower[first] >= max_upper - tol:
                    return self._with_outside(int(ids[first]), outside, base, max_upper, tol), \
                        "race", True, solvers.get(first)
            screen_left = info["screened"] < opts["screen"]
            race_left = info["raced"] < opts["candidates"]
            blocked = (unscreened and not screen_left) or any(
                j not in raced and not race_left for j in kc)
            if blocked and kc:
                # Candidates the budgets leave bounded only loosely: no exact certificate this
                # step; the best of the others, once they are told apart.
                k_upper = max(upper[j] for j in kc)
                if lower[first] >= k_upper - tol:
                    return int(ids[first]), "race", False, solvers.get(first)
            open_ = [j for j in kc if j not in final and (j in raced or race_left)]
            j = max(open_, key=lambda j: (upper[j], -ids[j]), default=None)
            if unscreened and screen_left and (j is None or top_filter > upper[j]):
                j = int(by_filter[ptr])
                ptr += 1
                solvers[j] = self._screen(a, m, v, j)
                info["screened"] += 1
                upper[j] = min(top_filter, solvers[j].rho * (1 + 1e-12), cap)
                lower[j] = 0.0
                known.append(j)
                self._drop_solvers(solvers, raced, upper, opts["candidates"])
                continue
            if j is None:
                return self._fallback(target, known, upper, raced, solvers)
            if j not in raced:
                info["raced"] += 1
                raced.add(j)
                if j not in solvers:  # dropped to save memory: screened again
                    solvers[j] = self._screen(a, m, v, j)
            solver = solvers[j]
            for _ in range(_TURN):
                solver.step()
            zero = np.zeros(size, dtype=bool)
            zero[j] = True
            lo, up, _, _ = rate_bounds(target.weights, target.ground,
                                       solver.x * np.sign(solver.x.sum()), zero)
            lower[j] = max(lower[j], min(lo, cap))
            upper[j] = min(upper[j], up, cap)
            if solver.iterations >= opts["max_iterations"] or (lo > 0 and up - lo <= opts["rtol"] * lo):
                final.add(j)
            info["iterations"] += _TURN

    @staticmethod
    def _screen(a, m, v, j):
        """The screen of candidate j: Rayleigh-Ritz on span{v, M e_j}, entry j held at zero."""
        e = np.zeros(v.size)
        e[j] = 1.0
        return Lobpcg1(a, m, v, zero=j, extra=m @ e)

    def _with_outside(self, pick, outside, base, max_upper, tol):
        """A follower outside the piece leaves the rate at ``base``; it wins a tie on id."""
        if outside is not None and outside < pick and max_upper - tol <= base:
            return outside
        return pick

    @staticmethod
    def _drop_solvers(solvers, raced, upper, keep):
        """Keep at most ``keep + 1`` screened-only solvers (4 vectors each), the best bounds."""
        screened = [j for j in solvers if j not in raced]
        if len(screened) > keep + 1:
            screened.sort(key=lambda j: upper[j])
            for j in screened[: len(screened) - keep - 1]:
                del solvers[j]

    def _fallback(self, target, known, upper, raced, solvers):
        """Budgets spent before the bounds decided: the best raced (else screened) candidate
        by its Rayleigh quotient, ties to the lowest id; not certified exact."""
        pool = [j for j in known if j in raced] or known
        rho = {j: solvers[j].rho if j in solvers else upper[j] for j in pool}
        best = max(rho.values())
        tol = self._tol(best)
        j = min((j for j in pool if rho[j] >= best - tol), key=lambda j: target.ids[j])
        return int(target.ids[j]), "race", False, solvers.get(j)

    # -- bookkeeping after a pick -----------------------------------------------------------
    def _promote(self, pick, target, solver):
        """Make ``pick`` a leader: split the piece holding it into the pieces it leaves and
        certify each one's rate (warm-started from the race's vector for the pick)."""
        self.order.append(int(pick))
        self.is_leader[pick] = True
        c = int(self.comps[pick])
        self.covered[c] = True
        holder = next((p for p in self.pieces if _holds(p.ids, pick)), None)
        if holder is not None:
            self.pieces.remove(holder)
        elif target is not None and target.leaderless and _holds(target.ids, pick):
            holder = target
        else:
            holder = self._component_piece(c)
        pos = int(np.searchsorted(holder.ids, pick))
        keep = np.delete(np.arange(holder.ids.size), pos)
        if keep.size == 0:
            return
        sub_w = sp.csr_array(holder.weights[keep][:, keep])
        to_pick = np.asarray(self.net.weights[holder.ids[keep]][:, [pick]].toarray()).ravel()
        ground = holder.ground[keep] + to_pick
        if solver is not None and holder is target:
            warm = (solver.x * np.sign(solver.x.sum()))[keep]
        else:
            warm = holder.vector[keep]
        ncomp, labels = connected_components(sub_w, directed=False)
        for part in range(ncomp):
            idx = np.flatnonzero(labels == part) if ncomp > 1 else np.arange(keep.size)
            pw = sp.csr_array(sub_w[idx][:, idx]) if ncomp > 1 else sub_w
            x0 = warm[idx]
            if not np.linalg.norm(x0) > 1e-6 * np.linalg.norm(warm):
                x0 = None  # the race's vector lives on another part
            self.pieces.append(self._certify_piece(holder.ids[keep[idx]], pw, ground[idx], x0))

    def _certify_piece(self, ids, weights, ground, x0):
        opts = self.opts
        if ids.size <= opts["dense_max"]:
            r = piece_rate(weights, ground, rtol=opts["rtol"], dense_max=opts["dense_max"])
            return _Piece(ids, weights, ground, _certified(r.lower, r.upper, r.rho, r.residual,
                                                           opts["rtol"], 0, "dense"), r.vector)
        a = piece_matrix(weights, ground)
        m = amg_preconditioner(a)
        solver = Lobpcg1(a, m, np.ones(ids.size) if x0 is None else x0)
        lower, upper, rho, res = refine(solver, weights, ground, opts["rtol"],
                                        max_iterations=opts["max_iterations"], deadline=self.deadline)
        self._check_time()
        x = solver.x * np.sign(solver.x.sum())
        return _Piece(ids, weights, ground,
                      _certified(lower, upper, rho, res, opts["rtol"], solver.iterations, "lobpcg"),
                      x / np.linalg.norm(x), a, m)


def _holds(ids, node):
    """Whether the sorted array ``ids`` contains ``node``."""
    pos = np.searchsorted(ids, node)
    return bool(pos < ids.size and ids[pos] == node)


def _options(options):
    unknown = set(options) - set(OPTIONS)
    if unknown:
        validate_options(OPTIONS, options, owner="method 'fast_greedy'")
    out = dict(DEFAULTS)
    out.update(validate_options(OPTIONS, options, owner="method 'fast_greedy'"))
    return out


@single_threaded
def fast_greedy(net, k, **options):
    """The ascending greedy on the rate for large sparse networks, with the rate certified.

    Parameters
    ----------
    net : Network
    k : int
        Number of leaders, ``1 <= k < net.n``.
    screen : int, default 128
        Candidates per step bounded by the Rayleigh-Ritz screen (one AMG V-cycle each).
    candidates : int, default 32
        Candidates per step raced by LOBPCG.
    rtol : float, default 1e-8
        Relative width of the certified bracket of every step's rate.
    dense_max : int, default 400
        Pieces of at most this many followers are scored exactly by dense LAPACK; networks of
        at most this many nodes get ``greedy``'s own picks.
    max_iterations : int, default 400
        LOBPCG steps allowed per candidate and per certified rate.
    max_seconds : float or None, default None
        A time budget; when it runs out before the k-th pick, ``LeaderlabError``.
    start : sequence of int, optional
        Leaders to begin with, in pick order (for instance another greedy's first picks): the
        result continues from them. Their eigenvectors are computed afresh, so near-ties (at
        the ``rtol`` level) may go differently than in a run that picked them itself.

    Returns
    -------
    FastGreedyResult

    Notes
    -----
    See the module docstring (:mod:`leaderlab.selection._fast_greedy`) for the algorithm, its
    cost and what it guarantees. Deterministic: no random numbers are drawn.

    Examples
    --------
    >>> from leaderlab import random_geometric_network
    >>> net = random_geometric_network(600, side=24.5, seed=2)
    >>> res = fast_greedy(net, 3, dense_max=32)
    >>> res.leaders.size, res.rate.certified, bool(res.rate.lower <= res.rate.rate <= res.rate.upper)
    (3, True, True)
    """
    from ..network._validation import check_k, check_network

    net = check_network(net)
    k = check_k(k, net.n)
    opts = _options(options)
    t0 = time.perf_counter()
    order, steps = _picks(net, k, opts)
    rate = steps[-1].rate if steps else certified_rate(net, np.sort(order), rtol=opts["rtol"])
    return FastGreedyResult(np.sort(order), order, rate, tuple(steps),
                            sum(s.exact for s in steps), time.perf_counter() - t0, opts)


def _picks(net, k, opts, *, seconds_out=None, certify=True):
    """``(order, steps)``: the first k picks, and one :class:`GreedyStep` per pick after
    ``start`` (none when ``certify`` is False and the network is ``greedy``'s: its order alone,
    for the leaders and the pick order). ``seconds_out`` as for the pick orders
    (:data:`~leaderlab.selection._registry.ORDERS`)."""
    t0 = time.perf_counter()
    deadline = None if opts["max_seconds"] in (None, math.inf) else t0 + opts["max_seconds"]
    steps = []
    start = [] if opts["start"] is None else [int(v) for v in np.asarray(opts["start"]).ravel()]
    if len(set(start)) != len(start) or any(not 0 <= v < net.n for v in start) or len(start) > k:
        raise LeaderlabError(f"start must hold at most k == {k} distinct node ids in 0..{net.n - 1}")
    if net.n <= opts["dense_max"]:
        order = greedy_order(net, k, start=start or None, seconds_out=seconds_out)
        for j in range(len(start), k) if certify else ():
            s0 = time.perf_counter()
            r = certified_rate(net, np.sort(order[: j + 1]), rtol=opts["rtol"])
            steps.append(GreedyStep(int(order[j]), r, "greedy", True, 0, 0, 0, time.perf_counter() - s0))
        if deadline is not None and time.perf_counter() > deadline:
            raise LeaderlabError(f"fast_greedy: max_seconds == {opts['max_seconds']:g} ran out; "
                                 "raise max_seconds or ask for fewer leaders")
    else:
        tick = pick_clock(seconds_out)
        run = _Run(net, opts, deadline)
        run.begin(start)
        for _ in range(k - len(start)):
            steps.append(run.step())
            tick()
        order = run.order
    return np.asarray(order, dtype=np.int64), steps


@register_method(
    "fast_greedy",
    description="greedy on the rate at scale: filter, Rayleigh-Ritz screen and LOBPCG race per step; rate certified",
    source="issue #26 (beyond the paper): the ascending greedy for sparse networks of millions",
    complexity="O(k (screen + race steps) m) for m edges, AMG-linear", max_n=None,
    options={name: OPTIONS[name] for name in OPTIONS if name != "start"})
def fast_greedy_leaders(net, k, *, rng, screen=128, candidates=32, rtol=DEFAULT_RTOL, dense_max=400,
                        max_iterations=400, max_seconds=None):
    """The leaders of :func:`fast_greedy` (sorted int64), without the result around them.

    Parameters
    ----------
    screen : int
        Candidates per step bounded by the Rayleigh-Ritz screen, 1 to 10**6 (default 128).
    candidates : int
        Candidates per step raced by LOBPCG, 1 to 10**4 (default 32).
    rtol : float
        Relative width of the certified bracket of every step's rate, 1e-13 to 1e-3
        (default 1e-8).
    dense_max : int
        Pieces of at most this many followers (32 to 3000, default 400) are scored exactly by
        dense LAPACK; networks of at most this many nodes get ``greedy``'s own picks.
    max_iterations : int
        LOBPCG steps allowed per candidate and per certified rate, 4 to 10**5 (default 400).
    max_seconds : float or None
        A time budget; when it runs out before the k-th pick, ``LeaderlabError``. None
        (default): none.

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import path_network
    >>> fast_greedy_leaders(path_network(9), 3, rng=np.random.default_rng(0)).tolist()
    [0, 4, 7]
    """
    order = fast_greedy_order(net, k, screen=screen, candidates=candidates, rtol=rtol,
                              dense_max=dense_max, max_iterations=max_iterations,
                              max_seconds=max_seconds)
    return np.sort(order)


@register_order("fast_greedy")
@single_threaded
def fast_greedy_order(net, k, *, screen=128, candidates=32, rtol=DEFAULT_RTOL, dense_max=400,
                      max_iterations=400, max_seconds=None, seconds_out=None):
    """``fast_greedy``'s first k picks in the order it makes them (int64).

    Prefix-consistent: each pick depends only on the picks before it (no random numbers, one
    BLAS thread), so ``np.sort(fast_greedy_order(net, K)[:k])`` is ``fast_greedy_leaders(net,
    k)`` for every k <= K. (No ``start``: a run continued from given picks recomputes their
    eigenvectors, which may settle near-ties differently; see ``fast_greedy``.) ``seconds_out``:
    a list that gets the seconds since the call after each pick (``selection._registry.ORDERS``).
    """
    from ..network._validation import check_k, check_network

    net = check_network(net)
    k = check_k(k, net.n)
    opts = _options({"screen": screen, "candidates": candidates, "rtol": rtol, "dense_max": dense_max,
                     "max_iterations": max_iterations, "max_seconds": max_seconds})
    return _picks(net, k, opts, seconds_out=seconds_out, certify=False)[0]
