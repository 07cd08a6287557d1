"""Changing links (dynamics/_links.py, _kernels/_relink.py, spectral/_moving.py): against the
network's own construction, a plain numpy loop, closed cases and the fixed-link models."""

import numpy as np
import pytest
import scipy.sparse as sp

import leaderlab as ll
from leaderlab import LeaderlabError
from leaderlab.dynamics._kernels._relink import laplacian_rows, link_rows, pair_weight
from leaderlab.spectral._moving import link_key, pair_weights, predict_final_network

CORE = ("converged", "time", "steps", "rate", "max_speed", "status")
EMPTY = (np.zeros(1, np.int64), np.zeros(0, np.int64))


def _csr(a):
    # As dynamics/_links.py passes a network's arrays (read-only, as the network holds them): the
    # kernels' specialisation the library compiles, not a second one for writable copies.
    return (np.ascontiguousarray(a.indptr, dtype=np.int64), np.ascontiguousarray(a.indices, dtype=np.int64),
            np.ascontiguousarray(a.data, dtype=np.float64))


def _links_at(x, radius, old, base, key, hysteresis=0.0):
    old = old if old is not None else (np.zeros(x.shape[0] + 1, np.int64), np.zeros(0, np.int64))
    return link_rows(np.ascontiguousarray(x), radius, radius + hysteresis, *old, *base, np.uint64(key), 50.0)


@pytest.mark.parametrize("seed", range(10))
def test_rows_are_the_networks_own(seed):
    # The links at the initial positions are the paper network's edges with its weights, and
    # their Laplacian rows are Network.laplacian's, bit for bit.
    net = ll.random_geometric_network(100, seed=seed)
    base = _csr(net.weights)
    ip, ix, w = _links_at(np.array(net.positions), 3.0, None, base, 1)
    assert np.array_equal(ip, base[0]) and np.array_equal(ix, base[1]) and np.array_equal(w, base[2])
    li, lj, ld = laplacian_rows(ip, ix, w)
    lap = net.laplacian
    assert np.array_equal(li, lap.indptr) and np.array_equal(lj, lap.indices)
    assert np.array_equal(ld, lap.data)


def test_pair_weights_compiled_equal_numpy_and_are_uniform():
    i = np.array([0, 3, 7, 2, 90]); j = np.array([5, 4, 99, 60, 91])
    a = pair_weights(123, 100, i, j)
    b = [pair_weight(np.uint64(123), 100, int(p), int(q), 50.0) for p, q in zip(i, j)]
    assert np.array_equal(a, np.array(b))
    assert np.array_equal(pair_weights(123, 100, j, i), a)
    u, v = np.triu_indices(400, 1)
    w = pair_weights(9, 400, u, v)
    assert w.min() > 0 and w.max() <= 50
    # Uniform on (0, 50]: mean 25, sd 50 / sqrt(12), over 79,800 pairs.
    assert abs(w.mean() - 25.0) < 4 * (50 / np.sqrt(12)) / np.sqrt(w.size)
    net = ll.random_geometric_network(30, seed=1)
    assert link_key(net) == link_key(ll.random_geometric_network(30, seed=1))
    assert link_key(net) != link_key(ll.random_geometric_network(30, seed=2))
    assert link_key(net, 5) == 5


def _complete(n, seed):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, 2.0, (n, 2))
    w = np.triu(rng.uniform(0.1, 1.0, (n, n)), 1)
    return ll.Network(sp.csr_array(w + w.T), pos)


def _same(a, b):
    for f in CORE:
        assert getattr(a, f) == getattr(b, f), f
    assert np.array_equal(a.final_state, b.final_state)
    assert np.array_equal(a.limit_state, b.limit_state)


@pytest.mark.parametrize("model", ["euler", "saturated"])
def test_radius_beyond_the_arena_is_the_static_complete_network(model):
    net = _complete(15, 0)
    for leaders in ([0], [0, 3], [2, 5, 11]):
        static = ll.simulate(net, leaders, model=model)
        moving = ll.simulate(net, leaders, model=model, link_radius=100.0, hysteresis=1.0)
        _same(static, moving)
        assert moving.link_changes == 0 and moving.lost_followers == 0
        assert moving.rate_min == moving.rate_final == pytest.approx(static.rate, rel=1e-12)
        # The moving loop itself took the static loop's steps.
        assert moving.info["links_loop_steps"] == static.steps
        assert static.link_changes is None


