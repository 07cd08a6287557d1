"""The certified rate: its bracket holds against dense LAPACK, closed forms and perturbed vectors."""

import math

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp

import leaderlab as ll
from leaderlab import LeaderlabError
from leaderlab.spectral._certified_rate import (
    FollowerPieces,
    Lobpcg1,
    certified_rate,
    piece_matrix,
    rate_bounds,
)
from leaderlab.spectral._convergence_rate import amg_preconditioner
from scale_reference import dense_rate, paper_network

EPS = np.finfo(float).eps


@pytest.mark.parametrize("n, seed, k", [(100, 1, 1), (100, 2, 5), (600, 3, 1), (600, 4, 6),
                                        (1500, 5, 15), (2500, 6, 25)])
def test_certified_rate_within_its_tolerance_of_dense_lapack(n, seed, k):
    """Dense pieces (n = 100) and LOBPCG pieces (n >= 600): the bracket holds the LAPACK value
    (up to LAPACK's own error) and is rtol wide."""
    net = paper_network(n, seed)
    leaders = np.sort(np.random.default_rng(seed).choice(n, k, replace=False))
    r = certified_rate(net, leaders, rtol=1e-8)
    exact, err = dense_rate(net, leaders)
    assert r.certified and r.width <= 1e-8
    assert r.lower - err <= exact <= r.upper + err
    assert r.rate == pytest.approx(exact, rel=1e-8)
    assert r.method == ("dense" if n - k <= 400 else "lobpcg")
    assert r.pieces == 1 and not r.leaderless


def test_closed_forms():
    # A path led from one end: 2 - 2 cos(pi / (2n - 1)); a star led by its hub: 1.
    for n in (10, 500, 2000):
        r = certified_rate(ll.path_network(n), [0], rtol=1e-9)
        exact = 2 - 2 * math.cos(math.pi / (2 * n - 1))
        assert r.lower * (1 - 1e-12) <= exact <= r.upper * (1 + 1e-12), n
    r = certified_rate(ll.star_network(800), [0])
    assert r.lower <= 1.0 <= r.upper and r.rate == pytest.approx(1.0, rel=1e-12)


def test_bounds_bracket_for_any_vector():
    """Rayleigh above and Collatz-Wielandt below hold for perturbed, random and partly zeroed
    vectors, not only near the eigenvector."""
    net = paper_network(300, 7)
    leaders = np.array([3, 100, 200])
    pieces = FollowerPieces(net, leaders)
    _, w, ground = pieces.piece(0)
    a = piece_matrix(w, ground).toarray()
    lam, vec = la.eigh(a)
    err = 8 * a.shape[0] * EPS * float(np.abs(a).sum(axis=1).max())  # LAPACK's own error
    v = np.abs(vec[:, 0])
    rng = np.random.default_rng(0)
    for scale in (0.0, 1e-8, 1e-4, 1e-2, 0.3, 3.0):
        x = v * np.exp(scale * rng.standard_normal(v.size))  # positive: both bounds apply
        lower, upper, rho, res = rate_bounds(w, ground, x)
        assert lower - err <= lam[0] <= upper + err, scale
        assert (lower > 0) == (scale <= 1e-4), scale  # a rough vector's quotients go negative
        if scale >= 1e-4:  # far from the eigenvector the bracket is wide: strictly inside
            assert lower < lam[0] < upper
    x = rng.standard_normal(v.size)  # signs mixed: only the Rayleigh bound
    lower, upper, _, _ = rate_bounds(w, ground, x)
    assert lower == 0.0 and upper >= lam[0]
    # Held entries: the bounds are those of the matrix without them.
    zero = np.zeros(v.size, dtype=bool)
    zero[[5, 17]] = True
    keep = np.flatnonzero(~zero)
    sub = la.eigh(a[np.ix_(keep, keep)])[0][0]
    x = v * (1 + 1e-3 * np.cos(np.arange(v.size)))
    x[zero] = 0.0
    lower, upper, _, _ = rate_bounds(w, ground, x, zero)
    assert 0 < lower < sub < upper


