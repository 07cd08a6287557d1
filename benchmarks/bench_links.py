"""Changing links: the cost per step of the relinking neighbour search (issue 23), n = 100,
1,000 and 10,000 agents at the paper's density (100 per 10 m x 10 m, range 3 m), 5 leaders.

Ours, per step, inside the compiled loop (``_kernels/_relink.py: moving_steps``), relinking
before every step: the Verlet test (may an agent have moved half the skin?), the distance test of
the near list (or of every candidate pair once an agent may have moved half the band), the cell
list searched again when the Verlet test fires, and the Laplacian's rows rebuilt when the links
change. Baselines timed in the same run: the same loop never relinking
(the linear step on fixed links, the static loop's arithmetic), scipy's ``cKDTree`` built and
queried (``query_pairs``) every step, and numpy's all pairwise distances every step (up to
1,000 agents). ``cell list`` is one full search by our cell list (the cost of a Verlet
rebuild); ``fixed links at the end``: the same loop never relinking, from where ours ended
(the links the followers have formed, denser than at t = 0). Every per-step time is this process's CPU time (``time.process_time``; all of it is
single-threaded): on a machine shared by many programs wall time measures the share of a core
we got, not the code. Ours: the run's first block of steps (from t = 0, where the followers
move fastest and the links change most), then the minimum over the next 3 blocks; the
baselines: the minimum over 3 blocks.

    python benchmarks/bench_links.py [--quick]
"""

import os
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

sys.path.insert(0, os.path.dirname(__file__))
from _harness import table  # noqa: E402

import leaderlab as ll  # noqa: E402
from leaderlab.dynamics._kernels._relink import initial_candidates, moving_steps, pair_candidates  # noqa: E402
from leaderlab.dynamics._links import BAND, SKIN  # noqa: E402
from leaderlab.spectral._moving import link_key  # noqa: E402

RADIUS = 3.0


def _setup(n, seed=1):
    side = 10.0 * np.sqrt(n / 100)
    net = ll.random_geometric_network(n, side=side, seed=seed, connected="allow")
    return net


def _loop(net, leaders, relink_every, start=None):
    """A closure stepping ``moving_steps`` ``steps`` steps from where the last call left (first
    from the network's positions and links, or from another loop's state ``start``)."""
    n = net.n
    leaders = np.asarray(leaders, dtype=np.int64)
    followers = np.setdiff1d(np.arange(n), leaders).astype(np.int64)
    mask = np.zeros(n, np.bool_)
    mask[leaders] = True
    w = net.weights
    base = (w.indptr.astype(np.int64), w.indices.astype(np.int64), w.data.astype(np.float64))
    lap = net.laplacian
    key = np.uint64(link_key(net))
    reach = RADIUS
    x = np.ascontiguousarray(net.positions, dtype=float)
    cand, (wi, wx, wd) = initial_candidates(x, RADIUS, reach, SKIN * reach, *base, key, 50.0)
    links = (wi, wx, wd, lap.indptr.astype(np.int64), lap.indices.astype(np.int64), lap.data.astype(float))
    target = np.zeros((followers.size, 2))
    # A stable step (dt lambda_max < 2, by Gershgorin lambda_max <= 2 max degree): at 1,000 agents
    # the paper's dt = 1 ms is not, and an oscillating swarm would time relinks of its own making.
    dt = min(1e-3, 0.9 / float(net.degrees.max()))
    st = {"x": x.copy(), "buf": x.copy(), "links": links, "cand": cand, "total": 0, "changes": 0}
    if start is not None:
        st.update(x=start["x"].copy(), buf=start["buf"].copy(), links=start["links"], total=start["total"],
                  cand=tuple(a.copy() for a in start["cand"]))
    xc = x.copy()

    def run(steps):
        # error -1: the criterion can never hold, so the loop never stops for a limit (a change
        # turns the test on); dirty False: no rate samples.
        out = moving_steps(st["x"], st["buf"], xc, followers, mask, target, False, dt, -1.0, False, steps,
                           st["total"] + 1, relink_every, 0, np.inf, np.zeros(1), RADIUS, reach,
                           SKIN * reach, BAND * reach, st["links"], st["cand"], base, key, 50.0, False, False, 2**62)
        st["x"], st["buf"], st["links"], st["cand"] = out[7], out[8], out[9], out[10]
        st["total"] += out[0]
        st["changes"] += out[2]
        return out[0]

    st["dt"] = dt
    return run, st


