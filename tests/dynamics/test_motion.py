"""Leaders that move and followers with inertia (issue 22): the steady lag against its closed
forms, the step counts against plain numpy loops, the double integrator's rate against the
closed form and the companion matrix, static settings unchanged, and bad input in one line."""

import math

import numpy as np
import pytest
import scipy.linalg as la

import leaderlab as ll
from leaderlab._errors import LeaderlabError
from leaderlab.dynamics._double_integrator import critical_lambda_min, inertia_rate, mode_rates
from leaderlab.dynamics._problem import build_problem, grounded_rows_matrix
from leaderlab.spectral import grounded_laplacian

V = np.array([0.03, 0.04])  # |v| = 0.05 m/s


def _h(net, leaders):
    l_ff, _ = grounded_laplacian(net, leaders)
    return la.solve(l_ff.toarray(), np.ones(l_ff.shape[0]))


def _paper(seed):
    net = ll.random_geometric_network(100, seed=seed)
    return net, ll.select_leaders(net, 1 + seed % 5, "kmeans", seed=seed)


# -- the steady lag -----------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(10))
def test_lag_is_hitting_times_times_speed_on_paper_networks(seed):
    net, leaders = _paper(seed)
    want = _h(net, leaders) * 0.05
    for model in ("euler", "continuous"):
        r = ll.simulate(net, leaders, model=model, leader_velocity=V)
        assert r.converged, (model, r.reason)
        np.testing.assert_allclose(r.info["lag"], want, rtol=1e-6)
        assert r.lag_max == pytest.approx(want.max(), rel=1e-6)
        assert r.lag_mean == pytest.approx(want.mean(), rel=1e-6)
        assert r.tracking_time == r.time
        assert r.tracking_error <= 5e-10 * (1 + 1e-6)  # the state's rounding, 1e-16 of 10 m


def _positions_line(n):
    return np.column_stack([np.arange(n, dtype=float), np.zeros(n)])


@pytest.mark.parametrize("n", [5, 12])
def test_lag_closed_forms_on_paths_and_rings(n):
    i = np.arange(n, dtype=float)
    cases = [
        (ll.path_network(n), [0], (i * (2 * n - 1 - i) / 2)[1:]),
        (ll.path_network(n), [0, n - 1], (i * (n - 1 - i) / 2)[1:-1]),
        (ll.ring_network(n), [0], (i * (n - i) / 2)[1:]),
    ]
    for net, leaders, h in cases:
        x0 = _positions_line(n)
        for model in ("euler", "continuous"):
            r = ll.simulate(net, leaders, model=model, initial=x0, leader_velocity=V, error=1e-9, dt=1e-2)
            assert r.converged
            np.testing.assert_allclose(r.info["lag"], h * 0.05, rtol=1e-6)


def test_single_leader_star_lag_is_one_over_the_weight():
    w = np.array([0.5, 1.0, 2.0, 4.0, 8.0])
    n = w.size + 1
    rows = np.zeros(2 * w.size, dtype=int)
    cols = np.zeros(2 * w.size, dtype=int)
    rows[: w.size], cols[: w.size] = 0, np.arange(1, n)
    rows[w.size:], cols[w.size:] = np.arange(1, n), 0
    import scipy.sparse as sp

    weights = sp.csr_array((np.concatenate([w, w]), (rows, cols)), shape=(n, n))
    net = ll.Network(weights, positions=np.random.default_rng(0).uniform(0, 1, (n, 2)))
    r = ll.simulate(net, [0], model="continuous", leader_velocity=(1.0, 0.0))
    np.testing.assert_allclose(r.info["lag"], 1.0 / w, rtol=1e-9)
    from leaderlab.selection._lag import hitting_times

    np.testing.assert_allclose(hitting_times(net, [0]), 1.0 / w, rtol=1e-12)


# -- step counts against plain loops ---------------------------------------------------------------
def _plain_moving(net, leaders, v, *, error=5e-10, dt=1e-3, max_steps=10**6):
    """x = x - dt (L_g x), then the leaders at x_L(0) + v t; the criterion against the target
    x_F*(t) - h v made the way the model makes it."""
    leaders = np.asarray(leaders)
    lg = grounded_rows_matrix(net, leaders)
    x = np.array(net.positions, dtype=float)
    xl0 = x[leaders].copy()
    prob = build_problem(net, leaders, x.copy(), error=error, dt=dt, max_steps=max_steps)
    from leaderlab.dynamics._motion import leader_motion

    motion = leader_motion(prob, {"leader_velocity": tuple(v)})
    f = prob.followers
    for s in range(1, max_steps + 1):
        x = x - dt * (lg @ x)
        x[leaders] = xl0 + np.asarray(v) * (s * dt)
        tgt = motion.target(np.array([s]))[0]
        if np.max(np.sqrt(np.sum((x[f] - tgt) ** 2, axis=0))) <= error:
            return s, x
    return None, x