def _two_groups():
    # Two tight groups 20 m apart, each complete and with its own leader: moving inside its
    # group's convex hull, no pair ever crosses the 3 m range.
    rng = np.random.default_rng(4)
    a = rng.uniform(0.0, 1.5, (8, 2))
    b = rng.uniform(0.0, 1.5, (8, 2)) + [20.0, 0.0]
    pos = np.vstack([a, b])
    return ll.random_geometric_network(16, seed=0).__class__(
        sp.csr_array(_geometric_weights(pos, 3.0)), pos)


def _geometric_weights(pos, radius):
    d = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1))
    rng = np.random.default_rng(1)
    w = np.triu(rng.uniform(1.0, 5.0, d.shape) * (d <= radius), 1)
    return w + w.T


@pytest.mark.parametrize("model", ["euler", "saturated"])
def test_radius_that_never_changes_the_links_gives_todays_results(model):
    net = _two_groups()
    for leaders in ([0, 8], [1, 2, 12]):
        static = ll.simulate(net, leaders, model=model)
        moving = ll.simulate(net, leaders, model=model, link_radius=3.0)
        assert moving.link_changes == 0  # checked: the link set never changed
        _same(static, moving)
        assert moving.info["links_loop_steps"] == static.steps
        loop = ll.simulate(net, leaders, model=model, **({"method": "loop"} if model == "euler" else {}))
        assert loop.steps == static.steps


def _reference(net, leaders, *, radius, hysteresis=0.0, every=1, dt=1e-3, error=5e-10, max_steps=20000,
               v_max=np.inf):
    """The plain numpy loop: all pairwise distances every relink, the network rebuilt by
    Network, its Laplacian's rows summed in column order (cumsum), the criterion's sums in
    follower order (cumsum)."""
    n = net.n
    key = link_key(net)
    x = np.array(net.positions, dtype=float)
    leaders = np.asarray(leaders)
    f = np.setdiff1d(np.arange(n), leaders)
    iu, ju = np.triu_indices(n, 1)
    base = net.weights.toarray()[iu, ju]
    pw = np.where(base > 0, base, pair_weights(key, n, iu, ju))

    def links(x, prev):
        d = x[iu] - x[ju]
        d = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
        on = d <= radius
        if prev is not None and hysteresis > 0:
            on |= prev & (d <= radius + hysteresis)
        return on

    def build(on):
        w = sp.coo_array((np.r_[pw[on], pw[on]], (np.r_[iu[on], ju[on]], np.r_[ju[on], iu[on]])), shape=(n, n))
        g = ll.Network(sp.csr_array(w))
        lap = g.laplacian
        lens = np.diff(lap.indptr)
        m = lens.max()
        cols = np.zeros((n, m), np.int64)
        vals = np.zeros((n, m))
        for i in range(n):
            cols[i, :lens[i]] = lap.indices[lap.indptr[i]:lap.indptr[i + 1]]
            vals[i, :lens[i]] = lap.data[lap.indptr[i]:lap.indptr[i + 1]]
        return g, cols, vals

    def crit(x, target):
        e = x[f] - target
        return all(np.sqrt(np.cumsum(e[:, k] * e[:, k])[-1]) <= error for k in range(2))

    def consistent(x, g, on):
        lim = x.copy()
        lim[f] = ll.limit_state(g, leaders, x)
        return np.array_equal(links(lim, on), on)

    on = links(x, None)
    g, cols, vals = build(on)
    target = ll.limit_state(g, leaders, x)
    sets = [on]
    if crit(x, target) and consistent(x, g, on):
        return 0, sets
    for s in range(max_steps):
        if s > 0 and s % every == 0:
            new = links(x, on)
            if not np.array_equal(new, on):
                on = new
                g, cols, vals = build(on)
                target = ll.limit_state(g, leaders, x)
                if crit(x, target) and consistent(x, g, on):
                    return s, sets
        lx = np.cumsum(vals * x[cols][:, :, 0], axis=1)[:, -1], np.cumsum(vals * x[cols][:, :, 1], axis=1)[:, -1]
        u = -np.column_stack(lx)[f]
        if np.isfinite(v_max):
            sp_ = np.sqrt(u[:, 0] * u[:, 0] + u[:, 1] * u[:, 1])
            over = sp_ * sp_ > v_max * v_max
            u[over] *= (v_max / sp_[over])[:, None]
        x = x.copy()
        x[f] = x[f] + dt * u
        sets.append(on)
        if crit(x, target) and consistent(x, g, on):
            return s + 1, sets
    return max_steps, sets


