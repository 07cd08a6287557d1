"""The batched linear loop against the single-run one, bit for bit.

Every run of ``simulate_many`` (which steps many leader sets of one network together through
``linear_batch``) must give exactly the step count, convergence, largest speed, rate and final
state of ``simulate`` (the single-run kernel) and of the record made with the single-run kernel
before the batched one existed (``batch_cases.py``, ``data/batch_cases.json``: 85 runs in 9
groups, stopping between step 0 and step 301,983, some at ``max_steps``).
"""

import json

import numpy as np
import pytest

import leaderlab as ll
from leaderlab.dynamics import _kernels as K
from leaderlab.dynamics._simulate import simulate_many

from batch_cases import DATA, GROUPS, build, summary

RECORD = json.loads(DATA.read_text())["runs"]


def test_the_record_covers_what_the_batch_must_handle():
    steps = [r["steps"] for r in RECORD]
    assert len(RECORD) >= 40
    assert min(steps) == 0 and max(steps) > 100_000
    assert any(not r["converged"] and r["steps"] > 0 for r in RECORD)   # stopped by max_steps
    assert any(r["converged"] and r["steps"] == 0 for r in RECORD)      # done before stepping
    # Groups with more runs than lanes, so that lanes are refilled while others run.
    assert max(len(g["leaders"]) for g in GROUPS) > K.LANES


@pytest.mark.parametrize("g", range(len(GROUPS)))
def test_batched_runs_equal_the_single_run_kernel_and_the_record(g):
    group = GROUPS[g]
    net, opts = build(group)
    recorded = [r for r in RECORD if r["group"] == g]
    many = simulate_many(net, group["leaders"], model=group["model"], **opts)
    assert len(many) == len(recorded) == len(group["leaders"])
    for leaders, rec, res in zip(group["leaders"], recorded, many):
        assert rec["leaders"] == leaders
        assert_matches_record(res, rec, net, group, (g, leaders))
        single = ll.simulate(net, leaders, model=group["model"], **opts)
        for field in ("converged", "time", "steps", "rate", "max_speed", "reason", "params", "info"):
            assert getattr(res, field) == getattr(single, field), (g, leaders, field)
        for field in ("final_state", "limit_state", "leaders"):
            assert np.array_equal(getattr(res, field), getattr(single, field)), (g, leaders, field)


def _close_hex(a, b, rtol=1e-12):
    a, b = float.fromhex(a), float.fromhex(b)
    return a == b or abs(a - b) <= rtol * max(abs(a), abs(b))


def assert_matches_record(res, rec, net, group, where):
    """``res`` against the record: bit for bit where the numbers are the compiled loops' own
    (steps, convergence, the stepped runs' states and speeds); to 1e-12 where they come from
    LAPACK, whose OpenBLAS kernels differ between CPUs in the last bits (the record was made on
    an AVX-512 machine): the rate, and what euler's closed form computes from the
    eigendecomposition (its final state and largest speed), whose final state is checked against
    the plain loop's instead."""
    got = summary(res)
    closed = rec["counted_by"] == "closed form"
    lapack = {"rate"} | ({"max_speed", "final"} if closed else set())
    assert {k: v for k, v in got.items() if k not in lapack} == \
        {k: rec[k] for k in got if k not in lapack}, where
    assert _close_hex(got["rate"], rec["rate"]), where
    if closed:
        assert _close_hex(got["max_speed"], rec["max_speed"]), where
        _, opts = build(group)
        loop = ll.simulate(net, res.leaders, model="euler", **dict(opts, method="loop"))
        assert loop.steps == res.steps, where
        np.testing.assert_allclose(res.final_state, loop.final_state, rtol=0, atol=1e-12)