@pytest.mark.parametrize("seed", [0, 3])
def test_euler_with_moving_leaders_counts_the_plain_loops_steps(seed):
    net, leaders = _paper(seed)
    steps, x = _plain_moving(net, leaders, V)
    r = ll.simulate(net, leaders, model="euler", leader_velocity=V)
    assert r.steps == steps
    assert np.array_equal(r.final_state, x)  # bit for bit


def _plain_double(net, leaders, k_p, k_d, *, error, dt, max_steps):
    """Semi-implicit Euler of the double integrator, followers from rest; returns the last step
    whose criterion failed, plus one, over ``max_steps`` steps, and the trajectory's end."""
    leaders = np.asarray(leaders)
    lg = grounded_rows_matrix(net, leaders)
    x = np.array(net.positions, dtype=float)
    f = np.setdiff1d(np.arange(net.n), leaders)
    target = ll.limit_state(net, leaders, x)
    v = np.zeros((f.size, 2))
    last = 0
    for s in range(1, max_steps + 1):
        a = -k_p * (lg @ x)[f] - k_d * v
        v = v + dt * a
        x[f] = x[f] + dt * v
        if np.max(np.sqrt(np.sum((x[f] - target) ** 2, axis=0))) > error:
            last = s
    return last, x


@pytest.mark.parametrize("k_d", [0.8, 12.0])  # underdamped and overdamped slowest modes
def test_double_integrator_step_count_against_a_plain_loop(k_d):
    net = ll.random_geometric_network(20, side=3.0, seed=4)
    leaders = [0, 7]
    r = ll.simulate(net, leaders, model="double_integrator", k_p=1.0, k_d=k_d, error=1e-6)
    assert r.converged
    last, x = _plain_double(net, leaders, 1.0, k_d, error=1e-6, dt=1e-3, max_steps=r.steps)
    assert r.time == pytest.approx((last + 1) * 1e-3, abs=0)
    assert round(r.time / 1e-3) == last + 1
    assert np.array_equal(r.final_state, x)


def test_double_integrator_certificate_waits_for_an_overshoot():
    # An underdamped network that overshoots: the error enters the ball and leaves it again, so
    # the time is later than the first entry.
    net = ll.path_network(3)
    x0 = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]])
    r = ll.simulate(net, [0], model="double_integrator", k_p=4.0, k_d=0.4, error=1e-3, initial=x0)
    lg = grounded_rows_matrix(net, [0])
    x, v = x0.copy(), np.zeros((2, 2))
    tgt = np.zeros((2, 2))
    inside = []
    for s in range(1, r.steps + 1):
        v = v + 1e-3 * (-4.0 * (lg @ x)[1:] - 0.4 * v)
        x[1:] = x[1:] + 1e-3 * v
        inside.append(np.max(np.sqrt(np.sum((x[1:] - tgt) ** 2, axis=0))) <= 1e-3)
    first_in = inside.index(True) + 1
    last_out = max(i + 1 for i, ok in enumerate(inside) if not ok)
    assert first_in < last_out
    assert r.time == pytest.approx((last_out + 1) * 1e-3)


# -- the double integrator's rate ----------------------------------------------------------------------
@pytest.mark.parametrize("k_d", [0.5, 3.0, 30.0])
def test_double_integrator_rate_against_closed_form_and_companion(k_d):
    net, leaders = _paper(2)
    k_p = 1.3
    l_ff = grounded_laplacian(net, leaders)[0].toarray()
    lam = la.eigvalsh(l_ff)
    r = ll.simulate(net, leaders, model="double_integrator", k_p=k_p, k_d=k_d, max_steps=0)
    closed = inertia_rate(lam[0], k_p, k_d)
    nf = l_ff.shape[0]
    comp = np.block([[np.zeros((nf, nf)), np.eye(nf)], [-k_p * l_ff, -k_d * np.eye(nf)]])
    companion = -np.max(la.eigvals(comp).real)
    assert r.rate == pytest.approx(closed, rel=1e-10)
    assert companion == pytest.approx(closed, rel=1e-10, abs=1e-10)
    assert float(np.min(mode_rates(lam, k_p, k_d))) == pytest.approx(closed, rel=1e-12)
    assert r.lambda_min == pytest.approx(lam[0], rel=1e-12)
    assert r.critical_lambda_min == critical_lambda_min(k_p, k_d) == k_d ** 2 / (4 * k_p)
    # The matrix exponential decays at that rate: ||exp(A t)|| ~ exp(-rate t) up to polynomial factors.
    t1, t2 = 40.0, 80.0
    g = [np.linalg.norm(la.expm(comp * t), 2) for t in (t1, t2)]
    assert -math.log(g[1] / g[0]) / (t2 - t1) == pytest.approx(closed, rel=0.05)


