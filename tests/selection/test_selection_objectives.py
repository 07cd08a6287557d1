"""Objectives optimised by name: every search method that compares leader sets takes
``objective=``; on toy objectives each one is checked against a brute-force truth (every subset,
or the plain greedy and swap loops written out here), and ``rate`` stays the default."""

import itertools
import math

import numpy as np
import pytest

import leaderlab as ll
from leaderlab import LeaderlabError, select_leaders
from leaderlab._declare import Objective
from leaderlab.selection._objectives import OBJECTIVES, objective_score, register_objective
from leaderlab.selection._registry import METHOD_OPTIONS

SEARCHES = ["greedy_naive", "greedy", "huge_random", "exhaustive", "local_search"]


def _edges_among(net, leaders):
    """Edges with both ends leaders: fewer is better (leaders spread out). Integer scores, so
    exact ties are everywhere and the tie rule decides."""
    inside = np.zeros(net.n, dtype=bool)
    inside[leaders] = True
    w = net.weights.tocoo()
    return float(np.count_nonzero(inside[w.row] & inside[w.col]) // 2)


def _degree_sum(net, leaders):
    """Summed weighted degree of the leaders: higher is better (a float score with a tolerance)."""
    return float(net.degrees[leaders].sum())


@pytest.fixture(scope="module", autouse=True)
def toy_objectives():
    added = [
        register_objective(Objective("edges_among", "", "lower", "edges among the leaders",
                                     score=_edges_among)),
        register_objective(Objective("degree_sum", "1/s", "higher", "summed weighted degree of the leaders",
                                     score=_degree_sum, tie_tol=lambda net: 1e-12 * float(net.degrees.sum()))),
    ]
    yield added
    for obj in added:
        del OBJECTIVES[obj.name]


def gain(name, net, leaders):
    obj = OBJECTIVES[name]
    s = obj.score(net, np.sort(np.asarray(leaders, dtype=np.int64)))
    return s if obj.better == "higher" else -s


def tol_of(name, net):
    t = OBJECTIVES[name].tie_tol
    return 0.0 if t is None else t(net)


def brute_best(name, net, k):
    """The lexicographically smallest k-set among those within the tolerance of the best gain."""
    sets = list(itertools.combinations(range(net.n), k))
    gains = [gain(name, net, s) for s in sets]
    top = max(gains)
    return [list(s) for s, g in zip(sets, gains) if g >= top - tol_of(name, net)][0]


def plain_greedy(name, net, k):
    chosen = []
    for _ in range(k):
        cand = [c for c in range(net.n) if c not in chosen]
        gains = [gain(name, net, chosen + [c]) for c in cand]
        top = max(gains)
        chosen.append(next(c for c, g in zip(cand, gains) if g >= top - tol_of(name, net)))
    return chosen


def plain_swaps(name, net, start):
    """First improvement, leader position by position, followers by increasing id."""
    cur = list(start)
    while True:
        g = gain(name, net, cur)
        for pos in range(len(cur)):
            for f in sorted(set(range(net.n)) - set(cur)):
                trial = cur[:pos] + [f] + cur[pos + 1:]
                if gain(name, net, trial) > g + tol_of(name, net):
                    cur = trial
                    break
            else:
                continue
            break
        else:
            return sorted(cur)


NETS = {
    "geometric": ll.random_geometric_network(10, seed=3),
    "path": ll.path_network(9),
    "disconnected": ll.random_geometric_network(11, seed=4, side=6.0, connected="allow"),
}


@pytest.mark.parametrize("objective", ["edges_among", "degree_sum"])
@pytest.mark.parametrize("net_name", sorted(NETS))
def test_subset_searches_find_the_brute_force_best(objective, net_name):
    net = NETS[net_name]
    for k in (1, 2, 3):
        truth = brute_best(objective, net, k)
        assert select_leaders(net, k, "exhaustive", objective=objective).tolist() == truth
        # Enough draws to cover every subset: huge random is exhaustive then.
        got = select_leaders(net, k, "huge_random", objective=objective, samples=math.comb(net.n, k), seed=1)
        assert got.tolist() == truth


def test_huge_random_scores_its_own_draws():
    from leaderlab.selection._subset_search import _rank_chunks, unrank

    net = ll.random_geometric_network(14, seed=6)
    k, samples = 4, 60
    got = select_leaders(net, k, "huge_random", objective="degree_sum", samples=samples, seed=7)
    drawn = [tuple(s) for ranks in _rank_chunks(math.comb(14, k), np.random.default_rng(7), samples)
             for s in unrank(ranks, 14, k).tolist()]
    gains = {s: gain("degree_sum", net, s) for s in drawn}
    top = max(gains.values())
    assert got.tolist() == list(min(s for s, g in gains.items() if g >= top - tol_of("degree_sum", net)))


@pytest.mark.parametrize("objective", ["edges_among", "degree_sum"])
@pytest.mark.parametrize("net_name", sorted(NETS))
def test_greedy_on_an_objective_is_the_plain_greedy(objective, net_name):
    from leaderlab.selection._greedy import greedy_order

    net = NETS[net_name]
    for k in (1, 2, 4):
        truth = sorted(plain_greedy(objective, net, k))
        for method in ("greedy", "greedy_naive"):
            assert select_leaders(net, k, method, objective=objective).tolist() == truth, method
    order = greedy_order(net, 4, objective=objective)
    assert order.tolist() == plain_greedy(objective, net, 4)
    # Continuing from a prefix gives the order computed in one go.
    assert greedy_order(net, 4, objective=objective, start=order[:2]).tolist() == order.tolist()


def test_lookahead_breaks_objective_ties_by_the_next_step():
    # edges_among on a path: every single leader ties (no edge), the lowest id wins plainly;
    # lookahead asks which first leader leaves the best second step: all still tie (a second
    # leader away from the first adds no edge), so the lowest id again, and no edge is ever made.
    net = ll.path_network(7)
    plain = select_leaders(net, 3, "greedy", objective="edges_among")
    look = select_leaders(net, 3, "greedy", objective="edges_among", tie="lookahead")
    assert plain.tolist() == [0, 2, 4] and _edges_among(net, look) == 0.0
    # On a star, degree_sum ties among the leaves after the hub: lookahead and plain agree.
    star = ll.star_network(6)
    assert select_leaders(star, 2, "greedy", objective="degree_sum", tie="lookahead").tolist() == [0, 1]


@pytest.mark.parametrize("objective", ["edges_among", "degree_sum"])
@pytest.mark.parametrize("net_name", sorted(NETS))
def test_local_search_on_an_objective_is_the_plain_swap_loop(objective, net_name):
    net = NETS[net_name]
    for start in ([0, 1, 2], [3, 4, 5, 6]):
        got = select_leaders(net, len(start), "local_search", start=start, objective=objective).tolist()
        assert got == plain_swaps(objective, net, start)
        assert gain(objective, net, got) >= gain(objective, net, start)
        # A swap-local optimum: no single swap gains more than the tolerance.
        for pos in range(len(got)):
            for f in set(range(net.n)) - set(got):
                trial = got[:pos] + [f] + got[pos + 1:]
                assert gain(objective, net, trial) <= gain(objective, net, got) + tol_of(objective, net)


def test_rate_is_the_default_and_unchanged():
    net = ll.random_geometric_network(24, seed=5)
    for method in SEARCHES:
        kw = {"samples": 200} if method == "huge_random" else {}
        a = select_leaders(net, 3, method, seed=2, **kw)
        b = select_leaders(net, 3, method, seed=2, objective="rate", **kw)
        assert np.array_equal(a, b), method
    assert objective_score(net, a, "rate") == ll.convergence_rate(net, a)


def test_every_search_declares_the_objective_by_the_registry():
    for method in SEARCHES:
        constraint = METHOD_OPTIONS[method]["objective"][0]
        assert constraint.accepts("rate") and constraint.accepts("edges_among")
        assert not constraint.accepts("bogus")
    net = ll.path_network(6)
    from leaderlab.selection._objectives import OBJECTIVES

    names = ", ".join(OBJECTIVES)  # leaderlab's own, then this file's test objectives
    assert names.startswith("rate, spacing") and names.endswith("edges_among, degree_sum")
    with pytest.raises(LeaderlabError, match=r"option objective == 'bogus': must be a registered objective: "
                                             + names):
        select_leaders(net, 2, "greedy", objective="bogus")


def test_above_the_dense_limit_the_searches_take_the_rate_only():
    # Their sparse paths score the rate by LOBPCG; another objective is refused before any work,
    # by select_leaders and at config load.
    from leaderlab.experiments._config import load_config

    big = ll.random_geometric_network(2100, side=10 * np.sqrt(21), seed=1)
    for method in ("huge_random", "local_search"):
        with pytest.raises(LeaderlabError, match=rf"^method '{method}' option objective == 'degree_sum': "
                                                 r"above 2000 nodes \(n == 2100\) only objective 'rate'"):
            select_leaders(big, 3, method, objective="degree_sum")
        cfg = {"name": "t", "seed": 1, "repetitions": 1, "ks": [3], "models": ["euler"], "error": 1e-3,
               "max_steps": 10, "network": {"generator": "random_geometric", "n": 2100, "side": 45.8},
               "methods": {"x": {"method": method, "objective": "degree_sum"}}}
        with pytest.raises(LeaderlabError, match=r"^config: methods\.x"):
            load_config(cfg)


def test_a_budget_stops_the_objective_searches_with_the_best_so_far():
    from leaderlab.selection._subset_search import _rank_chunks, unrank

    net = ll.random_geometric_network(30, side=5.0, seed=2)
    first = unrank(next(iter(_rank_chunks(math.comb(30, 3), np.random.default_rng(0), 50))), 30, 3)[0]
    got = select_leaders(net, 3, "huge_random", seed=0, samples=50, objective="degree_sum", max_seconds=1e-9)
    assert got.tolist() == first.tolist()  # the first draw scored, then the budget was out
    start = select_leaders(net, 3, "kmeans", seed=0)
    assert np.array_equal(select_leaders(net, 3, "local_search", seed=0, objective="degree_sum",
                                         max_seconds=1e-9), start)
    # No budget: the objective's own best, as before.
    assert not np.array_equal(select_leaders(net, 3, "local_search", seed=0, objective="degree_sum"), start)
