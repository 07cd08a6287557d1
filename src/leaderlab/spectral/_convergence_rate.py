"""The convergence rate lambda_min(L_FF), by dense LAPACK, shift-invert Lanczos or AMG-LOBPCG."""

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .._errors import LeaderlabError
from .._threads import blas_threads_for, one_blas_thread
from ..network._validation import check_leaders, check_network
from ._grounded_laplacian import dense_laplacian, followers_of, leaderless_mask

__all__ = ["convergence_rate", "RATE_METHODS", "amg_preconditioner", "vcycle_operator"]

RATE_METHODS = ("auto", "dense", "sparse", "shift-invert", "lobpcg")

# "auto" switches from dense LAPACK to sparse solvers above this many followers, and from
# shift-invert (a sparse LU) to LOBPCG with an AMG preconditioner above SHIFT_INVERT_MAX
# (measured in BENCHMARKS.md: LU fill-in grows faster than AMG's cost on 2-D geometric graphs).
DENSE_MAX = 400
SHIFT_INVERT_MAX = 5_000


def convergence_rate(net, leaders, *, method="auto", tol=1e-12):
    """Convergence rate of the followers: the smallest eigenvalue of the grounded Laplacian.

    Parameters
    ----------
    net : Network
    leaders : sequence of int
        Leader ids: unique, in 0..n-1, at least one and fewer than n.
    method : {"auto", "dense", "sparse", "shift-invert", "lobpcg"}
        "dense": LAPACK ``syevx`` for the smallest eigenvalue only. "shift-invert": Lanczos
        (ARPACK) on ``L_FF^{-1}`` from a sparse LU. "lobpcg": LOBPCG preconditioned by a
        smoothed-aggregation AMG V-cycle (pyamg). "sparse": whichever of the two sparse methods
        suits the size. "auto": dense up to 1000 followers, sparse above.
    tol : float
        Relative accuracy asked of the sparse solvers. The result agrees with dense LAPACK to
        about ``1e-9`` relative or better.

    Returns
    -------
    float
        ``lambda_min(L_FF)`` in 1/s (weights are gains in 1/s); the error of the ideal dynamics
        decays like ``exp(-rate * t)``.

    Notes
    -----
    The rate is exactly ``0.0`` when some connected component of the followers has no edge to a
    leader: those followers never feel the leaders. This is decided by graph connectivity (the
    network's connected components), not by comparing a computed eigenvalue with a threshold, so a
    returned positive rate always means every follower converges.

    Examples
    --------
    >>> from leaderlab import star_network
    >>> round(convergence_rate(star_network(5), [0]), 12)
    1.0
    >>> from leaderlab import Network
    >>> two_pairs = Network.from_adjacency([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]])
    >>> convergence_rate(two_pairs, [0])  # nodes 2 and 3 never feel the leader
    0.0
    """
    net = check_network(net)
    leaders = check_leaders(leaders, net.n)
    if method not in RATE_METHODS:
        raise LeaderlabError(f"method == {method!r}, must be one of {', '.join(RATE_METHODS)}")
    followers = followers_of(net.n, leaders)
    if leaderless_mask(net, leaders, followers).any():
        return 0.0
    nf = followers.size
    if method == "auto":
        method = "dense" if nf <= DENSE_MAX else "sparse"
    if method == "sparse":
        method = "shift-invert" if nf <= SHIFT_INVERT_MAX else "lobpcg"
    if method == "dense":
        return _dense_rate(net, followers)
    l_ff = sp.csr_array(net.laplacian[followers][:, followers])
    if nf == 1:
        return float(l_ff.toarray()[0, 0])
    # The sparse solvers' BLAS calls are on a few vectors (ARPACK's and LOBPCG's bases, the AMG
    # coarse solve): threads never paid there (n = 100,000: 4.0 s with one OpenBLAS thread,
    # 4.1 s with two on an idle machine) and cost 4x with other programs running.
    with one_blas_thread():
        if method == "shift-invert":
            return _shift_invert_rate(l_ff, tol)
        return _lobpcg_rate(l_ff, tol)


def smallest_eigenvalue_dense(a):
    """Smallest eigenvalue of a dense symmetric matrix (LAPACK syevx, only that one)."""
    if a.shape[0] == 1:
        return float(a[0, 0])
    with blas_threads_for(a.shape[0]):
        return float(
            la.eigh(a, eigvals_only=True, subset_by_index=[0, 0], driver="evx", check_finite=False)[0]
        )


def _dense_rate(net, followers):
    lap = net.laplacian
    if net.n <= 4 * DENSE_MAX:
        dense = dense_laplacian(net)
        a = dense[np.ix_(followers, followers)]
    else:
        a = lap[followers][:, followers].toarray()
    return smallest_eigenvalue_dense(a)