def test_double_integrator_lag_is_kd_over_kp_times_hitting_times():
    net, leaders = _paper(1)
    r = ll.simulate(net, leaders, model="double_integrator", k_p=2.0, k_d=5.0, leader_velocity=V)
    assert r.converged
    np.testing.assert_allclose(r.info["lag"], 2.5 * _h(net, leaders) * 0.05, rtol=1e-6)


# -- static and neutral settings unchanged ---------------------------------------------------------------
@pytest.mark.parametrize("model", ["euler", "saturated", "continuous"])
def test_static_leaders_are_todays_results(model):
    net, leaders = _paper(5)
    a = ll.simulate(net, leaders, model=model)
    b = ll.simulate(net, leaders, model=model, leader_velocity=None, waypoints=None)
    assert a.time == b.time and a.steps == b.steps and np.array_equal(a.final_state, b.final_state)
    assert a.lag_max is None and a.tracking_time is None


def test_saturated_accel_inf_is_todays_and_a_bound_slows():
    net, leaders = _paper(6)
    a = ll.simulate(net, leaders, model="saturated")
    b = ll.simulate(net, leaders, model="saturated", accel_max=math.inf)
    assert a.steps == b.steps and np.array_equal(a.final_state, b.final_state)
    c = ll.simulate(net, leaders, model="saturated", accel_max=0.05)
    assert c.converged and c.time > a.time and c.info["bound_steps"] > 0


def test_saturated_with_huge_accel_bound_equals_the_unbounded_loop():
    # accel_max so large it never acts: the tracking loop performs saturated's operations.
    net, leaders = _paper(7)
    a = ll.simulate(net, leaders, model="saturated")
    b = ll.simulate(net, leaders, model="saturated", accel_max=1e300)
    assert a.steps == b.steps and np.array_equal(a.final_state, b.final_state)


def test_leaders_speed_is_bounded_in_the_speed_limited_model():
    net, leaders = _paper(8)
    r = ll.simulate(net, leaders, model="saturated", leader_velocity=(1.0, 0.0), v_max=0.154, max_steps=1000)
    assert r.params["leader_velocity_applied"] == pytest.approx((0.154, 0.0))
    # Leaders at the followers' top speed: the followers can never close the gap.
    assert r.status == "max_steps"
    moved = r.final_state[leaders] - np.asarray(net.positions)[leaders]
    np.testing.assert_allclose(moved, np.tile([0.154 * 1.0, 0.0], (len(leaders), 1)), atol=1e-12)
    # Below the limit the lag is the hitting times' again.
    r = ll.simulate(net, leaders, model="saturated", leader_velocity=(0.05, 0.0))
    assert r.converged and "leader_velocity_applied" not in r.params
    np.testing.assert_allclose(r.info["lag"], _h(net, leaders) * 0.05, rtol=1e-6)


# -- waypoints and paths -------------------------------------------------------------------------------
def test_waypoints_end_at_the_static_limit_of_the_final_positions():
    net, leaders = _paper(0)
    wp = {int(leaders[0]): [[5.0, 5.0], [6.0, 4.0]]}
    for model in ("euler", "continuous"):
        r = ll.simulate(net, leaders, model=model, waypoints=wp, leader_speed=0.2)
        assert r.converged
        x = r.final_state
        assert np.allclose(x[leaders[0]], [6.0, 4.0])
        f = np.setdiff1d(np.arange(net.n), leaders)
        lim = ll.limit_state(net, leaders, x)
        assert np.max(np.sqrt(np.sum((x[f] - lim) ** 2, axis=0))) <= 5e-10 * (1 + 1e-6)
        legs = math.dist(net.positions[leaders[0]], (5, 5)) + math.dist((5, 5), (6, 4))
        assert r.time > legs / 0.2
    e = ll.simulate(net, leaders, model="euler", waypoints=wp, leader_speed=0.2)
    c = ll.simulate(net, leaders, model="continuous", waypoints=wp, leader_speed=0.2)
    assert e.time == pytest.approx(c.time, abs=0.01)


def test_a_path_callable_equals_the_constant_velocity():
    net, leaders = _paper(4)
    x0 = np.array(net.positions)[leaders]
    a = ll.simulate(net, leaders, model="euler", leader_velocity=V)
    b = ll.simulate(net, leaders, model="euler", leader_path=lambda t: x0 + V * t)
    assert a.steps == b.steps
    np.testing.assert_allclose(b.final_state, a.final_state, rtol=0, atol=1e-12)


