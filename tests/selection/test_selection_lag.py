"""The lag objectives (hitting times L_FF^{-1} 1) and lag_greedy: closed forms, brute force, the
plain greedy's picks, and the search methods optimising them by name."""

import itertools

import numpy as np
import pytest
import scipy.linalg as la
import scipy.sparse as sp

import leaderlab as ll
from leaderlab.selection import objective_score
from leaderlab.selection._lag import hitting_times
from leaderlab.spectral import grounded_laplacian


def _brute_h(net, leaders):
    l_ff, _ = grounded_laplacian(net, leaders)
    return la.solve(l_ff.toarray(), np.ones(l_ff.shape[0]))


@pytest.mark.parametrize("n", [2, 3, 7, 20])
def test_closed_forms(n):
    i = np.arange(n, dtype=float)
    np.testing.assert_allclose(hitting_times(ll.path_network(n), [0]), (i * (2 * n - 1 - i) / 2)[1:], rtol=1e-12)
    if n >= 3:
        np.testing.assert_allclose(hitting_times(ll.path_network(n), [0, n - 1]), (i * (n - 1 - i) / 2)[1:-1],
                                   rtol=1e-12)
        np.testing.assert_allclose(hitting_times(ll.ring_network(n), [0]), (i * (n - i) / 2)[1:], rtol=1e-12)


def test_star_led_from_its_centre_and_scores():
    w = np.array([0.25, 1.0, 3.0, 10.0])
    n = w.size + 1
    r = np.r_[np.zeros(w.size, int), np.arange(1, n)]
    c = np.r_[np.arange(1, n), np.zeros(w.size, int)]
    net = ll.Network(sp.csr_array((np.r_[w, w], (r, c)), shape=(n, n)))
    np.testing.assert_allclose(hitting_times(net, [0]), 1 / w, rtol=1e-12)
    assert objective_score(net, [0], "lag") == pytest.approx(4.0)
    assert objective_score(net, [0], "mean_lag") == pytest.approx(np.mean(1 / w))


def test_leaderless_components_score_inf():
    a = sp.csr_array(np.array([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 2], [0, 0, 2, 0]], float))
    net = ll.Network(a)
    assert objective_score(net, [0], "lag") == np.inf
    assert objective_score(net, [0, 2], "lag") == pytest.approx(1.0)


@pytest.mark.parametrize("seed", range(10))
def test_hitting_times_on_paper_networks_against_a_dense_solve(seed):
    net = ll.random_geometric_network(100, seed=seed)
    leaders = ll.select_leaders(net, 3, "kmeans", seed=seed)
    np.testing.assert_allclose(hitting_times(net, leaders), _brute_h(net, leaders), rtol=1e-10)


def _brute_best(net, k, objective):
    best, arg = np.inf, None
    for s in itertools.combinations(range(net.n), k):
        v = objective_score(net, list(s), objective)
        if v < best - 1e-12:
            best, arg = v, s
    return best, arg


@pytest.mark.parametrize("objective", ["lag", "mean_lag"])
@pytest.mark.parametrize("seed", [1, 2])
def test_exhaustive_and_huge_random_find_the_brute_force_optimum(objective, seed):
    net = ll.random_geometric_network(12, side=4.0, seed=seed)
    for k in (1, 2, 3):
        best, _ = _brute_best(net, k, objective)
        ex = ll.select_leaders(net, k, "exhaustive", objective=objective)
        assert objective_score(net, ex, objective) == pytest.approx(best, rel=1e-12)
        # C(12, k) <= 220 sets: huge random's draws cover them at this size.
        hr = ll.select_leaders(net, k, "huge_random", objective=objective, seed=seed, samples=5000)
        assert objective_score(net, hr, objective) == pytest.approx(best, rel=1e-12)
        ls = ll.select_leaders(net, k, "local_search", objective=objective)
        assert objective_score(net, ls, objective) >= best * (1 - 1e-12)


@pytest.mark.parametrize("objective", ["lag", "mean_lag"])
@pytest.mark.parametrize("seed", range(4))
def test_lag_greedy_picks_the_plain_greedys_leaders(objective, seed):
    net = ll.random_geometric_network(60, side=7.0, seed=seed)
    for k in (1, 2, 5, 8):
        fast = ll.select_leaders(net, k, "lag_greedy", objective=objective)
        plain = ll.select_leaders(net, k, "greedy", objective=objective)
        assert fast.tolist() == plain.tolist()


def test_lag_greedy_on_a_disconnected_network_and_its_prefixes():
    a = sp.block_diag([ll.path_network(5).weights, ll.path_network(4).weights], format="csr")
    net = ll.Network(sp.csr_array(a))
    for k in (1, 2, 3, 4):
        assert ll.select_leaders(net, k, "lag_greedy").tolist() == ll.select_leaders(net, k, "greedy",
                                                                                    objective="lag").tolist()
    from leaderlab.selection._lag import lag_greedy_order

    order = lag_greedy_order(net, 4)
    for k in range(1, 5):
        assert sorted(order[:k].tolist()) == ll.select_leaders(net, k, "lag_greedy").tolist()
