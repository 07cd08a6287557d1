"""Grounded Laplacian, limit state and convergence rate against closed forms and dense LAPACK."""

import math

import numpy as np
import pytest
import scipy.linalg as sla

import leaderlab as ll
from leaderlab import LeaderlabError, Network

SPARSE = ["sparse", "shift-invert", "lobpcg"]
ALL = ["auto", "dense"] + SPARSE


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("n", [2, 5, 17, 40])
def test_path_one_end_leader(n, method):
    rate = ll.convergence_rate(ll.path_network(n), [0], method=method)
    assert rate == pytest.approx(2 - 2 * math.cos(math.pi / (2 * n - 1)), rel=1e-10)


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("n", [3, 8, 31])
def test_ring_one_leader(n, method):
    for leader in (0, n // 2):
        rate = ll.convergence_rate(ll.ring_network(n), [leader], method=method)
        assert rate == pytest.approx(2 - 2 * math.cos(math.pi / n), rel=1e-10)


@pytest.mark.parametrize("method", ALL)
def test_star_centre_leader(method):
    assert ll.convergence_rate(ll.star_network(12), [0], method=method) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("method", ALL)
@pytest.mark.parametrize("k", [1, 2, 5, 9])
def test_complete_graph_any_k_leaders(k, method):
    rng = np.random.default_rng(k)
    leaders = rng.choice(10, size=k, replace=False)
    assert ll.convergence_rate(ll.complete_network(10), leaders, method=method) == pytest.approx(k, rel=1e-10)


def test_scaled_weights_scale_the_rate():
    net = ll.random_geometric_network(60, seed=5)
    scaled = Network(net.weights * 3.5, net.positions)
    for method in ALL:
        r1 = ll.convergence_rate(net, [1, 20], method=method)
        r2 = ll.convergence_rate(scaled, [1, 20], method=method)
        assert r2 == pytest.approx(3.5 * r1, rel=1e-9)
    w = ll.path_network(6, weight=4.0)
    assert ll.convergence_rate(w, [0]) == pytest.approx(4 * (2 - 2 * math.cos(math.pi / 11)), rel=1e-12)


def test_grounded_laplacian_blocks():
    net = ll.random_geometric_network(30, seed=1)
    leaders = [4, 2, 17]
    l_ff, followers = ll.grounded_laplacian(net, leaders)
    full = net.laplacian.toarray()
    keep = [i for i in range(30) if i not in leaders]
    np.testing.assert_array_equal(followers, keep)
    np.testing.assert_array_equal(l_ff.toarray(), full[np.ix_(keep, keep)])
    assert (l_ff != l_ff.T).nnz == 0


# 200: nf <= 400, "auto" is dense; 1700: "auto" is shift-invert, and n > 1600 = 4 DENSE_MAX takes
# the dense method's uncached slice (the n = 1200 and 3000 cases add size only: each costs dense
# eigendecompositions of 1200 and 3000 followers, about 3 min at 3000, so they are slow).
@pytest.mark.parametrize("n", [200, 1700, pytest.param(1200, marks=pytest.mark.slow),
                               pytest.param(3000, marks=pytest.mark.slow)])
def test_dense_and_sparse_agree_on_geometric_networks(n):
    side = 10 * math.sqrt(n / 100)
    net = ll.random_geometric_network(n, side=side, seed=n)
    rng = np.random.default_rng(n)
    for k in (1, max(1, n // 100)):
        leaders = rng.choice(n, size=k, replace=False)
        l_ff, _ = ll.grounded_laplacian(net, leaders)
        # Independent truth: the full symmetric eigensolver of numpy.
        truth = np.linalg.eigvalsh(l_ff.toarray())[0]
        for method in ALL:
            assert ll.convergence_rate(net, leaders, method=method) == pytest.approx(truth, rel=1e-9)


def _two_components():
    a = np.zeros((6, 6))
    for u, v in [(0, 1), (1, 2), (3, 4), (4, 5)]:
        a[u, v] = a[v, u] = 1.0
    return Network(a)


@pytest.mark.parametrize("method", ALL)
def test_leaderless_component_gives_exact_zero(method):
    net = _two_components()
    assert ll.convergence_rate(net, [0], method=method) == 0.0
    assert ll.convergence_rate(net, [0, 4], method=method) > 0
    # A middle leader splits a path into two follower groups, each touching it: L_FF = I.
    assert ll.convergence_rate(ll.path_network(3), [1], method=method) == pytest.approx(1.0)
    # Geometric network with an isolated agent and the leader elsewhere.
    geo = ll.random_geometric_network(50, radius=1.0, seed=2, connected="allow")
    assert not geo.is_connected
    assert ll.convergence_rate(geo, [0], method=method) == 0.0


def test_leaderless_followers_mask():
    mask = ll.leaderless_followers(_two_components(), [0])
    np.testing.assert_array_equal(mask, [False, False, True, True, True])


def test_limit_state_closed_form_path():
    # Leaders at both ends of a uniform path: followers settle on the straight line between them.
    net = ll.path_network(6)
    x = np.zeros(6)
    x[0], x[5] = 1.0, 6.0
    np.testing.assert_allclose(ll.limit_state(net, [0, 5], x), [2, 3, 4, 5], rtol=1e-12)
    # One leader: everyone goes to it.
    np.testing.assert_allclose(ll.limit_state(ll.ring_network(7), [3], np.arange(7.0)), np.full(6, 3.0))


def test_limit_state_matches_dense_solve_and_is_a_fixed_point():
    net = ll.random_geometric_network(80, seed=9)
    leaders = [5, 30, 66]
    x = net.positions
    xf = ll.limit_state(net, leaders, x)
    lap = net.laplacian.toarray()
    f = [i for i in range(80) if i not in leaders]
    truth = -np.linalg.solve(lap[np.ix_(f, f)], lap[np.ix_(f, leaders)] @ x[leaders])
    np.testing.assert_allclose(xf, truth, rtol=1e-10, atol=1e-12)
    full = x.copy()
    full[f] = xf
    np.testing.assert_allclose((lap @ full)[f], 0, atol=1e-9)
    # Above the cached dense Laplacian (n > 400) but a dense factorisation of L_FF.
    mid = ll.random_geometric_network(600, side=25.0, seed=2)
    lead = [0, 300, 599]
    fm = np.setdiff1d(np.arange(600), lead)
    lm = mid.laplacian.toarray()
    truth = -np.linalg.solve(lm[np.ix_(fm, fm)], lm[np.ix_(fm, lead)] @ mid.positions[lead])
    np.testing.assert_allclose(ll.limit_state(mid, lead, mid.positions), truth, rtol=1e-10, atol=1e-11)
    # Large-network path (sparse LU) agrees with the dense one.
    big = ll.random_geometric_network(2500, side=50.0, seed=1)
    lead = np.arange(0, 2500, 100)
    fb = np.setdiff1d(np.arange(2500), lead)
    lb = big.laplacian.toarray()
    truth = -np.linalg.solve(lb[np.ix_(fb, fb)], lb[np.ix_(fb, lead)] @ big.positions[lead])
    np.testing.assert_allclose(ll.limit_state(big, lead, big.positions), truth, rtol=1e-9, atol=1e-10)


def test_limit_state_leaderless_component_is_its_mean():
    net = _two_components()
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0, 8.0])
    out = ll.limit_state(net, [0], x)
    np.testing.assert_allclose(out, [0, 0, 5, 5, 5])
    # Check against the matrix exponential of the full leaderless block (an independent route).
    lap = net.laplacian.toarray()[3:, 3:]
    np.testing.assert_allclose(sla.expm(-200 * lap) @ x[3:], [5, 5, 5], rtol=1e-9)


@pytest.mark.parametrize("leaders, words", [
    ([], "empty"), ([1, 1], "repeated"), ([0, 9], "out of range"), ([-1], "out of range"),
    ([0, 1, 2, 3, 4], "all 5 nodes"), ([0.5], "integer"), ([[0, 1]], "1-D"), (["a"], "integer"),
    ([True], "integer"),
])
def test_bad_leaders_raise(leaders, words):
    with pytest.raises(LeaderlabError, match=words):
        ll.convergence_rate(ll.path_network(5), leaders)


def test_bad_rate_method_and_state():
    with pytest.raises(LeaderlabError, match="method"):
        ll.convergence_rate(ll.path_network(5), [0], method="magic")
    with pytest.raises(LeaderlabError, match="shape"):
        ll.limit_state(ll.path_network(5), [0], np.zeros(4))
    with pytest.raises(LeaderlabError, match="Network"):
        ll.convergence_rate(np.eye(3), [0])


def test_leaders_accept_numpy_and_float_integers():
    net = ll.path_network(5)
    a = ll.convergence_rate(net, np.array([0, 4], dtype=np.int32))
    b = ll.convergence_rate(net, [4.0, 0.0])
    assert a == b


@pytest.mark.slow
@pytest.mark.parametrize("n", [30_000, 100_000])
def test_lobpcg_agrees_with_shift_invert_at_scale(n):
    net = ll.random_geometric_network(n, side=10 * math.sqrt(n / 100), seed=3, connected="allow")
    leaders = np.arange(0, n, 100)
    if ll.convergence_rate(net, leaders) == 0.0:
        pytest.skip("drawn network leaves a leaderless component")
    a = ll.convergence_rate(net, leaders, method="lobpcg")
    b = ll.convergence_rate(net, leaders, method="shift-invert")
    assert a == pytest.approx(b, rel=1e-9)
