"""fast_greedy against the exact greedy, its certified rates against dense LAPACK, its prefixes,
its handling of components, and its refusals."""

import json

import numpy as np
import pytest
import scipy.sparse as sp

import leaderlab as ll
from leaderlab import LeaderlabError, select_leaders
from leaderlab.selection._fast_greedy import OPTIONS, fast_greedy, fast_greedy_order
from leaderlab.selection._greedy import greedy_order
from scale_reference import dense_rate, paper_network, rows_on_one_and_two_workers

SPARSE = {"dense_max": 32}  # the sparse path (filter, screen, race) on small networks


@pytest.fixture(scope="module")
def runs():
    """(network, greedy's order, fast_greedy's result) on paper-density networks, sparse path."""
    out = []
    for n, seed in ((300, 0), (300, 1), (400, 2), (600, 3)):
        net = paper_network(n, seed)
        out.append((net, greedy_order(net, 10), fast_greedy(net, 10, **SPARSE)))
    return out


def test_agrees_with_exact_greedy(runs):
    """Given greedy's first j picks, fast_greedy's next pick is greedy's on at least 95% of the
    steps, and its rate is within 1% of greedy's everywhere; a pick flagged exact is greedy's."""
    agree = total = 0
    for net, g, res in runs:
        for j in range(10):
            if np.array_equal(res.order[:j], g[:j]):
                pick, step = res.order[j], res.steps[j]
            else:
                cont = fast_greedy(net, j + 1, start=g[:j], **SPARSE)
                pick, step = cont.order[j], cont.steps[-1]
            agree += int(pick == g[j])
            total += 1
            if step.exact:
                assert pick == g[j]
        assert res.rate.rate >= 0.99 * ll.convergence_rate(net, g)
    assert agree >= 0.95 * total, (agree, total)


def test_every_steps_rate_is_certified_against_dense_lapack(runs):
    for net, _, res in runs:
        for j, step in enumerate(res.steps):
            exact, err = dense_rate(net, np.sort(res.order[: j + 1]))
            r = step.rate
            assert r.certified and r.width <= 1e-8
            assert r.lower - err <= exact <= r.upper + err
        assert res.rate == res.steps[-1].rate
        # The rate never falls as leaders are added (grounding more never lowers lambda_min).
        rates = [s.rate.rate for s in res.steps]
        assert all(b >= a * (1 - 1e-12) for a, b in zip(rates, rates[1:]))


def test_a_full_screen_certifies_every_pick_as_greedys():
    """With every follower screened and raced, the bounds decide each step: all exact, and
    exactly greedy's picks."""
    net = paper_network(200, 4)
    res = fast_greedy(net, 6, screen=200, candidates=200, **SPARSE)
    assert res.exact_steps == 6 and all(s.rule == "race" for s in res.steps)
    assert np.array_equal(res.order, greedy_order(net, 6))


@pytest.mark.parametrize("net", [paper_network(100, 11), ll.path_network(15), ll.star_network(9)],
                         ids=["paper", "path", "star"])
def test_small_networks_get_greedys_own_order(net):
    k = min(8, net.n - 1)
    res = fast_greedy(net, k)
    assert np.array_equal(res.order, greedy_order(net, k))
    assert all(s.rule == "greedy" and s.exact for s in res.steps)
    assert np.array_equal(select_leaders(net, k, "fast_greedy"), np.sort(greedy_order(net, k)))


def test_prefix_consistent_and_deterministic():
    net = paper_network(400, 5)
    order = fast_greedy_order(net, 8, **SPARSE)
    for k in range(1, 8):
        assert np.array_equal(fast_greedy_order(net, k, **SPARSE), order[:k]), k
        assert np.array_equal(select_leaders(net, k, "fast_greedy", seed=k, **SPARSE), np.sort(order[:k]))
    assert np.array_equal(fast_greedy_order(net, 8, **SPARSE), order)


def _blocks(*nets):
    return ll.Network(sp.block_diag([m.weights for m in nets]).tocsr())