def _shift_invert_rate(l_ff, tol):
    lu = spla.splu(sp.csc_array(l_ff), permc_spec="MMD_AT_PLUS_A")
    nf = l_ff.shape[0]
    op = spla.LinearOperator((nf, nf), matvec=lu.solve, dtype=np.float64)
    # Deterministic start vector: the same input gives the same float output every time.
    v0 = np.random.default_rng(0).standard_normal(nf)
    mu = spla.eigsh(op, k=1, which="LM", v0=v0, tol=tol, return_eigenvectors=False)
    return float(1.0 / mu[0])


def amg_preconditioner(a):
    """A smoothed-aggregation AMG V-cycle for the sparse symmetric positive definite ``a``, as a
    ``LinearOperator`` approximating ``a^{-1}`` (pyamg).

    One forward Gauss-Seidel sweep before and one backward after keep the V-cycle symmetric
    (LOBPCG and conjugate gradients need a symmetric positive definite preconditioner) at half
    the default's cost; the iteration count is set by the spectral gap, not by a stronger
    smoother (measured).
    """
    import pyamg

    # pyamg estimates spectral radii from numpy's global random state: fix it for the set-up,
    # so that the same matrix always gets the same hierarchy (and results do not depend on what
    # ran before in the process), and give the caller's state back.
    state = np.random.get_state()
    np.random.seed(0)
    try:
        ml = pyamg.smoothed_aggregation_solver(
            a, symmetry="hermitian", max_coarse=500,
            presmoother=("gauss_seidel", {"sweep": "forward"}),
            postsmoother=("gauss_seidel", {"sweep": "backward"}),
        )
    finally:
        np.random.set_state(state)
    return vcycle_operator(ml)


def vcycle_operator(ml):
    """One V-cycle of the pyamg hierarchy ``ml`` as a ``LinearOperator`` (x0 = 0)."""
    levels, coarse = ml.levels, ml.coarse_solver

    # pyamg's own operator (``ml.aspreconditioner``) runs ``ml.solve(b, maxiter=1)``, which
    # forms the fine-level residual before and after the cycle only to test convergence: two of
    # the cycle's three fine-level products. This is the same cycle without them, the same
    # floating-point operations in the same order otherwise (tested bit for bit).
    def cycle(lvl, x, b):
        level = levels[lvl]
        level.presmoother(level.A, x, b)
        coarse_b = level.R @ (b - level.A @ x)
        coarse_x = np.zeros_like(coarse_b)
        if lvl == len(levels) - 2:
            coarse_x[:] = coarse(levels[-1].A, coarse_b)
        else:
            cycle(lvl + 1, coarse_x, coarse_b)
        x += level.P @ coarse_x
        level.postsmoother(level.A, x, b)

    def matvec(b):
        b = np.ravel(b)
        if len(levels) == 1:
            return coarse(levels[0].A, b)
        x = np.zeros_like(b)
        cycle(0, x, b)
        return x

    return spla.LinearOperator(levels[0].A.shape, matvec, dtype=np.float64)


def _lobpcg_rate(l_ff, tol):
    nf = l_ff.shape[0]
    if nf <= 32:  # LOBPCG itself falls back to dense below a few blocks
        return smallest_eigenvalue_dense(l_ff.toarray())
    m = amg_preconditioner(l_ff)
    # One vector: measured faster than blocks of 2 or 4 on geometric networks (fewer flops per
    # iteration outweigh the extra iterations), and LOBPCG still finds the smallest eigenvalue.
    vecs = np.random.default_rng(0).standard_normal((nf, 1))
    scale = float(l_ff.diagonal().max())
    # The Rayleigh quotient's error is about residual**2 / gap. A first pass to a residual of
    # 1e-6 of the matrix scale gives lambda to a few digits; the second asks a residual of
    # 1e-5 * lambda, which puts the relative error of lambda near 1e-10 when the gap is of the
    # order of lambda, and far below when it is larger (see tests and BENCHMARKS.md).
    lam = None
    for rtol in (1e-6 * scale, None):
        if rtol is None:
            rtol = min(1e-8 * scale, max(tol, 1e-15) ** 0.5 * 10 * lam)
        for _ in range(4):  # restarts, in case maxiter ran out first
            vals, vecs = spla.lobpcg(l_ff, vecs, M=m, largest=False, tol=rtol, maxiter=500)
            v = vecs[:, 0]
            lam = float(v @ (l_ff @ v) / (v @ v))
            if np.linalg.norm(l_ff @ v - lam * v) <= 2 * rtol * np.linalg.norm(v):
                break
    return lam
