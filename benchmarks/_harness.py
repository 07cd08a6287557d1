"""Shared benchmark helpers: timing by median of repeats, machine description, result files.

A benchmark module ``bench_<area>.py`` defines ``main(quick=False) -> str``: it times our code
and a plain baseline in the same run and returns a Markdown section (a table with medians and
ratios). ``python benchmarks/run.py`` runs them all and assembles BENCHMARKS.md.
"""

import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def median_time(fn, *, repeat=5, warmup=1):
    """Median wall time of ``fn()`` in seconds over ``repeat`` runs after ``warmup`` runs.

    Returns ``(median_seconds, last_return_value)``.
    """
    out = None
    for _ in range(warmup):
        out = fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def peak_rss_mb():
    """Peak resident memory of this process so far, MiB (Linux ru_maxrss is in KiB)."""
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def machine():
    """A Markdown list describing the machine and library versions."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f"{kb / 2**20:.0f} GiB"
    except (OSError, ValueError, IndexError):
        pass
    versions = []
    for mod in ("numpy", "scipy", "sklearn", "numba", "pyamg", "networkx", "dask"):
        try:
            m = __import__(mod)
            versions.append(f"{mod} {m.__version__}")
        except ImportError:
            pass
    try:
        from threadpoolctl import threadpool_info

        blas = ", ".join(sorted({f"{i['internal_api']} {i.get('version')}" for i in threadpool_info()}))
    except Exception:
        blas = "unknown"
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=Path(__file__).parent).stdout.strip()
    except OSError:
        commit = "unknown"
    return "\n".join([
        f"- CPU: {cpu}, {os.cpu_count()} cores, {mem} memory",
        f"- Python {sys.version.split()[0]} on {platform.platform()}",
        f"- {', '.join(versions)}",
        f"- BLAS/OpenMP: {blas}",
        f"- leaderlab commit {commit}, measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}",
    ])


def table(header, rows):
    """A Markdown table from a header list and row lists."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def fmt_s(seconds):
    if seconds >= 1:
        return f"{seconds:.2f} s"
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.2f} ms"
    return f"{seconds * 1e6:.1f} µs"
