"""Selection at scale (issue #26): ``fast_greedy`` against the exact ``greedy`` where it runs, and
against k-means, max degree and random on networks of 10^4 to 10^6 agents.

1. Agreement (n <= 3000, paper density, ``fast_greedy`` with its defaults): for every step j
   of k = 1..20, is ``fast_greedy``'s pick, given greedy's first j - 1 picks, greedy's j-th? And
   the rate of the whole run against greedy's. The paper's own networks (n = 100) are below
   ``dense_max``, where ``fast_greedy`` *is* greedy, so they run with ``dense_max = 32`` (the
   sparse path). Exact greedy is the baseline, timed in the same run.
2. Scale (n = 10^4, 10^5, 10^6, k = 10, the paper's density: side 10 sqrt(n / 100) m, radius
   3 m): wall time, CPU time and peak memory of ``fast_greedy`` and of the baselines, each in
   its own process; every set's rate certified (``certified_rate``, relative width 1e-8).
3. Growth: time and memory per step against n, a power-law fit over the sizes, beside n log n.

The machine is shared while this runs: the load average is recorded beside every figure, and
CPU time (``time.process_time``) is given beside wall time because it does not count the time
other programs take the cores.
"""

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

from _harness import fmt_s, machine, table

HERE = Path(__file__).parent
IMG = HERE.parent / "docs" / "img" / "selection_scale.png"

CHILD = r"""
import json, sys, time, resource
import numpy as np
import leaderlab as ll
from leaderlab.selection._fast_greedy import fast_greedy
from leaderlab.spectral._certified_rate import certified_rate
n, k, method, seed = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
opts = json.loads(sys.argv[5])
t = time.perf_counter()
net = ll.random_geometric_network(n, side=10 * np.sqrt(n / 100), seed=seed, connected="allow")
gen = time.perf_counter() - t
base_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t, c = time.perf_counter(), time.process_time()
out = {"n": n, "k": k, "method": method, "edges": net.n_edges, "generate": gen, "net_mb": base_mb}
if method == "fast_greedy":
    res = fast_greedy(net, k, **opts)
    leaders = res.leaders
    out["steps"] = [s.to_dict() for s in res.steps]
else:
    leaders = ll.select_leaders(net, k, method, seed=seed, **opts)
out["seconds"], out["cpu"] = time.perf_counter() - t, time.process_time() - c
out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
t = time.perf_counter()
r = res.rate if method == "fast_greedy" else certified_rate(net, leaders)
out["rate_seconds"] = time.perf_counter() - t
out["rate"] = r.to_dict()
out["leaders"] = leaders.tolist()
print(json.dumps(out))
"""

AGREE = r"""
import json, sys, time
import numpy as np
import leaderlab as ll
from leaderlab.selection._fast_greedy import fast_greedy
from leaderlab.selection._greedy import greedy_order
n, seed, K = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
opts = json.loads(sys.argv[4])
net = ll.random_geometric_network(n, side=10 * np.sqrt(n / 100), seed=seed)
t, c = time.perf_counter(), time.process_time()
g = greedy_order(net, K)
tg, cg = time.perf_counter() - t, time.process_time() - c
t, c = time.perf_counter(), time.process_time()
res = fast_greedy(net, K, **opts)
tf, cf = time.perf_counter() - t, time.process_time() - c
same, exact = [], []
for j in range(K):
    if np.array_equal(res.order[:j], g[:j]):
        pick, step = res.order[j], res.steps[j]
    else:  # continue from greedy's own first j picks
        cont = fast_greedy(net, j + 1, start=g[:j], **opts)
        pick, step = cont.order[j], cont.steps[-1]
    same.append(bool(pick == g[j]))
    exact.append(bool(step.exact))
ratios = [float(res.steps[j].rate.rate / ll.convergence_rate(net, np.sort(g[:j + 1]))) for j in range(K)]
print(json.dumps({"n": n, "seed": seed, "same": same, "exact": exact, "ratios": ratios,
                  "greedy_s": tg, "greedy_cpu": cg, "fast_s": tf, "fast_cpu": cf}))
"""


def _load():
    try:
        return os.getloadavg()[0]
    except OSError:  # pragma: no cover
        return float("nan")


def _child(code, *args, timeout=None):
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True,
                       timeout=timeout)
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-3000:])
    return json.loads(r.stdout.strip().splitlines()[-1])