# -- bad input ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("options, text", [
    ({"leader_velocity": (math.nan, 0.0)}, "leader_velocity"),
    ({"leader_velocity": (math.inf, 0.0)}, "leader_velocity"),
    ({"leader_velocity": (1.0, 0.0, 0.0)}, "leader_velocity has 3 components"),
    ({"waypoints": {}, "leader_speed": 0.1}, "waypoints"),
    ({"waypoints": {3: []}, "leader_speed": 0.1}, "waypoints"),
    ({"waypoints": {99: [[1, 1]]}, "leader_speed": 0.1}, "waypoints for 99"),
    ({"waypoints": {3: [[1, math.nan]]}, "leader_speed": 0.1}, "waypoints"),
    ({"waypoints": {3: [[1, 1]]}}, "need leader_speed"),
    ({"waypoints": {3: [[1, 1]]}, "leader_speed": math.inf}, "leader_speed"),
    ({"leader_speed": 0.1}, "give waypoints too"),
    ({"leader_velocity": (1, 0), "waypoints": {3: [[1, 1]]}, "leader_speed": 1}, "give one of"),
    ({"leader_path": 3}, "leader_path"),
])
def test_bad_trajectories_are_one_line(options, text):
    net = ll.random_geometric_network(30, seed=1)
    with pytest.raises(LeaderlabError, match=text) as info:
        ll.simulate(net, [3, 5], model="euler", **options)
    assert "\n" not in str(info.value)


def test_a_path_that_returns_nonsense_is_one_line():
    net = ll.random_geometric_network(30, seed=1)
    with pytest.raises(LeaderlabError, match=r"leader_path\(0.001\) must return a \(2, 2\)"):
        ll.simulate(net, [3, 5], model="euler", leader_path=lambda t: np.zeros(3))
    with pytest.raises(LeaderlabError, match="'continuous' takes leader_velocity or waypoints"):
        ll.simulate(net, [3, 5], model="continuous", leader_path=lambda t: np.zeros((2, 2)))


@pytest.mark.parametrize("options", [{"k_d": 0.0}, {"k_d": -1.0}, {"k_p": 0.0}, {"k_p": -2.0},
                                     {"k_p": math.nan}, {"accel_max": 0.0}])
def test_bad_gains_are_one_line(options):
    net = ll.random_geometric_network(30, seed=1)
    with pytest.raises(LeaderlabError, match=f"option {next(iter(options))} ==") as info:
        ll.simulate(net, [3], model="double_integrator", **options)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("argv, text", [
    (["--leader-velocity", "nan,0"], "leader_velocity"),
    (["--waypoints", "{}", "--leader-speed", "0.1"], "waypoints"),
    (["--waypoints", '{"99": [[1, 1]]}', "--leader-speed", "0.1"], "waypoints for 99"),
    (["--waypoints", '{"3": [[1, 1]]}'], "need leader_speed"),
    (["--model", "double_integrator", "--k-d", "0"], "k_d"),
    (["--model", "double_integrator", "--k-p", "-1"], "k_p"),
    (["--model", "epuck2", "--leader-velocity", "1,0"], "does not apply"),
])
def test_bad_motion_on_the_command_line_exits_2(tmp_path, capsys, argv, text):
    from leaderlab.cli import main

    path = tmp_path / "net.npz"
    assert main(["network", "generate", "--n", "30", "--seed", "1", "-o", str(path)]) == 0
    capsys.readouterr()
    assert main(["simulate", str(path), "--leaders", "3,5", *argv]) == 2
    err = capsys.readouterr().err
    assert text in err and err.count("\n") == 1 and "Traceback" not in err


def test_the_command_line_runs_moving_leaders(tmp_path, capsys):
    import json

    from leaderlab.cli import main

    path = tmp_path / "net.npz"
    assert main(["network", "generate", "--n", "30", "--seed", "1", "-o", str(path)]) == 0
    capsys.readouterr()
    assert main(["simulate", str(path), "--leaders", "3,5", "--leader-velocity", "0.03,0.04", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    r = ll.simulate(ll.load_network(path), [3, 5], leader_velocity=V)
    assert out["lag_max"] == pytest.approx(r.lag_max, rel=1e-12) and out["lag_max"] > 0
    assert out["params"]["leader_velocity"] == [0.03, 0.04]


def test_recorded_moving_runs_end_at_the_final_state():
    net = ll.random_geometric_network(30, seed=2)
    r = ll.simulate(net, [0, 7], model="euler", leader_velocity=V, record_every=50)
    plain = ll.simulate(net, [0, 7], model="euler", leader_velocity=V)
    assert r.steps == plain.steps and np.array_equal(r.final_state, plain.final_state)
    assert r.trajectory_steps[0] == 0 and r.trajectory_steps[-1] == r.steps
    assert np.all(r.trajectory_steps[1:-1] % 50 == 0)
    assert np.array_equal(r.trajectory[-1], r.final_state)
    # The leaders' rows move along v.
    s = r.trajectory_steps[3]
    np.testing.assert_array_equal(r.trajectory[3][[0, 7]], np.asarray(net.positions)[[0, 7]] + V * (s * 1e-3))
