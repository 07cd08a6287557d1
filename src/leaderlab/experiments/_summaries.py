"""Pure computations on a results table: per-cell statistics, paired differences, rankings.

The input is the DataFrame of :func:`leaderlab.experiments._results_db.read_results` (one row per task,
columns ``repetition, k, method, model, rate, time, converged, selection_seconds, ...``). Nothing
here reads files, draws or prints.

Conventions
-----------
- A *cell* is one ``(method, model, k)``; its sample is the repetitions in it.
- ``time`` statistics use the converged runs only (a run that did not converge has ``time = inf``);
  ``n_failed`` counts the others so that a reader sees them. ``rate`` uses every run.
- The interval is the two-sided 95% **t-interval of the mean**:
  ``mean +- t_{0.975, n-1} * s / sqrt(n)`` with ``s`` the sample standard deviation (ddof=1).
  It is NaN when fewer than two values are available.
- ``spread`` is ``max - min`` (the paper's Fig. 3 measure of scatter).
- *Paired* statistics compare methods on the same networks: a pair is one ``(repetition,
  network_seed)`` holding a usable value for both methods (a task redrawn after a timeout used
  another network and is no pair): :func:`paired_values`, :func:`paired_arrays`. Their tests
  (the sign-flip test of a ratio of means, simultaneous bands) are in
  :mod:`leaderlab.experiments._paired`; :func:`paired_difference` is the plain t-interval of a
  mean difference, for summaries.
"""

import math

import numpy as np
import pandas as pd
from scipy import stats

__all__ = [
    "CONFIDENCE",
    "METRICS",
    "t_interval",
    "summarize",
    "paired_difference",
    "rank_methods",
    "cell",
    "paired_values",
    "wide_values",
    "paired_arrays",
]

CONFIDENCE = 0.95
METRICS = ("time", "rate", "selection_seconds", "simulation_seconds")
# How each metric is ordered: True when larger is better.
LARGER_IS_BETTER = {"time": False, "rate": True, "selection_seconds": False, "simulation_seconds": False,
                    "spread": False}

_STAT_COLUMNS = ["n", "n_failed", "mean", "median", "min", "max", "spread", "std", "ci_low", "ci_high",
                 "ci_half"]


def t_interval(values, confidence=CONFIDENCE):
    """Return ``(mean, half_width)`` of the two-sided t-interval of the mean of ``values``.

    ``half_width`` is NaN for fewer than two values (and 0 when they are all equal).
    """
    x = np.asarray(values, dtype=float)
    n = x.size
    if n == 0:
        return math.nan, math.nan
    mean = float(x.mean())
    if n < 2:
        return mean, math.nan
    s = float(x.std(ddof=1))
    half = float(stats.t.ppf(0.5 + confidence / 2.0, n - 1) * s / math.sqrt(n))
    return mean, half


def _stats(values, n_failed, confidence):
    x = np.asarray(values, dtype=float)
    mean, half = t_interval(x, confidence)
    if x.size:
        med, lo, hi = float(np.median(x)), float(x.min()), float(x.max())
        std = float(x.std(ddof=1)) if x.size > 1 else math.nan
    else:
        med = lo = hi = std = math.nan
    return {
        "n": int(x.size), "n_failed": int(n_failed), "mean": mean, "median": med, "min": lo, "max": hi,
        "spread": hi - lo, "std": std, "ci_low": mean - half, "ci_high": mean + half, "ci_half": half,
    }


def _usable(df, metric):
    """Rows whose ``metric`` value enters the statistics, and the count of those left out."""
    vals = pd.to_numeric(df[metric], errors="coerce").astype(float)
    ok = np.isfinite(vals.to_numpy())
    if metric == "time" and "converged" in df:
        ok &= df["converged"].astype(bool).to_numpy()
    return vals[ok], int((~ok).sum())


