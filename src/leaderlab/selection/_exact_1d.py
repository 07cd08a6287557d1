"""Exact optimal leaders on weighted paths and rings (Patterson, McGlohon & Dyagilev, 2016).

On a path or a ring the leaders cut the followers into segments of consecutive nodes. Each
segment's block of L_FF is the principal tridiagonal submatrix of L on its nodes (a follower's
diagonal entry keeps its edges to the neighbouring leaders), the blocks are independent, and the
rate is the minimum over the segments of their smallest eigenvalues. A dynamic programme over
the position of each leader maximises that minimum exactly: O(k n^2) for a path after the
O(n^2) segment eigenvalues (each O(n) by bisection on a tridiagonal matrix), and n such
programmes for a ring, one per position of a first leader (O(k n^3), as the paper states).
Segments whose eigenvalue is below the rate of evenly spaced leaders are in no optimal placement
and are skipped, which makes the eigenvalue work about O(n (n / k)^2) on even weights.
Segment eigenvalues are bisected on Sturm counts, compiled with numba.

Among optimal sets (within the tie tolerance of :mod:`leaderlab.selection._scoring`) the one returned is
the smallest in the order along the graph, starting at the lowest-id end of a path, or at node 0
of a ring towards its lower-id neighbour; when the ids follow the graph (as for
``path_network``/``ring_network``) that is the lexicographically smallest set of ids.

References
----------
S. Patterson, N. McGlohon, K. Dyagilev, "Optimal k-leader selection for coherence and convergence
rate in one-dimensional networks", IEEE Transactions on Control of Network Systems, 2016.
"""

import numba
import numpy as np

from .._jit import njit
from .._errors import LeaderlabError
from ._registry import register_method
from ._scoring import CHOLESKY_RTOL, check_dense_size, exact_rate, matrix_scale, single_threaded, tie_tol

__all__ = ["exact_1d_leaders", "graph_order", "MAX_N"]

MAX_N = 1000


def graph_order(net):
    """``("path" | "ring", order)``: the nodes along a path or ring graph; raise otherwise."""
    n = net.n
    cnt = net.edge_counts
    w = net.weights
    shape = None
    if net.is_connected and n >= 2 and cnt.max() <= 2:
        if net.n_edges == n - 1:
            shape = "path"
        elif net.n_edges == n and n >= 3 and np.all(cnt == 2):
            shape = "ring"
    if shape is None:
        raise LeaderlabError(
            f"exact_1d needs a connected path or ring graph; this network has {n} nodes, "
            f"{net.n_edges} edges and maximum {int(cnt.max()) if n else 0} neighbours"
        )
    start = int(np.flatnonzero(cnt == 1)[0]) if shape == "path" else 0
    order = [start]
    prev = -1
    cur = start
    for _ in range(n - 1):
        nbrs = sorted(int(v) for v in w.indices[w.indptr[cur]:w.indptr[cur + 1]] if v != prev)
        prev, cur = cur, nbrs[0]
        order.append(cur)
    return shape, np.array(order, dtype=np.int64)


@njit(nogil=True)
def _segment_table_kernel(diag, off2, cyclic, n, max_len, scale, lower, floor):
    table = np.full((n, max_len + 1), np.inf)
    eps = np.finfo(np.float64).eps
    pivmin = max(scale, 1e-300) * eps * eps
    for a in range(n):
        top = max_len if cyclic else n - a
        upper = scale  # lambda_min of a longer segment is at most that of a shorter one
        for length in range(1, top + 1):
            lo, hi = lower, upper
            while hi - lo > 2 * eps * max(abs(lo), abs(hi)) + pivmin:
                x = 0.5 * (lo + hi)
                # Sturm count: the number of eigenvalues below x is the number of negative
                # pivots of T - x I (Gaussian elimination on a tridiagonal matrix).
                # The count up to this length is >= 1 as soon as one pivot is negative.
                neg = 0
                q = diag[a] - x
                if abs(q) < pivmin:
                    q = -pivmin
                if q < 0:
                    neg = 1
                i = 1
                while neg == 0 and i < length:
                    q = diag[a + i] - x - off2[a + i - 1] / q
                    if abs(q) < pivmin:
                        q = -pivmin
                    if q < 0:
                        neg = 1
                    i += 1
                if neg >= 1:
                    hi = x
                else:
                    lo = x
            value = 0.5 * (lo + hi)
            if value < floor:
                # This segment and every longer one from a (interlacing) are below a rate that
                # a known placement reaches: they are in no optimal placement.
                table[a, length:] = -np.inf
                break
            table[a, length] = value
            upper = hi
    return table


