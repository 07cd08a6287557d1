"""Exact optimal leaders on weighted paths and rings (Patterson, McGlohon & Dyagilev, 2016).

On a path or a ring the leaders cut the followers into segments of consecutive nodes. Each
segment's block of L_FF is the principal tridiagonal submatrix of L on its nodes (a follower's
diagonal entry keeps its edges to the neighbouring leaders), the blocks are independent, and the
rate is the minimum over the segments of their smallest eigenvalues. A dynamic programme over
the position of each leader maximises that minimum exactly: O(k n^2) for a path after the
O(n^2) segment eigenvalues (each O(n) by bisection on a tridiagonal matrix), and n such
programmes for a ring, one per position of a first leader (O(k n^3), as the paper states).

Among optimal sets (within the tie tolerance of :mod:`leaderlab._scoring`) the one returned is
the smallest in the order along the graph, starting at the lowest-id end of a path, or at node 0
of a ring towards its lower-id neighbour; when the ids follow the graph (as for
``path_network``/``ring_network``) that is the lexicographically smallest set of ids.

References
----------
S. Patterson, N. McGlohon, K. Dyagilev, "Optimal k-leader selection for coherence and convergence
rate in one-dimensional networks", IEEE Transactions on Control of Network Systems, 2016.
"""

import numpy as np
from scipy.linalg import eigvalsh_tridiagonal

from ._errors import LeaderlabError
from ._scoring import check_dense_size, single_threaded, tie_tol

__all__ = ["exact_1d_leaders", "graph_order", "MAX_N"]

MAX_N = 500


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


def _segment_table(diag, off, cyclic):
    """T[a, length] = lambda_min of the tridiagonal block of ``length`` nodes from position a
    (wrapping around when cyclic); ``inf`` for length 0 (an empty segment imposes nothing)."""
    n = diag.size
    max_len = n - 1 if cyclic else n
    table = np.full((n, max_len + 1), np.inf)
    for a in range(n):
        top = max_len if cyclic else n - a
        idx = (a + np.arange(top)) % n
        d = diag[idx]
        e = off[idx[:-1]]  # off[i] couples position i and i + 1 (mod n)
        for length in range(1, top + 1):
            table[a, length] = eigvalsh_tridiagonal(
                d[:length], e[:length - 1], select="i", select_range=(0, 0), check_finite=False
            )[0]
    return table


def _backward(seg, m, k):
    """B[j][p] for j = 0..k-1: the best minimum over the segments right of the j-th leader at
    position p, with leaders j+1..k-1 still to place, on a path of m positions.

    ``seg(a, b)`` gives lambda_min of positions a..b-1 as an array broadcast over a and b.
    """
    pos = np.arange(m)
    b = [None] * k
    b[k - 1] = seg(pos + 1, np.full(m, m))
    for j in range(k - 2, -1, -1):
        # Leader j at p, leader j + 1 at q > p.
        mat = np.minimum(seg(pos[:, None] + 1, pos[None, :]), b[j + 1][None, :])
        mat[pos[:, None] >= pos[None, :]] = -np.inf
        b[j] = mat.max(axis=1)
    return b


def _solve_path(seg, m, k, tol):
    """(value, positions) of the optimal placement of k leaders on m path positions."""
    pos = np.arange(m)
    b = _backward(seg, m, k)
    head = seg(np.zeros(m, dtype=np.int64), pos)
    total = np.minimum(head, b[0])
    value = float(total.max())
    chosen = []
    prev = -1
    for j in range(k):
        gap = seg(np.full(m, prev + 1), pos)
        ok = (pos > prev) & (np.minimum(gap, b[j]) >= value - tol)
        p = int(np.flatnonzero(ok)[0])
        chosen.append(p)
        prev = p
    return value, chosen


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
    if shape == "path":
        table = _segment_table(diag, off, cyclic=False)

        def seg(a, b):
            a, b = np.broadcast_arrays(a, b)
            length = np.clip(b - a, 0, None)
            return table[np.clip(a, 0, n - 1), length]

        _, chosen = _solve_path(seg, n, k, tol)
        return np.sort(order[np.array(chosen)])

    table = _segment_table(diag, off, cyclic=True)
    best_value, candidates = -np.inf, []
    m = n - 1
    for p in range(n):
        # Leader at ring position p; the rest is a path of positions p+1..p+n-1 (mod n).
        def seg(a, b, p=p):
            a, b = np.broadcast_arrays(a, b)
            length = np.clip(b - a, 0, None)
            return table[(p + 1 + np.clip(a, 0, m)) % n, length]

        if k == 1:
            value, chosen = float(table[(p + 1) % n, m]), []
        else:
            value, chosen = _solve_path(seg, m, k - 1, tol)
        ids = tuple(sorted([int(order[p])] + [int(order[(p + 1 + c) % n]) for c in chosen]))
        candidates.append((value, ids))
        best_value = max(best_value, value)
    return np.array(min(ids for value, ids in candidates if value >= best_value - tol), dtype=np.int64)
