"""Leader selection: one conformance suite over every method, known optima, brute-force truths."""

import itertools
import math

import numpy as np
import pytest

import leaderlab as ll
from leaderlab import METHOD_INFO, METHODS, LeaderlabError, select_leaders

# Tolerance on rates compared across methods: far above LAPACK rounding, far below real gaps.
RTOL = 1e-9


def weighted_path(n, seed, ring=False):
    rng = np.random.default_rng(seed)
    w = np.zeros((n, n))
    m = n if ring else n - 1
    for i in range(m):
        j = (i + 1) % n
        w[i, j] = w[j, i] = rng.uniform(0.5, 5.0)
    return ll.Network(w)


def brute_force(net, k):
    """(best rate, lexicographically smallest best set) over itertools.combinations."""
    rates = {c: ll.convergence_rate(net, list(c)) for c in itertools.combinations(range(net.n), k)}
    best = max(rates.values())
    tol = 1e-10 * 2 * net.degrees.max()
    return best, min(c for c, r in rates.items() if r >= best - tol)


GEOMETRIC = ll.random_geometric_network(24, seed=5)
RING = weighted_path(24, seed=1, ring=True)


def net_for(method):
    return RING if method == "exact_1d" else GEOMETRIC


# -- conformance: every registered method ---------------------------------------------------------
@pytest.mark.parametrize("method", sorted(METHODS))
def test_conformance(method):
    net = net_for(method)
    # feasible_rate fails (by design, in one line) where no set's limit fits bodies: with one
    # leader every follower's limit is the leader's place; on this network k = 4 is the first.
    for k in (4, 5) if method == "feasible_rate" else (1, 3):
        leaders = select_leaders(net, k, method, seed=11)
        assert leaders.dtype == np.int64 and leaders.shape == (k,)
        assert np.all(np.diff(leaders) > 0), "sorted and unique"
        assert leaders.min() >= 0 and leaders.max() < net.n
        assert np.array_equal(leaders, select_leaders(net, k, method, seed=11)), "same seed"
        # The same through the registry function directly, with a Generator as the seed.
        direct = METHODS[method](net, k, rng=np.random.default_rng(11))
        assert np.array_equal(np.sort(direct), leaders)
    for bad_k in (0, -1, net.n, net.n + 3):
        with pytest.raises(LeaderlabError, match="k =="):
            select_leaders(net, bad_k, method, seed=0)
    with pytest.raises(LeaderlabError, match="unknown option 'no_such_option'"):
        select_leaders(net, 2, method, seed=0, no_such_option=1)


def _orders():
    from leaderlab.selection._registry import ORDERS

    return ORDERS


def test_the_prefix_consistent_methods_are_registered():
    # The sweep shares a pick order only among these; a method added here must pass the test below.
    assert set(_orders()) == {"greedy", "eigenvector_greedy", "top_single", "fast_greedy", "lag_greedy"}
    assert set(_orders()) <= set(METHODS)


@pytest.mark.parametrize("method", ["greedy", "eigenvector_greedy", "top_single", "fast_greedy", "lag_greedy"])
@pytest.mark.parametrize("net", [GEOMETRIC, ll.random_geometric_network(30, seed=8, connected="allow"),
                                 ll.path_network(11), ll.star_network(9)],
                         ids=["geometric", "disconnected", "path", "star"])
def test_pick_order_prefixes_are_the_method_for_every_k(method, net):
    """A registered pick order gives, for every k, exactly the method's own leaders (computed
    from scratch); continuing from a prefix (``start``) gives the order computed in one go."""
    import inspect

    order_fn = _orders()[method]
    K = net.n - 1
    order = order_fn(net, K)
    assert order.dtype == np.int64 and np.unique(order).size == K
    for k in range(1, K + 1):
        assert np.array_equal(np.sort(order[:k]), select_leaders(net, k, method)), k
    if "start" in inspect.signature(order_fn).parameters:
        assert np.array_equal(order_fn(net, K, start=order_fn(net, 3)), order)
        assert np.array_equal(order_fn(net, 2, start=order), order[:2])


@pytest.mark.parametrize("method", sorted(METHODS))
def test_metadata(method):
    info = METHOD_INFO[method]
    assert set(info) == {"description", "source", "complexity", "max_n"}
    assert info["description"] and info["source"] and "O(" in info["complexity"]
    assert info["max_n"] is None or info["max_n"] >= 400
    assert METHODS[method].__doc__ and "Examples" in METHODS[method].__doc__