def agreement(sizes, *, K=20):
    """Rows per (n, options): steps agreeing / total, worst rate ratio, times."""
    rows, raw = [], []
    for n, networks, opts in sizes:
        before = _load()
        runs = [_child(AGREE, n, seed, K, json.dumps(opts)) for seed in range(networks)]
        raw += runs
        same = sum(sum(r["same"]) for r in runs)
        total = sum(len(r["same"]) for r in runs)
        exact = sum(sum(r["exact"]) for r in runs)
        worst = min(min(r["ratios"]) for r in runs)
        whole = sum(all(r["same"]) for r in runs)
        rows.append([f"{n:,}", networks, json.dumps(opts) if opts else "defaults",
                     f"{same}/{total} ({100 * same / total:.1f}%)", f"{exact}", f"{whole}/{networks}",
                     f"{100 * (worst - 1):+.2f}%",
                     fmt_s(sum(r["greedy_s"] for r in runs) / networks),
                     fmt_s(sum(r["fast_s"] for r in runs) / networks),
                     f"{sum(r['fast_cpu'] for r in runs) / sum(r['greedy_cpu'] for r in runs):.2f}",
                     f"{before:.1f}-{_load():.1f}"])
        print(rows[-1], flush=True)
    return rows, raw


def scale(sizes, *, k=10, seed=5, methods=("fast_greedy", "kmeans", "max_degree", "random")):
    results = []
    for n in sizes:
        for method in methods:
            before = _load()
            res = _child(CHILD, n, k, method, seed, "{}")
            res["load"] = (before, _load())
            results.append(res)
            print(n, method, round(res["seconds"], 2), round(res["peak_mb"]), res["rate"]["rate"], flush=True)
    return results


def ceiling(n, *, picks, k=10, seed=5, timeout=2700):
    """Where k = 10 at ``n`` is beyond the session: ``fast_greedy``'s first ``picks`` picks (time
    and memory per pick, to extrapolate from) and k-means' k leaders with their certified rate,
    each in its own process; a process that runs out of ``timeout`` seconds is reported as such."""
    from concurrent.futures import ThreadPoolExecutor

    def one(method, kk):
        before, t = _load(), time.perf_counter()
        try:
            res = _child(CHILD, n, kk, method, seed, "{}", timeout=timeout)
        except subprocess.TimeoutExpired:
            res = {"n": n, "k": kk, "method": method, "timeout": timeout}
        res["load"] = (before, _load())
        res["wall_total"] = time.perf_counter() - t
        print(n, method, res.get("seconds"), res.get("peak_mb"), flush=True)
        return res

    # Side by side (two processes): on a shared machine each gets its own share of the cores.
    with ThreadPoolExecutor(2) as pool:
        return list(pool.map(one, ("kmeans", "fast_greedy"), (k, picks)))


def _fit(xs, ys):
    """Least-squares exponent b of y = a x^b."""
    lx = [math.log(x) for x in xs]
    ly = [math.log(y) for y in ys]
    mx, my = sum(lx) / len(lx), sum(ly) / len(ly)
    return sum((a - mx) * (b - my) for a, b in zip(lx, ly)) / sum((a - mx) ** 2 for a in lx)


def figure(results, picks, path=IMG):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fast = [r for r in results if r["method"] == "fast_greedy"]
    ns = [r["n"] for r in fast]
    pn = [p[0] for p in picks]
    per_step = [p[1] for p in picks]
    cpu_step = [p[2] for p in picks]
    mem = [p[3] / 1024 for p in picks]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    ax1.loglog(pn, per_step, "o-", label="wall time per pick (s)")
    ax1.loglog(pn, cpu_step, "s--", label="CPU time per pick (s)")
    ax1.loglog(pn, mem, "^-", label="peak memory (GB)")
    ref = [cpu_step[0] * (n * math.log(n)) / (pn[0] * math.log(pn[0])) for n in pn]
    ax1.loglog(pn, ref, ":", color="grey", label="n log n (through the first CPU point)")
    ax1.set_xlabel("agents n")
    ax1.set_title("fast_greedy per pick, paper density (shared machine)")
    ax1.legend(fontsize=8)
    methods = ["kmeans", "max_degree", "random"]
    width = 0.25
    for i, m in enumerate(methods):
        ratios = []
        for n in ns:
            base = next(r for r in results if r["n"] == n and r["method"] == m)["rate"]["rate"]
            ratios.append(base / next(r for r in fast if r["n"] == n)["rate"]["rate"])
        ax2.bar([j + (i - 1) * width for j in range(len(ns))], ratios, width, label=m)
    ax2.axhline(1.0, color="black", lw=0.8)
    ax2.set_xticks(range(len(ns)))
    ax2.set_xticklabels([f"{n:,}" for n in ns])
    ax2.set_xlabel("agents n")
    ax2.set_ylabel("rate / fast_greedy's rate")
    ax2.set_title("the same networks, k = 10")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _raw(part, quick):
    return HERE / "results" / f"selection_scale_{part}{'_quick' if quick else ''}.json"


