"""Formations (``simulate(..., formation=, shift=, rotation=)``, ``dynamics/_formation.py``):
the limit against its closed form, ``euler``'s step count against a plain loop, translation
invariance, zero offsets as today's runs, bodies that arrive, and bad input."""

import itertools

import numpy as np
import pytest

import leaderlab as ll
from leaderlab.cli import main
from leaderlab.dynamics._formation import (CLEARANCE, formation_limit, formation_offsets, formation_task,
                                           spread_layout)
from leaderlab.dynamics._problem import grounded_rows_matrix

PAPER = [ll.random_geometric_network(100, seed=s) for s in range(10)]


def closed_form(net, leaders, x, d):
    """``d_F - L_FF^{-1} L_FL (x_L - d_L)`` with dense numpy."""
    lap = net.laplacian.toarray()
    f = np.setdiff1d(np.arange(net.n), leaders)
    return d[f] - np.linalg.solve(lap[np.ix_(f, f)], lap[np.ix_(f, leaders)] @ (x[leaders] - d[leaders]))


@pytest.mark.parametrize("i", range(10))
def test_limit_is_the_closed_form_on_paper_networks(i):
    net = PAPER[i]
    rng = np.random.default_rng(i)
    leaders = ll.select_leaders(net, 1 + i % 9, "kmeans", seed=i)
    d = rng.uniform(-2, 2, size=(net.n, 2))
    want = closed_form(net, leaders, net.positions, d)
    got = ll.simulate(net, leaders, model="continuous", formation=d, error=1e-6)
    f = np.setdiff1d(np.arange(net.n), leaders)
    scale = max(1.0, np.abs(want).max())
    assert np.abs(got.limit_state[f] - want).max() <= 1e-12 * scale
    assert np.abs(formation_limit(net, leaders, net.positions, d) - want).max() <= 1e-12 * scale
    # The leaders stay put, the followers end at the formation's limit.
    assert np.array_equal(got.limit_state[leaders], net.positions[leaders])
    assert np.abs(got.final_state[f] - want).max() < 1e-6


def test_the_task_limit_is_the_goal():
    net = PAPER[0]
    leaders = ll.select_leaders(net, 4, "kmeans", seed=0)
    task = formation_task(net.positions, leaders, "initial", shift=(5.0, -1.0), rotation=0.3)
    f = np.setdiff1d(np.arange(net.n), leaders)
    r = ll.simulate(net, leaders, model="continuous", formation="initial", shift=(5.0, -1.0), rotation=0.3,
                    error=1e-6)
    np.testing.assert_allclose(r.limit_state, task.goal, rtol=0, atol=1e-12)
    # The goal is the spread layout rotated about its centroid and translated: distances kept.
    spread, _ = spread_layout(net.positions)
    dist = np.linalg.norm(spread[:, None] - spread[None], axis=2)
    np.testing.assert_allclose(np.linalg.norm(task.goal[:, None] - task.goal[None], axis=2), dist, atol=1e-12)
    np.testing.assert_allclose(task.goal.mean(axis=0), spread.mean(axis=0) + (5.0, -1.0), atol=1e-12)
    np.testing.assert_array_equal(task.initial[f], spread[f])
    np.testing.assert_array_equal(task.initial[leaders], task.goal[leaders])
    assert r.info["formation"]["shift"] == [5.0, -1.0] and r.info["formation"]["feasible"]


def plain_loop(net, leaders, x, d, error, max_steps=10**6):
    """The paper's loop on x - d, written out: x <- x - dt L_g (x - d), per-axis criterion."""
    lg = grounded_rows_matrix(net, leaders)
    f = np.setdiff1d(np.arange(net.n), leaders)
    z = x - d
    z_star = ll.limit_state(net, leaders, z)
    for step in range(max_steps + 1):
        dev = np.sqrt(((z[f] - z_star) ** 2).sum(axis=0))
        if dev.max() <= error:
            return step
        z = z - 1e-3 * (lg @ z)
    return None


@pytest.mark.parametrize("i", range(4))
def test_euler_step_count_is_the_plain_loops(i):
    net = PAPER[i]
    leaders = ll.select_leaders(net, 3 + i, "kmeans", seed=i)
    task = formation_task(net.positions, leaders, "initial", shift=(5.0, 0.0))
    want = plain_loop(net, leaders, task.initial, task.offsets, 5e-10)
    r = ll.simulate(net, leaders, model="euler", formation="initial", shift=(5.0, 0.0))
    assert r.converged and r.steps == want