def summarize(results, *, metrics=("time", "rate"), confidence=CONFIDENCE):
    """Statistics per ``(method, model, k)`` cell, long format.

    Returns a DataFrame with columns ``method, model, k, metric`` and ``n, n_failed, mean, median,
    min, max, spread, std, ci_low, ci_high, ci_half`` (see the module notes for the conventions),
    sorted by method, model, metric, k. Metrics absent from ``results`` are skipped.
    """
    rows = []
    metrics = [m for m in metrics if m in results.columns]
    if len(results):
        for (method, model, k), g in results.groupby(["method", "model", "k"], sort=True):
            for metric in metrics:
                vals, failed = _usable(g, metric)
                rows.append({"method": method, "model": model, "k": int(k), "metric": metric,
                             **_stats(vals, failed, confidence)})
    out = pd.DataFrame(rows, columns=["method", "model", "k", "metric", *_STAT_COLUMNS])
    return out.sort_values(["method", "model", "metric", "k"], kind="stable").reset_index(drop=True)


def cell(summary, *, method, model, k, metric):
    """The one summary row of a cell as a dict, or None when the cell is absent or empty."""
    s = summary[(summary["method"] == method) & (summary["model"] == model) & (summary["k"] == k)
                & (summary["metric"] == metric)]
    if s.empty or s["n"].iloc[0] == 0:
        return None
    return s.iloc[0].to_dict()


def wide_values(results, *, model, k, metric="time"):
    """Every method's ``metric`` on every network of one ``(model, k)``.

    Returns ``(values, present)``: DataFrames indexed by ``(repetition, network_seed)`` with one
    column per method; ``values`` is NaN where the method has no row on that network or its value
    is not usable (module notes), ``present`` is True where it has a row. :func:`paired_values`
    selects from them.
    """
    sel = results[(results["model"] == model) & (results["k"] == k)]
    vals, _ = _usable(sel, metric)
    value = np.full(len(sel), np.nan)
    value[np.isin(sel.index, vals.index)] = vals.to_numpy()
    frame = pd.DataFrame({"repetition": sel["repetition"].astype("int64").to_numpy(),
                          "network_seed": sel["network_seed"].astype("int64").to_numpy(),
                          "method": sel["method"].to_numpy(), "value": value, "present": 1.0})
    frame = frame.drop_duplicates(["repetition", "network_seed", "method"])
    index = ["repetition", "network_seed"]
    values = frame.pivot(index=index, columns="method", values="value").astype(float).sort_index()
    present = frame.pivot(index=index, columns="method", values="present").reindex(values.index).notna()
    return values, present


