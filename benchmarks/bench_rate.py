"""convergence_rate against numpy's eigvalsh of the dense L_FF, on the paper's density.

Networks: random_geometric_network(n, side=10*sqrt(n/100), radius=3) (mean degree about 25),
k = max(1, n/100) leaders spread over the ids. Each size runs in a fresh process so that its
peak memory is its own.
"""

import json
import math
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _harness import fmt_s, table  # noqa: E402

_CASE = r"""
import json, math, resource, sys, time
import numpy as np
sys.path.insert(0, {here!r})
from _harness import median_time
import leaderlab as ll
n, methods, baseline, repeat = {n}, {methods!r}, {baseline!r}, {repeat}
t0 = time.perf_counter()
net = ll.random_geometric_network(n, side=10 * math.sqrt(n / 100), seed=1, connected="allow")
gen = time.perf_counter() - t0
leaders = np.arange(0, n, 100) if n >= 100 else np.array([0])
out = dict(n=n, k=int(leaders.size), edges=net.n_edges, generate_s=gen, methods={{}})
for m in methods:
    t, r = median_time(lambda: ll.convergence_rate(net, leaders, method=m), repeat=repeat, warmup=1 if repeat > 1 else 0)
    out["methods"][m] = dict(seconds=t, rate=r)
if baseline:
    # The baseline is timed on the dense eigvalsh alone, its matrix built outside the clock.
    l_ff, _ = ll.grounded_laplacian(net, leaders)
    dense = l_ff.toarray()
    t, r = median_time(lambda: float(np.linalg.eigvalsh(dense)[0]), repeat=repeat, warmup=1 if repeat > 1 else 0)
    out["baseline"] = dict(seconds=t, rate=r)
out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(out))
"""


def _run(n, methods, baseline, repeat):
    code = _CASE.format(here=str(Path(__file__).parent), n=n, methods=methods, baseline=baseline, repeat=repeat)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(quick=False):
    cases = [
        (100, ["auto", "dense"], True, 200),
        (1000, ["auto", "dense", "shift-invert", "lobpcg"], True, 5),
        (3000, ["auto", "dense", "shift-invert", "lobpcg"], True, 3),
        (10_000, ["auto", "shift-invert", "lobpcg"], True, 1),
        (100_000, ["auto", "lobpcg"], False, 3),
        (1_000_000, ["auto"], False, 1),
    ]
    if quick:
        cases = [(100, ["auto", "dense"], True, 50), (3000, ["auto", "shift-invert", "lobpcg"], True, 1),
                 (30_000, ["auto"], False, 1)]
    rows = []
    for n, methods, baseline, repeat in cases:
        res = _run(n, methods, baseline, repeat)
        base = res.get("baseline")
        for m, v in res["methods"].items():
            agree = ""
            ratio = ""
            if base:
                ratio = f"{base['seconds'] / v['seconds']:.1f}x"
                agree = f"{abs(v['rate'] - base['rate']) / base['rate']:.1e}"
            rows.append([f"{n:,}", res["k"], f"{res['edges']:,}", m, fmt_s(v["seconds"]),
                         fmt_s(base["seconds"]) if base else "not run (dense too large)", ratio, agree,
                         f"{res['peak_rss_mb']:,.0f} MiB"])
        print(rows[-1], flush=True)
    header = ["n", "k", "edges", "method", "convergence_rate (median)", "eigvalsh baseline", "speed-up",
              "rel. diff. vs baseline", "peak memory of the process"]
    return "\n".join([
        "## Convergence rate (`convergence_rate`)",
        "",
        "Paper density (side = 10*sqrt(n/100) m, radius 3 m, mean degree about 25), k = n/100 leaders. "
        "Baseline: `numpy.linalg.eigvalsh` of the dense L_FF (matrix built outside the clock). "
        "`auto` is dense LAPACK (syevx, smallest eigenvalue only) up to 400 followers, shift-invert "
        "Lanczos up to 5000, AMG-preconditioned LOBPCG above. Each size ran in its own process; "
        "the memory column is that process's peak (network generation included).",
        "",
        table(header, rows),
    ])


if __name__ == "__main__":
    print(main(quick="--quick" in sys.argv))