@pytest.mark.parametrize("model", ["euler", "saturated", "epuck2"])
def test_moving_goal_and_start_together_changes_nothing(model):
    net = ll.random_geometric_network(30, side=4.0, radius=1.5, seed=3)
    leaders = ll.select_leaders(net, 3, "kmeans", seed=1)
    t = np.array([20.0, -7.0])
    moved = ll.Network(net.weights, positions=net.positions + t)
    a = ll.simulate(net, leaders, model=model, formation="initial", shift=(5.0, 1.0), error=1e-6, seed=2)
    b = ll.simulate(moved, leaders, model=model, formation="initial", shift=(5.0, 1.0), error=1e-6, seed=2)
    assert a.converged and b.converged
    assert a.steps == b.steps and a.time == b.time
    np.testing.assert_allclose(b.final_state - t, a.final_state, rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.limit_state - t, a.limit_state, rtol=0, atol=1e-12)


CASES = [("euler", {}), ("continuous", {}), ("saturated", {}), ("epuck2", {}),
         ("epuck2", {"avoidance": "barrier"}), ("physical", {}), ("physical", {"avoidance": "barrier"})]


@pytest.mark.parametrize("model, opts", CASES)
def test_zero_offsets_are_todays_run_bit_for_bit(model, opts):
    net = ll.random_geometric_network(20, side=3.0, radius=1.2, seed=4)
    leaders = ll.select_leaders(net, 3, "kmeans", seed=1)
    common = dict(model=model, error=1e-4, max_steps=20_000, seed=5, **opts)
    a = ll.simulate(net, leaders, **common)
    b = ll.simulate(net, leaders, formation=np.zeros((net.n, 2)), **common)
    assert (a.steps, a.time, a.status, a.max_speed, a.rate) == (b.steps, b.time, b.status, b.max_speed, b.rate)
    assert a.final_state.tobytes() == b.final_state.tobytes()
    assert a.observables == b.observables


def test_a_feasible_formation_with_bodies_arrives():
    # Three robots side by side, the formation moved 1 m across their line: nobody's path
    # crosses another's, so bodies converge by Definition 1 without touching.
    net = ll.path_network(3)
    x = np.array([[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]])
    r = ll.simulate(net, [1], model="physical", initial=x, formation="initial", shift=(0.0, 1.0),
                    max_steps=200_000, seed=1)
    assert r.status == "converged" and r.converged and r.time < 200
    assert r.info["max_overlap"] <= 5e-4 and r.contacts == 0
    np.testing.assert_allclose(r.final_state, x + (0.0, 1.0), rtol=0, atol=5e-10 * 2)


@pytest.mark.slow
def test_the_paper_task_with_avoidance_arrives_without_overlap():
    net = PAPER[0]
    leaders = ll.select_leaders(net, 5, "kmeans", seed=1)
    r = ll.simulate(net, leaders, model="physical", formation="initial", shift=(5.0, 0.0), max_steps=120_000,
                    seed=3, avoidance="barrier")
    assert r.status == "converged" and r.feasible
    assert r.info["max_overlap"] <= 5e-4 and r.min_distance > 2 * 0.037 - 5e-4
    f = np.setdiff1d(np.arange(net.n), leaders)
    dev = np.sqrt(((r.final_state[f] - r.limit_state[f]) ** 2).sum(axis=0))
    assert dev.max() <= 5e-10


def test_an_infeasible_formation_is_reported_before_running():
    net = PAPER[1]
    leaders = ll.select_leaders(net, 3, "kmeans", seed=1)
    task = formation_task(net.positions, leaders, {"shape": "grid", "spacing": 0.1}, shift=(5.0, 0.0))
    assert not task.feasible and task.closest == pytest.approx(0.1)
    r = ll.simulate(net, leaders, model="physical", formation={"shape": "grid", "spacing": 0.1},
                    shift=(5.0, 0.0), seed=1)
    assert r.status == "infeasible" and r.steps == 0 and not r.converged
    assert "formation infeasible" in r.reason and "0.136" in r.reason
    assert r.info["formation"]["feasible"] is False


def test_spread_layout_clears_every_pair():
    x = np.array([[0.0, 0.0], [0.01, 0.0], [0.0, 0.02], [3.0, 3.0]])
    y, shift = spread_layout(x)
    d = np.linalg.norm(y[:, None] - y[None], axis=2)[np.triu_indices(4, 1)]
    assert d.min() >= CLEARANCE - 1e-12
    assert shift == pytest.approx(np.linalg.norm(y - x, axis=1).max())
    assert np.array_equal(y[3], x[3])  # a point far from the others is not moved