def run_parts(parts, quick=False):
    """Measure the parts asked for (``agree``, ``scale``, ``ceiling``) and save their raw results,
    so that a long part can be measured on its own (``--part scale``) and the section rebuilt
    from all three. Sized for this 2-core machine shared with six other jobs (load average
    20-35, each process getting about 1/20 of a core): the agreement at n = 3000 (greedy's
    limit), k = 10 at 10^5 agents and anything at 10^6 were beyond one session there; 10^5 gets
    its ceiling measured (``ceiling``: one pick of ``fast_greedy``, k-means' ten leaders)."""
    agree_sizes = [(100, 20, {"dense_max": 32}), (600, 5, {}), (1000, 3, {}), (2000, 1, {})]
    scale_sizes = [10_000, 30_000]
    big, picks = 100_000, 1
    if quick:
        agree_sizes = [(100, 3, {"dense_max": 32}), (600, 2, {})]
        scale_sizes = [10_000, 30_000]
        big = 100_000
    _raw("agree", quick).parent.mkdir(exist_ok=True)
    if "agree" in parts:
        rows, raw = agreement(agree_sizes, K=20 if not quick else 8)
        _raw("agree", quick).write_text(json.dumps({"rows": rows, "raw": raw}))
    if "scale" in parts:
        _raw("scale", quick).write_text(json.dumps(scale(scale_sizes)))
    if "ceiling" in parts:
        _raw("ceiling", quick).write_text(json.dumps(ceiling(big, picks=picks)))


def _per_pick(results, ceiling_runs):
    """(n, wall per pick, CPU per pick, peak MiB) of every finished ``fast_greedy`` run, the
    ceiling's included (its first picks)."""
    out = []
    for r in list(results) + list(ceiling_runs):
        if r["method"] == "fast_greedy" and "seconds" in r:
            out.append((r["n"], r["seconds"] / r["k"], r["cpu"] / r["k"], r["peak_mb"]))
    return sorted(out)


def _ceiling_rows(ceiling_runs):
    rows = []
    for r in ceiling_runs:
        load = f"{r['load'][0]:.1f}-{r['load'][1]:.1f}"
        if "seconds" not in r:
            rows.append([f"{r['n']:,}", f"`{r['method']}`", r["k"], f"not done in {r['timeout']} s", "", "", "",
                         "", load])
            continue
        rate = r["rate"]
        rows.append([f"{r['n']:,}", f"`{r['method']}`", r["k"], fmt_s(r["generate"]), fmt_s(r["seconds"]),
                     fmt_s(r["cpu"]), f"{r['peak_mb']:,.0f} MiB",
                     f"{rate['rate']:.6g} ({rate['width']:.1e} wide)", load])
    return rows