def _per_step(fn, steps, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t0 = time.process_time()
        done = fn(steps)
        done = done if isinstance(done, int) else steps
        best = min(best, (time.process_time() - t0) / done)
    return best


def main(quick=False):
    sizes = (100, 1000) if quick else (100, 1000, 10000)
    steps_of = {100: 2000, 1000: 300, 10000: 40}
    load = os.getloadavg()[0]
    rows = []
    for n in sizes:
        net = _setup(n)
        leaders = ll.select_leaders(net, 5, "kmeans", seed=0)
        steps = steps_of[n] // (4 if quick else 1)
        moving, st = _loop(net, leaders, 1)
        fixed, _ = _loop(net, leaders, 2**53)
        moving(2), fixed(2)  # compile
        # Ours first from t = 0 (the links change most while the followers move fastest), then
        # the next blocks (fewer changes as the followers slow down).
        t_first = _per_step(moving, steps, repeat=1)
        changes_first, steps_first = st["changes"], st["total"]
        t_moving = _per_step(moving, steps)
        t_fixed = _per_step(fixed, steps)
        # The same loop never relinking from where ours ended: the linear step on the links the
        # followers have formed by then (denser than at t = 0: they bunch up).
        now, _ = _loop(net, leaders, 2**53, start=st)
        now(2)
        t_now = _per_step(now, steps)
        x = st["x"]
        reach = RADIUS + SKIN * RADIUS
        pair_candidates(x, reach)
        t_cells = _per_step(lambda s: [pair_candidates(x, reach) for _ in range(s)], max(steps // 10, 5))
        t_tree = _per_step(lambda s: [cKDTree(x).query_pairs(RADIUS, output_type="ndarray") for _ in range(s)],
                           max(steps // 10, 5))
        if n <= 1000:
            iu, ju = np.triu_indices(n, 1)

            def allpairs(s):
                for _ in range(s):
                    d = x[iu] - x[ju]
                    np.nonzero(np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2) <= RADIUS)

            t_all = _per_step(allpairs, max(steps // 20, 3))
        else:
            t_all = np.nan
        relink = t_first - t_fixed
        rows.append([f"{n:,}", f"{net.weights.nnz // 2:,}", f"{t_first * 1e6:,.1f}", f"{t_moving * 1e6:,.1f}",
                     f"{t_fixed * 1e6:,.1f}", f"{t_now * 1e6:,.1f}", f"{relink * 1e6:,.1f}", f"{t_first / t_fixed:.2f}x",
                     f"{t_moving / t_now:.2f}x", f"{t_cells * 1e6:,.1f}", f"{t_tree * 1e6:,.1f}",
                     "-" if np.isnan(t_all) else f"{t_all * 1e6:,.0f}",
                     f"{t_tree / max(relink, 1e-9):.1f}x", f"{changes_first:,} in {steps_first:,}",
                     f"{st['changes'] - changes_first:,} in {st['total'] - steps_first:,}", f"{st['dt'] * 1e3:.3g}"])
    header = ["n", "links at t = 0", "ours, first block (µs)", "ours, next blocks (µs)",
              "fixed links at t = 0, step (µs)", "fixed links at the end, step (µs)",
              "relink share, first block (µs)", "ours / fixed at t = 0, first block",
              "ours / fixed at the end, next blocks",
              "cell list, one full search (µs)", "cKDTree build + query_pairs (µs)",
              "numpy all pairs (µs)", "cKDTree / our relink", "link changes in steps, first block",
              "link changes in steps, next blocks", "dt (ms)"]
    return "\n".join([
        "## Changing links: the relinking neighbour search per step",
        "",
        __doc__.split("\n\n")[1].replace("\n", " "),
        f"Load average (1 min) at the start: {load:.1f} (the machine was shared).",
        "",
        table(header, rows),
    ])


if __name__ == "__main__":
    print(main(quick="--quick" in sys.argv))
