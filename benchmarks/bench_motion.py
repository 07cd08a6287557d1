"""Moving leaders and inertia: what the tracking loop costs against the static loops, and
``lag_greedy`` against the plain greedy on the same objective, in one run.

- ``saturated`` with leaders at 5 cm/s and with an acceleration bound (the tracking loop,
  ``dynamics/_kernels/_tracking.py``) against ``saturated`` with static leaders (the planar
  loop), CPU seconds per million follower-steps, on paper networks (n = 100, k = 5 k-means);
- ``euler`` with moving leaders against the plain numpy loop it equals bit for bit;
- ``lag_greedy`` against ``greedy(objective="lag")`` (the plain loop), n = 100 and 300, k = 9:
  identical picks required.

CPU seconds (``time.process_time``), so that a shared machine's load inflates them less than
wall time; the load average is printed.

    python benchmarks/bench_motion.py
"""

import os
import time

import numpy as np

import leaderlab as ll
from leaderlab.dynamics._problem import grounded_rows_matrix


def cpu(f, repeat=3):
    best, out = None, None
    for _ in range(repeat):
        t = time.process_time()
        out = f()
        dt = time.process_time() - t
        best = dt if best is None else min(best, dt)
    return best, out


def main():
    print(f"load average {os.getloadavg()[0]:.1f}")
    print("| run | steps | CPU s | CPU s per 1e6 follower-steps |")
    print("|---|---|---|---|")
    for seed in (1, 2):
        net = ll.random_geometric_network(100, seed=seed)
        leaders = ll.select_leaders(net, 5, "kmeans", seed=seed)
        ll.simulate(net, leaders, model="saturated", leader_velocity=(0.05, 0), max_steps=10)  # compile
        ll.simulate(net, leaders, model="saturated", accel_max=0.5, max_steps=10)
        for label, kw in (("saturated, static", {}), ("saturated, leaders 5 cm/s", {"leader_velocity": (0.05, 0)}),
                          ("saturated, accel_max 0.5", {"accel_max": 0.5})):
            t, r = cpu(lambda: ll.simulate(net, leaders, model="saturated", **kw))
            print(f"| seed {seed}: {label} | {r.steps} | {t:.3f} | {t / (r.steps * 95) * 1e6:.3f} |")
        t, r = cpu(lambda: ll.simulate(net, leaders, model="euler", leader_velocity=(0.05, 0)))
        lg = grounded_rows_matrix(net, leaders)

        def plain():
            x = np.array(net.positions)
            xl0 = x[leaders].copy()
            for s in range(1, r.steps + 1):
                x = x - 1e-3 * (lg @ x)
                x[leaders] = xl0 + np.array([0.05, 0]) * (s * 1e-3)
            return x

        tp, x = cpu(plain, repeat=1)
        same = np.array_equal(x, r.final_state)
        print(f"| seed {seed}: euler, leaders 5 cm/s ({'bit for bit' if same else '**DIFFERENT**'} the numpy loop, "
              f"{tp:.3f} s) | {r.steps} | {t:.3f} | {t / (r.steps * 95) * 1e6:.3f} |")
    print()
    print("| n | k | greedy(objective='lag') | lag_greedy | speed-up | same picks |")
    print("|---|---|---|---|---|---|")
    for n in (100, 300):
        net = ll.random_geometric_network(n, seed=n)
        tf, fast = cpu(lambda: ll.select_leaders(net, 9, "lag_greedy"))
        tp, plain_ = cpu(lambda: ll.select_leaders(net, 9, "greedy", objective="lag"), repeat=1)
        print(f"| {n} | 9 | {tp:.2f} s | {tf:.3f} s | {tp / tf:.0f}x | {'yes' if np.array_equal(fast, plain_) else '**NO**'} |")


if __name__ == "__main__":
    main()
