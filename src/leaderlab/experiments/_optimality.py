"""Each method's distance from the optimum on the networks of a results database.

For one network and one k, a method's **gap** is ``1 - rate / best``, where ``rate`` is the
convergence rate ``lambda_min(L_FF)`` of its leaders and ``best`` the rate of the best leader set
known for that network and k:

- **proven** where the exhaustive search can run (``C(n, k) <= exhaustive_max_sets``; the
  default 200,000 admits k <= 3 at n = 100): ``best`` is the optimum, and the gap is the
  distance from it;
- elsewhere the best of every method's leaders and of ``local_search`` (swaps while the rate
  improves) started from each of them. This is a lower bound on the optimum, so the gap it gives
  is a lower bound on the true gap.

Every rate is computed here by one function (``exact_rate``: dense LAPACK on the cached
Laplacian), so a method whose set is the proven optimum has a gap of exactly 0, and no gap is
negative (``best`` includes every method's own rate).

Everything needed is in the database: the leaders are stored in each row, and the network is
redrawn from the config and the row's ``network_seed``. One **unit** is ``(repetition,
network_seed, k)``; its result is stored in two side tables of the same SQLite file,
``optimality`` (one row per unit: ``best_rate``, ``best_leaders``, ``proven``, ``source``,
``seconds``) and ``optimality_methods`` (one row per unit and method: ``rate``, and
``local_rate``, the rate local search reached from that method's leaders, NULL where the optimum
is proven). Units are computed in parallel and committed as they finish, so an interrupted
computation resumes where it stopped and a report never recomputes them.

Measured on the paper's network (n = 100; on this project's 2-core machine, load about 1):
exhaustive k = 1 0.4 s, k = 2 0.1 s, k = 3 0.8 s, k = 4 15 s (3.9 million sets), k = 5 would be
75 million sets; local search from one start 0.04-0.5 s for k <= 9, 1-3 s at k = 20, 6-40 s at
k = 50, 3-7 s at k = 90.
"""

import json
import math
import time

import numpy as np

from .._errors import LeaderlabError
from .._paper import FIGURE_KS

__all__ = ["compute_optimality", "read_optimality", "optimality_gaps", "summarize_gaps", "default_units",
           "EXHAUSTIVE_MAX_SETS", "FULL_KS", "FULL_REPETITIONS", "LARGE_K_REPETITIONS"]

#: Exhaustive search where C(n, k) is at most this (k <= 3 at n = 100: 161,700 sets, under a second).
EXHAUSTIVE_MAX_SETS = 200_000
#: On a database with more than SMALL_GRID units, :func:`default_units` takes k = 1..9 on the
#: first FULL_REPETITIONS networks and the larger ks of FULL_KS on the first LARGE_K_REPETITIONS.
#: Measured on one network (n = 100, eight starts, one core): at load 4-5, 16 s at k = 20, 99 s at
#: k = 45, 39 s at k = 90; at load 7-8, 5 s at k = 10, 120 s at k = 30, 170 s at k = 45, 470 s at
#: k = 60. The k <= 9 units take 1-3 s each (270 of them: 11 min wall on 2 workers at load 8).
#: The full preset's default therefore costs about 6-8 min on 2 workers at load 4, instead of
#: days for all 9,000 units.
FULL_KS = FIGURE_KS + (20, 45, 90)
FULL_REPETITIONS = 30
LARGE_K_REPETITIONS = 3
SMALL_GRID = 200

_SCHEMA = """
CREATE TABLE IF NOT EXISTS optimality (
    run_id INTEGER NOT NULL,
    repetition INTEGER NOT NULL,
    network_seed INTEGER NOT NULL,
    k INTEGER NOT NULL,
    best_rate REAL NOT NULL,
    best_leaders TEXT NOT NULL,
    proven INTEGER NOT NULL,
    source TEXT NOT NULL,
    seconds REAL NOT NULL,
    PRIMARY KEY (run_id, repetition, network_seed, k)
);
CREATE TABLE IF NOT EXISTS optimality_methods (
    run_id INTEGER NOT NULL,
    repetition INTEGER NOT NULL,
    network_seed INTEGER NOT NULL,
    k INTEGER NOT NULL,
    method TEXT NOT NULL,
    rate REAL NOT NULL,
    local_rate REAL,
    PRIMARY KEY (run_id, repetition, network_seed, k, method)
);
"""