def _pairs_mask(pairs, n):
    iu, ju = np.triu_indices(n, 1)
    m = np.zeros((n, n), bool)
    if len(pairs):
        m[pairs[:, 0], pairs[:, 1]] = True
    return m[iu, ju]


# Ten paper networks; the reference loop builds a Network at every change (thousands per run),
# so eight of them run with the slow tests (seed 2 alone took 82 s in CI, seeds 0 and 1 about a
# second each).
@pytest.mark.parametrize("seed", [*range(2), *(pytest.param(s, marks=pytest.mark.slow) for s in range(2, 10))])
def test_kernel_against_the_plain_numpy_loop(seed):
    net = ll.random_geometric_network(100, seed=seed)
    leaders = ll.select_leaders(net, 5, "kmeans", seed=seed)
    every = 1 if seed % 2 else 3
    # error 1 cm: the runs meet the criterion within a few thousand steps, so that the stopping
    # rule is compared too, and the frames recorded at every step stay small.
    steps, sets = _reference(net, leaders, radius=3.0, every=every, error=1e-2)
    r = ll.simulate(net, leaders, model="euler", link_radius=3.0, relink_every=every, record_every=1,
                    error=1e-2, max_steps=20000)
    assert r.steps == steps and (r.status in ("converged", "disconnected")) == (steps < 20000)
    frames = r.info["links"]["frames"] if "frames" in r.info["links"] else None
    if r.link_changes:
        assert len(frames) == len(sets)
        for got, want in zip(frames, sets):
            assert np.array_equal(_pairs_mask(got, net.n), want)
        changes = sum(int((a != b).sum()) for a, b in zip(sets[:-1], sets[1:]))
        assert r.link_changes == changes
    else:
        assert all(np.array_equal(s, sets[0]) for s in sets)


def test_hysteresis_flips_an_oscillating_link_once():
    base = _csr(ll.Network(sp.csr_array((2, 2))).weights)
    flips = {}
    for h in (0.0, 0.2):
        old, state, n_flips = None, None, 0
        for t in range(20):
            d = 2.95 if t % 2 == 0 else 3.05
            x = np.array([[0.0, 0.0], [d, 0.0]])
            ip, ix, _ = _links_at(x, 3.0, old, base, 1, hysteresis=h)
            linked = ix.size > 0
            if state is not None and linked != state:
                n_flips += 1
            state, old = linked, (ip, ix)
        flips[h] = n_flips
    assert flips[0.0] == 19 and flips[0.2] == 0  # formed at t = 0, never broken