@pytest.mark.parametrize("parts", [(300, 60), (60, 300), (300, 5), (5, 300)])
def test_disconnected_networks_get_greedys_picks(parts):
    """One component left to cover, the bottleneck piece, pieces capped by another piece's rate
    and pieces small enough for dense scores: the same picks as greedy."""
    pieces = [ll.path_network(5, weight=3.0) if n == 5 else paper_network(n, n) for n in parts]
    net = _blocks(*pieces)
    res = fast_greedy(net, 8, **SPARSE)
    assert np.array_equal(res.order, greedy_order(net, 8))
    assert res.rate.rate == pytest.approx(ll.convergence_rate(net, res.leaders), rel=1e-9)
    assert res.steps[0].rule == "uncovered" and res.steps[0].rate.leaderless


def test_a_leaderless_component_has_rate_zero():
    net = _blocks(paper_network(300, 1), paper_network(60, 2), ll.path_network(5))
    res = fast_greedy(net, 4, **SPARSE)
    # Three components: whatever the picks, one stays leaderless; greedy's lowest-id rule.
    assert np.array_equal(res.order, greedy_order(net, 4)) and res.order.tolist() == [0, 1, 2, 3]
    assert res.rate.rate == 0.0 and res.rate.leaderless and res.rate.certified
    assert all(s.rule == "uncovered" for s in res.steps)


def test_refusals_are_one_line():
    net = paper_network(300, 0)
    for k in (0, net.n, net.n + 1):
        with pytest.raises(LeaderlabError, match="k =="):
            fast_greedy(net, k)
    for bad in ({"screen": 0}, {"candidates": 1.5}, {"rtol": 1.0}, {"dense_max": 5},
                {"max_seconds": -1.0}, {"max_seconds": 0.0}, {"no_such": 1}):
        with pytest.raises(LeaderlabError) as info:
            fast_greedy(net, 2, **bad)
        assert "\n" not in str(info.value) and "fast_greedy" in str(info.value)
    with pytest.raises(LeaderlabError, match="max_seconds == 1e-06 ran out after 0 picks"):
        fast_greedy(net, 5, max_seconds=1e-6, **SPARSE)
    with pytest.raises(LeaderlabError, match="start"):
        fast_greedy(net, 2, start=[1, 1])
    assert set(OPTIONS) >= {"screen", "candidates", "rtol", "dense_max", "max_seconds"}


def test_cli_select_and_refusals(tmp_path, capsys):
    from leaderlab.cli import main

    net = paper_network(300, 0)
    path = tmp_path / "net.npz"
    ll.save_network(net, path)
    run = ["select", str(path), "--method", "fast_greedy", "--json"]
    code = main(run + ["-k", "3", "--option", "dense_max=32"])
    out = capsys.readouterr()
    assert code == 0, out.err
    assert json.loads(out.out)["leaders"] == np.sort(fast_greedy_order(net, 3, **SPARSE)).tolist()
    for extra in (["-k", "300"], ["-k", "3", "--option", "max_seconds=1e-9", "--option", "dense_max=32"],
                  ["-k", "3", "--option", "screen=0"]):
        code = main(run + extra)
        err = capsys.readouterr().err
        assert code == 2, extra
        assert err.strip().count("\n") == 0 and "Traceback" not in err, err


def test_sweep_rows_identical_with_any_number_of_workers(tmp_path):
    cfg = {"name": "fg", "seed": 3, "repetitions": 2, "ks": [1, 3],
           "network": {"generator": "random_geometric", "n": 80, "side": 9.0, "radius": 3.0},
           "methods": {"fast_greedy": {"dense_max": 32}}, "models": ["euler"], "error": 1e-4,
           "max_steps": 100000}
    rows, network_of = rows_on_one_and_two_workers(cfg, tmp_path)
    assert len(rows) == 4
    for _, row in rows.iterrows():
        order = fast_greedy_order(network_of(row), int(row["k"]), dense_max=32)
        assert json.loads(row["leaders"]) == np.sort(order).tolist()