def _leader_sets(results):
    """``{(repetition, network_seed, k): {method: leaders}}`` from the result rows (one per task;
    the models of a task share its leaders; failed selections, stored as ``[]``, are left out)."""
    units = {}
    rows = results.drop_duplicates(["repetition", "network_seed", "k", "method"])
    for rep, seed, k, method, leaders in zip(rows["repetition"], rows["network_seed"], rows["k"],
                                             rows["method"], rows["leaders"]):
        ids = json.loads(leaders) if isinstance(leaders, str) else list(leaders)
        if len(ids) != int(k):
            continue
        units.setdefault((int(rep), int(seed), int(k)), {})[str(method)] = sorted(int(i) for i in ids)
    return units


def _ks_text(ks):
    """``[1, 2, 3, 5, 9]`` -> ``'1..3, 5, 9'``."""
    parts, run = [], []
    for k in sorted(ks):
        if run and k != run[-1] + 1:
            parts.append(f"{run[0]}..{run[-1]}" if len(run) > 2 else ", ".join(map(str, run)))
            run = []
        run.append(k)
    if run:
        parts.append(f"{run[0]}..{run[-1]}" if len(run) > 2 else ", ".join(map(str, run)))
    return ", ".join(parts) or "none"


def default_units(results, *, ks=None, repetitions=None):
    """The units to compute: every ``(repetition, network_seed, k)`` of ``results``, or a subset.

    ``ks`` and ``repetitions`` (the first that many repetitions) restrict it. Without them, a
    database of at most ``SMALL_GRID`` units (``reproduce --quick``: 90) is taken whole; a larger
    one (the ``paper`` preset: 9,000) gets k = 1..9 on its first ``FULL_REPETITIONS`` networks and
    the larger ks of ``FULL_KS`` on its first ``LARGE_K_REPETITIONS``.
    """
    units = sorted(_leader_sets(results))
    reps = sorted({u[0] for u in units})
    if ks is not None:
        have = sorted({u[2] for u in units})
        absent = sorted(set(int(k) for k in ks) - set(have))
        if absent:
            raise LeaderlabError(f"ks == {_ks_text(absent)}: the database has no leader sets for "
                                 f"{'that k' if len(absent) == 1 else 'those ks'}; its ks are {_ks_text(have)}")
    if ks is not None or repetitions is not None:
        keep_k = set(int(k) for k in ks) if ks is not None else None
        keep_r = set(reps[:int(repetitions)]) if repetitions is not None else None
        return [u for u in units if (keep_k is None or u[2] in keep_k) and (keep_r is None or u[0] in keep_r)]
    if len(units) <= SMALL_GRID:
        return units
    small = set(reps[:FULL_REPETITIONS])
    large = set(reps[:LARGE_K_REPETITIONS])
    return [u for u in units if u[2] in FULL_KS and (u[0] in large or (u[2] <= 9 and u[0] in small))]


_NETS = {}


def _network(network_config, seed):
    from ._config import make_network

    key = (json.dumps(network_config, sort_keys=True), int(seed))
    if key not in _NETS:
        if len(_NETS) >= 4:
            _NETS.pop(next(iter(_NETS)))
        _NETS[key] = make_network(network_config, seed=int(seed))
    return _NETS[key]


def optimality_unit(shared, item):
    """Compute one unit in a worker: ``shared = (network config, exhaustive_max_sets)``,
    ``item = (repetition, network_seed, k, {method: leaders})``. Pure: the result depends only on
    its arguments (local search from a given set is deterministic)."""
    from ..selection import select_leaders
    from ..selection._scoring import exact_rate
    from ._executors import limit_threads

    limit_threads()
    network_config, max_sets = shared
    rep, seed, k, sets = item
    t0 = time.perf_counter()
    net = _network(network_config, seed)
    rates = {m: exact_rate(net, s) for m, s in sets.items()}
    local = dict.fromkeys(sets)
    if math.comb(net.n, k) <= max_sets:
        best_set = select_leaders(net, k, "exhaustive", max_sets=max_sets).tolist()
        best_rate, proven, source = exact_rate(net, best_set), True, "exhaustive"
    else:
        best_rate, best_set, source, proven = -math.inf, None, "", False
        reached = {}
        for m in sorted(sets, key=lambda m: (-rates[m], m)):  # the best starts first
            start = tuple(sets[m])
            if start not in reached:
                end = select_leaders(net, k, "local_search", start=list(start)).tolist()
                reached[start] = (exact_rate(net, end), end)
            local[m], end = reached[start]
            if local[m] > best_rate:
                best_rate, best_set, source = local[m], end, f"local_search from {m}"
    # best includes every method's own rate, so no gap is negative.
    top = max(rates, key=lambda m: (rates[m], m)) if rates else None
    if top is not None and rates[top] > best_rate:
        best_rate, best_set, source = rates[top], sets[top], top + (" (proven optimal rate)" if proven else "")
    return {"repetition": rep, "network_seed": seed, "k": k, "best_rate": float(best_rate),
            "best_leaders": [int(i) for i in best_set], "proven": bool(proven), "source": source,
            "rates": rates, "local_rates": local, "seconds": time.perf_counter() - t0}


