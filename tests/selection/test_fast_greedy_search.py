"""Huge random and local search at scale: the certified sparse evaluator against dense references,
the time budget and what the result says about it."""

import math

import numpy as np
import pytest

import leaderlab as ll
from leaderlab import LeaderlabError, select_leaders
from leaderlab.selection._fast_greedy import _options, _Run
from leaderlab.selection._large_search import SetEvaluator, huge_random_large, local_search_large
from leaderlab.selection._local_search import local_search
from leaderlab.selection._subset_search import (
    _rank_chunks,
    huge_random,
    search_subsets_plain,
    unrank,
)
from scale_reference import dense_rate, paper_network


def test_sparse_huge_random_picks_the_plain_searchs_set():
    """The same draws scored by the sparse evaluator (early rejection, certified survivors) and
    by one eigvalsh per set: the same best set, and its certified rate brackets LAPACK's."""
    net = paper_network(300, 1)
    k = 4
    draws = lambda: _rank_chunks(math.comb(net.n, k), np.random.default_rng(3), 300)  # noqa: E731
    plain, plain_rate = search_subsets_plain(net, draws(), k)
    res = huge_random_large(net, (unrank(r, net.n, k) for r in draws()))
    assert res.leaders.tolist() == plain.tolist()
    assert res.stopped == "complete" and res.scored == 300 and res.path == "sparse"
    exact, err = dense_rate(net, res.leaders)
    assert res.rate.lower - err <= exact <= res.rate.upper + err and res.rate.certified
    assert exact == pytest.approx(plain_rate, rel=1e-9)


def test_set_evaluator_rejects_only_sets_below_the_bar():
    net = paper_network(400, 2)
    ev = SetEvaluator(net)
    rng = np.random.default_rng(0)
    sets = [np.sort(rng.choice(net.n, 5, replace=False)) for _ in range(12)]
    rates = [dense_rate(net, s)[0] for s in sets]
    bar = float(np.median(rates))
    for s, r in zip(sets, rates):
        got = ev.score(s, below=bar)
        if got is None:
            assert r < bar  # rejected: certainly below
        else:
            lower, upper, _, _ = got
            assert lower * (1 - 1e-9) <= r <= upper * (1 + 1e-9)
    # A set that leaves a component leaderless scores exactly 0.
    two = ll.Network(np.kron(np.eye(2), ll.path_network(4).weights.toarray()))
    assert SetEvaluator(two).score([0])[:3] == (0.0, 0.0, 0.0)


def test_sparse_local_search_ends_at_its_own_local_optimum():
    net = paper_network(300, 4)
    start = select_leaders(net, 4, "kmeans", seed=1)
    res = local_search_large(net, start)
    exact, err = dense_rate(net, res.leaders)
    assert res.rate.lower - err <= exact <= res.rate.upper + err
    assert exact >= dense_rate(net, start)[0] * (1 - 1e-12)
    assert res.stopped == "complete" and res.accepted >= 1 and res.scored >= res.accepted + 4
    # No leader can be traded for the follower a fast_greedy step picks without it.
    current = res.leaders.tolist()
    for pos in range(len(current)):
        run = _Run(net, _options({}), None)
        run.begin(current[:pos] + current[pos + 1:])
        step = run.step()
        assert step.rate.lower <= res.rate.upper * (1 + 1e-7)


def test_both_searches_run_above_the_dense_limit_within_a_budget():
    net = paper_network(2200, 5)  # above MAX_N = 2000: the sparse path
    km = select_leaders(net, 3, "kmeans", seed=0)
    hr = huge_random(net, 3, samples=40, seed=0, max_seconds=600)
    assert hr.path == "sparse" and hr.stopped == "complete" and hr.scored == 40
    ls = local_search(net, 3, seed=0, max_seconds=600)
    assert ls.path == "sparse" and ls.stopped in ("complete", "max_passes")
    assert ls.rate.rate >= ll.convergence_rate(net, km) * (1 - 1e-9)
    assert np.array_equal(select_leaders(net, 3, "huge_random", seed=0, samples=40), hr.leaders)


def test_budgets_are_reported_or_refused():
    small = paper_network(100, 6)
    # Dense paths stop with the best set so far and say so.
    hr = huge_random(small, 5, seed=1, max_seconds=1e-9)
    assert hr.stopped == "max_seconds" and hr.path == "dense" and hr.leaders.size == 5
    ls = local_search(small, 5, seed=1, max_seconds=1e-9)
    assert ls.stopped == "max_seconds" and ls.accepted == 0
    assert np.array_equal(ls.leaders, select_leaders(small, 5, "kmeans", seed=1))
    # Neutral settings are the methods' own results.
    assert np.array_equal(huge_random(small, 5, seed=1).leaders, select_leaders(small, 5, "huge_random", seed=1))
    assert np.array_equal(local_search(small, 5, seed=1).leaders, select_leaders(small, 5, "local_search", seed=1))
    big = paper_network(2100, 7)
    with pytest.raises(LeaderlabError, match="huge_random: max_seconds == 1e-09 ran out before the first"):
        huge_random(big, 3, samples=10, seed=1, max_seconds=1e-9)
    with pytest.raises(LeaderlabError, match="local_search: max_seconds == 1e-09 ran out"):
        local_search(big, 3, seed=1, max_seconds=1e-9)
    for bad in (0, -1.0, "soon", True):
        with pytest.raises(LeaderlabError, match="max_seconds =="):
            huge_random(small, 2, max_seconds=bad)


def test_cli_budget_too_small_exits_2(tmp_path, capsys):
    from leaderlab.cli import main

    net = paper_network(2100, 7)
    path = tmp_path / "big.npz"
    ll.save_network(net, path)
    for method in ("huge_random", "local_search"):
        code = main(["select", str(path), "-k", "3", "--method", method, "--option", "max_seconds=1e-9"])
        err = capsys.readouterr().err
        assert code == 2 and "max_seconds" in err
        assert err.strip().count("\n") == 0 and "Traceback" not in err