def test_a_stretched_link_disconnects_a_follower():
    # Leader 0 pulls follower 1 hard (weight 50); follower 2 hangs on 1 by a weak link 2.9 m
    # long, on the far side: 1 runs to 0 faster than 2 follows, the link stretches past 3 m.
    pos = np.array([[0.0, 0.0], [1.0, 0.0], [3.9, 0.0]])
    w = np.zeros((3, 3)); w[0, 1] = w[1, 0] = 50.0; w[1, 2] = w[2, 1] = 0.1
    net = ll.Network(sp.csr_array(w), pos)
    r = ll.simulate(net, [0], model="euler", link_radius=3.0)
    assert r.status == "disconnected" and not r.converged and r.time == np.inf
    assert r.cutoff_count == 1 and r.lost_followers == 1
    # The cut-off time by a plain loop: the first step whose relink sees |x1 - x2| > 3.
    x = pos.copy()
    lap = np.array([[0, 0, 0], [-50, 50.1, -0.1], [0, -0.1, 0.1]])
    s = 0
    while np.hypot(*(x[1] - x[2])) <= 3.0:
        x = x - 1e-3 * (lap @ x)
        s += 1
    assert r.cutoff_time == pytest.approx(s * 1e-3, abs=1e-12)
    assert r.link_changes == 1
    # Follower 2 is left where it was cut off.
    assert np.allclose(r.limit_state[2], r.final_state[2])


def test_prediction_of_the_final_network():
    net = _two_groups()
    p = predict_final_network(net, [0, 8], radius=3.0)
    assert p.settled and p.network == ll.Network(net.weights) and p.lost == 0
    assert p.rate == pytest.approx(ll.convergence_rate(net, [0, 8]), rel=1e-12)


@pytest.mark.parametrize("bad, what", [({"link_radius": -1.0}, "link_radius"), ({"link_radius": 3.0, "hysteresis": -0.1}, "hysteresis"),
                                       ({"link_radius": 3.0, "relink_every": 0}, "relink_every")])
def test_bad_link_options_are_refused(bad, what):
    net = ll.random_geometric_network(20, seed=1)
    with pytest.raises(LeaderlabError, match=what):
        ll.simulate(net, [0], model="saturated", **bad)


def _simulate_cli(capsys, *argv):
    """``leaderlab simulate ...`` in this process (the command line's own code, without a
    process start-up): exit status, stdout, stderr. An uncaught exception fails the test."""
    from leaderlab.cli import main

    try:
        code = main(["simulate", *map(str, argv)])
    except SystemExit as exc:  # argparse's usage errors
        code = exc.code
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("flags, what", [(["--link-radius", "-1"], "link_radius"),
                                         (["--link-radius", "3", "--hysteresis", "-0.5"], "hysteresis"),
                                         (["--link-radius", "3", "--relink-every", "0"], "relink_every"),
                                         # changing links with moving leaders, inertia or a formation
                                         (["--link-radius", "3", "--model", "euler", "--leader-velocity", "0.05,0"],
                                          "link_radius == 3.0 (changing links) and leader_velocity"),
                                         (["--link-radius", "3", "--accel-max", "1"],
                                          "link_radius == 3.0 (changing links) and accel_max"),
                                         (["--link-radius", "3", "--model", "euler", "--formation", "initial"],
                                          "link_radius == 3.0 (changing links) and formation")])
def test_bad_link_flags_one_line_exit_2(tmp_path, capsys, flags, what):
    path = tmp_path / "net.npz"
    ll.save_network(ll.random_geometric_network(20, seed=1), path)
    code, _, err = _simulate_cli(capsys, path, "--leaders", "0", "--model", "saturated", *flags)
    assert code == 2, err
    assert what in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.parametrize("model", ["continuous", "epuck2", "physical"])
def test_link_flags_refused_by_the_other_models(tmp_path, capsys, model):
    # physical's own "radius" is its body's; the links' range is another option, link_radius.
    path = tmp_path / "net.npz"
    ll.save_network(ll.random_geometric_network(20, seed=1), path)
    code, _, err = _simulate_cli(capsys, path, "--leaders", "0", "--model", model, "--link-radius", "3")
    assert code == 2, err
    err = err.strip()
    assert "--link-radius" in err and model in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_simulate_json_with_links(tmp_path, capsys):
    import json

    path = tmp_path / "net.npz"
    net = ll.random_geometric_network(30, side=6.0, seed=2)
    ll.save_network(net, path)
    code, stdout, err = _simulate_cli(capsys, path, "--leaders", "0,5", "--model", "euler", "--link-radius", "3",
                                      "--json")
    assert code == 0, err
    out = json.loads(stdout)
    r = ll.simulate(net, [0, 5], model="euler", link_radius=3.0)
    assert out["steps"] == r.steps and out["link_changes"] == r.link_changes


