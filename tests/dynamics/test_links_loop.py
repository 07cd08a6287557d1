"""The changing links' loop without a limit solve at every change (dynamics/_links.py,
_kernels/_relink.py): its rate samples on the time grid against a brute-force recomputation from
the recorded link sets, the criterion against the plain numpy loop with capped speeds, and how
few limits it solves."""

import math

import numpy as np
import pytest
import scipy.sparse as sp

import leaderlab as ll
from leaderlab.dynamics import _links
from leaderlab.dynamics._links import RATE_PER_DECADE, RATE_T0, rate_grid_step
from leaderlab.spectral._moving import link_key, pair_weights
from test_links import _reference


@pytest.mark.parametrize("dt", [2e-4, 1e-3, 3.7e-4])
def test_rate_grid_step_is_the_next_grid_step(dt):
    # The grid by enumeration: ceil(t_m / dt) for t_m = RATE_T0 * 10**(m / RATE_PER_DECADE).
    grid = sorted({math.ceil(RATE_T0 * 10.0 ** (m / RATE_PER_DECADE) / dt) for m in range(200)})
    for g in [0, 1, 2, 3, 4, 5, 6, 9, 10, 11, 50, 99, 100, 101, 777, 5000, 123456, 10**7]:
        assert rate_grid_step(g, dt) == min(s for s in grid if s > g), g


def _network_of(pairs, n, pw):
    """The Network of a frame's links (``(m, 2)`` pairs ``u < v``), with each pair's one weight."""
    u, v = pairs[:, 0], pairs[:, 1]
    w = pw[u, v]
    return ll.Network(sp.csr_array(sp.coo_array((np.r_[w, w], (np.r_[u, v], np.r_[v, u])), shape=(n, n))))


def _rate(g, leaders):
    f = np.setdiff1d(np.arange(g.n), leaders)
    lam = np.linalg.eigvalsh(g.laplacian.toarray()[np.ix_(f, f)])
    lost = ll.spectral._grounded_laplacian.leaderless_mask(g, np.asarray(leaders), f).any()
    return 0.0 if lost else float(lam[0])


@pytest.mark.parametrize("model", ["euler", "saturated"])
def test_rate_samples_are_the_grids_networks(model):
    # The samples by their definition, from every step's link set: the initial network at t = 0;
    # the first network of the changes; at the first step g at or after each grid time at which
    # the links differ from the last sample, the links the step before g used (time g dt); the
    # final network. rate_min is their minimum.
    net = ll.random_geometric_network(30, side=6.0, seed=2)
    leaders = [0, 5]
    dt = 1e-3
    r = ll.simulate(net, leaders, model=model, link_radius=3.0, record_every=1, dt=dt, error=1e-6,
                    max_steps=20000)
    frames = r.info["links"]["frames"]
    assert r.link_changes > 20 and len(frames) == r.steps + 1
    n = net.n
    iu, ju = np.triu_indices(n, 1)
    base = net.weights.toarray()[iu, ju]
    pw = np.zeros((n, n))
    pw[iu, ju] = np.where(base > 0, base, pair_weights(link_key(net), n, iu, ju))
    same = [np.array_equal(frames[s], frames[s + 1]) for s in range(r.steps)]
    grid = sorted({math.ceil(RATE_T0 * 10.0 ** (m / RATE_PER_DECADE) / dt) for m in range(200)})
    want_t, want_r = [0.0], [_rate(_network_of(frames[0], n, pw), leaders)]
    first = same.index(False)  # the step whose relink made the first change
    sampled = first + 1
    want_t.append(sampled * dt)
    want_r.append(_rate(_network_of(frames[sampled], n, pw), leaders))
    for t in grid:
        if t <= sampled:
            continue
        # The first step at or after t at which the links differ from the last sample's.
        g = next((g for g in range(t, r.steps) if not np.array_equal(frames[g], frames[sampled])), None)
        if g is None:
            break
        sampled = g
        want_t.append(g * dt)
        want_r.append(_rate(_network_of(frames[g], n, pw), leaders))
    want_t.append(r.steps * dt)
    want_r.append(_rate(_network_of(frames[-1], n, pw), leaders))
    got = r.info["links"]
    assert np.allclose(got["times"], want_t, rtol=0, atol=1e-12)
    assert np.allclose(got["rates"], want_r, rtol=1e-10, atol=1e-10)
    assert r.rate_min == pytest.approx(min(want_r), rel=1e-10, abs=1e-10)
    assert r.rate_final == pytest.approx(want_r[-1], rel=1e-10, abs=1e-10)
    # Fewer samples than changes: the grid, not every change.
    assert len(got["times"]) < r.link_changes


