"""Consensus dynamics: every model against an independent truth (plain loops, closed forms)."""

import json

import numpy as np
import pytest

import leaderlab as ll
from leaderlab.dynamics import convergence_time, simulate
from leaderlab.dynamics._problem import grounded_rows_matrix


# -- independent references -------------------------------------------------------------------
def reference_loop(net, leaders, *, dt=1e-3, error=5e-10, max_steps=10**6, criterion="per_axis",
                   v_max=None, cap="norm", x0=None):
    """The paper's loop in plain numpy: check the criterion, step x <- x - dt L x, repeat."""
    leaders = np.sort(np.asarray(leaders))
    lg = grounded_rows_matrix(net, leaders)           # the Laplacian with the leaders' rows zero
    fol = np.setdiff1d(np.arange(net.n), leaders)
    x = np.array(net.positions if x0 is None else x0, dtype=float)
    xs = ll.limit_state(net, leaders, x)
    s = 0
    while True:
        dev = x[fol] - xs
        per_axis = np.sqrt(np.sum(dev ** 2, axis=0))
        value = per_axis.max() if criterion == "per_axis" else np.sqrt(np.sum(dev ** 2))
        if value <= error:
            return s, x
        if s == max_steps:
            return None, x
        if v_max is None:
            x = x - dt * (lg @ x)
        else:
            u = -(lg @ x)
            if cap == "norm":
                speed = np.sqrt(np.sum(u ** 2, axis=1))
                over = speed > v_max
                u[over] *= (v_max / speed[over])[:, None]
            else:
                u = np.clip(u, -v_max, v_max)
            x = x + dt * u
        s += 1


def small_network(n, seed, weights=(0.0, 50.0)):
    # Radius scaled so that n agents in the 10 m square are connected with a few redraws.
    return ll.random_geometric_network(n, radius=min(10.0, 30.0 / np.sqrt(n)), weights=weights,
                                       seed=seed)


def pick(n, k, seed):
    return np.sort(np.random.default_rng(seed).choice(n, k, replace=False))


CASES = [(10, 1, 0), (15, 2, 1), (20, 1, 2), (30, 3, 3), (40, 2, 4), (60, 5, 5), (60, 1, 6)]


# -- euler ------------------------------------------------------------------------------------
@pytest.mark.parametrize("n,k,seed", CASES)
def test_euler_equals_plain_loop(n, k, seed):
    net = small_network(n, seed)
    leaders = pick(n, k, seed)
    steps, x_ref = reference_loop(net, leaders)
    r = simulate(net, leaders, model="euler")
    assert r.converged and r.steps == steps
    assert r.time == pytest.approx(steps * 1e-3, rel=1e-15)
    np.testing.assert_allclose(r.final_state, x_ref, rtol=0, atol=1e-12)
    # The compiled loop performs the plain loop's floating-point operations.
    r_loop = simulate(net, leaders, model="euler", method="loop")
    assert r_loop.steps == steps
    np.testing.assert_array_equal(r_loop.final_state, x_ref)


def test_euler_norm_criterion_and_paper_network():
    net = ll.random_geometric_network(100, seed=1)
    for leaders, criterion in [([3, 60], "norm"), (pick(100, 5, 0), "per_axis")]:
        steps, x_ref = reference_loop(net, leaders, criterion=criterion)
        r = simulate(net, leaders, criterion=criterion)
        assert r.steps == steps
        np.testing.assert_allclose(r.final_state, x_ref, atol=1e-12)


def test_euler_defers_to_the_loop_when_rounding_decides():
    # dt * lambda_min ~ 1e-4: the float loop stops 6 steps after the exact-arithmetic count.
    net = ll.random_geometric_network(40, seed=0, weights=(0.0, 5.0))
    leaders = pick(40, 2, 0)
    exact = simulate(net, leaders, dt=5e-4, method="closed-form").steps
    auto = simulate(net, leaders, dt=5e-4)
    assert auto.info["counted_by"] == "compiled loop"
    assert auto.steps == reference_loop(net, leaders, dt=5e-4)[0] != exact