def paired_arrays(results, *, model, metric="time"):
    """Every method's ``metric`` on every network, for every k of one model at once, as arrays.

    Returns ``{k: (keys, methods, values, present)}``: ``keys`` an ``(n, 2)`` int64 array of
    ``(repetition, network_seed)`` (sorted), ``methods`` a list, ``values`` an ``(n, len(methods))``
    float array, NaN where the method has no row on that network or its value is not usable
    (module notes), ``present`` a bool array, True where it has a row. The numpy counterpart of
    :func:`wide_values` (the same selection), for callers that read many pairs of one table.
    """
    sel = results[results["model"] == model] if "model" in results else results
    out = {}
    if not len(sel):
        return out
    vals, _ = _usable(sel, metric)
    value = np.full(len(sel), np.nan)
    value[np.isin(sel.index, vals.index)] = vals.to_numpy()
    frame = pd.DataFrame({"k": sel["k"].astype("int64").to_numpy(),
                          "repetition": sel["repetition"].astype("int64").to_numpy(),
                          "network_seed": sel["network_seed"].astype("int64").to_numpy(),
                          "method": sel["method"].to_numpy(), "value": value})
    frame = frame.drop_duplicates(["k", "repetition", "network_seed", "method"])
    methods = sorted(frame["method"].unique())
    col = {m: j for j, m in enumerate(methods)}
    frame = frame.sort_values(["k", "repetition", "network_seed"], kind="stable")
    k_all = frame["k"].to_numpy()
    keys_all = frame[["repetition", "network_seed"]].to_numpy()
    m_all = frame["method"].map(col).to_numpy()
    v_all = frame["value"].to_numpy()
    bounds = np.flatnonzero(np.diff(k_all)) + 1
    for lo, hi in zip(np.r_[0, bounds], np.r_[bounds, len(frame)]):
        keys, inv = np.unique(keys_all[lo:hi], axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        values = np.full((len(keys), len(methods)), np.nan)
        present = np.zeros((len(keys), len(methods)), dtype=bool)
        values[inv, m_all[lo:hi]] = v_all[lo:hi]
        present[inv, m_all[lo:hi]] = True
        out[int(k_all[lo])] = (keys, methods, values, present)
    return out


def paired_values(results, *, methods, model, k, metric="time", wide=None):
    """Values of several methods on the same networks, one row per pair, one column per method.

    A row is one ``(repetition, network_seed)`` where every method in ``methods`` has a usable
    ``metric`` value (see the module notes: ``time`` needs a converged run). Returns
    ``(table, n_dropped)``: a DataFrame indexed by ``(repetition, network_seed)``, and how many
    networks held some of the methods but not a usable value of each. ``wide`` is
    :func:`wide_values` of the same cell, when the caller has it already.
    """
    methods = list(dict.fromkeys(methods))
    values, present = wide if wide is not None else wide_values(results, model=model, k=k, metric=metric)
    have = [m for m in methods if m in values.columns]
    seen = int(present[have].to_numpy().any(axis=1).sum()) if have else 0
    if len(have) < len(methods):
        index = pd.MultiIndex.from_arrays([[], []], names=["repetition", "network_seed"])
        return pd.DataFrame(columns=methods, index=index, dtype=float), seen
    v = values[methods]
    table = v[np.isfinite(v.to_numpy()).all(axis=1)]
    return table, seen - len(table)


def paired_difference(results, *, a, b, model, k, metric="time", confidence=CONFIDENCE):
    """Paired comparison of methods ``a`` and ``b`` on the same networks.

    Returns a dict ``n, mean, ci_low, ci_high, relative`` for ``d = metric(a) - metric(b)`` over the
    pairs (:func:`paired_values`; ``relative = mean(d) / mean(metric(b))``), and ``significant``:
    whether the t-interval of ``mean(d)`` excludes 0. None when no pair exists.
    """
    table, _ = paired_values(results, methods=[a, b], model=model, k=k, metric=metric)
    if table.empty:
        return None
    d = table[a].to_numpy() - table[b].to_numpy()
    mean, half = t_interval(d, confidence)
    base = float(table[b].mean())
    lo, hi = mean - half, mean + half
    return {"n": int(len(d)), "mean": mean, "ci_low": lo, "ci_high": hi,
            "relative": mean / base if base else math.nan,
            "significant": bool(np.isfinite(half) and (lo > 0 or hi < 0))}


def rank_methods(results, *, metric="time", models=None, ks=None):
    """Rank methods on paired networks: for every ``(model, k, repetition)`` holding all the
    methods, rank them by ``metric`` (1 = best; ``time``: smaller is better and a run that did not
    converge ranks last; ``rate``: larger is better); average the ranks.

    Returns a DataFrame with ``model, method, mean_rank, wins`` (how often ranked first),
    ``blocks`` (how many ``(k, repetition)`` blocks were ranked) and ``mean_metric`` (mean over
    those blocks), sorted by model then mean rank. Ties share the average rank.
    """
    df = results
    if models is not None:
        df = df[df["model"].isin(list(models))]
    if ks is not None:
        df = df[df["k"].isin(list(ks))]
    larger = LARGER_IS_BETTER.get(metric, False)
    out = []
    for model, gm in df.groupby("model", sort=True):
        methods = sorted(gm["method"].unique())
        vals = gm[["k", "repetition", "method", metric]].copy()
        v = pd.to_numeric(vals[metric], errors="coerce").astype(float)
        if metric == "time" and "converged" in gm:
            v = v.where(gm["converged"].astype(bool), math.inf)
        vals[metric] = v.fillna(-math.inf if larger else math.inf)
        wide = vals.pivot_table(index=["k", "repetition"], columns="method", values=metric, aggfunc="first")
        wide = wide.dropna(axis=0, how="any")
        if wide.empty or len(methods) < 1:
            continue
        ranks = wide.rank(axis=1, ascending=not larger, method="average")
        finite = wide.replace([math.inf, -math.inf], math.nan)
        for m in wide.columns:
            out.append({"model": model, "method": m, "mean_rank": float(ranks[m].mean()),
                        "wins": int((ranks[m] == 1).sum()), "blocks": int(len(wide)),
                        "mean_metric": float(finite[m].mean())})
    res = pd.DataFrame(out, columns=["model", "method", "mean_rank", "wins", "blocks", "mean_metric"])
    return res.sort_values(["model", "mean_rank", "method"], kind="stable").reset_index(drop=True)