def test_a_network_that_densifies_until_the_step_is_unstable_says_so():
    # Followers bunching near their limits link to many more neighbours: on this network's final
    # links dt * lambda_max(L_FF) is 2.8 (1.07 at t = 0), so the capped speeds chatter about
    # the limit and the run cannot meet the criterion.
    net = ll.random_geometric_network(100, seed=3)
    leaders = ll.select_leaders(net, 5, "kmeans", seed=0)
    r = ll.simulate(net, leaders, model="saturated", link_radius=3.0, max_steps=60000)
    u, v, w = r.info["links"]["final_edges"]
    lap = ll.Network(sp.csr_array(sp.coo_array((np.r_[w, w], (np.r_[u, v], np.r_[v, u])), shape=(100, 100)))).laplacian
    f = np.setdiff1d(np.arange(100), leaders)
    lam_max = np.linalg.eigvalsh(lap.toarray()[np.ix_(f, f)])[-1]
    assert 1e-3 * lam_max >= 2.0
    assert r.status == "diverged" and not r.converged and "unstable on the final network" in r.reason
    assert r.reason.startswith("criterion not met within max_steps == 60000 steps")
    assert f"{1e-3 * lam_max:.6g}" in r.reason


# Changing links with moving leaders, an acceleration bound or a formation are refused before any
# work, in one line naming both options: the relinking loop does none of these (yet), and no
# option may be silently ignored.
COMBINED = [("euler", {"leader_velocity": (0.05, 0.0)}, "leader_velocity"),
            ("euler", {"leader_path": lambda t: np.zeros((1, 2))}, "leader_path"),
            ("saturated", {"waypoints": {0: [[1.0, 1.0]]}, "leader_speed": 0.1}, "waypoints"),
            ("saturated", {"accel_max": 1.0}, "accel_max"),
            ("euler", {"formation": "initial"}, "formation"),
            ("saturated", {"formation": "grid"}, "formation")]


@pytest.mark.parametrize("model, extra, what", COMBINED)
def test_links_with_motion_or_formation_are_refused(model, extra, what, monkeypatch):
    from leaderlab.dynamics import _kernels

    net = ll.random_geometric_network(20, seed=1)

    def never(*a, **k):
        raise AssertionError("stepped")

    monkeypatch.setattr(_kernels._relink, "moving_steps", never)
    with pytest.raises(LeaderlabError, match=f"link_radius == 3.0 .*and {what} cannot be combined") as exc:
        ll.simulate(net, [0], model=model, link_radius=3.0, **extra)
    assert "\n" not in str(exc.value)
    # Without link_radius both run as before; accel_max = inf is no bound, so it combines.
    assert ll.simulate(net, [0], model=model, max_steps=5, **extra).steps <= 5
    assert ll.simulate(net, [0], model="saturated", link_radius=3.0, accel_max=np.inf, max_steps=5).steps <= 5


def test_a_config_with_links_and_a_formation_is_refused(tmp_path):
    from leaderlab.experiments._config import load_config

    cfg = tmp_path / "c.toml"
    cfg.write_text('formation = "initial"\nks = [1]\n[network]\ngenerator = "random_geometric"\nn = 20\n'
                   '[methods.max_degree]\n[models.euler]\nlink_radius = 3.0\n')
    with pytest.raises(LeaderlabError, match="models.euler: link_radius == 3.0 .*and formation cannot be combined"):
        load_config(cfg)


@pytest.mark.parametrize("model", ["continuous", "epuck2", "physical", "double_integrator"])
def test_link_radius_refused_by_the_other_models(model):
    # The links' range is link_radius, never physical's "radius" (its body's).
    net = ll.random_geometric_network(12, side=3.0, radius=1.5, seed=4)
    with pytest.raises(LeaderlabError, match=f"model '{model}' option link_radius: .*no changing links.*"
                                             "exist for euler, saturated") as exc:
        ll.simulate(net, [0], model=model, link_radius=3.0)
    assert "\n" not in str(exc.value)