def _segment_table(diag, off, cyclic, floor=-np.inf):
    """T[a, length] = lambda_min of the tridiagonal block of ``length`` nodes from position a
    (wrapping around when cyclic); ``inf`` for length 0 (an empty segment imposes nothing).

    Computed by bisection on Sturm counts (as LAPACK's stebz does), to full precision; by
    interlacing, lambda_min of a segment bounds that of every longer one from the same start,
    which tightens the brackets. Segments whose eigenvalue is below ``floor`` get ``-inf``, and
    longer ones from the same start are not computed.
    """
    n = diag.size
    max_len = n - 1 if cyclic else n
    absoff = np.abs(off)
    # Gershgorin: every eigenvalue of every segment lies in [lower, scale]; lower = 0 for the
    # diagonally dominant blocks of a Laplacian.
    scale = float(np.max(diag + absoff + np.roll(absoff, 1))) + 1.0
    lower = min(0.0, float(np.min(diag - absoff - np.roll(absoff, 1))))
    # Arrays written out twice, so that a segment wrapping around a ring reads straight on.
    diag2 = np.tile(np.asarray(diag, dtype=np.float64), 2)
    off2 = np.tile(np.asarray(off, dtype=np.float64) ** 2, 2)
    return _segment_table_kernel(diag2, off2, cyclic, n, max_len, scale, lower, float(floor))


def _solve_path(e, m, k, tol):
    """(value, positions) of the optimal placement of k leaders on a path of m positions.

    ``e[a, b]`` is lambda_min of positions a..b-1 (``inf`` when empty, ``-inf`` when excluded).
    ``b[j][p]`` is the best minimum over the segments right of leader j placed at p.
    """
    pos = np.arange(m)
    right_of = pos[:, None] < pos[None, :]  # leader j at p, leader j + 1 at q > p
    between = e[1:m + 1, :m]  # between[p, q] = segment p+1..q-1
    b = [None] * k
    b[k - 1] = e[pos + 1, m]
    for j in range(k - 2, -1, -1):
        b[j] = np.where(right_of, np.minimum(between, b[j + 1][None, :]), -np.inf).max(axis=1)
    value = float(np.minimum(e[0, :m], b[0]).max())
    chosen = []
    prev = -1
    for j in range(k):
        ok = (pos > prev) & (np.minimum(e[prev + 1, :m], b[j]) >= value - tol)
        prev = int(np.flatnonzero(ok)[0])
        chosen.append(prev)
    return value, chosen


def _path_segments(table, start, m, n):
    """e[a, b] of :func:`_solve_path` for the m positions start, start+1, ... (mod n)."""
    a = np.arange(m + 1)[:, None]
    length = np.arange(m + 1)[None, :] - a
    e = np.where(length > 0, table[(start + np.minimum(a, m - 1)) % n, np.clip(length, 0, m)], np.inf)
    return e


@register_method(
    "exact_1d", description="exact optimum on weighted paths and rings (dynamic programme over segments)",
    source="Patterson, McGlohon & Dyagilev 2016 (cited by the paper)",
    complexity="O(n^2) eigenvalues + O(k n^2) path, O(k n^3) ring", max_n=MAX_N)
@single_threaded
def exact_1d_leaders(net, k, *, rng):
    """The exact optimal k leaders of a weighted path or ring graph (any positive weights).

    Raises ``LeaderlabError`` for any other graph. See the module docstring for the method
    and the tie rule.

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import path_network, ring_network
    >>> exact_1d_leaders(path_network(9), 3, rng=np.random.default_rng(0)).tolist()
    [1, 4, 7]
    >>> exact_1d_leaders(ring_network(12), 3, rng=np.random.default_rng(0)).tolist()
    [0, 4, 8]
    """
    check_dense_size(net, "exact_1d", MAX_N)
    shape, order = graph_order(net)
    n = net.n
    tol = tie_tol(net)
    diag = net.degrees[order]
    nxt = np.roll(order, -1)
    off = -np.asarray(net.weights[order, nxt]).ravel()
    # The rate of evenly spaced leaders bounds the optimum from below, so segments below it
    # (long ones) need no eigenvalue: O(n (n/k)^2) segment work instead of O(n^3) for k >> 1.
    even = order[((np.arange(k) + 0.5) * n / k).astype(np.int64)]
    floor = exact_rate(net, np.sort(even)) - tol - CHOLESKY_RTOL * matrix_scale(net)
    if shape == "path":
        table = _segment_table(diag, off, cyclic=False, floor=floor)
        _, chosen = _solve_path(_path_segments(table, 0, n, n), n, k, tol)
        return np.sort(order[np.array(chosen)])

    table = _segment_table(diag, off, cyclic=True, floor=floor)
    best_value, candidates = -np.inf, []
    m = n - 1
    for p in range(n):
        # Leader at ring position p; the rest is a path of positions p+1..p+n-1 (mod n).
        if k == 1:
            value, chosen = float(table[(p + 1) % n, m]), []
        else:
            value, chosen = _solve_path(_path_segments(table, p + 1, m, n), m, k - 1, tol)
        if value == -np.inf:
            continue
        ids = tuple(sorted([int(order[p])] + [int(order[(p + 1 + c) % n]) for c in chosen]))
        candidates.append((value, ids))
        best_value = max(best_value, value)
    return np.array(min(ids for value, ids in candidates if value >= best_value - tol), dtype=np.int64)
