"""The lag objectives (hitting times) and the greedy on them, ``lag_greedy``.

When every leader moves at one constant velocity ``v``, follower ``i`` trails its instantaneous
limit by ``h_i |v|`` in the steady state, ``h = L_FF^{-1} 1`` (``dynamics/_motion.py``): ``h_i``
is the expected time a continuous-time random walk with rates ``w_ij`` started at ``i`` takes to
hit a leader. So the leaders that make a convoy tight minimise the hitting times, not the rate:
the objective of absorbing random-walk centrality (Mavroforakis, Mathioudakis and Gionis, ICDM
2015, whose greedy on the mean has a guarantee since that objective is supermodular), close to
the coherence objective ``tr L_FF^{-1}`` of Lin, Fardad and Jovanovic (IEEE TAC 2014).

- ``lag``: ``max_i h_i`` in seconds (lower is better): the largest steady lag per m/s of speed;
- ``mean_lag``: the mean of ``h`` over the followers (lower is better).

Both are ``inf`` when some follower component has no leader.

Closed forms (unit weights; tested): a path of ``n`` nodes led from node 0 has ``h_i = i (2n -
1 - i) / 2`` (``h_i - h_(i-1) = n - i``: the walk must cross the edge towards 0 with the ``n -
i`` nodes behind it); led from both ends, ``h_i = i (n - 1 - i) / 2``; a ring of ``n`` led from
node 0, ``h_i = i (n - i) / 2`` (the second difference of ``i (n - i)`` is -2); a star led from
its centre, ``h = 1 / w`` for each leaf of weight ``w``.

``lag_greedy`` makes the choices of ``greedy`` with ``objective="lag"`` (or ``"mean_lag"``) in
O(n^3 + k n^2) instead of O(k n^4): with ``M = L_FF^{-1}``, promoting follower ``i`` to leader
leaves ``M' = M_(-i,-i) - M_(-i,i) M_(i,-i) / M_ii`` (the Schur complement), so every
candidate's new hitting times are ``h' = h_(-i) - M_(-i,i) h_i / M_ii`` and their sum is
``sum(h) - h_i^2 / M_ii``, all candidates in O(n^2). The first leader of a connected network
comes from the pseudoinverse ``L^+``: grounded at ``i``, ``h_j = n (L^+_ii - L^+_ji)``. Scores
within ``1e-6`` (relative) of the best are re-scored exactly by the objective, so the picks are
the plain greedy's.
"""

import numpy as np
import scipy.linalg as la

from .._declare import Objective, Options
from ..network._validation import check_leaders
from ._objectives import oriented_scorer, register_objective
from ._registry import pick_clock, register_method, register_order
from ._scoring import check_dense_size, dense_laplacian, single_threaded

__all__ = ["hitting_times", "lag_greedy_leaders", "lag_greedy_order", "LAG", "MEAN_LAG", "MAX_N"]

MAX_N = 3000
_RESCORE_RTOL = 1e-6
_TIE_RTOL = 1e-9


def hitting_times(net, leaders):
    """``h = L_FF^{-1} 1`` for the followers of ``leaders`` (in follower order), seconds; ``inf``
    for the followers in components without a leader.

    Examples
    --------
    >>> from leaderlab import path_network
    >>> hitting_times(path_network(4), [0]).round(12).tolist()   # i (2n - 1 - i) / 2 with n = 4
    [3.0, 5.0, 6.0]
    """
    leaders = check_leaders(leaders, net.n)
    from ..spectral._grounded_laplacian import grounded_laplacian, leaderless_mask

    l_ff, followers = grounded_laplacian(net, leaders)
    if followers.size == 0:
        return np.zeros(0)
    h = np.full(followers.size, np.inf)
    lost = leaderless_mask(net, leaders, followers)
    keep = ~lost
    if keep.any():
        if net.n <= MAX_N:
            a = dense_laplacian(net)[np.ix_(followers[keep], followers[keep])]
            h[keep] = la.solve(a, np.ones(int(keep.sum())), assume_a="pos", check_finite=False)
        else:
            from ..spectral._limit_state import spd_solve

            sub = l_ff[keep][:, keep]
            h[keep] = spd_solve(sub, np.ones(int(keep.sum())))
    return h


def _lag(net, leaders):
    h = hitting_times(net, leaders)
    return float(h.max()) if h.size else 0.0


def _mean_lag(net, leaders):
    h = hitting_times(net, leaders)
    return float(h.mean()) if h.size else 0.0


def _tie_tol(net):
    # Hitting times scale as 1 / (weight): ties within a relative 1e-9 of n / (smallest degree).
    deg = net.degrees
    pos = deg[deg > 0]
    return _TIE_RTOL * net.n / float(pos.min()) if pos.size else 0.0


