"""Other readings of the paper's "choose k-leader": cheaper than the exact ascending greedy.

The paper describes choose k-leader only as an ascending method whose cost is "between O(kn^3)
and O(kn^4) due to the need to calculate the eigenvalues of the Laplacian matrix and then choose
the smallest eigenvalue k times"; its pseudocode is in a reference we do not have. ``greedy``
(:mod:`leaderlab.selection._greedy`) reads it as the exact ascending greedy on the convergence
rate. Two cheaper readings fit the same words, and the report checks the paper's claims under
each:

- ``eigenvector_greedy``: the best single leader first, then at each step the follower with the
  largest entry (in absolute value) of the lowest eigenvector of the current grounded Laplacian
  ``L_FF``: the follower that a first-order perturbation says matters most to the slowest mode.
  One eigendecomposition per step, no candidate scoring.
- ``top_single``: the k nodes with the best single-leader rate, scored once on the whole network
  (one eigendecomposition and a secular equation per node, as greedy's first step).

Both share the tie rules of :mod:`leaderlab.selection._scoring`: rates within ``tie_tol`` tie and
go to the lowest node id. For eigenvectors, where a repeated smallest eigenvalue leaves the
eigenvector undefined (a star grounded at its hub, two equal leaderless components), a node's
entry is the norm of its row in an orthonormal basis of the whole lowest eigenspace (eigenvalues
within ``tie_tol`` of the smallest), which does not depend on the basis LAPACK returns; for a
simple eigenvalue it is ``|v_i|``. Entries within ``ENTRY_RTOL`` of the largest tie.
"""

import numpy as np
import scipy.linalg as la

from ._greedy import MAX_N, greedy_with_stats, secular_smallest
from ._registry import pick_clock, register_method, register_order
from ._scoring import (
    check_dense_size,
    dense_laplacian,
    exact_rate,
    matrix_scale,
    single_threaded,
    submatrix,
    tie_tol,
)

__all__ = ["eigenvector_greedy_leaders", "top_single_leaders", "eigenvector_greedy_order",
           "top_single_order", "single_leader_rates", "lowest_mode_weights", "ENTRY_RTOL"]

#: Eigenvector entries within this fraction of the largest are ties (lowest id wins). Entries of a
#: unit eigenvector are accurate to about ``eps * ||L|| / gap``; 1e-8 is far above that for the
#: gaps of the networks studied here and far below real differences between nodes.
ENTRY_RTOL = 1e-8
# Secular roots closer to a decision boundary than this (times the matrix scale) are re-scored by
# the exact rate, as in greedy.
VERIFY_RTOL = 1e-7
# Eigenpairs computed at first when looking for the lowest eigenspace; all of them if it is larger.
_FIRST_PAIRS = 8

_SOURCE = ("leaderlab's reading of the paper's choose k-leader ('calculate the eigenvalues ... and "
           "then choose the smallest eigenvalue k times')")


def single_leader_rates(net):
    """Approximate rate of every single-leader set ``{i}``, and the rounding margin of each.

    Returns ``(rates, margin)``: ``rates[i]`` is ``lambda_min`` of L with row and column i deleted
    (the secular-equation root of :mod:`leaderlab.selection._greedy`, exact to a few rounding units
    of ``||L||``), 0.0 when the network has more than one component (a single leader leaves one
    leaderless); ``margin`` bounds the root's error with a wide safety factor.
    """
    n = net.n
    margin = VERIFY_RTOL * matrix_scale(net)
    comps = net.components
    if n < 2 or int(comps.max()) > 0:
        return np.zeros(n), margin
    lam, vec = la.eigh(dense_laplacian(net), driver="evd", check_finite=False)
    return secular_smallest(lam, vec ** 2), margin


def _top_by_rate(net, ids, approx, margin, k, tick=lambda: None):
    """The k ids of best exact rate, one at a time: the lowest id among those within ``tie_tol``
    of the best remaining; a candidate's exact rate is computed only when its approximate rate is
    within ``tie_tol + margin`` of the best remaining approximate rate; ``tick()`` after each pick."""
    tol = tie_tol(net)
    exact = {}
    remaining = np.ones(ids.size, dtype=bool)
    chosen = []
    for _ in range(k):
        idx = np.flatnonzero(remaining)
        top = approx[idx].max()
        near = idx[approx[idx] >= top - tol - margin]
        if near.size > 1:
            for j in near:
                if j not in exact:
                    exact[j] = exact_rate(net, [int(ids[j])])
            rates = np.array([exact[j] for j in near])
            pick = near[np.flatnonzero(rates >= rates.max() - tol)[0]]
        else:
            pick = near[0]
        chosen.append(int(ids[pick]))
        remaining[pick] = False
        tick()
    return chosen


@register_method(
    "top_single",
    description="the k nodes with the best single-leader rate (one scoring, no update)",
    source=_SOURCE, complexity="O(n^3): one eigendecomposition and n secular roots", max_n=MAX_N)