def test_a_run_does_not_depend_on_its_batch():
    """The same run in batches of different sizes, orders and neighbours: the same numbers."""
    group = GROUPS[0]
    net, opts = build(group)
    sets = group["leaders"]
    alone = simulate_many(net, [sets[3]] * 2, model="saturated", **opts)[0]
    for batch in (sets, sets[::-1], sets[3:4] + sets[:3] + sets[:3]):
        res = simulate_many(net, batch, model="saturated", **opts)[batch.index(sets[3])]
        assert res.steps == alone.steps and res.max_speed == alone.max_speed
        assert np.array_equal(res.final_state, alone.final_state)


def test_kernel_outputs_directly_against_linear_loop():
    """linear_batch itself (no simulate around it), all runs in one call: every output array."""
    from leaderlab.dynamics._problem import build_problem

    net = ll.random_geometric_network(25, side=3.0, radius=1.3, seed=4)
    rng = np.random.default_rng(1)
    sets = [np.sort(rng.choice(25, size=k, replace=False)) for k in (1, 2, 3, 5, 9, 14, 20, 24, 1, 2, 6)]
    x0 = rng.uniform(0, 3, size=(25, 2))
    for mode, vmax in ((K.CAP_NORM, 0.1), (K.CAP_PER_AXIS, 0.05), (K.CAP_NONE, np.inf)):
        probs = [build_problem(net, s, x0, error=1e-7, dt=2e-3, max_steps=30000) for s in sets]
        R = len(probs)
        follower = np.zeros((R, 25), dtype=bool)
        for r, p in enumerate(probs):
            follower[r, p.followers] = True
        out = (np.zeros(R, np.int64), np.zeros(R, bool), np.zeros(R), np.zeros((R, 25, 2)))
        lap = net.laplacian
        # The Laplacian's arrays as _stepping passes them (read-only, as the network holds them):
        # the specialisation the library compiles, not a second one for writable copies.
        K.linear_batch(np.ascontiguousarray(lap.indptr, dtype=np.int64),
                       np.ascontiguousarray(lap.indices, dtype=np.int64), lap.data,
                       np.repeat(x0[None], R, axis=0), np.stack([p.limit_full for p in probs]),
                       follower, np.arange(R)[::-1].copy(), 2e-3, 1e-7, False, 30000, mode, vmax, *out)
        for r, p in enumerate(probs):
            buf = np.empty_like(x0)
            steps, met, speed, state = K.linear_loop(p.indptr, p.indices, p.data, x0.copy(), buf,
                                                     p.followers, p.target, 2e-3, 1e-7, False, 30000,
                                                     mode, vmax)
            assert (out[0][r], out[1][r], out[2][r]) == (steps, met, speed), (mode, r)
            assert np.array_equal(out[3][r], state), (mode, r)


def test_other_models_and_trajectories_run_one_by_one():
    net = ll.random_geometric_network(20, side=3.0, radius=1.5, seed=2)
    sets = [[0], [1, 5], [2, 3, 4]]
    for model, opts in (("continuous", {}), ("epuck2", {"error": 1e-3}),
                        ("saturated", {"record_every": 50, "error": 1e-5})):
        many = simulate_many(net, sets, model=model, seeds=[1, 2, 3], **opts)
        for s, seed, res in zip(sets, [1, 2, 3], many):
            single = ll.simulate(net, s, model=model, seed=seed, **opts)
            assert (res.steps, res.time, res.max_speed) == (single.steps, single.time, single.max_speed)
            assert np.array_equal(res.final_state, single.final_state)
            if single.trajectory is not None:
                assert np.array_equal(res.trajectory, single.trajectory)


def test_bad_input_is_refused_like_simulate():
    net = ll.random_geometric_network(10, seed=1)
    with pytest.raises(ll.LeaderlabError, match="v_max"):
        simulate_many(net, [[0], [1]], model="saturated", v_max=-1.0)
    with pytest.raises(ll.LeaderlabError, match="seeds has 1 entries for 2 leader sets"):
        simulate_many(net, [[0], [1]], seeds=[0])
    with pytest.raises(ll.LeaderlabError, match="model =="):
        simulate_many(net, [[0]], model="nope")
