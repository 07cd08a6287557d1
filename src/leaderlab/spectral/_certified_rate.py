"""The convergence rate with a certificate, at any size: a Rayleigh quotient above and a
Collatz-Wielandt (scaled Gershgorin) bound below, and the warm-started one-vector LOBPCG that
computes them.

Two bounds hold for the grounded Laplacian ``A = L_FF`` of one connected set of followers (a
symmetric Z-matrix: non-positive off-diagonal, non-negative row sums) and any vector ``x``:

- Rayleigh: ``lambda_min(A) <= x^T A x / x^T x`` for every ``x != 0``;
- Collatz-Wielandt: ``lambda_min(A) >= min_j (A x)_j / x_j`` for every ``x > 0``. (Write
  ``A = s I - B`` with ``B >= 0``; then ``lambda_min(A) = s - rho(B)`` and ``rho(B) <= max_j
  (B x)_j / x_j``. It is Gershgorin's theorem for ``D^{-1} A D`` with ``D = diag(x)``.)

Near the lowest eigenvector (positive, by Perron-Frobenius) both close on ``lambda_min``: the
Rayleigh quotient with the square of the vector's error, the Collatz-Wielandt bound with its
entrywise relative error. Both are evaluated with their rounding errors bounded (below), so the
bracket holds for the numbers as computed, not only in exact arithmetic.

Rounding. ``(A x)_j`` is summed in the difference form ``s_j x_j + sum_k w_jk (x_j - x_k)``
(``s_j``: the weight from follower j to the leaders, ``w_jk`` the follower-follower weights),
whose error is at most ``(m_j + 3) eps (s_j x_j + sum_k w_jk |x_j - x_k|)`` for a row of ``m_j``
weights: the cancellation of ``d_j x_j - sum_k w_jk x_k``, which would cost ``d_j / lambda``
relative digits (1e7 at a million agents), never happens. The Rayleigh quotient's two sums are
compensated (Neumaier), with their error bounded too.
"""

import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .._jit import njit
from .._errors import LeaderlabError
from .._threads import one_blas_thread
from ..network._validation import check_leaders, check_network, check_positive_float, check_positive_int
from ._convergence_rate import amg_preconditioner
from ._grounded_laplacian import followers_of

__all__ = ["CertifiedRate", "certified_rate", "Lobpcg1", "rate_bounds", "FollowerPieces",
           "DENSE_MAX", "DEFAULT_RTOL"]

#: Pieces of at most this many followers are solved by dense LAPACK (as ``convergence_rate``).
DENSE_MAX = 400
#: Relative width asked of a certified bracket by default: ``(upper - lower) <= rtol * lower``.
DEFAULT_RTOL = 1e-8
# Exact Ax is recomputed every this many LOBPCG steps, so the recurrence's drift stays small.
_REFRESH = 10
# A bracket is re-checked every this many LOBPCG steps while it is being narrowed.
_CHECK_EVERY = 4
_EPS = np.finfo(float).eps


@njit(nogil=True)
def _bounds_kernel(indptr, indices, data, ground, x, zero, ax):
    """``(num, num_err, den, den_err, cw_lower, min_x)`` for ``x`` on the followers of one piece.

    ``indptr, indices, data``: the follower-follower weights (CSR, positive, no diagonal);
    ``ground``: each follower's weight to the leaders (plus any shift); ``zero``: 1 where ``x``
    is held at 0 (followers being made leaders: their rows are skipped, their columns enter as
    ``x_k = 0``). Writes ``A x`` into ``ax`` and returns the compensated sums ``x^T A x`` and
    ``x^T x`` with bounds on their errors, and the Collatz-Wielandt lower bound (``-inf`` unless
    every free ``x_j > 0``)."""
    n = x.size
    num = 0.0
    num_c = 0.0
    num_abs = 0.0
    den = 0.0
    den_c = 0.0
    cw = np.inf
    min_x = np.inf
    for j in range(n):
        if zero[j]:
            ax[j] = 0.0
            continue
        xj = x[j]
        s = ground[j] * xj
        mag = abs(s)
        for p in range(indptr[j], indptr[j + 1]):
            t = data[p] * (xj - x[indices[p]])
            s += t
            mag += abs(t)
        m = indptr[j + 1] - indptr[j] + 3
        err = 2.0 * m * 1.1102230246251565e-16 * mag
        ax[j] = s
        if xj < min_x:
            min_x = xj
        if xj > 0.0:
            ratio = (s - err) / xj
            if ratio < cw:
                cw = ratio
        # Neumaier's compensated sums of x_j (A x)_j and x_j^2.
        term = xj * s
        num_abs += abs(xj) * err + abs(term)
        tsum = num + term
        if abs(num) >= abs(term):
            num_c += (num - tsum) + term
        else:
            num_c += (term - tsum) + num
        num = tsum
        sq = xj * xj
        tsum = den + sq
        if den >= sq:
            den_c += (den - tsum) + sq
        else:
            den_c += (sq - tsum) + den
        den = tsum
    u = 1.1102230246251565e-16
    # Each product is off by u relative; Neumaier's sum by 2u |sum| + O(n u^2) sum |terms|.
    num_err = num_abs * (u + 4.0 * n * u * u) + 2.0 * u * abs(num + num_c)
    for j in range(n):
        if zero[j] == 0 and x[j] <= 0.0:
            cw = -np.inf
            break
    den_tot = den + den_c
    den_err = den_tot * (3.0 * u + 4.0 * n * u * u)
    return num + num_c, num_err, den_tot, den_err, cw, min_x