def test_registry_is_plain_and_complete():
    assert set(METHODS) == set(METHOD_INFO) == {
        "random", "max_degree", "average_degree", "kmeans", "kmeans_max_degree", "agglomerative",
        "spectral", "huge_random", "greedy_naive", "greedy", "eigenvector_greedy", "top_single", "fast_greedy",
        "exact_1d", "exhaustive", "local_search", "feasible_rate", "lag_greedy",
    }
    assert isinstance(METHODS, dict)  # a dict that adds installed packages' methods when first read


def test_unknown_method_lists_valid_ones():
    with pytest.raises(LeaderlabError, match="must be one of random, max_degree"):
        select_leaders(GEOMETRIC, 2, "kmean")
    with pytest.raises(LeaderlabError, match="its options are: weighted"):
        select_leaders(GEOMETRIC, 2, "max_degree", weight=False)


def test_callable_method_and_bad_results():
    def first_k(net, k, *, rng, offset=0):
        return np.arange(offset, offset + k)[::-1]

    assert select_leaders(GEOMETRIC, 3, first_k, offset=2).tolist() == [2, 3, 4]
    with pytest.raises(LeaderlabError, match="valid options: offset"):
        select_leaders(GEOMETRIC, 3, first_k, other=1)
    with pytest.raises(LeaderlabError, match="invalid leaders"):
        select_leaders(GEOMETRIC, 2, lambda net, k, *, rng: np.array([1, 1]))
    with pytest.raises(LeaderlabError, match="not 2 integer node ids"):
        select_leaders(GEOMETRIC, 2, lambda net, k, *, rng: np.array([1]))


def test_size_limits_refuse_clearly():
    big = ll.Network(np.zeros((401, 401)))
    with pytest.raises(LeaderlabError, match="at most 400 nodes"):
        select_leaders(big, 2, "greedy_naive")
    for name, info in METHOD_INFO.items():
        if info["max_n"] is not None:
            assert info["max_n"] >= 400, name


# -- known optima -------------------------------------------------------------------------------
@pytest.mark.parametrize("method", ["exact_1d", "exhaustive", "huge_random"])
def test_path_of_nine(method):
    net = ll.path_network(9)
    leaders = select_leaders(net, 3, method, seed=0)
    assert leaders.tolist() == [1, 4, 7]
    assert ll.convergence_rate(net, leaders) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("method", ["exact_1d", "exhaustive", "huge_random"])
def test_ring_of_twelve(method):
    net = ll.ring_network(12)
    leaders = select_leaders(net, 3, method, seed=0)
    assert leaders.tolist() == [0, 4, 8]  # the lowest of the four optimal rotations
    assert ll.convergence_rate(net, leaders) == pytest.approx(2 - 2 * math.cos(math.pi / 4), rel=1e-12)


@pytest.mark.parametrize("seed", range(4))
def test_exhaustive_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    n, k = int(rng.integers(8, 12)), int(rng.integers(1, 4))
    nets = [
        ll.random_geometric_network(n, side=4.0, radius=2.0, seed=seed),
        ll.erdos_renyi_network(n, 0.25, weights=(0.0, 5.0), seed=seed),  # often disconnected
    ]
    for net in nets:
        best, best_set = brute_force(net, k)
        got = select_leaders(net, k, "exhaustive")
        assert tuple(got.tolist()) == best_set
        assert ll.convergence_rate(net, got) == pytest.approx(best, rel=RTOL, abs=1e-12)


def test_no_method_beats_exhaustive():
    net = ll.random_geometric_network(14, side=5.0, radius=2.0, seed=3)
    k = 3
    best = ll.convergence_rate(net, select_leaders(net, k, "exhaustive"))
    assert best == pytest.approx(brute_force(net, k)[0], rel=RTOL)
    for method in METHODS:
        if method == "exact_1d":
            continue
        rate = ll.convergence_rate(net, select_leaders(net, k, method, seed=2))
        assert rate <= best * (1 + RTOL), method


@pytest.mark.parametrize("seed", range(6))
def test_exact_1d_equals_brute_force_on_weighted_paths_and_rings(seed):
    rng = np.random.default_rng(100 + seed)
    n, k = int(rng.integers(6, 12)), int(rng.integers(1, 4))
    for ring in (False, True):
        net = weighted_path(n, seed, ring=ring)
        best, best_set = brute_force(net, k)
        got = select_leaders(net, k, "exact_1d")
        assert ll.convergence_rate(net, got) == pytest.approx(best, rel=RTOL)
        assert tuple(got.tolist()) == best_set


