"""Scoring leader sets on one network: the exact rate, the tie rule, and a Cholesky rejection test.

Every selection method that compares leader sets by their convergence rate goes through this
module, so that they all share one definition of "better" and one tie rule:

- the rate of a set is ``lambda_min(L_FF)`` from dense LAPACK on a submatrix of the cached dense
  Laplacian, and exactly ``0.0`` when some follower component has no leader;
- two rates closer than ``tie_tol(net)`` (``1e-10`` times a bound on ``||L||_2``) are a tie, and a tie
  goes to the lowest node id (for sets: the lexicographically smallest sorted set). Rates that
  agree to ten digits relative to the matrix scale are equal up to the rounding of the eigensolvers
  themselves, so a strict float comparison would let the last bits of LAPACK pick the leaders.
"""

import numpy as np
from scipy.linalg.lapack import dpotrf

from .._jit import njit
from .._errors import LeaderlabError
from .._threads import one_blas_thread, single_threaded
from ..spectral._convergence_rate import smallest_eigenvalue_dense
from ..spectral._grounded_laplacian import dense_laplacian as _dense_laplacian

__all__ = [
    "TIE_RTOL",
    "check_dense_size",
    "dense_laplacian",
    "matrix_scale",
    "tie_tol",
    "exact_rate",
    "is_above",
    "covers_components",
    "single_threaded_blas",
    "single_threaded",
    "RayleighBounds",
]

# Rates closer than TIE_RTOL * matrix_scale(net) are ties (see the module docstring).
TIE_RTOL = 1e-10
# A Cholesky test at shift s certifies lambda_min > s only up to a backward error of about
# n * eps * ||A||; tests are run at a shift lowered by this much more (relative to the scale), far
# above that error, so that a rejected set is certainly below the threshold.
CHOLESKY_RTOL = 1e-9


def single_threaded_blas():
    """A context in which BLAS/LAPACK use one thread (:func:`leaderlab._threads.one_blas_thread`).

    The dense methods factorise thousands of matrices of a few hundred rows; at that size threads
    cost more in synchronisation than they save, and on a busy machine a two-thread OpenBLAS ran
    a 90 x 90 eigenvalue ten times slower than one thread (measured in BENCHMARKS.md's machine).
    """
    return one_blas_thread()


def dense_laplacian(net):
    """The dense Laplacian, cached on the network (read-only)."""
    return _dense_laplacian(net)


def matrix_scale(net):
    """``2 * max weighted degree``: an upper bound on ``||L||_2`` (Gershgorin), 0 with no edges."""
    return 2.0 * float(net.degrees.max()) if net.n else 0.0


def tie_tol(net):
    """Rates of ``net`` closer than this are ties."""
    return TIE_RTOL * matrix_scale(net)


def check_dense_size(net, method, max_n):
    """Raise LeaderlabError when a dense method is asked for a network above its size limit."""
    if max_n is not None and net.n > max_n:
        raise LeaderlabError(
            f"method {method!r} needs dense O(n^3) eigenvalue work: n == {net.n} is above its "
            f"limit of {max_n} nodes; use a method without a size limit (random, max_degree, "
            "average_degree, kmeans)"
        )


def covers_components(net, leaders):
    """True when every connected component of ``net`` holds a leader.

    In a network whose components all hold a leader, every follower component has an edge to a
    leader (an edge leaving it must end at a leader), so this is exactly "no leaderless
    followers" and the rate is positive.
    """
    comps = net.components
    ncomp = int(comps.max()) + 1 if net.n else 0
    if ncomp <= 1:
        return True
    return np.unique(comps[np.asarray(leaders)]).size == ncomp


def followers_mask(n, leaders):
    mask = np.ones(n, dtype=bool)
    mask[np.asarray(leaders, dtype=np.int64)] = False
    return mask


def exact_rate(net, leaders, *, eig=smallest_eigenvalue_dense):
    """``lambda_min(L_FF)`` by dense LAPACK, or exactly 0.0 with a leaderless follower component.

    ``eig`` maps a dense symmetric matrix to its smallest eigenvalue; every method that compares
    rates uses the default, the benchmarks pass ``numpy.linalg.eigvalsh`` for the plain baseline.
    """
    if not covers_components(net, leaders):
        return 0.0
    f = np.flatnonzero(followers_mask(net.n, leaders))
    return float(eig(submatrix(dense_laplacian(net), f)))


def submatrix(dense, idx):
    """``dense[np.ix_(idx, idx)]`` as a new C-ordered array (two takes are faster than ix_)."""
    return dense.take(idx, axis=0).take(idx, axis=1)