def test_bracket_tightens_with_the_vector():
    net = paper_network(300, 8)
    _, w, ground = FollowerPieces(net, [0]).piece(0)
    a = piece_matrix(w, ground).toarray()
    lam, vec = la.eigh(a)
    v = np.abs(vec[:, 0])
    err = 8 * a.shape[0] * EPS * float(np.abs(a).sum(axis=1).max())
    widths = []
    for scale in (1e-4, 1e-6, 1e-8):
        x = v * (1 + scale * np.sin(np.arange(v.size)))
        lower, upper, _, _ = rate_bounds(w, ground, x)
        assert lower - err <= lam[0] <= upper + err
        widths.append((upper - lower) / lam[0])
    # Collatz-Wielandt is first order in the vector's entrywise error, times d_max / rate.
    assert widths[0] > 50 * widths[1] > 2500 * widths[2]
    assert widths[2] < 1e-4


def test_lobpcg1_with_held_entries_is_the_smaller_problem():
    net = paper_network(800, 9)
    leaders = np.array([10])
    _, w, ground = FollowerPieces(net, leaders).piece(0)
    a = piece_matrix(w, ground)
    m = amg_preconditioner(a)
    held = [4, 300]
    solver = Lobpcg1(a, m, np.ones(a.shape[0]), zero=held)
    for _ in range(60):
        solver.step()
    keep = np.setdiff1d(np.arange(a.shape[0]), held)
    exact = la.eigvalsh(a.toarray()[np.ix_(keep, keep)])[0]
    assert solver.rho == pytest.approx(exact, rel=1e-10)
    assert np.all(solver.x[held] == 0.0)
    # With the Green's function of a held entry as a second start, the first Ritz value is an
    # upper bound already close to the answer.
    e = np.zeros(a.shape[0])
    e[4] = 1.0
    warm = Lobpcg1(a, m, np.ones(a.shape[0]), zero=4, extra=m @ e)
    exact4 = la.eigvalsh(np.delete(np.delete(a.toarray(), 4, 0), 4, 1))[0]
    assert exact4 <= warm.rho * (1 + 1e-12)


def test_pieces_leaderless_and_errors():
    # Two components, one leader: the other component is leaderless, the rate exactly 0.
    w = sp.block_diag([ll.path_network(5).weights, ll.path_network(4).weights]).tocsr()
    net = ll.Network(w)
    r = certified_rate(net, [0])
    assert r.leaderless and r.rate == r.lower == r.upper == 0.0 and r.certified
    # A leader in each: two pieces, the slower (the longer path) sets the rate.
    r = certified_rate(net, [0, 5])
    assert r.pieces == 2 and r.lower <= 2 - 2 * math.cos(math.pi / 9) <= r.upper
    # A leader cutting a path in two: two grounded pieces.
    r = certified_rate(ll.path_network(9), [4])
    assert r.pieces == 2 and r.rate == pytest.approx(2 - 2 * math.cos(math.pi / 9), rel=1e-12)
    for bad in ({"rtol": 0.0}, {"rtol": 0.5}, {"rtol": float("nan")}, {"max_iterations": 0}):
        with pytest.raises(LeaderlabError):
            certified_rate(net, [0], **bad)
    with pytest.raises(LeaderlabError):
        certified_rate(net, list(range(9)))
    assert set(r.to_dict()) >= {"rate", "lower", "upper", "rtol", "certified", "width"}


def test_vcycle_is_pyamgs_own_and_the_hierarchy_is_deterministic():
    import pyamg

    from leaderlab.spectral._convergence_rate import vcycle_operator

    net = paper_network(6000, 10)
    f = np.arange(1, net.n)
    a = sp.csr_array(net.laplacian[f][:, f])
    ml = pyamg.smoothed_aggregation_solver(
        a, symmetry="hermitian", max_coarse=500,
        presmoother=("gauss_seidel", {"sweep": "forward"}),
        postsmoother=("gauss_seidel", {"sweep": "backward"}))
    x = np.random.default_rng(0).standard_normal((a.shape[0], 2))
    assert np.array_equal(vcycle_operator(ml) @ x, ml.aspreconditioner(cycle="V") @ x)
    # pyamg draws from numpy's global state; the preconditioner does not depend on it, and the
    # caller's state is left as it was.
    np.random.seed(1)
    m1 = amg_preconditioner(a)
    after = np.random.rand()
    np.random.seed(2)
    m2 = amg_preconditioner(a)
    np.random.seed(1)
    assert np.random.rand() == after
    assert np.array_equal(m1 @ x[:, 0], m2 @ x[:, 0])