def rate_bounds(weights, ground, x, zero=None):
    """Rigorous ``(lower, upper, rayleigh, residual)`` of ``lambda_min`` of one piece's ``L_FF``.

    Parameters
    ----------
    weights : csr_array
        Follower-follower weights of the piece (symmetric, positive, no diagonal).
    ground : ndarray
        Each follower's total weight to the leaders (> 0 somewhere in the piece).
    x : ndarray
        Any vector; the closer to the lowest eigenvector, the tighter the bracket.
    zero : ndarray of bool, optional
        Followers held at 0 (made leaders): the bracket is that of the matrix without them.

    Returns
    -------
    lower : float
        The Collatz-Wielandt bound, or 0.0 when some free ``x_j <= 0`` (a grounded Laplacian's
        eigenvalues are never negative).
    upper : float
        The Rayleigh quotient rounded up by its error bound.
    rayleigh : float
        The Rayleigh quotient as computed.
    residual : float
        ``||A x - rayleigh x|| / ||x||``.
    """
    n = x.size
    zero = np.zeros(n, dtype=np.uint8) if zero is None else np.asarray(zero, dtype=np.uint8)
    ax = np.empty(n)
    num, num_err, den, den_err, cw, _ = _bounds_kernel(
        weights.indptr, weights.indices, weights.data, ground, x, zero, ax)
    rho = num / den
    upper = (num + num_err) / (den - den_err) * (1 + 4 * _EPS)
    lower = max(0.0, cw * (1 - 4 * _EPS)) if np.isfinite(cw) else 0.0
    r = ax - rho * x
    r[zero.astype(bool)] = 0.0
    return min(lower, upper), upper, rho, float(np.sqrt(np.sum(r * r) / den))