def section(quick=False):
    agree_rows = json.loads(_raw("agree", quick).read_text())["rows"]
    results = json.loads(_raw("scale", quick).read_text())
    ceiling_runs = json.loads(_raw("ceiling", quick).read_text()) if _raw("ceiling", quick).exists() else []
    scale_sizes = sorted({r["n"] for r in results})
    rows = []
    for n in scale_sizes:
        fast = next(r for r in results if r["n"] == n and r["method"] == "fast_greedy")
        for r in (x for x in results if x["n"] == n):
            rate = r["rate"]
            rows.append([f"{n:,}", f"{r['edges']:,}", f"`{r['method']}`", fmt_s(r["seconds"]), fmt_s(r["cpu"]),
                         f"{r['peak_mb']:,.0f} MiB", f"{rate['rate']:.6g}",
                         f"{rate['width']:.1e}" + ("" if rate["certified"] else " (not certified)"),
                         f"{rate['rate'] / fast['rate']['rate']:.3f}",
                         f"{r['load'][0]:.1f}-{r['load'][1]:.1f}"])
    fast = [r for r in results if r["method"] == "fast_greedy"]
    picks = _per_pick(results, ceiling_runs)
    ns = [p[0] for p in picks]
    b_time = _fit(ns, [p[1] for p in picks])
    b_cpu = _fit(ns, [p[2] for p in picks])
    b_mem = _fit(ns, [p[3] for p in picks])
    b_nlogn = _fit(ns, [n * math.log(n) for n in ns])
    steps = []
    for r in fast:
        s = r["steps"]
        steps.append([f"{r['n']:,}", f"{sum(x['screened'] for x in s) / len(s):.0f}",
                      f"{sum(x['raced'] for x in s) / len(s):.1f}",
                      f"{sum(x['iterations'] for x in s) / len(s):.0f}",
                      f"{sum(x['exact'] for x in s)}/{len(s)}", fmt_s(r["seconds"] / r["k"]),
                      fmt_s(r["cpu"] / r["k"])])
    path = figure(results, picks)
    ceiling_text = []
    if ceiling_runs:
        big = ceiling_runs[0]["n"]
        ceiling_text = [
            "",
            f"**Ceiling at n = {big:,}** (k = 10 there was beyond one session on this shared machine: "
            "`fast_greedy`'s first pick alone, and k-means' ten leaders with their certified rate, "
            "in two processes side by side, network generation included in the peak memory):",
            "",
            table(["n", "method", "k", "generate", "select", "CPU", "peak memory", "rate (1/s)", "load"],
                  _ceiling_rows(ceiling_runs)),
        ]

    return "\n".join([
        "## Selection at scale (`fast_greedy`, `bench_selection_scale.py`)",
        "",
        "Issue #26. `fast_greedy` (filter, Rayleigh-Ritz screen and LOBPCG race per step; "
        "`selection/_fast_greedy.py`) against the exact `greedy` where it runs, and against "
        "k-means, max degree and random at 10^4 to 10^6 agents, on the paper's density (side "
        "10 sqrt(n/100) m, radius 3 m, weights uniform in (0, 50]).",
        "",
        "**Agreement with exact greedy** (k = 1..20 on each network): a step agrees when "
        "`fast_greedy`, given greedy's first j - 1 picks, picks greedy's j-th; *exact* counts the "
        "steps its bounds certified as greedy's pick; *whole runs* are networks where all 20 picks "
        "agree; the rate ratio is `fast_greedy`'s rate over greedy's at the same k (worst case). "
        "n = 100 is the paper's network, run with `dense_max = 32` so that the sparse path is what "
        "is measured (with the defaults it is greedy's own order).",
        "",
        table(["n", "networks", "options", "steps agreeing", "exact", "whole runs", "worst rate ratio - 1",
               "greedy (20 picks)", "fast_greedy (20 picks)", "CPU fast_greedy / greedy", "load"], agree_rows),
        "",
        "**At scale** (k = 10, seed 5, each method in its own process; the memory column is that "
        "process's peak, network included; rates certified by `certified_rate` to a relative "
        "width of 1e-8, `fast_greedy`'s by its own last step):",
        "",
        table(["n", "edges", "method", "wall", "CPU", "peak memory", "rate (1/s)", "bracket width",
               "rate / fast_greedy's", "load"], rows),
        "",
        "Per pick (means over the 10 picks):",
        "",
        table(["n", "screened", "raced", "LOBPCG steps", "exact picks", "wall per pick", "CPU per pick"], steps),
        "",
        *ceiling_text,
        "",
        f"Growth over n = {', '.join(f'{n:,}' for n in ns)} (least-squares power law through "
        f"every size): time per pick ~ n^{b_time:.2f} (wall), n^{b_cpu:.2f} (CPU); peak memory "
        f"~ n^{b_mem:.2f}; n log n is n^{b_nlogn:.2f} over this range. Figure: "
        f"`{path.relative_to(HERE.parent)}`.",
    ])


def main(quick=False):
    run_parts(("agree", "scale"), quick)
    return section(quick)


if __name__ == "__main__":
    # python bench_selection_scale.py [--quick] [--part agree|scale ...] [--section]
    quick = "--quick" in sys.argv
    parts = [sys.argv[i + 1] for i, a in enumerate(sys.argv) if a == "--part"]
    if parts:
        run_parts(parts, quick)
    if "--section" in sys.argv or not parts:
        text = main(quick) if not parts and "--section" not in sys.argv else section(quick)
        # As run.py saves a section: with the machine it was measured on.
        text += f"\n\n<details><summary>Machine for this section</summary>\n\n{machine()}\n\n</details>"
        (HERE / "results" / "selection_scale.md").write_text(text + "\n")
        print(text)
