"""How often feasible_rate finds a leader set whose rendezvous limit fits e-puck2 bodies on the
paper's networks, and how its rate compares with greedy's (issue 21, item 3).

The networks of the `paper` preset (repetitions 0..R-1, the same seeds as every study), every
k = 1..9: feasible_rate_search's status, spacing and rate; the spacing of the sets of the paper's
methods (greedy, kmeans, max_degree, huge_random) on the same networks for comparison; CPU
seconds per search. Prints a Markdown table (the README's) and, with --json, every row.

    python benchmarks/feasible_rate_study.py [--repetitions 30] [--json rows.json]
"""

import argparse
import json
import os
import time

import numpy as np


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repetitions", type=int, default=30)
    ap.add_argument("--ks", default="1:9")
    ap.add_argument("--json", default=None)
    ap.add_argument("--restarts", type=int, default=4, help="random restarts, at --restart-ks only")
    ap.add_argument("--restart-ks", default="9")
    args = ap.parse_args()

    from leaderlab import select_leaders
    from leaderlab.experiments import preset
    from leaderlab.experiments._tasks import task_network
    from leaderlab.selection._feasible import feasible_rate_search
    from leaderlab.selection._scoring import exact_rate
    from leaderlab.selection._spacing import limit_spacing

    lo, hi = (int(v) for v in args.ks.split(":"))
    ks = list(range(lo, hi + 1))
    config = preset("paper")
    restart_ks = {int(v) for v in args.restart_ks.split(",") if v}
    rows = []
    for rep in range(args.repetitions):
        net, _ = task_network(config, rep)
        for k in ks:
            c0 = time.process_time()
            res = feasible_rate_search(net, k)
            cpu = time.process_time() - c0
            row = {"repetition": rep, "k": k, "found": res.found, "spacing": res.spacing,
                   "rate": res.rate, "cpu": cpu}
            for m in ("greedy", "kmeans", "max_degree", "huge_random"):
                leaders = select_leaders(net, k, m, seed=rep * 100 + k)
                row[f"{m}_spacing"] = limit_spacing(net, leaders)
                row[f"{m}_rate"] = exact_rate(net, leaders)
            if k in restart_ks:
                c0 = time.process_time()
                more = feasible_rate_search(net, k, restarts=args.restarts, seed=rep)
                row.update(found_r=more.found, rate_r=more.rate, cpu_r=time.process_time() - c0)
            rows.append(row)
        print(f"network {rep}: found at k = {[r['k'] for r in rows if r['repetition'] == rep and r['found']]}",
              flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    thr = 2 * 0.037
    print(f"\n{args.repetitions} networks of the `paper` preset; load {os.getloadavg()[0]:.1f}\n")
    print("| k | feasible_rate found | rate / greedy's (mean, min-max) | spacing, m (median) | "
          "paper's methods' sets feasible | CPU s (median) |")
    print("|---|---|---|---|---|---|")
    for k in ks:
        rk = [r for r in rows if r["k"] == k]
        f = [r for r in rk if r["found"]]
        ratio = [r["rate"] / r["greedy_rate"] for r in f]
        others = sum(r[f"{m}_spacing"] >= thr for r in rk for m in ("greedy", "kmeans", "max_degree", "huge_random"))
        rtxt = f"{np.mean(ratio):.2f} ({min(ratio):.2f}-{max(ratio):.2f})" if ratio else "-"
        print(f"| {k} | {len(f)} of {len(rk)} | {rtxt} | {np.median([r['spacing'] for r in rk]):.3f} | "
              f"{others} of {4 * len(rk)} | {np.median([r['cpu'] for r in rk]):.2f} |")
    for k in sorted(restart_ks):
        rk = [r for r in rows if r["k"] == k and "found_r" in r]
        f = [r for r in rk if r["found_r"]]
        ratio = [r["rate_r"] / r["greedy_rate"] for r in f]
        print(f"\nk = {k} with restarts = {args.restarts}: found on {len(f)} of {len(rk)} networks "
              f"(without: {sum(r['found'] for r in rk)}); rate / greedy's {np.mean(ratio):.2f} "
              f"({min(ratio):.2f}-{max(ratio):.2f}); CPU s median {np.median([r['cpu_r'] for r in rk]):.2f}"
              if ratio else f"\nk = {k} with restarts: none found")


if __name__ == "__main__":
    main()