class Lobpcg1:
    """One-vector LOBPCG for the lowest eigenpair of a sparse symmetric positive definite matrix,
    with some entries held at zero, advanced one step at a time.

    Holding entry i at zero (``zero``) solves the eigenproblem of the matrix without row and
    column i: every vector the iteration forms is zero there, so the Rayleigh-Ritz steps are
    those of the smaller matrix. Stepping lets a caller race several of them and stop each one
    as soon as its bounds decide what it needs.

    Parameters
    ----------
    a : csr_array
        The matrix (a grounded Laplacian).
    precond : LinearOperator
        An approximate inverse of ``a`` (:func:`leaderlab.spectral._convergence_rate.amg_preconditioner`).
    x0 : ndarray
        The start (a warm start: the previous lowest eigenvector).
    zero : int, array of int or None
        Entries held at zero.
    extra : ndarray, optional
        A second start direction: the first Rayleigh-Ritz step is on ``span{x0, extra}`` (e.g.
        ``precond @ e_i``, the approximate Green's function of the new leader i, which holds
        the dip the new leader makes in the eigenvector).
    """

    def __init__(self, a, precond, x0, *, zero=None, extra=None):
        self.a, self.precond = a, precond
        self.zero = None if zero is None else np.atleast_1d(np.asarray(zero, dtype=np.int64))
        x = np.array(x0, dtype=np.float64)
        self._hold(x)
        x /= np.linalg.norm(x)
        ax = self._apply(x)
        self.p = self.ap = None
        if extra is not None:
            e = np.array(extra, dtype=np.float64)
            self._hold(e)
            e -= x * (x @ e)
            norm = np.linalg.norm(e)
            if norm > 0:
                e /= norm
                x, ax, self.p, self.ap = self._ritz([x, e], [ax, self._apply(e)])
        self.x, self.ax = x, ax
        self.rho = float(x @ ax)
        self.iterations = 0
        self.residual = float(np.linalg.norm(ax - self.rho * x))

    def _hold(self, v):
        if self.zero is not None:
            v[self.zero] = 0.0

    def _apply(self, v):
        out = self.a @ v
        self._hold(out)
        return out

    @staticmethod
    def _ritz(basis, images):
        """Lowest Ritz pair on ``span(basis)`` (normalised vectors), and the direction it moved.

        The 2 x 2 or 3 x 3 Gram matrices are formed from dot products (no n x 3 copies) and
        solved by numpy; nearly dependent directions (the search direction at convergence) are
        dropped from the end until the Gram matrix is well conditioned."""
        m = len(basis)
        g = np.empty((m, m))
        h = np.empty((m, m))
        for i in range(m):
            for j in range(i, m):
                g[i, j] = g[j, i] = basis[i] @ basis[j]
                h[i, j] = h[j, i] = 0.5 * (basis[i] @ images[j] + basis[j] @ images[i])
        while True:
            try:
                r = np.linalg.cholesky(g).T
                if np.min(np.abs(np.diag(r))) > 1e-7 or m <= 2:
                    break
            except np.linalg.LinAlgError:
                if m <= 2:
                    raise
            m -= 1
            g, h = g[:m, :m], h[:m, :m]
        rinv = np.linalg.inv(r)
        _, vecs = np.linalg.eigh(rinv.T @ h @ rinv)
        c = rinv @ vecs[:, 0]
        x = c[0] * basis[0]
        ax = c[0] * images[0]
        p = c[1] * basis[1]
        ap = c[1] * images[1]
        for i in range(2, m):
            p += c[i] * basis[i]
            ap += c[i] * images[i]
        x += p
        ax += ap
        nx = np.linalg.norm(x)
        np_ = np.linalg.norm(p)
        if np_ == 0:
            return x / nx, ax / nx, None, None
        return x / nx, ax / nx, p / np_, ap / np_

    def step(self):
        """One LOBPCG step: Rayleigh-Ritz on ``span{x, M r, p}``. Returns the new Rayleigh quotient."""
        x, ax = self.x, self.ax
        r = ax - self.rho * x
        self.residual = float(np.linalg.norm(r))
        w = self.precond @ r
        self._hold(w)
        w -= x * (x @ w)
        norm = np.linalg.norm(w)
        if not norm > 0:
            return self.rho
        w /= norm
        basis, images = [x, w], [ax, self._apply(w)]
        if self.p is not None:
            basis.append(self.p)
            images.append(self.ap)
        x, ax, self.p, self.ap = self._ritz(basis, images)
        self.iterations += 1
        if self.iterations % _REFRESH == 0:
            ax = self._apply(x)
        self.x, self.ax = x, ax
        self.rho = float(x @ ax)
        return self.rho


class FollowerPieces:
    """The followers of a leader set split into connected pieces (components of the follower
    subgraph), each with its weights and its weight to the leaders.

    A piece with no edge to a leader is leaderless (its followers never feel the leaders; the
    rate is exactly 0). The rate of the whole set is the smallest over the pieces: ``L_FF`` is
    block diagonal over them.
    """

    def __init__(self, net, leaders):
        n = net.n
        self.followers = followers_of(n, leaders)
        w = net.weights
        is_leader = np.zeros(n, dtype=bool)
        is_leader[leaders] = True
        # Weight to the leaders as a sum of positive terms (no cancellation).
        self.ground_all = np.asarray(w @ is_leader.astype(np.float64))
        w_ff = sp.csr_array(w[self.followers][:, self.followers])
        self.count, labels = connected_components(w_ff, directed=False)
        self.labels = labels
        self.w_ff = w_ff
        order = np.argsort(labels, kind="stable")
        bounds = np.searchsorted(labels[order], np.arange(self.count + 1))
        self.members = [order[bounds[c]:bounds[c + 1]] for c in range(self.count)]

    def piece(self, c):
        """``(ids, weights, ground)`` of piece c: its follower ids (network ids, ascending), its
        follower-follower weights (csr_array) and each follower's weight to the leaders."""
        local = self.members[c]
        ids = self.followers[local]
        return ids, sp.csr_array(self.w_ff[local][:, local]), self.ground_all[ids]


