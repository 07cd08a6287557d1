"""Selection at scale (issue 26), the large checks: slow-marked, run with ``pytest -m slow``.

- the targets' agreement with exact greedy on 20 of the paper's networks, k = 1..20;
- the paper's density generated sparse at 10^5 agents;
- ``fast_greedy`` at 10^5 agents, k = 10: its certified rate against AMG-LOBPCG's
  ``convergence_rate`` (another solver) and at least k-means' on the same network;
- huge random and local search at 10^5 agents within a budget the result reports;
- sweep rows identical on 1 and 2 workers where every method takes its sparse path.
"""

import json
import math

import numpy as np
import pytest

import leaderlab as ll
from leaderlab import select_leaders
from leaderlab.selection._fast_greedy import fast_greedy, fast_greedy_order
from leaderlab.selection._greedy import greedy_order
from leaderlab.selection._local_search import local_search
from leaderlab.selection._subset_search import huge_random
from scale_reference import paper_network, rows_on_one_and_two_workers

pytestmark = pytest.mark.slow


def test_agreement_with_exact_greedy_on_twenty_paper_networks():
    """On at least 95% of the steps of k = 1..20 over 20 paper networks (n = 100, the sparse
    path: dense_max = 32), fast_greedy given greedy's first j - 1 picks picks greedy's j-th, and
    every k's rate is within 1% of greedy's."""
    agree = total = 0
    for seed in range(20):
        net = ll.random_geometric_network(100, seed=seed)
        g = greedy_order(net, 20)
        res = fast_greedy(net, 20, dense_max=32)
        for j in range(20):
            if np.array_equal(res.order[:j], g[:j]):
                pick, step = res.order[j], res.steps[j]
            else:
                cont = fast_greedy(net, j + 1, start=g[:j], dense_max=32)
                pick, step = cont.order[j], cont.steps[-1]
            agree += int(pick == g[j])
            total += 1
            if step.exact:
                assert pick == g[j]
            exact = ll.convergence_rate(net, np.sort(g[: j + 1]))
            assert res.steps[j].rate.rate >= 0.99 * exact, (seed, j)
    assert total == 400 and agree >= 0.95 * total, agree


@pytest.fixture(scope="module")
def big():
    return paper_network(100_000, 5, connected="allow")


def test_the_paper_density_is_generated_sparse(big):
    # 10^5 agents: a dense n x n array would need 80 GB; the KD-tree gives about 28 neighbours
    # each, fewer near the border (one agent per m^2: pi r^2 (n - 1) / n neighbours inside).
    inside = math.pi * 9 * (big.n - 1) / big.n
    assert big.n == 100_000 and 0.9 * inside < 2 * big.n_edges / big.n < inside
    w = big.weights
    assert w.nnz == 2 * big.n_edges and (w != w.T).nnz == 0


def test_fast_greedy_at_a_hundred_thousand_agents(big):
    res = fast_greedy(big, 10)
    assert res.leaders.size == 10 and len(res.steps) == 10
    assert np.array_equal(np.sort(res.order), res.leaders)
    r = res.rate
    assert r.certified and r.lower <= r.rate <= r.upper and r.upper - r.lower <= 1e-8 * r.lower
    # Another solver: scipy's LOBPCG with the AMG preconditioner (spectral.convergence_rate).
    other = ll.convergence_rate(big, res.leaders, method="lobpcg")
    assert abs(other - r.rate) <= 1e-6 * r.rate
    # The rate never falls as leaders are added, and each step's bracket holds the next's lower.
    rates = [s.rate for s in res.steps]
    assert all(b.upper >= a.lower for a, b in zip(rates, rates[1:]))
    km = select_leaders(big, 10, "kmeans", seed=5)
    assert r.lower >= ll.convergence_rate(big, km, method="lobpcg") * (1 + 1e-6)
    # The first three picks are a three-leader run's (prefix consistency at scale).
    assert np.array_equal(fast_greedy_order(big, 3), res.order[:3])


def test_both_searches_at_a_hundred_thousand_agents_within_a_budget(big):
    hr = huge_random(big, 10, samples=20, seed=1, max_seconds=120)
    assert hr.path == "sparse" and hr.stopped in ("complete", "max_seconds") and 1 <= hr.scored <= 20
    assert hr.max_seconds == 120 and hr.rate.certified
    assert abs(ll.convergence_rate(big, hr.leaders, method="lobpcg") - hr.rate.rate) <= 1e-6 * hr.rate.rate
    start = select_leaders(big, 10, "max_degree")
    ls = local_search(big, 10, start=start, max_seconds=300, seed=1)
    assert ls.path == "sparse" and ls.stopped in ("complete", "max_seconds", "max_passes")
    assert ls.rate.certified and ls.rate.lower >= ll.convergence_rate(big, start, method="lobpcg") * (1 - 1e-6)
    assert ls.accepted <= ls.scored


def test_sweep_rows_identical_on_one_and_two_workers_on_the_sparse_paths(tmp_path):
    cfg = {"name": "scale", "seed": 7, "repetitions": 2, "ks": [2, 4],
           "network": {"generator": "random_geometric", "n": 2500, "side": 50.0, "radius": 3.0,
                       "connected": "allow"},
           "methods": {"fast_greedy": {}, "huge_random": {"samples": 6}},
           "models": ["euler"], "error": 1e-2, "max_steps": 2000}
    rows, network_of = rows_on_one_and_two_workers(cfg, tmp_path)
    assert len(rows) == 8
    for _, row in rows[rows["method"] == "fast_greedy"].iterrows():
        order = fast_greedy_order(network_of(row), int(row["k"]))
        assert json.loads(row["leaders"]) == np.sort(order).tolist()
