"""Build the paper's figures (and the extended ones) from a results table, as PNG and SVG files.

Figures of the paper (k = 1..9), each model read through its role (:mod:`leaderlab._roles`:
``euler`` plays "without physical limits", ``saturated`` "with physical limits", unless told
otherwise; a role's time is its observable, :mod:`leaderlab.report._rows`):

- ``fig1a`` / ``fig1b``: convergence time of random, max degree, average degree, k-means and
  choose-k-leader (greedy), without / with physical limits;
- ``fig2a``: convergence rate of k-means, greedy, random and huge random;
  ``fig2b`` / ``fig2c``: their convergence times without / with limits;
- ``fig3a`` / ``fig3b``: spread (max - min) of convergence time, without / with limits.

Beyond the paper: ``all_time_<model>``, ``all_spread_<model>`` and ``all_rate`` over every k and
every method in the data; ``selection_time`` (selection wall time against k); ``network`` (one
network with each method's leaders and the k-means clusters); ``optimality_gap`` (each method's
gap to the best known leader set against k, from the database's optimality tables).

The claims' effects (:func:`build_claim_figures`, from evaluated claims): ``effect_claim<n>``,
one panel per evaluable part, each comparison's ratio of means against k with its 95%
simultaneous band and the thresholds the claim reads.

With bodies (:func:`build_body_figures`, on a run with the model that plays ``bodies``,
``physical``): ``bodies_time`` (the points' convergence time and the bodies' time, their settle
time, same networks and leaders),
``bodies_residual`` (residual error at rest) and ``bodies_feasible`` (fraction of runs whose
limit state is feasible), by method and k.

A figure whose methods or models are absent from the data is skipped with the reason recorded.
Figures are drawn on ``matplotlib.figure.Figure`` objects (no pyplot state, no display needed).
"""

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._paper import ALGORITHMS, FAST, FIG2, FIGURE_KS
from .._roles import resolve_roles
from ..experiments._summaries import summarize
from . import plot
from ._rows import rate_model, role_models, role_rows

__all__ = ["FigureRecord", "build_figures", "build_body_figures", "build_claim_figures", "feasible_summary",
           "redraw_network", "PAPER_FIGURES"]

# name: (kind, methods, role (None: the rate), caption)
PAPER_FIGURES = {
    "fig1a": ("time", FAST, "no_limits", "Fig. 1a: k-means against four other algorithms, without physical limits."),
    "fig1b": ("time", FAST, "limits", "Fig. 1b: k-means against four other algorithms, with physical limits on speed."),
    "fig2a": ("rate", FIG2, None, "Fig. 2a: convergence rates of huge random selection and three algorithms."),
    "fig2b": ("time", FIG2, "no_limits", "Fig. 2b: their convergence time without physical limits."),
    "fig2c": ("time", FIG2, "limits", "Fig. 2c: their convergence time with physical limits on speed."),
    "fig3a": ("spread", ALGORITHMS, "no_limits",
              "Fig. 3a: scatter (max - min) of convergence time without physical limits."),
    "fig3b": ("spread", ALGORITHMS, "limits", "Fig. 3b: scatter (max - min) of convergence time with physical limits."),
}


@dataclass
class FigureRecord:
    """One figure: its name, caption, written files (format -> path) or the reason it was skipped."""

    name: str
    caption: str
    files: dict = field(default_factory=dict)
    skipped: str = ""


def _new_figure(size=(8.2, 4.4)):
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, dpi=110, layout="constrained")
    return fig, fig.subplots()


def _save(fig, out_dir, name, formats):
    files = {}
    for fmt in formats:
        path = Path(out_dir) / f"{name}.{fmt}"
        fig.savefig(path, format=fmt, metadata=_metadata(fmt))
        files[fmt] = path
    return files


def _metadata(fmt):
    # Fixed metadata so files are reproducible and carry no URL (SVG/PDF default to one).
    if fmt == "svg":
        return {"Creator": "leaderlab", "Date": None}
    if fmt == "png":
        return {"Software": "leaderlab"}
    return None