@pytest.mark.parametrize("seed", [0, 3])
def test_capped_speeds_against_the_plain_numpy_loop(seed):
    # saturated's capped step: the same link sets at every step and the same stopping step as the
    # numpy loop that solves for the limit at every change and tests the criterion after every step.
    net = ll.random_geometric_network(40, side=6.5, seed=seed)
    leaders = ll.select_leaders(net, 3, "kmeans", seed=seed)
    steps, sets = _reference(net, leaders, radius=3.0, hysteresis=0.2, error=1e-3, max_steps=6000, v_max=0.154)
    r = ll.simulate(net, leaders, model="saturated", link_radius=3.0, hysteresis=0.2, record_every=1,
                    error=1e-3, max_steps=6000)
    assert r.link_changes > 0 and r.steps == steps
    frames = r.info["links"]["frames"]
    assert len(frames) == len(sets)
    iu, ju = np.triu_indices(net.n, 1)
    for got, want in zip(frames, sets):
        m = np.zeros((net.n, net.n), bool)
        m[got[:, 0], got[:, 1]] = True
        assert np.array_equal(m[iu, ju], want)


def test_limits_are_solved_only_where_the_criterion_may_hold(monkeypatch):
    # Thousands of changes, a handful of limit solves: the residual bound excludes the criterion
    # while the followers are far from any limit. The run stops where the numpy loop stops
    # (tested above and in test_links.py); here the count.
    net = ll.random_geometric_network(100, seed=0)
    leaders = ll.select_leaders(net, 5, "kmeans", seed=0)
    calls = []
    solve = _links.limit_state

    def counted(*a):
        calls.append(1)
        return solve(*a)

    monkeypatch.setattr(_links, "limit_state", counted)
    r = ll.simulate(net, leaders, model="euler", link_radius=3.0, dt=2e-4)
    assert r.status == "converged" and r.link_changes > 1000
    assert len(calls) <= 10


@pytest.mark.parametrize("model", ["euler", "saturated"])
def test_a_budget_that_ends_at_the_convergence_step_converges(model):
    # The state after the last step is tested too (after a change the loop tests a state at the
    # next step's sums, and after the last step there is none): with max_steps at the step the
    # run meets the criterion it converges there, one step fewer does not.
    net = ll.random_geometric_network(40, side=6.5, seed=0)
    leaders = ll.select_leaders(net, 3, "kmeans", seed=0)
    kw = dict(model=model, link_radius=3.0, error=1e-3)
    r = ll.simulate(net, leaders, **kw, max_steps=60000)
    assert r.status in ("converged", "disconnected") and r.link_changes > 0
    at = ll.simulate(net, leaders, **kw, max_steps=r.steps)
    assert at.status == r.status and at.steps == r.steps and np.array_equal(at.final_state, r.final_state)
    before = ll.simulate(net, leaders, **kw, max_steps=r.steps - 1)
    assert before.status == "max_steps" and before.steps == r.steps - 1


def test_capped_speeds_cut_off_a_group_that_gathers_where_its_mean_moved():
    # Leader 0 pulls follower 1 away; the chain 2 - 3 - 4 hangs on 1 by one link 2.99 m long,
    # which breaks within a few steps while the chain's speeds are capped. Capped speeds are not
    # antisymmetric (u2 = u3 = v_max to the right, u4 = v_max to the left at first), so the
    # chain's mean moves before it gathers: the run must end "disconnected" at the point where
    # the three have gathered, not run out its budget against the mean at the cut.
    pos = np.array([[-1.0, 0.0], [0.0, 0.0], [2.99, 0.0], [3.99, 0.0], [5.99, 0.0]])
    w = np.zeros((5, 5))
    for i, j, wij in [(0, 1, 50.0), (1, 2, 0.01), (2, 3, 50.0), (3, 4, 50.0)]:
        w[i, j] = w[j, i] = wij
    net = ll.Network(sp.csr_array(w), pos)
    r = ll.simulate(net, [0], model="saturated", link_radius=3.0, error=1e-6, max_steps=200000)
    assert r.status == "disconnected" and r.cutoff_count == 3 and r.lost_followers == 3
    chain = r.final_state[2:]
    mean_at_cut = pos[2:].mean(axis=0)
    # Gathered at one point, which is not the mean at t = 0 (nor at the cut, a step later).
    assert np.all(np.abs(chain - chain.mean(axis=0)) <= 1e-6)
    assert abs(chain.mean(axis=0)[0] - mean_at_cut[0]) > 1e-3
    assert np.allclose(r.limit_state[2:], chain.mean(axis=0), atol=1e-6)