@single_threaded
def top_single_leaders(net, k, *, rng):
    """The k nodes whose single-leader convergence rate is largest.

    Every node i is scored once by ``lambda_min`` of the Laplacian with row and column i deleted
    (the rate with i as the only leader); the k best are the leaders, ties to the lowest id. This
    reads "choose the smallest eigenvalue k times" as k picks from one list of eigenvalues, with
    no update between picks. On a disconnected network every single-leader rate is 0 and the
    leaders are the k lowest ids.

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import path_network
    >>> top_single_leaders(path_network(9), 3, rng=np.random.default_rng(0)).tolist()  # centre first
    [3, 4, 5]
    """
    return np.sort(top_single_order(net, k))


@register_order("top_single")
@single_threaded
def top_single_order(net, k, *, seconds_out=None):
    """``top_single``'s first k picks, best single-leader rate first (int64).

    Prefix-consistent: each pick depends only on those before it, so
    ``np.sort(top_single_order(net, K)[:k])`` is ``top_single_leaders(net, k)`` for k <= K.
    ``seconds_out``: a list that gets the seconds since the call after each pick
    (``selection._registry.ORDERS``); the first holds the scoring of every node.
    """
    tick = pick_clock(seconds_out)
    check_dense_size(net, "top_single", MAX_N)
    approx, margin = single_leader_rates(net)
    return np.array(_top_by_rate(net, np.arange(net.n), approx, margin, k, tick), dtype=np.int64)


def lowest_mode_weights(a, tol):
    """``w_i = sum_j V[i, j]^2`` over an orthonormal basis V of the lowest eigenspace of ``a``.

    The lowest eigenspace holds the eigenvalues within ``tol`` of the smallest. For a simple
    smallest eigenvalue ``w_i = v_i^2``; for a repeated one ``w_i`` is the squared norm of the
    projection of node i onto the eigenspace, which does not depend on the basis.
    """
    m = a.shape[0]
    if m == 1:
        return np.ones(1)
    top = min(m, _FIRST_PAIRS) - 1
    lam, vec = la.eigh(a, subset_by_index=[0, top], driver="evr", check_finite=False)
    if top < m - 1 and lam[-1] <= lam[0] + tol:  # the eigenspace may extend past what we computed
        lam, vec = la.eigh(a, driver="evd", check_finite=False)
    cluster = lam <= lam[0] + tol
    return (vec[:, cluster] ** 2).sum(axis=1)


@register_method(
    "eigenvector_greedy",
    description="best single leader, then each step the follower with the largest |entry| of L_FF's lowest eigenvector",
    source=_SOURCE, complexity="O(k n^3): one eigendecomposition per step", max_n=MAX_N)
@single_threaded
def eigenvector_greedy_leaders(net, k, *, rng):
    """Ascending selection led by the slowest mode.

    The first leader is the best single leader (greedy's first pick, the same tie rule). Then, k - 1
    times, the follower with the largest absolute entry of the eigenvector of the smallest
    eigenvalue of the current grounded Laplacian ``L_FF`` becomes a leader: the follower where the
    slowest mode is largest, which a first-order perturbation argument says grounding helps most.
    Ties (entries within ``ENTRY_RTOL`` of the largest) go to the lowest id; a repeated smallest
    eigenvalue is handled basis-free (module docstring), so on a network with leaderless follower
    components (zero eigenvalues) the pick lies in the smallest of them.

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import path_network
    >>> eigenvector_greedy_leaders(path_network(9), 2, rng=np.random.default_rng(0)).tolist()
    [0, 4]
    """
    return np.sort(eigenvector_greedy_order(net, k))


@register_order("eigenvector_greedy")
@single_threaded
def eigenvector_greedy_order(net, k, *, start=None, seconds_out=None):
    """``eigenvector_greedy``'s first k picks in the order it makes them (int64).

    Prefix-consistent: ``np.sort(eigenvector_greedy_order(net, K)[:k])`` is
    ``eigenvector_greedy_leaders(net, k)`` for k <= K. With ``start`` (its own first picks from
    an earlier call) it continues from there. ``seconds_out``: a list that gets the seconds since
    the call after each pick made (``selection._registry.ORDERS``).
    """
    tick = pick_clock(seconds_out)
    check_dense_size(net, "eigenvector_greedy", MAX_N)
    n = net.n
    tol = tie_tol(net)
    dense = dense_laplacian(net)
    order = [int(v) for v in (start if start is not None else ())][:k]
    if not order and k >= 1:
        order.append(int(greedy_with_stats(net, 1)[0][0]))
        tick()
    is_leader = np.zeros(n, dtype=bool)
    is_leader[order] = True
    while len(order) < k:
        f = np.flatnonzero(~is_leader)
        w = np.sqrt(lowest_mode_weights(submatrix(dense, f), tol))
        pick = int(f[np.flatnonzero(w >= w.max() * (1.0 - ENTRY_RTOL))[0]])
        is_leader[pick] = True
        order.append(pick)
        tick()
    return np.array(order, dtype=np.int64)