def _wrap(title, width=58):
    """A long title on two lines, so that it is never cut at the figure's edge."""
    import textwrap

    return "\n".join(textwrap.wrap(title, width)) if title else title


def _draw_curve(kind, summary, methods, model, ax, title, metric="time"):
    title = _wrap(title)
    if kind == "spread":
        return plot.plot_spread_vs_k(summary, methods, model=model, metric=metric, ax=ax, title=title)
    return plot.plot_metric_vs_k(summary, metric if kind == "time" else kind, methods, model=model, ax=ax,
                                 title=title)


def build_figures(results, out_dir, *, run_info=None, formats=("png", "svg"), network=True, optimality=None,
                  roles=None):
    """Write every figure the data allows into ``out_dir``; return a list of :class:`FigureRecord`.

    ``results`` is a :func:`leaderlab.read_results` DataFrame. ``run_info`` (the
    :func:`read_run_info` dict) is needed for the network picture, which redraws repetition 0's
    network from the config (``network=False`` skips it). ``optimality`` is the database's
    optimality table (:func:`leaderlab.experiments._optimality.read_optimality`), for the gap
    figure. ``roles``: which model plays each role, over the paper's bindings
    (:func:`leaderlab._roles.resolve_roles`).
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    roles = resolve_roles(roles)
    summary = summarize(results, metrics=("time", "rate", "selection_seconds"))
    methods_present = set(results["method"].unique()) if len(results) else set()
    models_present = set(results["model"].unique()) if len(results) else set()
    ks_present = sorted(int(k) for k in results["k"].unique()) if len(results) else []
    rmodel = rate_model(models_present, roles)
    records = []

    paper_ks = [k for k in ks_present if k in FIGURE_KS]
    for name, (kind, methods, role_name, caption) in PAPER_FIGURES.items():
        role = roles[role_name] if role_name is not None else None
        model = rmodel if role_name is None else role.model if role is not None else None
        have = [m for m in methods if m in methods_present]
        rec = FigureRecord(name=name, caption=caption)
        if model is None and role_name is not None:
            rec.skipped = f"no model plays {role_name}"
        elif model not in models_present:
            rec.skipped = f"model {model!r} not in the data"
        elif not have:
            rec.skipped = "none of its methods in the data: " + ", ".join(methods)
        elif not paper_ks:
            rec.skipped = f"no k in {FIGURE_KS[0]}..{FIGURE_KS[-1]} in the data"
        else:
            missing = [m for m in methods if m not in methods_present]
            if missing:
                rec.caption += " (absent from the data: " + ", ".join(missing) + ")"
            metric = "rate" if role is None else role.time
            s = summary if role is None or role.time == "time" else summarize(role_rows(results, role),
                                                                             metrics=(role.time,))
            s = s[s["k"].isin(paper_ks)]
            fig, ax = _new_figure()
            title = {"time": "Convergence time", "rate": "Convergence rate",
                     "spread": "Spread of convergence time"}[kind]
            _draw_curve(kind, s, have, model, ax, f"{name}: {title}" + ("" if role is None else f", {role.label}"),
                        metric)
            rec.files = _save(fig, out_dir, name, formats)
        records.append(rec)

    all_methods = [m for m in plot.METHOD_LABELS if m in methods_present] + sorted(
        m for m in methods_present if m not in plot.METHOD_LABELS)
    krange = f"k = {ks_present[0]}..{ks_present[-1]}" if ks_present else ""
    # The models that play the paper's two roles first, each named by its role where it is read
    # by its Definition 1 time.
    first = role_models({n: roles[n] for n in ("no_limits", "limits")})
    labels = {}
    for role in roles.values():
        if role is not None and role.time == "time":
            labels.setdefault(role.model, role.label)
    for model in sorted(models_present, key=lambda m: (first.index(m) if m in first else len(first), m)):
        lim = labels.get(model, f"model {model}")
        for kind, label in (("time", "Convergence time"), ("spread", "Spread of convergence time")):
            name = f"all_{kind}_{model}"
            fig, ax = _new_figure((9.4, 4.8))
            _draw_curve(kind, summary, all_methods, model, ax, f"{label}, every method, {krange}, {lim}")
            records.append(FigureRecord(name=name, caption=f"{label} of every method over {krange}, {lim}.",
                                        files=_save(fig, out_dir, name, formats)))
    if rmodel is not None:
        fig, ax = _new_figure((9.4, 4.8))
        _draw_curve("rate", summary, all_methods, rmodel, ax, f"Convergence rate, every method, {krange}")
        records.append(FigureRecord(name="all_rate", caption=f"Convergence rate of every method over {krange}.",
                                    files=_save(fig, out_dir, "all_rate", formats)))
        sel = summary[(summary["metric"] == "selection_seconds") & (summary["model"] == rmodel)]
        rec = FigureRecord(name="selection_time", caption="Wall time of leader selection against k "
                           "(one network per repetition; log scale).")
        if sel.empty or not (sel["mean"] > 0).any():
            rec.skipped = "no selection times in the data"
        else:
            fig, ax = _new_figure((9.4, 4.8))
            plot.plot_selection_time(summary, all_methods, model=rmodel, ax=ax, title="Leader selection time")
            rec.files = _save(fig, out_dir, "selection_time", formats)
        records.append(rec)
    records.append(_gap_figure(optimality, out_dir, formats))
    if network:
        records.append(_network_figure(results, run_info, out_dir, formats))
    return records


def _gap_figure(optimality, out_dir, formats):
    rec = FigureRecord(name="optimality_gap", caption="")
    if optimality is None or not len(optimality):
        rec.skipped = "no optimality tables in the database (leaderlab optimality DB computes them)"
        return rec
    from ..experiments._optimality import summarize_gaps

    gaps = summarize_gaps(optimality)
    ks = sorted(int(k) for k in gaps["k"].unique())
    proven = sorted(int(k) for k in gaps.loc[gaps["proven"], "k"].unique())
    n = int(gaps["n"].max())
    fig, ax = _new_figure((8.4, 4.8))
    plot.plot_optimality_gap(gaps, ax=ax, title="Gap to the best known leader set")
    rec.files = _save(fig, out_dir, "optimality_gap", formats)
    where = (f"the proven optimum (exhaustive search) for k = {', '.join(map(str, proven))}, elsewhere " if proven
             else "")
    rec.caption = (f"Gap to the best known leader set: 1 - rate / best, mean over up to {n} networks per k "
                   f"(k = {', '.join(map(str, ks))}), with its 95% t-interval. Best is {where}the best of every "
                   "method's leaders and of local search started from each (a lower bound on the optimum, so "
                   "those gaps are lower bounds).")
    return rec


def redraw_network(cfg, rows):
    """``(k, rows, seed, net)``: k = 5 if ``rows`` (one repetition's) have it, else their middle
    k; the rows of that k; their network's seed, and the network redrawn from the config."""
    from ..experiments._config import make_network

    ks = sorted(int(k) for k in rows["k"].unique())
    k = 5 if 5 in ks else ks[len(ks) // 2]
    rows = rows[rows["k"] == k]
    seed = rows["network_seed"].dropna()
    seed = int(seed.iloc[0]) if len(seed) else None
    return k, rows, seed, make_network(cfg["network"], seed=seed)


def _network_figure(results, run_info, out_dir, formats):
    rec = FigureRecord(name="network", caption="")
    cfg = (run_info or {}).get("config") or {}
    if not cfg.get("network") or not len(results):
        rec.skipped = "no network configuration in the run information"
        return rec
    reps = sorted(results["repetition"].unique())
    rep = int(reps[0])
    rows = results[results["repetition"] == rep]
    try:
        k, rows, seed, net = redraw_network(cfg, rows)
    except Exception as exc:  # the picture is optional: say why it is missing
        rec.skipped = f"could not redraw the network: {exc}"
        return rec
    if net.positions is None:
        rec.skipped = "the network has no positions"
        return rec
    leaders = {}
    for method in [m for m in plot.METHOD_LABELS if m in set(rows["method"])]:
        leaders[method] = json.loads(rows[rows["method"] == method]["leaders"].iloc[0])
    if "kmeans" in leaders:
        # The k-means partition is "nearest centre"; the stored leaders are the nodes nearest the
        # centres, so the nearest-leader cells show the clusters consistently with the leaders drawn.
        lead = np.asarray(leaders["kmeans"], dtype=int)
        d = np.linalg.norm(net.positions[:, None, :] - net.positions[lead][None, :, :], axis=2)
        clusters = np.argmin(d, axis=1)
        how = "agents coloured by their nearest k-means leader (the k-means cells)"
    else:
        clusters = _kmeans_clusters(net, k, cfg, seed)
        how = "agents coloured by a k-means clustering of their positions"
    fig, ax = _new_figure((9.0, 6.0))
    plot.plot_network(net, leaders, clusters, ax=ax,
                      title=f"Network of repetition {rep} (n = {net.n}), leaders for k = {k}")
    rec.files = _save(fig, out_dir, "network", formats)
    rec.caption = (f"Repetition {rep}'s network (seed {seed}), k = {k}: {how}, edge width proportional "
                   "to weight, each method's leaders marked.")
    return rec


def _kmeans_clusters(net, k, cfg, seed):
    """Cluster labels for the picture: k-means on agent positions (scikit-learn, fixed seed)."""
    try:
        from sklearn.cluster import KMeans

        opts = (cfg.get("methods") or {}).get("kmeans") or {}
        n_init = int(opts.get("n_init", 10))
        km = KMeans(n_clusters=k, n_init=n_init, random_state=np.random.default_rng(seed).integers(2**31 - 1))
        return km.fit_predict(net.positions)
    except Exception:
        return None


def feasible_summary(results, *, model):
    """The fraction of runs of ``model`` whose limit is feasible per (method, k), in the long
    format of ``summarize`` (metric ``"feasible"``; interval: the 95% Wilson score interval)."""
    import pandas as pd

    rows = []
    sel = results[(results["model"] == model) & results["feasible"].notna()]
    z = 1.959963984540054
    for (method, k), g in sel.groupby(["method", "k"], sort=True):
        n = len(g)
        p = float(g["feasible"].astype(bool).mean())
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        rows.append({"method": method, "model": model, "k": int(k), "metric": "feasible", "n": n,
                     "n_failed": 0, "mean": p, "median": p, "min": p, "max": p, "spread": 0.0,
                     "std": np.nan, "ci_low": centre - half, "ci_high": centre + half,
                     "ci_half": half})
    return pd.DataFrame(rows, columns=["method", "model", "k", "metric", "n", "n_failed", "mean",
                                       "median", "min", "max", "spread", "std", "ci_low",
                                       "ci_high", "ci_half"])


def build_body_figures(results, out_dir, *, formats=("png", "svg"), roles=None):
    """The figures of robots with bodies from a run holding the model that plays ``bodies``
    (``physical``; and, for the left panel of ``bodies_time``, the one that plays ``limits`` on the
    same networks and leaders); a list of :class:`FigureRecord` (empty when the data has no rows of
    the bodies' model). ``roles`` as in :func:`build_figures`."""
    out_dir = Path(out_dir)
    roles = resolve_roles(roles)
    body, points = roles["bodies"], roles["limits"]
    if body is None or not len(results) or body.model not in set(results["model"]):
        return []
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarize(results, metrics=("time", "residual_error"))
    present = set(results["method"])
    methods = [m for m in plot.METHOD_LABELS if m in present] + sorted(present - set(plot.METHOD_LABELS))
    records = []
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.4), dpi=110, layout="constrained")
    left, right = fig.subplots(1, 2, sharey=True)
    name = points.model if points is not None else "none"
    if points is not None and points.model in set(results["model"]):
        plot.plot_metric_vs_k(summarize(role_rows(results, points), metrics=(points.time,)), points.time,
                              methods, model=points.model, ax=left, title=f"Points ({name}): convergence time")
    else:
        left.set_title(f"Points ({name}): not in the data")
    time = body.time.replace("_", " ")
    plot.plot_metric_vs_k(summarize(role_rows(results, body), metrics=(body.time,)), body.time, methods,
                          model=body.model, ax=right, title=f"Bodies ({body.model}): {time}")
    right.yaxis.set_tick_params(labelleft=True)
    records.append(FigureRecord(
        name="bodies_time", files=_save(fig, out_dir, "bodies_time", formats),
        caption="Same networks and leaders: the speed-limited points' convergence time (left) and "
                "the e-puck2 bodies' settle time, the first time after which no robot moves more than "
                "1 mm over the next second (right). Mean with a 95% t-interval band over the runs that "
                "converged or settled (the others are counted in the tables)."))
    fig, ax = _new_figure((7.2, 4.8))
    plot.plot_metric_vs_k(summary, "residual_error", methods, model=body.model, ax=ax, logy=True,
                          title="Bodies: distance from the ideal limit at rest")
    records.append(FigureRecord(
        name="bodies_residual", files=_save(fig, out_dir, "bodies_residual", formats),
        caption="Residual error of the bodies at the end of the run: the paper's per-axis norm "
                "(the larger of the x and y 2-norms over the followers) of the distance from the "
                "ideal limit state, m (log scale). Mean with a 95% t-interval band."))
    feas = feasible_summary(results, model=body.model)
    fig, ax = _new_figure((7.2, 4.8))
    plot.plot_metric_vs_k(feas, "feasible", methods, model=body.model, ax=ax,
                          title="Limit state reachable with bodies")
    ax.set_ylim(-0.05, 1.05)
    if ax.get_legend() is not None:
        ax.get_legend().set_title("fraction, 95% Wilson interval band", prop={"size": 8})
    records.append(FigureRecord(
        name="bodies_feasible", files=_save(fig, out_dir, "bodies_feasible", formats),
        caption="Fraction of runs whose limit state is feasible (no two limit positions closer than "
                "two body radii, 74 mm), with the 95% Wilson interval."))
    return records


