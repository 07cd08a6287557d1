"""Huge random selection and local search on large sparse networks, within a time budget.

Above ``MAX_N`` nodes (the dense methods' limit) both searches compare leader sets through the
certified evaluator of :mod:`leaderlab.spectral._certified_rate`, as ``fast_greedy`` does:

- **huge random**: the same uniform draws as the dense search (lexicographic ranks, sorted), each
  set scored by one-vector LOBPCG on ``L`` with the leaders' entries held at zero, preconditioned
  by one AMG V-cycle of ``L + sigma I`` built once for the whole search. A set is dropped as soon
  as its Rayleigh quotient (an upper bound on its rate) is below the best set's certified lower
  bound, usually after a few steps; a set that survives is iterated until its bracket is
  ``rtol`` wide. Ties within ``tol`` go to the lexicographically smallest set, as in the dense
  search.
- **local search**: from the start's leaders, for each leader s in turn, the best follower to add
  to the others (one ``fast_greedy`` step from them: filter, screen and race); the swap is taken
  when it raises the certified rate beyond the tie tolerance, and the scan restarts. It ends at a
  set no such swap improves, after ``max_passes`` accepted swaps, or when the budget runs out.
  The neighbourhood is smaller than the dense search's (which tries every leader-follower swap):
  each leader is swapped only for the follower the race finds best.

``max_seconds`` bounds the wall time; the result (:class:`SearchResult`) says whether the search
completed or the budget stopped it, and how many sets it scored. A budget too small to score even
one set is refused (``LeaderlabError``), because there would be no answer to return.
"""

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .._declare import Interval, validate_option
from .._errors import LeaderlabError
from ..spectral._certified_rate import (
    DEFAULT_RTOL,
    CertifiedRate,
    Lobpcg1,
    certified_rate,
    piece_matrix,
    rate_bounds,
)
from ..spectral._convergence_rate import amg_preconditioner
from ._scoring import covers_components, single_threaded, tie_tol

__all__ = ["SearchResult", "SetEvaluator", "huge_random_large", "local_search_large", "STOPS",
           "MAX_SECONDS_OPTION", "check_budget", "deadline_of"]

#: How a search ended.
STOPS = ("complete", "max_seconds", "max_passes")
# Rates within this fraction of each other also tie (as in fast_greedy).
TIE_RATE_RTOL = 1e-7


@dataclass(frozen=True)
class SearchResult:
    """What a budgeted search returns.

    Attributes
    ----------
    leaders : ndarray of int64
        The best set found, sorted.
    rate : CertifiedRate
        Its rate, certified.
    method : str
        ``"huge_random"`` or ``"local_search"``.
    path : str
        ``"dense"`` (the exact dense search of networks up to ``MAX_N`` nodes) or ``"sparse"``.
    stopped : str
        ``"complete"`` (every draw scored; a local optimum), ``"max_seconds"`` (the budget ran
        out first) or ``"max_passes"``.
    scored : int
        Leader sets scored (huge random: draws; local search: swaps tried).
    accepted : int
        Improving swaps taken (local search; 0 for huge random).
    seconds, max_seconds : float
        Wall time spent, and the budget (None: none).
    """

    leaders: np.ndarray
    rate: CertifiedRate
    method: str
    path: str
    stopped: str
    scored: int
    accepted: int
    seconds: float
    max_seconds: object

    def to_dict(self):
        return {"leaders": self.leaders.tolist(), "rate": self.rate.to_dict(), "method": self.method,
                "path": self.path, "stopped": self.stopped, "scored": self.scored,
                "accepted": self.accepted, "seconds": self.seconds, "max_seconds": self.max_seconds}


#: The declaration of a search's ``max_seconds`` option: None (no budget) or seconds > 0
#: (``inf``: no budget either).
MAX_SECONDS_OPTION = [None, Interval(float, 0, math.inf, closed="neither", inf=True)]


def check_budget(max_seconds, *, owner):
    """``max_seconds`` checked against :data:`MAX_SECONDS_OPTION`: None or a float."""
    return validate_option("max_seconds", max_seconds, MAX_SECONDS_OPTION, owner=owner)


def deadline_of(max_seconds, start):
    """The clock time at which a budget of ``max_seconds`` from ``start`` runs out (None: never)."""
    return None if max_seconds is None or max_seconds == math.inf else start + float(max_seconds)


def _too_small(method, max_seconds, what):
    return LeaderlabError(f"{method}: max_seconds == {max_seconds:g} ran out before {what}; "
                          "raise max_seconds")