def test_exact_1d_relabelled_path_and_errors():
    base = weighted_path(10, seed=3)
    perm = np.random.default_rng(0).permutation(10)
    w = base.weights.toarray()[np.ix_(perm, perm)]
    net = ll.Network(w)
    got = select_leaders(net, 3, "exact_1d")
    assert ll.convergence_rate(net, got) == pytest.approx(brute_force(net, 3)[0], rel=RTOL)
    for bad in (ll.star_network(5), ll.grid_network(3, 3), ll.Network(np.zeros((4, 4)))):
        with pytest.raises(LeaderlabError, match="path or ring"):
            select_leaders(bad, 1, "exact_1d")


def test_huge_random_equals_exhaustive_when_all_sets_fit():
    for seed in range(3):
        net = ll.random_geometric_network(12, side=5.0, radius=2.0, seed=seed)
        for k in (2, 3):
            assert math.comb(12, k) <= 10_000
            assert np.array_equal(
                select_leaders(net, k, "huge_random", seed=seed), select_leaders(net, k, "exhaustive")
            )


def test_exhaustive_refuses_above_max_sets():
    with pytest.raises(LeaderlabError, match="max_sets"):
        select_leaders(GEOMETRIC, 5, "exhaustive", max_sets=1000)


@pytest.mark.parametrize("start", ["kmeans", "random", "max_degree", "average_degree"])
def test_local_search_never_below_start(start):
    for seed in range(3):
        net = ll.random_geometric_network(40, seed=seed)
        for k in (2, 5):
            begin = select_leaders(net, k, start, seed=seed)
            end = select_leaders(net, k, "local_search", seed=seed, start=start)
            assert ll.convergence_rate(net, end) >= ll.convergence_rate(net, begin)
            explicit = select_leaders(net, k, "local_search", start=begin.tolist())
            assert np.array_equal(explicit, end)


def test_local_search_ends_at_a_swap_local_optimum():
    for net, k in [(ll.path_network(9), 3), (ll.random_geometric_network(25, seed=4), 3)]:
        got = select_leaders(net, k, "local_search", start=list(range(k)))
        rate = ll.convergence_rate(net, got)
        tol = 1e-10 * 2 * net.degrees.max()
        for pos in range(k):
            for f in set(range(net.n)) - set(got.tolist()):
                trial = got.copy()
                trial[pos] = f
                assert ll.convergence_rate(net, trial) <= rate + tol


def test_local_search_checks_start():
    net = ll.path_network(9)
    with pytest.raises(LeaderlabError, match="start has 2 leaders"):
        select_leaders(net, 3, "local_search", start=[0, 1])
    with pytest.raises(LeaderlabError, match="recurse"):
        select_leaders(net, 3, "local_search", start="local_search")


# -- degree and random methods ------------------------------------------------------------------
def test_degree_methods_and_ties():
    net = ll.star_network(6)  # hub 0 of degree 5, five leaves of degree 1
    assert select_leaders(net, 1, "max_degree").tolist() == [0]
    assert select_leaders(net, 3, "max_degree").tolist() == [0, 1, 2]  # ties: lowest ids
    assert select_leaders(net, 2, "average_degree").tolist() == [1, 2]  # mean 5/3: leaves closer
    w = np.array([[0, 10, 0, 0], [10, 0, 1, 1], [0, 1, 0, 0], [0, 1, 0, 0]], dtype=float)
    net = ll.Network(w)
    assert select_leaders(net, 1, "max_degree").tolist() == [1]
    assert select_leaders(net, 2, "max_degree").tolist() == [0, 1]  # weighted: 11, 10, 1, 1
    assert select_leaders(net, 2, "max_degree", weighted=False).tolist() == [0, 1]  # counts 1,3,1,1: tie->0


def test_random_is_uniform_enough_and_seeded():
    net = ll.Network(np.zeros((10, 10)))
    counts = np.zeros(10)
    for s in range(600):
        counts[select_leaders(net, 3, "random", seed=s)] += 1
    assert counts.sum() == 1800 and np.all(np.abs(counts - 180) < 60)
    assert not np.array_equal(select_leaders(net, 5, "random", seed=1), select_leaders(net, 5, "random", seed=2))


@pytest.mark.parametrize("ring", [False, True])
def test_exact_1d_equals_exhaustive_on_longer_weighted_graphs(ring):
    # Long enough that the evenly-spaced floor skips most segments.
    net = weighted_path(24, seed=7, ring=ring)
    for k in (1, 3, 4):
        a, b = select_leaders(net, k, "exact_1d"), select_leaders(net, k, "exhaustive")
        assert np.array_equal(a, b), k