def test_grid_assignment_is_the_minimum_cost_one():
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, size=(6, 2))
    d = formation_offsets(x, {"shape": "grid", "spacing": 0.4})
    slots = {tuple(v) for v in d.round(12)}
    assert len(slots) == 6
    # The lattice: 3 columns, 2 rows, 0.4 apart, centred on the centroid.
    xs, ys = sorted({v[0] for v in slots}), sorted({v[1] for v in slots})
    np.testing.assert_allclose(np.diff(xs), 0.4) and np.testing.assert_allclose(np.diff(ys), 0.4)
    np.testing.assert_allclose(np.mean(list(slots), axis=0), x.mean(axis=0), atol=1e-12)
    cost = ((x - d) ** 2).sum()
    pool = np.array(list(slots))
    best = min(((x - pool[list(p)]) ** 2).sum() for p in itertools.permutations(range(6)))
    assert cost == pytest.approx(best, rel=1e-12)


def test_circle_slots_are_evenly_spaced():
    x = np.random.default_rng(1).uniform(0, 2, size=(12, 2))
    d = formation_offsets(x, {"shape": "circle", "spacing": 0.3})
    c = d.mean(axis=0)
    np.testing.assert_allclose(c, x.mean(axis=0), atol=1e-12)
    r = np.linalg.norm(d - c, axis=1)
    np.testing.assert_allclose(r, 0.3 / (2 * np.sin(np.pi / 12)), rtol=1e-12)
    dist = np.linalg.norm(d[:, None] - d[None], axis=2)
    np.testing.assert_allclose(np.sort(dist + np.eye(12) * 9, axis=1)[:, 0], 0.3, rtol=1e-12)


@pytest.mark.parametrize("kw, message", [
    ({"formation": np.zeros((5, 2))}, "formation must have the states' shape"),
    ({"formation": np.full((20, 2), np.nan)}, "NaN"),
    ({"formation": "triangle"}, "formation == 'triangle'"),
    ({"formation": {"shape": "grid", "spacing": -1}}, "spacing"),
    ({"formation": "initial", "shift": (1.0,)}, "shift"),
    ({"formation": "initial", "shift": (np.inf, 0.0)}, "shift"),
    ({"formation": "initial", "shift": "ab"}, "shift"),
    ({"shift": (1.0, 0.0)}, "give a formation"),
    ({"formation": "initial", "rotation": float("nan")}, "rotation"),
])
def test_bad_formations_are_one_line_errors(kw, message):
    net = ll.random_geometric_network(20, side=3.0, radius=1.2, seed=4)
    with pytest.raises(ll.LeaderlabError, match=message) as info:
        ll.simulate(net, [0], **kw)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("args, message", [
    (["--formation", "[[1, 2]]"], "formation must have the states' shape"),
    (["--formation", "[[NaN, 1]]"], "NaN"),
    (["--formation", "triangle"], "--formation == 'triangle'"),
    (["--formation", "initial", "--shift", "1,2,3"], "--shift == '1,2,3'"),
    (["--formation", "initial", "--shift", "inf,0"], "--shift == 'inf,0'"),
    (["--formation", "initial", "--shift", "a,b"], "--shift == 'a,b'"),
])
def test_cli_bad_formations_exit_2_in_one_line(tmp_path, capsys, args, message):
    net = ll.random_geometric_network(20, side=3.0, radius=1.2, seed=4)
    ll.save_network(net, tmp_path / "n.npz")
    code = main(["simulate", str(tmp_path / "n.npz"), "--leaders", "0", *args])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_cli_runs_the_task(tmp_path, capsys):
    import json

    net = ll.random_geometric_network(20, side=3.0, radius=1.2, seed=4)
    ll.save_network(net, tmp_path / "n.npz")
    code = main(["simulate", str(tmp_path / "n.npz"), "--leaders", "0,5", "--formation", "initial",
                 "--shift=5,0", "--error", "1e-6", "--json"])
    out = json.loads(capsys.readouterr().out)
    want = ll.simulate(net, [0, 5], formation="initial", shift=(5.0, 0.0), error=1e-6)
    assert code == 0 and out["steps"] == want.steps and out["formation"]["shift"] == [5.0, 0.0]