@pytest.mark.slow
def test_euler_auto_always_equals_loop():
    """The certification band is wide enough: 80 cases over n, k, dt and weight scales."""
    decided = 0
    total = 0
    for seed in range(80):
        n = [10, 20, 40, 60, 100][seed % 5]
        dt = [1e-3, 5e-4, 2e-3, 1e-4][seed % 4]
        weights = (0.0, [50.0, 5.0][seed % 2])
        net = small_network(n, 100 + seed, weights) if n < 100 else ll.random_geometric_network(
            100, seed=seed, weights=weights)
        leaders = pick(n, 1 + seed % 5, seed)
        auto = simulate(net, leaders, dt=dt, max_steps=400_000)
        loop = simulate(net, leaders, dt=dt, max_steps=400_000, method="loop")
        assert auto.steps == loop.steps and auto.converged == loop.converged, (seed, auto, loop)
        if auto.converged:
            np.testing.assert_allclose(auto.final_state, loop.final_state, atol=1e-11)
        decided += auto.info.get("counted_by") == "closed form"
        total += 1
    assert decided >= total // 3


@pytest.mark.slow
def test_euler_band_covers_loop_rounding():
    """Re-measure how far the float loop's error strays from the closed form's model at the
    stopping step and the step before, on runs the calibration never saw: inside the regime
    where the closed form decides, the band must be at least twice the drift (it was
    TAU_MARGIN = 5 times the worst drift of the calibration), and every step count must be
    the loop's."""
    import scipy.linalg as la

    from leaderlab.dynamics import _euler as em
    from leaderlab.dynamics._problem import build_problem

    worst, inside = 0.0, 0
    for seed in range(60):
        if seed % 2 == 0:   # the paper's setting
            n, dt, weights, k, error = 100, 1e-3, (0.0, 50.0), 1 + (seed // 2) % 5, 5e-10
        else:
            n = [10, 20, 40, 60, 100][seed % 5]
            dt = [1e-3, 5e-4, 2e-3, 1e-4][seed % 4]
            weights = (0.0, [50.0, 5.0, 1.0][seed % 3])
            k, error = 1 + seed % 4, [5e-10, 1e-8, 1e-12][seed % 3]
        net = ll.random_geometric_network(n, seed=900_000 + seed, weights=weights)
        leaders = pick(n, k, seed)
        opts = dict(dt=dt, error=error, max_steps=300_000)
        loop = simulate(net, leaders, method="loop", **opts)
        if not loop.converged or loop.steps < 2:
            continue
        assert simulate(net, leaders, **opts).steps == loop.steps
        s = loop.steps
        fol = np.setdiff1d(np.arange(n), leaders)
        prev = simulate(net, leaders, method="loop", **dict(opts, max_steps=s - 1)).final_state
        x0 = np.array(net.positions)
        xs = ll.limit_state(net, leaders, x0)
        lam, vec = la.eigh(net.laplacian.toarray()[np.ix_(fol, fol)])
        xscale = max(np.abs(x0).max(), np.abs(xs).max())
        band = em.band_halfwidth(lam, dt, xscale, error)
        if band is None:
            continue
        inside += 1
        pr = build_problem(net, leaders, x0, error=error, dt=dt, max_steps=300_000)
        mu, _, c, g = em.modal_model(pr, lam, vec)
        for q, st in ((s - 1, prev), (s, loop.final_state)):
            # The criterion's value (largest per-axis norm), as the stopping rule sees it.
            measured = np.sqrt(((st[fol] - xs) ** 2).sum(0)).max()
            model = np.sqrt(((g + mu[:, None] ** q * c) ** 2).sum(0)).max()
            worst = max(worst, abs(measured - model) / band)
    assert inside >= 25
    assert worst < 0.5


def test_euler_unstable_step_is_reported():
    net = small_network(20, 3)
    r = simulate(net, [0], model="euler", dt=1.0)
    assert not r.converged and r.time == np.inf and "unstable" in r.reason


def test_euler_max_speed_is_the_loops():
    net = small_network(20, 8)
    leaders = [2, 9]
    lg = grounded_rows_matrix(net, leaders)
    x = np.array(net.positions)
    steps = simulate(net, leaders).steps
    best = 0.0
    for _ in range(steps):
        v = lg @ x
        best = max(best, np.sqrt((v ** 2).sum(1)).max())
        x = x - 1e-3 * v
    assert simulate(net, leaders).max_speed == pytest.approx(best, rel=1e-9)


# -- continuous -------------------------------------------------------------------------------
def test_continuous_complete_graph_closed_form():
    n = 6
    x = np.zeros((n, 1))
    x[1:] = 2.0                               # every follower 2 m from the leader
    # L_FF = n I - J has eigenvalue 1 along the all-ones vector: e(t) = 2 sqrt(n - 1) exp(-t).
    t = convergence_time(ll.complete_network(n), [0], model="continuous", initial=x, error=1e-7)
    assert t == pytest.approx(np.log(2 * np.sqrt(n - 1) / 1e-7), rel=1e-12)
    # Off the slow mode: e(t)^2 = e^-2t a^2 + e^-2nt b^2, a root of a known function.
    x = np.zeros((n, 2))
    x[1:, 0] = np.arange(1, n)
    x[1:, 1] = 1.0
    r = simulate(ll.complete_network(n), [0], model="continuous", initial=x, error=1e-6)
    e0 = x[1:, 0]
    a, b = np.linalg.norm(np.full(n - 1, e0.mean())), np.linalg.norm(e0 - e0.mean())
    assert np.sqrt(np.exp(-2 * r.time) * a ** 2 + np.exp(-2 * n * r.time) * b ** 2) == pytest.approx(1e-6, rel=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_continuous_is_the_limit_of_euler(seed):
    net = ll.random_geometric_network(40, seed=seed, weights=(0.0, 5.0))
    leaders = pick(40, 2, seed)
    t_c = convergence_time(net, leaders, model="continuous")
    rate = ll.convergence_rate(net, leaders)
    for dt in (2e-3, 5e-4):
        # The exact-arithmetic step count: the float loop's may differ by a few steps when
        # dt * lambda_min is small (rounding stagnation, see _euler_model).
        t_e = convergence_time(net, leaders, model="euler", dt=dt, method="closed-form")
        rel = (t_c - t_e) / t_c
        # Euler's slow mode decays like (1 - dt lambda)^s = exp(-s dt lambda (1 + dt lambda / 2 ...))
        assert rel == pytest.approx(dt * rate / 2, rel=0.2, abs=2 * dt / t_c)


# -- saturated --------------------------------------------------------------------------------
@pytest.mark.parametrize("n,k,seed", CASES[:4])
def test_saturated_infinite_cap_is_euler(n, k, seed):
    net = small_network(n, seed)
    leaders = pick(n, k, seed)
    e = simulate(net, leaders, model="euler", method="loop")
    s = simulate(net, leaders, model="saturated", v_max=np.inf)
    assert s.steps == e.steps
    np.testing.assert_array_equal(s.final_state, e.final_state)


@pytest.mark.parametrize("cap", ["norm", "per_axis"])
def test_saturated_matches_numpy_loop(cap):
    net = small_network(25, 7)
    leaders = [1, 12]
    steps, x_ref = reference_loop(net, leaders, v_max=0.5, cap=cap)
    r = simulate(net, leaders, model="saturated", v_max=0.5, cap=cap)
    assert r.converged and abs(r.steps - steps) <= 1
    # A per-axis cap lets a diagonal move reach sqrt(2) v_max.
    assert r.max_speed <= 0.5 * (np.sqrt(2) if cap == "per_axis" else 1) * (1 + 1e-12)
    assert r.info["stays_converged"]
    if r.steps == steps:
        np.testing.assert_allclose(r.final_state, x_ref, atol=1e-12)


@pytest.mark.parametrize("cap,criterion", [("norm", "per_axis"), ("per_axis", "norm")])
@pytest.mark.parametrize("n,k", [(23, 2), (30, 3), (41, 4)])
def test_saturated_planar_loop_equals_generic_loop(cap, criterion, n, k):
    # The planar (d == 2) loop is a separate, reordered kernel; a zero third coordinate changes
    # no floating-point result, so the generic d == 3 loop is its bit-for-bit reference.
    net = small_network(n, n)
    leaders = pick(n, k, n)
    x2 = np.asarray(net.positions, dtype=float)
    x3 = np.column_stack([x2, np.zeros(n)])
    kw = dict(model="saturated", v_max=0.5, cap=cap, criterion=criterion)
    a = simulate(net, leaders, initial=x2, **kw)
    b = simulate(net, leaders, initial=x3, **kw)
    assert a.converged and a.steps == b.steps and a.max_speed == b.max_speed
    np.testing.assert_array_equal(a.final_state, b.final_state[:, :2])
    r = simulate(net, leaders, initial=x2, record_every=37, **kw)
    assert r.steps == a.steps
    np.testing.assert_array_equal(r.final_state, a.final_state)


def test_saturated_paper_network_is_capped_and_slower():
    net = ll.random_geometric_network(100, seed=1)
    leaders = pick(100, 5, 0)
    sat = simulate(net, leaders, model="saturated")
    eul = simulate(net, leaders, model="euler")
    assert sat.converged and sat.steps > 10 * eul.steps
    assert sat.max_speed == pytest.approx(0.154)


# -- epuck2 -----------------------------------------------------------------------------------
def test_epuck2_wheels_within_limits():
    net = small_network(20, 5)
    r = simulate(net, [3], model="epuck2", seed=1, max_steps=3000, record_every=1,
                 wheel_accel=200.0)
    w = r.info["trajectory_wheel_speeds"]
    assert np.abs(w).max() <= 7.536 * (1 + 1e-12)
    assert np.abs(np.diff(w, axis=0)).max() <= 200.0 * 1e-3 * (1 + 1e-9)
    # Recover the wheel speeds from the poses alone: heading change and axle-centre arc.
    fol = np.setdiff1d(np.arange(20), r.leaders)
    th = r.info["trajectory_headings"][:, fol]
    p = r.trajectory[:, fol]
    c = p - 0.026 * np.stack([np.cos(th), np.sin(th)], axis=-1)
    dth = np.diff(th, axis=0)
    chord = np.linalg.norm(np.diff(c, axis=0), axis=-1)
    arc = np.where(np.abs(dth) > 1e-9, chord * (dth / 2) / np.sin(np.where(np.abs(dth) > 1e-9, dth / 2, 1.0)), chord)
    v, om = arc / 1e-3, dth / 1e-3
    wheels = np.maximum(np.abs(v - om * 0.026), np.abs(v + om * 0.026)) / 0.0205
    assert wheels.max() <= 7.536 * (1 + 1e-7)   # poses rounded at 1e-16 * 10 m over 0.15 mm moves
    assert r.max_speed <= 0.0205 * 7.536 * (1 + 1e-9)


def test_epuck2_without_limits_follows_euler():
    net = ll.random_geometric_network(15, seed=2, weights=(0.0, 1.0))
    leaders = [0, 7]
    devs = []
    for dt in (2e-3, 1e-3):
        kw = dict(dt=dt, max_steps=int(2.0 / dt), record_every=int(0.1 / dt))
        e = simulate(net, leaders, model="euler", **kw)
        p = simulate(net, leaders, model="epuck2", wheel_max=np.inf, seed=0, **kw)
        m = min(len(e.trajectory), len(p.trajectory))
        devs.append(np.abs(e.trajectory[:m] - p.trajectory[:m]).max())
    assert devs[0] < 0.05
    assert devs[0] / devs[1] == pytest.approx(2.0, rel=0.25)  # first order in dt


def test_epuck2_reproducible():
    net = small_network(15, 4)
    a = simulate(net, [2], model="epuck2", seed=5, max_steps=500)
    b = simulate(net, [2], model="epuck2", seed=5, max_steps=500)
    c = simulate(net, [2], model="epuck2", seed=6, max_steps=500)
    np.testing.assert_array_equal(a.final_state, b.final_state)
    assert not np.array_equal(a.final_state, c.final_state)


@pytest.mark.parametrize("model", ["saturated", "epuck2"])
@pytest.mark.parametrize("every,max_steps", [(1, 400), (7, 10**6), (50, 333)])
def test_recording_kernel_equals_one_call_per_chunk(monkeypatch, model, every, max_steps):
    # The recording kernels run the chunks themselves; the reference is one call per chunk of
    # the plain kernels, as before. Tiny blocks make the driver resume across calls.
    from leaderlab.dynamics import _kernels as K
    from leaderlab.dynamics import _stepping as S

    monkeypatch.setattr(S, "RECORD_BLOCK_BYTES", 3 * 30 * 2 * 8)
    net = small_network(30, 3)
    leaders = [2, 17]
    kw = dict(v_max=0.5) if model == "saturated" else dict(seed=4, wheel_accel=100.0)
    r = simulate(net, leaders, model=model, record_every=every, max_steps=max_steps, **kw)
    full = simulate(net, leaders, model=model, max_steps=max_steps, **kw)
    assert r.steps == full.steps and r.converged == full.converged
    np.testing.assert_array_equal(r.final_state, full.final_state)
    assert r.max_speed == full.max_speed
    # One call per chunk.
    fol = np.setdiff1d(np.arange(30), leaders)
    ind = grounded_rows_matrix(net, leaders)
    x = np.array(net.positions, dtype=float)
    target = np.ascontiguousarray(ll.limit_state(net, leaders, x))
    bufs = [x, np.empty_like(x)]
    theta = np.random.default_rng(4).uniform(0.0, 2 * np.pi, 30)
    wheels = np.zeros((fol.size, 2))
    states, steps_at, total = [x.copy()], [0], 0
    while True:
        n = min(every, max_steps - total)
        if model == "saturated":
            s, met, _, out = K.linear_loop(ind.indptr.astype(np.int64), ind.indices.astype(np.int64),
                                           ind.data, bufs[0], bufs[1], fol, target, 1e-3, 5e-10,
                                           False, n, K.CAP_NORM, 0.5)
        else:
            s, met, _, _, out = K.unicycle_loop(ind.indptr.astype(np.int64),
                                                ind.indices.astype(np.int64), ind.data, bufs[0],
                                                bufs[1], theta, wheels, fol, target, 1e-3, 5e-10,
                                                False, n, 0.026, 0.0205, 0.052, 7.536, 100.0)
        if out is not bufs[0]:
            bufs.reverse()
        total += s
        if s:
            states.append(bufs[0].copy())
            steps_at.append(total)
        if met or total >= max_steps or s == 0:
            break
    np.testing.assert_array_equal(r.trajectory_steps, steps_at)
    np.testing.assert_array_equal(r.trajectory, np.stack(states))
    if model == "epuck2":
        np.testing.assert_array_equal(r.info["final_headings"], theta)
        np.testing.assert_array_equal(r.info["trajectory_wheel_speeds"][-1], wheels)


# -- reporting, not raising -------------------------------------------------------------------
def test_every_model_is_covered():
    # The tests parametrized over ll.MODELS cover the whole registry; a model that drops out of
    # it (or a registry that is no longer read) fails here rather than silently narrowing them.
    from leaderlab.dynamics._registry import MODEL_MODULES

    assert ll.MODELS == tuple(MODEL_MODULES)
    assert {"continuous", "euler", "saturated", "epuck2", "physical"} <= set(ll.MODELS)


@pytest.mark.parametrize("model", ll.MODELS)
def test_budget_and_leaderless_are_reported(model):
    net = small_network(20, 1)
    r = simulate(net, [0], model=model, max_steps=5)
    assert not r.converged and r.time == np.inf and r.reason
    two = ll.Network.from_adjacency([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]],
                                    positions=np.arange(8.0).reshape(4, 2))
    r = simulate(two, [0], model=model)
    assert not r.converged and r.rate == 0.0 and r.steps == 0 and "without a leader" in r.reason


@pytest.mark.parametrize("model", ll.MODELS)
def test_every_model_is_reproducible_and_records_what_it_returns(model):
    net = small_network(20, 1)
    kw = dict(max_steps=3000, error=1e-3, seed=3)
    a = simulate(net, [0, 7], model=model, record_every=50, **kw)
    b = simulate(net, [0, 7], model=model, **kw)
    again = simulate(net, [0, 7], model=model, record_every=50, **kw)
    assert (a.steps, a.converged, a.time) == (b.steps, b.converged, b.time)
    np.testing.assert_array_equal(a.trajectory[-1], a.final_state)
    assert a.trajectory_steps[0] == 0 and np.all(np.diff(a.trajectory_steps) > 0)
    # euler's closed form computes the final state otherwise than its loop: to rounding.
    np.testing.assert_allclose(a.final_state, b.final_state, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(again.final_state, a.final_state)
    np.testing.assert_array_equal(again.trajectory, a.trajectory)
    json.dumps(a.to_dict())


def test_bad_input_raises():
    no_pos = ll.Network.from_adjacency(ll.path_network(4).weights)
    with pytest.raises(ll.LeaderlabError, match="no positions"):
        simulate(no_pos, [0])
    r = simulate(no_pos, [0], initial=[0.0, 1.0, 2.0, 3.0], error=1e-6)
    assert r.converged and r.final_state.shape == (4, 1)
    net = small_network(10, 0)
    for kw, msg in [({"model": "rk4"}, "model"), ({"criterion": "max"}, "criterion"),
                    ({"error": 0}, "error"), ({"model": "saturated", "cap": "x"}, "cap"),
                    ({"model": "saturated", "v_max": -1}, "v_max")]:
        with pytest.raises(ll.LeaderlabError, match=msg):
            simulate(net, [0], **kw)
    with pytest.raises(ll.LeaderlabError, match="unknown option 'v_max' for model 'euler'"):
        simulate(net, [0], model="euler", v_max=1.0)


def test_result_serialises():
    net = small_network(12, 2)
    r = simulate(net, [0], model="saturated", v_max=1.0, record_every=100)
    d = r.to_dict()
    json.dumps(d)
    assert d["converged"] and d["steps"] == r.steps and d["params"]["v_max"] == 1.0
    df = r.to_pandas()
    assert len(df) == r.trajectory.shape[0] * 12 and set(df.columns) >= {"step", "time", "x", "y"}
    assert df["step"].iloc[-1] == r.steps
    np.testing.assert_array_equal(r.trajectory[-1], r.final_state)


def test_cli_simulate(tmp_path, capsys):
    from leaderlab.cli import main

    path = tmp_path / "net.npz"
    ll.save_network(small_network(20, 2), path)
    assert main(["simulate", str(path), "--leaders", "0,5", "--model", "saturated", "--v-max",
                 "1", "--json", "--plot", str(tmp_path / "t.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    r = simulate(ll.load_network(path), [0, 5], model="saturated", v_max=1.0)
    assert out["steps"] == r.steps and out["converged"] is True
    assert (tmp_path / "t.png").stat().st_size > 1000
    assert main(["simulate", str(path), "--leaders", "0", "--model", "euler", "--v-max", "1"]) == 2


def test_unknown_model_option_is_a_leaderlab_error_listing_the_valid_ones():
    net = ll.path_network(5)
    with pytest.raises(ll.LeaderlabError, match=r"unknown option 'vmax'.*v_max, cap"):
        ll.simulate(net, [0], model="saturated", vmax=1.0)
    # continuous's only options are the leaders' motion (issue 22).
    with pytest.raises(ll.LeaderlabError, match="options are: leader_velocity, waypoints, leader_speed, leader_path"):
        ll.simulate(net, [0], model="continuous", v_max=1.0)
