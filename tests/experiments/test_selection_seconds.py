"""Each k's own selection time for the prefix-consistent methods (greedy, the two readings, fast_greedy).

A sweep computes such a method's pick order once per network, to the largest k it needs, and
serves every smaller k from it; each row's ``selection_seconds`` must still be the time to make
that k's first k picks, not the whole order's cost on one task and nothing on the others.

Wall-clock times cannot be compared exactly, so the pick orders' clock is replaced by a count of
work, the eigendecompositions done (every rate, secular equation and eigenvector of these methods
goes through ``scipy.linalg.eigh``): a deterministic clock, against which the rows' times are
checked exactly, against the work of a fresh selection of k leaders by the method itself.
"""

import numpy as np
import pytest
import scipy.linalg

import leaderlab.experiments._tasks as tasks_mod
import leaderlab.selection._registry as registry
from leaderlab import random_geometric_network, select_leaders
from leaderlab.experiments._config import load_config
from leaderlab.experiments._tasks import run_task, run_tasks, task_network, tasks_of

PREFIX = sorted(registry.ORDERS)
KS = [1, 2, 5, 10]
CONFIG = {
    "name": "selection-seconds", "seed": 5, "repetitions": 1, "ks": KS,
    "network": {"generator": "random_geometric", "n": 40, "side": 5.0, "radius": 1.6},
    "methods": {name: {} for name in PREFIX},
    "models": ["euler"], "error": 1e-4, "max_steps": 100000,
}


@pytest.fixture
def work_clock(monkeypatch):
    """The pick orders' clock reads the number of dense factorisations done so far
    (eigendecompositions; inverses, pseudoinverses and solves for ``lag_greedy``)."""
    done = [0]

    def counting(real):
        def counted(*args, **kwargs):
            done[0] += 1
            return real(*args, **kwargs)

        return counted

    for name in ("eigh", "inv", "pinvh", "solve"):
        monkeypatch.setattr(scipy.linalg, name, counting(getattr(scipy.linalg, name)))
    monkeypatch.setattr(registry, "_clock", lambda: float(done[0]))
    return lambda: float(done[0])


def test_every_pick_order_takes_seconds_out():
    assert PREFIX == ["eigenvector_greedy", "fast_greedy", "greedy", "lag_greedy", "top_single"]
    with pytest.raises(TypeError, match="seconds_out"):
        registry.register_order("no_clock")(lambda net, k: np.arange(k))
    assert "no_clock" not in registry.ORDERS


@pytest.mark.parametrize("name", PREFIX)
def test_an_orders_time_after_k_picks_is_the_work_of_a_fresh_selection_of_k(name, work_clock):
    net = random_geometric_network(40, side=5.0, radius=1.6, seed=3)
    recorded = []
    order = registry.ORDERS[name](net, 12, seconds_out=recorded)
    assert len(recorded) == order.size == 12 and recorded == sorted(recorded)
    for k in (1, 2, 5, 12):
        before = work_clock()
        leaders = select_leaders(net, k, name)
        assert recorded[k - 1] == work_clock() - before, k
        assert np.array_equal(leaders, np.sort(order[:k]))
    if name != "top_single":  # one eigendecomposition per pick; top_single scores every node once
        assert recorded[9] > recorded[1] > recorded[0] >= 1


def test_a_continued_order_adds_its_own_picks_to_the_prefix_time(work_clock):
    cfg = load_config(dict(CONFIG, methods={"greedy": {}}))
    net, nseed = task_network(cfg, 0)
    nkey = tasks_mod._network_key(cfg, nseed)
    tasks_mod._ORDER_CACHE.clear()
    cost = {}
    for k in (2, 10):
        before = work_clock()
        select_leaders(net, k, "greedy")
        cost[k] = work_clock() - before
    assert tasks_mod._select(cfg, net, nkey, 2, "greedy", 0, 2)[1] == cost[2]
    leaders, seconds = tasks_mod._select(cfg, net, nkey, 10, "greedy", 0, 10)  # continues from 2
    assert np.array_equal(leaders, select_leaders(net, 10, "greedy"))
    assert seconds == cost[10] and cost[10] > cost[2]
    tasks_mod._ORDER_CACHE.clear()


def test_sweep_rows_carry_each_ks_own_selection_time(work_clock):
    cfg = load_config(CONFIG)
    tasks_mod._warm_up(cfg)
    tasks_mod._ORDER_CACHE.clear()
    out = run_tasks(cfg, list(tasks_of(cfg)))
    rows = {(r["method"], r["k"]): r["selection_seconds"] for r in out["rows"]}
    net, _ = task_network(cfg, 0)
    for name in PREFIX:
        for k in KS:
            before = work_clock()
            select_leaders(net, k, name)
            assert rows[name, k] == work_clock() - before, (name, k)
    # ... the same whether the task ran in its group or alone (the order computed to k only).
    for t in [(0, 5, "greedy"), (0, 2, "eigenvector_greedy"), (0, 10, "top_single")]:
        tasks_mod._ORDER_CACHE.clear()
        assert run_task(cfg, t)["rows"][0]["selection_seconds"] == rows[t[2], t[1]], t
    tasks_mod._ORDER_CACHE.clear()


def test_sweep_selection_time_grows_with_k_on_the_wall_clock():
    # Real time: the order's clock after 10 picks is later than after 2 (each pick is an
    # eigendecomposition). Before, k = 1 carried the whole order and the others the ~1e-5 s of
    # sorting it.
    cfg = load_config(dict(CONFIG, methods={"greedy": {}}))
    tasks_mod._warm_up(cfg)
    tasks_mod._ORDER_CACHE.clear()
    rows = {r["k"]: r["selection_seconds"] for r in run_tasks(cfg, list(tasks_of(cfg)))["rows"]}
    assert rows[10] > rows[5] > rows[2] > rows[1] > 0
    tasks_mod._ORDER_CACHE.clear()