class SetEvaluator:
    """``lambda_min(L_FF)`` of many leader sets of one network through one AMG hierarchy.

    The V-cycle is built once on ``L + sigma I`` (``sigma``: the mean degree over n, near the
    single-leader rates; ``L`` itself is singular); a set's ``L_FF`` is ``L`` with the leaders'
    entries held at zero (:class:`Lobpcg1`), so nothing is rebuilt per set.
    """

    def __init__(self, net, *, rtol=DEFAULT_RTOL, max_iterations=400):
        self.net = net
        self.weights = sp.csr_array(net.weights)
        self.zeros = np.zeros(net.n)
        self.a = piece_matrix(self.weights, self.zeros)
        sigma = float(net.degrees.mean()) / net.n
        self.precond = amg_preconditioner(piece_matrix(self.weights, self.zeros, sigma))
        self.rtol, self.max_iterations = rtol, max_iterations
        self.tol_scale = tie_tol(net)

    def tol(self, rate):
        return min(self.tol_scale, TIE_RATE_RTOL * max(rate, 0.0))

    def score(self, leaders, *, below=-np.inf, x0=None, deadline=None):
        """``(lower, upper, rho, x)`` of a set, or None once its upper bound is below ``below``.

        A set with a leaderless component scores exactly 0. The bracket is that of the whole
        ``L_FF``; when the followers fall into several pieces the Collatz-Wielandt bound may not
        apply (0.0 below) and :func:`certified_rate` settles it piece by piece.
        """
        leaders = np.asarray(leaders, dtype=np.int64)
        if not covers_components(self.net, leaders):
            return (0.0, 0.0, 0.0, None) if below <= 0.0 else None
        zero = np.zeros(self.net.n, dtype=bool)
        zero[leaders] = True
        start = np.ones(self.net.n) if x0 is None else np.abs(x0)
        solver = Lobpcg1(self.a, self.precond, start, zero=leaders)
        while True:
            x = solver.x * np.sign(solver.x.sum())
            lower, upper, rho, _ = rate_bounds(self.weights, self.zeros, x, zero)
            if upper < below:
                return None
            if (lower > 0 and upper - lower <= self.rtol * lower) or solver.iterations >= self.max_iterations \
                    or (deadline is not None and time.perf_counter() > deadline):
                return lower, upper, rho, x
            for _ in range(3):
                solver.step()


@single_threaded
def huge_random_large(net, sets, *, max_seconds=None, rtol=DEFAULT_RTOL):
    """The best of ``sets`` (an iterable of (m, k) arrays of sorted leader sets, lexicographic
    order within each), scored by :class:`SetEvaluator` within the budget. Returns a
    :class:`SearchResult`."""
    t0 = time.perf_counter()
    deadline = deadline_of(max_seconds, t0)
    ev = SetEvaluator(net, rtol=rtol)
    best = None  # (lower, upper, rho, x, set)
    scored = 0
    stopped = "complete"
    for chunk in sets:
        for s in chunk:
            if deadline is not None and time.perf_counter() > deadline:
                stopped = "max_seconds"
                break
            if best is None:
                got = ev.score(s, deadline=deadline)
            else:
                # Dropped once certainly below the best beyond a tie (ties: smallest set wins,
                # and every later draw is lexicographically larger within its chunk).
                got = ev.score(s, below=best[0] - ev.tol(best[0]), x0=best[3])
            scored += 1
            if got is None:
                continue
            if best is None or got[2] > best[2] + ev.tol(best[2]) or \
                    (abs(got[2] - best[2]) <= ev.tol(best[2]) and tuple(s) < tuple(best[4])):
                best = got + (np.array(s, dtype=np.int64),)
        if stopped != "complete":
            break
    if best is None:
        raise _too_small("huge_random", max_seconds, f"the first of the draws was scored (n == {net.n})")
    leaders = np.sort(best[4])
    return SearchResult(leaders, certified_rate(net, leaders, rtol=rtol), "huge_random", "sparse",
                        stopped, scored, 0, time.perf_counter() - t0, max_seconds)


@single_threaded
def local_search_large(net, leaders, *, max_passes=1000, max_seconds=None, rtol=DEFAULT_RTOL,
                       step_options=None):
    """Swaps from ``leaders`` (module docstring) within the budget; a :class:`SearchResult`."""
    from ._fast_greedy import _options, _Run

    t0 = time.perf_counter()
    deadline = deadline_of(max_seconds, t0)
    current = [int(v) for v in leaders]
    rate = certified_rate(net, np.sort(current), rtol=rtol)
    if deadline is not None and time.perf_counter() > deadline:
        raise _too_small("local_search", max_seconds, f"the start's rate was certified (n == {net.n})")
    opts = _options(dict(step_options or {}, rtol=rtol))
    scored = accepted = 0
    stopped = "complete"
    while stopped == "complete":
        improved = False
        for pos in range(len(current)):
            if deadline is not None and time.perf_counter() > deadline:
                stopped = "max_seconds"
                break
            others = current[:pos] + current[pos + 1:]
            run = _Run(net, opts, None)
            run.begin(others)
            step = run.step()
            scored += 1
            new = step.rate
            tol = min(tie_tol(net), TIE_RATE_RTOL * rate.rate)
            if step.pick != current[pos] and new.lower > rate.upper + tol:
                current = others + [step.pick]
                rate, improved = new, True
                accepted += 1
                break
        if stopped != "complete":
            break
        if not improved:
            break
        if accepted >= max_passes:
            stopped = "max_passes"
    out = np.sort(np.array(current, dtype=np.int64))
    return SearchResult(out, rate, "local_search", "sparse", stopped, scored, accepted,
                        time.perf_counter() - t0, max_seconds)