def build_claim_figures(claims, out_dir, *, formats=("png", "svg")):
    """One figure per claim with an evaluable part, ``effect_claim<n>``: each part's comparisons
    (ratio of means against k) with the part's simultaneous band (:func:`plot.plot_effect_band`);
    a list of :class:`FigureRecord`."""
    from matplotlib.figure import Figure

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    records = []
    for c in claims:
        parts = [p for p in c.parts if p.effects]
        if not parts:
            continue
        fig = Figure(figsize=(5.2 * len(parts) + 0.6, 5.0), dpi=110, layout="constrained")
        axes = fig.subplots(1, len(parts), squeeze=False)[0]
        for ax, p in zip(axes, parts):
            ylabel = "ratio of mean deviations" if p.band.get("kind") == "spread" else "ratio of means"
            plot.plot_effect_band(p.effects, ax=ax, lines=p.band.get("lines", (1.0,)),
                                  title=_wrap(f"{p.name}: {p.status}", 48), ylabel=ylabel)
        name = f"effect_claim{c.number}"
        records.append(FigureRecord(
            name=name, files=_save(fig, out_dir, name, formats),
            caption=(f"Claim {c.number}: each comparison's ratio of means (a / b; lower is faster for times, "
                     "higher is better for rates) against k, with the part's 95% simultaneous band over all its "
                     "comparisons and k (shaded); dashed, the thresholds the claim reads. Where a band leaves "
                     "the plot it is unbounded or wider than shown.")))
    return records