def _open(db_path):
    """``(connection, lock)``: the database opened for writing, as its one writer (a sweep writing
    the same file at the same time is refused, as a second sweep is)."""
    from ._results_db import WriterLock, _connect, _sqlite_errors

    lock = WriterLock(db_path)
    try:
        conn = _connect(db_path, create=True)
        with _sqlite_errors(db_path, "write"), conn:
            conn.executescript(_SCHEMA)
    except BaseException:
        lock.release()
        raise
    return conn, lock


def compute_optimality(db_path, *, ks=None, repetitions=None, exhaustive_max_sets=EXHAUSTIVE_MAX_SETS,
                       executor="processes", workers=None, scheduler=None, quiet=False):
    """Compute (or resume) the optimality tables of a results database.

    Parameters
    ----------
    db_path : str or Path
        A results database (:func:`leaderlab.run_sweep`); its side tables are written in place.
    ks, repetitions
        The units to compute (:func:`default_units`; default: all of a small database, a stated
        subset of a large one).
    exhaustive_max_sets : int
        Exhaustive search (a proven optimum) where ``C(n, k)`` is at most this; the range of
        ``exhaustive``'s ``max_sets`` (1 to 10**10, a work budget).
    executor, workers, scheduler
        As for :func:`leaderlab.run_sweep` (``serial``, ``processes``, ``dask``; default every core).

    Returns
    -------
    dict
        ``units`` (in the selection), ``stored_before``, ``computed``, ``seconds``.
    """
    from .._declare import validate_option
    from ..selection._registry import METHOD_OPTIONS
    from ._executors import make_executor
    from ._progress import Progress, format_duration
    from ._results_db import _sqlite_errors, read_results, read_run_info

    exhaustive_max_sets = validate_option("exhaustive_max_sets", exhaustive_max_sets,
                                          METHOD_OPTIONS["exhaustive"]["max_sets"], owner="compute_optimality")
    info = read_run_info(db_path)
    cfg = info["config"]
    if not cfg.get("network"):
        raise LeaderlabError(f"results database {str(db_path)!r} has no network config to redraw networks from")
    results = read_results(db_path)
    results = results[results["run_id"] == info["run_id"]]
    sets = _leader_sets(results)
    units = default_units(results, ks=ks, repetitions=repetitions)
    ex = make_executor(executor, workers=workers, scheduler=scheduler)
    t0 = time.perf_counter()
    conn, lock = _open(db_path)
    try:
        with _sqlite_errors(db_path):
            done = {tuple(r) for r in conn.execute(
                "SELECT repetition, network_seed, k FROM optimality WHERE run_id = ?", (info["run_id"],))}
        todo = [u for u in units if u not in done]
        # The costliest units (large k) first, so that the workers finish together; but one unit
        # of every k before the rest, so that the ETA is made of measured costs from the start.
        todo.sort(key=lambda u: (-u[2], u[0]))
        firsts = list({u[2]: u for u in reversed(todo)}.values())[::-1]
        todo = firsts + [u for u in todo if u not in set(firsts)]
        cost = {}  # k -> measured seconds of its units
        left = {}
        for u in todo:
            left[u[2]] = left.get(u[2], 0) + 1
        n_workers = 1 if ex.name == "serial" else max(1, ex.workers)

        def eta():
            if any(c and k not in cost for k, c in left.items()):
                return None
            return sum(c * float(np.mean(cost[k])) for k, c in left.items() if c) / n_workers
        out = {"units": len(units), "stored_before": len(units) - len(todo), "computed": 0, "seconds": 0.0}
        if not quiet and todo:
            import sys

            print(f"leaderlab: optimality of {len(todo)} (network, k) units "
                  f"({out['stored_before']} stored already)", file=sys.stderr)
        progress = Progress(len(units), out["stored_before"], quiet=quiet, label="(network, k) units",
                            ticker=True, eta=eta)
        items = [(u[0], u[1], u[2], sets[u]) for u in todo]
        try:
            with ex:
                for _item, res in ex.run(optimality_unit, (cfg["network"], int(exhaustive_max_sets)), items):
                    with _sqlite_errors(db_path, "write"):
                        _store(conn, info["run_id"], res)
                    cost.setdefault(res["k"], []).append(float(res["seconds"]))
                    left[res["k"]] -= 1
                    out["computed"] += 1
                    progress.update(1)
        finally:
            progress.close()
    finally:
        conn.close()
        lock.release()
    out["seconds"] = time.perf_counter() - t0
    if not quiet and out["computed"]:
        import sys

        print(f"leaderlab: optimality: {out['computed']} units in {format_duration(out['seconds'])}",
              file=sys.stderr)
    return out