def piece_matrix(weights, ground, shift=0.0):
    """The grounded Laplacian ``diag(ground + row sums) - weights`` of a piece (csr_array)."""
    d = np.asarray(weights.sum(axis=1)).ravel() + ground + shift
    return sp.csr_array(sp.diags_array(d, format="csr") - weights)


@dataclass(frozen=True)
class CertifiedRate:
    """``lambda_min(L_FF)`` of a leader set, with a rigorous bracket.

    Attributes
    ----------
    rate : float
        The convergence rate: the Rayleigh quotient of the computed eigenvector (within the
        bracket), or exactly 0.0 when a follower piece has no leader (decided by connectivity).
    lower, upper : float
        ``lower <= lambda_min(L_FF) <= upper``, including rounding (module docstring).
    rtol : float
        The relative width asked: ``upper - lower <= rtol * lower``.
    certified : bool
        Whether the bracket reached ``rtol`` (False when the rounding floor or the iteration
        budget stopped it first; ``lower``/``upper`` still hold).
    residual : float
        ``||L_FF x - rate x|| / ||x||`` for the eigenvector of the slowest piece.
    pieces : int
        Connected pieces of the followers.
    leaderless : bool
        True when some piece has no edge to a leader (then rate == lower == upper == 0.0).
    iterations : int
        LOBPCG steps spent (0 for dense pieces).
    method : str
        ``"dense"`` (LAPACK) or ``"lobpcg"`` for the slowest piece; ``"connectivity"`` when leaderless.
    """

    rate: float
    lower: float
    upper: float
    rtol: float
    certified: bool
    residual: float
    pieces: int
    leaderless: bool
    iterations: int
    method: str

    @property
    def width(self):
        """``(upper - lower) / lower``: the relative width achieved (inf when lower is 0)."""
        if self.leaderless:
            return 0.0
        return (self.upper - self.lower) / self.lower if self.lower > 0 else np.inf

    def to_dict(self):
        return {"rate": self.rate, "lower": self.lower, "upper": self.upper, "rtol": self.rtol,
                "certified": self.certified, "width": self.width, "residual": self.residual,
                "pieces": self.pieces, "leaderless": self.leaderless,
                "iterations": self.iterations, "method": self.method}


@dataclass(frozen=True)
class _PieceRate:
    lower: float
    upper: float
    rho: float
    residual: float
    iterations: int
    method: str
    vector: object


def _dense_piece(weights, ground, rtol):
    a = piece_matrix(weights, ground).toarray()
    m = a.shape[0]
    if m == 1:
        v = a[0, 0]
        return _PieceRate(v, v, v, 0.0, 0, "dense", np.ones(1))
    lam, vec = la.eigh(a, subset_by_index=[0, 0], driver="evr", check_finite=False)
    x = vec[:, 0] * np.sign(vec[:, 0].sum())
    lower, upper, rho, res = rate_bounds(weights, ground, x)
    if lower == 0.0:
        # A Perron vector with entries that round to zero or below (a deep trap in the piece):
        # LAPACK's backward error bounds the eigenvalue instead.
        scale = float(np.abs(a).sum(axis=1).max())
        lower = max(0.0, float(lam[0]) - 4 * m * _EPS * scale)
    return _PieceRate(lower, upper, rho, res, 0, "dense", x)


def refine(solver, weights, ground, rtol, *, max_iterations, deadline=None, zero=None):
    """Step ``solver`` (a :class:`Lobpcg1`) until the bracket of its vector is ``rtol`` wide,
    its width stops shrinking (the rounding floor), ``max_iterations`` is reached or the clock
    passes ``deadline``. Returns ``(lower, upper, rho, residual)`` of the last vector."""
    best = None
    stalled = 0
    while True:
        x = solver.x * np.sign(solver.x.sum())
        lower, upper, rho, res = rate_bounds(weights, ground, x, zero)
        width = (upper - lower) / lower if lower > 0 else np.inf
        if best is not None and width >= 0.5 * best[0]:
            stalled += 1
        else:
            stalled = 0
        if best is None or width < best[0]:
            best = (width, lower, upper, rho, res)
        if (width <= rtol or stalled >= 3 or solver.iterations >= max_iterations
                or (deadline is not None and time.perf_counter() > deadline)):
            return best[1:]
        for _ in range(_CHECK_EVERY):
            solver.step()