def is_above(a, shift):
    """True when ``a - shift * I`` is positive definite (its Cholesky factorisation succeeds).

    ``a`` is a dense symmetric matrix that may be overwritten. True means ``lambda_min(a) > shift``
    up to the factorisation's backward error; callers lower ``shift`` by ``CHOLESKY_RTOL`` times the
    scale before concluding "below".
    """
    a.ravel()[:: a.shape[0] + 1] -= shift
    # The transpose of a C-ordered symmetric matrix is the same matrix in Fortran order, which
    # LAPACK factorises in place without a copy.
    _, info = dpotrf(a.T, lower=1, clean=0, overwrite_a=1)
    if info < 0:  # pragma: no cover - an illegal argument is a bug here, not a property of a
        raise RuntimeError(f"dpotrf argument {-info} is illegal")
    return info == 0


class RayleighBounds:
    """Upper bounds on lambda_min(L_FF) for many leader sets at once, from fixed test vectors.

    The vectors are the columns of ``(L + alpha I)^{-1}`` at a few node "centres" (smooth bumps
    that decay away from the centre) and the constant vector. For a vector x zeroed on the
    leaders S, ``x^T L x = q - 2 sum_{s in S} x_s (L x)_s + x_S^T L_SS x_S``; ``L_SS`` is summed
    over its nonzeros (the edges among the leaders), so each set's bounds cost O((k + e_S) m) for
    m vectors and e_S edges among its k leaders, compiled (:func:`_rayleigh_bounds`).
    """

    def __init__(self, dense, m_max=40):
        n = dense.shape[0]
        scale = max(float(np.abs(dense).sum(axis=1).max()), 1e-300)
        # alpha near a typical rate makes the bumps about the size of the region one leader
        # serves; 1 / n of the scale is in that range for the networks studied here.
        alpha = scale / max(n, 1) + 1e-300
        centres = np.linspace(0, n - 1, num=min(n, m_max)).round().astype(np.int64)
        centres = np.unique(centres)
        rhs = np.zeros((n, centres.size))
        rhs[centres, np.arange(centres.size)] = 1.0
        b = np.linalg.solve(dense + alpha * np.eye(n), rhs)
        b = np.concatenate([b, np.ones((n, 1))], axis=1)
        b /= np.linalg.norm(b, axis=0)
        self.b = b
        self.lb = dense @ b
        self.q = np.einsum("ij,ij->j", b, self.lb)
        self.dense = dense
        self.error = 1e-12 * scale
        self._terms = None

    def __call__(self, subsets):
        if self._terms is None:
            self._terms = _bound_terms(self.dense, self.b, self.lb)
        subsets = np.ascontiguousarray(subsets, dtype=np.int64)
        out = np.empty(subsets.shape[0])
        _rayleigh_bounds(subsets, *self._terms, self.q, self.b.shape[1], self.error, out)
        return out


def _bound_terms(dense, b, lb):
    """Per node ``b_a * (L b)_a`` and ``b_a^2``, and per nonzero ``L_ac`` of the Laplacian
    ``L_ac b_a * b_c`` (rows of vectors padded to a multiple of 8), with the CSR structure:
    each set's bounds are then sums of these rows."""
    n, m = b.shape
    mp = -(-m // 8) * 8
    pad = lambda x: np.pad(x, ((0, 0), (0, mp - m)))  # noqa: E731
    rows, cols = np.nonzero(dense)
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    edge = pad(dense[rows, cols][:, None] * b[rows] * b[cols])
    return (pad(b * lb), pad(b * b), indptr, cols.astype(np.int64), np.ascontiguousarray(edge))


@njit(nogil=True)
def _rayleigh_bounds(subsets, blb, bb, indptr, indices, edge, q, m, error, out):
    """:class:`RayleighBounds` for every row of ``subsets``: ``min_v (x_v^T L x_v) / (x_v^T
    x_v)`` over the first ``m`` vectors that keep more than a quarter of their mass on the
    followers (inf if none), plus ``error``; the per-node and per-edge terms from
    :func:`_bound_terms`."""
    n, mp = bb.shape
    inset = np.zeros(n, np.int64)
    t1 = np.empty(mp)
    t2 = np.empty(mp)
    t3 = np.empty(mp)
    inner = np.empty(indices.size, np.int64)
    for s in range(subsets.shape[0]):
        row = subsets[s]
        for a in row:
            inset[a] = 1
        t1[:] = 0.0
        t2[:] = 0.0
        t3[:] = 0.0
        # The nonzeros of L_SS, listed without branches (their test is unpredictable).
        cnt = 0
        for a in row:
            for v in range(mp):
                t1[v] += blb[a, v]
                t3[v] += bb[a, v]
            for p in range(indptr[a], indptr[a + 1]):
                inner[cnt] = p
                cnt += inset[indices[p]]
        for j in range(cnt):
            p = inner[j]
            for v in range(mp):
                t2[v] += edge[p, v]
        best = np.inf
        for v in range(m):
            den = 1.0 - t3[v]
            # Only vectors that keep most of their mass on the followers give a reliable quotient.
            if den > 0.25:
                val = (q[v] - 2.0 * t1[v] + t2[v]) / den
                if val < best:
                    best = val
        out[s] = best + error
        for a in row:
            inset[a] = 0