def _store(conn, run_id, res):
    key = (run_id, res["repetition"], res["network_seed"], res["k"])
    with conn:  # one transaction per unit: a killed run leaves whole units only
        conn.execute("INSERT OR REPLACE INTO optimality VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
                     (*key, res["best_rate"], json.dumps(res["best_leaders"]), int(res["proven"]),
                      res["source"], float(res["seconds"])))
        conn.executemany("INSERT OR REPLACE INTO optimality_methods VALUES (?, ?, ?, ?, ?, ?, ?)",
                         [(*key, m, float(r), None if res["local_rates"][m] is None else float(res["local_rates"][m]))
                          for m, r in res["rates"].items()])


def read_optimality(db_path):
    """The optimality tables of a results database as one DataFrame, or None when absent.

    One row per (repetition, network_seed, k, method): ``run_id, repetition, network_seed, k,
    method, rate, local_rate, best_rate, best_leaders, proven, source``.
    """
    import pandas as pd

    from ._results_db import _connect, _sqlite_errors

    conn = _connect(db_path, create=False)
    try:
        with _sqlite_errors(db_path):
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
            if not {"optimality", "optimality_methods"} <= tables:
                return None
            cur = conn.execute(
                "SELECT m.run_id, m.repetition, m.network_seed, m.k, m.method, m.rate, m.local_rate, "
                "o.best_rate, o.best_leaders, o.proven, o.source FROM optimality_methods m JOIN optimality o "
                "USING (run_id, repetition, network_seed, k) ORDER BY m.run_id, m.repetition, m.k, m.method")
            rows = cur.fetchall()
    finally:
        conn.close()
    cols = ["run_id", "repetition", "network_seed", "k", "method", "rate", "local_rate", "best_rate",
            "best_leaders", "proven", "source"]
    df = pd.DataFrame.from_records(rows, columns=cols)
    df["proven"] = df["proven"].astype(bool)
    for c in ("rate", "local_rate", "best_rate"):
        df[c] = pd.to_numeric(df[c], errors="coerce").astype(float)
    return df


def optimality_gaps(table):
    """Add ``gap = 1 - rate / best`` (with ``best = max(best_rate, rate)``; 0 when best is 0) to a
    :func:`read_optimality` table, and return it."""
    df = table.copy()
    best = np.maximum(df["best_rate"].to_numpy(float), df["rate"].to_numpy(float))
    rate = df["rate"].to_numpy(float)
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = np.where(best > 0, 1.0 - rate / best, 0.0)
    df["gap"] = np.clip(gap, 0.0, 1.0)
    return df


def summarize_gaps(table, *, confidence=0.95):
    """Gap statistics per ``(method, k)`` over the networks of a :func:`read_optimality` table.

    Returns a DataFrame with ``method, k, n, mean, ci_low, ci_high, median, max, at_best`` (the
    fraction of networks where the method has the best known rate, gap <= 1e-9) and ``proven``
    (every network's best set is the proven optimum). Gaps are fractions (0.1 = 10% below).
    """
    import pandas as pd

    from ._summaries import t_interval

    df = optimality_gaps(table)
    rows = []
    for (method, k), g in df.groupby(["method", "k"], sort=True):
        gap = g["gap"].to_numpy(float)
        mean, half = t_interval(gap, confidence)
        rows.append({"method": method, "k": int(k), "n": int(gap.size), "mean": mean,
                     "ci_low": max(mean - half, 0.0) if np.isfinite(half) else math.nan,
                     "ci_high": mean + half if np.isfinite(half) else math.nan,
                     "median": float(np.median(gap)), "max": float(gap.max()),
                     "at_best": float(np.mean(gap <= 1e-9)), "proven": bool(g["proven"].all())})
    return pd.DataFrame(rows, columns=["method", "k", "n", "mean", "ci_low", "ci_high", "median", "max",
                                       "at_best", "proven"])