def _sparse_piece(weights, ground, rtol, max_iterations, x0=None):
    a = piece_matrix(weights, ground)
    m = amg_preconditioner(a)
    solver = Lobpcg1(a, m, np.ones(a.shape[0]) if x0 is None else x0)
    lower, upper, rho, res = refine(solver, weights, ground, rtol, max_iterations=max_iterations)
    return _PieceRate(lower, upper, rho, res, solver.iterations, "lobpcg",
                      solver.x * np.sign(solver.x.sum()))


def piece_rate(weights, ground, *, rtol=DEFAULT_RTOL, max_iterations=1000, dense_max=DENSE_MAX,
               x0=None):
    """The certified rate of one connected, grounded piece (a :class:`_PieceRate`)."""
    if weights.shape[0] <= dense_max:
        return _dense_piece(weights, ground, rtol)
    return _sparse_piece(weights, ground, rtol, max_iterations, x0)


def certified_rate(net, leaders, *, rtol=DEFAULT_RTOL, max_iterations=1000):
    """The convergence rate ``lambda_min(L_FF)`` with a rigorous bracket, at any network size.

    Parameters
    ----------
    net : Network
    leaders : sequence of int
        Leader ids: unique, in 0..n-1, at least one and fewer than n.
    rtol : float
        Relative width asked of the bracket, ``upper - lower <= rtol * lower`` (in (0, 0.1]).
    max_iterations : int
        LOBPCG steps allowed per piece above ``DENSE_MAX`` followers.

    Returns
    -------
    CertifiedRate

    Notes
    -----
    The followers are split into connected pieces (``L_FF`` is block diagonal over them); the rate
    is the smallest over the pieces, and exactly 0 when a piece has no edge to a leader. Pieces
    of up to ``DENSE_MAX`` followers take their eigenvector from LAPACK, larger ones from LOBPCG
    preconditioned by an AMG V-cycle; for each, the Rayleigh quotient bounds the rate above and
    the Collatz-Wielandt quotient ``min_j (L_FF x)_j / x_j`` below, both with their rounding
    errors bounded (module docstring). Iterations stop when the bracket is ``rtol`` wide or has
    stopped narrowing (its rounding floor, about ``eps * d_max / rate`` times the smoothness of
    the eigenvector); ``certified`` says which.

    Examples
    --------
    >>> import math
    >>> from leaderlab import path_network
    >>> r = certified_rate(path_network(10), [0])
    >>> exact = 2 - 2 * math.cos(math.pi / 19)
    >>> r.certified, math.isclose(r.rate, exact, rel_tol=1e-12), r.lower <= r.rate <= r.upper
    (True, True, True)
    >>> r.upper - r.lower <= 1e-8 * r.lower
    True
    """
    net = check_network(net)
    leaders = check_leaders(leaders, net.n)
    rtol = check_positive_float(rtol, "rtol")
    if rtol > 0.1:
        raise LeaderlabError(f"rtol == {rtol!r}, must be in (0, 0.1]")
    max_iterations = check_positive_int(max_iterations, "max_iterations")
    with one_blas_thread():
        pieces = FollowerPieces(net, leaders)
        rates = []
        for c in range(pieces.count):
            _, weights, ground = pieces.piece(c)
            if not ground.any():
                return CertifiedRate(0.0, 0.0, 0.0, rtol, True, 0.0, pieces.count, True, 0,
                                     "connectivity")
            rates.append(piece_rate(weights, ground, rtol=rtol, max_iterations=max_iterations))
    slow = min(rates, key=lambda r: r.rho)
    lower = min(r.lower for r in rates)
    upper = min(r.upper for r in rates)
    return CertifiedRate(float(slow.rho), float(lower), float(upper), rtol,
                         bool(upper - lower <= rtol * lower), float(slow.residual), pieces.count,
                         False, int(sum(r.iterations for r in rates)), slow.method)