LAG = register_objective(Objective(
    "lag", "s", "lower",
    "largest hitting time max_i (L_FF^{-1} 1)_i: the steady lag behind leaders moving at 1 m/s, in m",
    score=_lag, tie_tol=_tie_tol,
))
MEAN_LAG = register_objective(Objective(
    "mean_lag", "s", "lower",
    "mean hitting time of the followers, mean (L_FF^{-1} 1): the mean steady lag at 1 m/s, in m",
    score=_mean_lag, tie_tol=_tie_tol,
))

_LAG_OBJECTIVES = ("lag", "mean_lag")


@register_method(
    "lag_greedy",
    description="greedy ascending on the lag behind moving leaders (hitting times L_FF^{-1} 1), by Schur downdates",
    source="Mavroforakis, Mathioudakis & Gionis 2015 (absorbing random-walk centrality)",
    complexity="O(n^3 + k n^2)", max_n=MAX_N,
    options={"objective": [Options(_LAG_OBJECTIVES)]})
def lag_greedy_leaders(net, k, *, rng, objective="lag"):
    """Greedy selection for leaders that move: k times, the node whose promotion to leader most
    lowers the largest hitting time (``objective="lag"``) or the mean (``"mean_lag"``), ties to
    the lowest node id; the picks of ``greedy`` with the same ``objective``, faster.

    Parameters
    ----------
    objective : {"lag", "mean_lag"}
        Which hitting-time objective to minimise.

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import path_network, select_leaders
    >>> select_leaders(path_network(9), 1, "lag_greedy").tolist()   # the centre
    [4]
    """
    return np.sort(lag_greedy_order(net, k, objective=objective))


@register_order("lag_greedy")
@single_threaded
def lag_greedy_order(net, k, *, objective="lag", start=None, seconds_out=None):
    """``lag_greedy``'s first ``k`` picks in order (prefix-consistent; ``start`` continues an
    earlier order with the same ``objective``)."""
    tick = pick_clock(seconds_out)
    check_dense_size(net, "lag_greedy", MAX_N)
    gain, tol = oriented_scorer(objective, net)
    order = [int(v) for v in (start if start is not None else ())][:k]
    lap = dense_laplacian(net)
    n = net.n
    comps = net.components
    while len(order) < k:
        is_leader = np.zeros(n, dtype=bool)
        is_leader[order] = True
        cand = np.flatnonzero(~is_leader)
        covered = np.zeros(int(comps.max()) + 1, dtype=bool)
        covered[comps[order]] = True
        if not order and covered.size == 1:
            scores = _first_scores(lap, objective)
        elif covered.all():
            scores = _downdate_scores(lap, cand, objective)
        else:
            # Some component has no leader: every set scores inf until each has one; the plain
            # rule decides.
            gains = np.array([gain(order + [int(c)]) for c in cand])
            order.append(int(cand[np.flatnonzero(gains >= gains.max() - tol)[0]]))
            tick()
            continue
        order.append(_choose(cand, scores, order, gain, tol))
        tick()
    return np.array(order, dtype=np.int64)


def _choose(cand, scores, order, gain, tol):
    """The plain greedy's choice: scores (lower better) within ``_RESCORE_RTOL`` of the best are
    re-scored exactly, then gains within ``tol`` tie, the lowest id wins."""
    best = scores.min()
    close = np.flatnonzero(scores <= best + _RESCORE_RTOL * abs(best) + tol)
    exact = np.array([gain(order + [int(cand[j])]) for j in close])
    return int(cand[close[np.flatnonzero(exact >= exact.max() - tol)[0]]])


def _first_scores(lap, objective):
    """Every node's score as the single leader of a connected network, from ``L^+``."""
    n = lap.shape[0]
    lp = la.pinvh(lap, check_finite=False)
    diag = np.diag(lp)
    if objective == "mean_lag":
        return n * n * diag / (n - 1) if n > 1 else np.zeros(1)
    h = n * (diag[None, :] - lp)  # h[j, i]: from j to the leader i
    np.fill_diagonal(h, -np.inf)
    return h.max(axis=0) if n > 1 else np.zeros(1)


def _downdate_scores(lap, cand, objective):
    """Every candidate's score when promoted, from ``M = L_FF^{-1}`` of the current followers."""
    a = lap[np.ix_(cand, cand)]
    m = la.inv(a, check_finite=False)
    m = (m + m.T) / 2.0
    h = m.sum(axis=1)
    d = np.diag(m)
    if cand.size == 1:
        return np.zeros(1)
    if objective == "mean_lag":
        return (h.sum() - h * h / d) / (cand.size - 1)
    hp = h[:, None] - m * (h / d)[None, :]  # hp[j, i]: j's hitting time with i promoted
    np.fill_diagonal(hp, -np.inf)
    return hp.max(axis=0)
