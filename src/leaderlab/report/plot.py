"""Plots of leader-selection results, networks and swarms.

Every function draws on ``ax`` (a new figure's axes when None), never computes a statistic, never
calls ``plt.show()``, and returns what it drew. Statistics come from
``leaderlab.experiments.summarize`` (long format: ``method, model, k, metric, mean, ci_low,
ci_high, spread, ...``).

Units: convergence time in s, convergence rate (smallest eigenvalue of the grounded Laplacian)
in 1/s, positions in m, k is the number of leaders.
"""

import numpy as np

from .._paper import HUGE_RANDOM_SAMPLES

__all__ = [
    "METHOD_LABELS",
    "METRIC_LABELS",
    "method_color",
    "plot_metric_vs_k",
    "plot_spread_vs_k",
    "plot_selection_time",
    "plot_optimality_gap",
    "plot_effect_band",
    "plot_network",
    "plot_swarm",
]

METHOD_LABELS = {
    "random": "random",
    "max_degree": "max degree",
    "average_degree": "average degree",
    "kmeans": "k-means",
    "kmeans_max_degree": "k-means, max-degree leader",
    "agglomerative": "agglomerative",
    "spectral": "spectral",
    "huge_random": f"huge random ({HUGE_RANDOM_SAMPLES} draws)",
    "greedy": "choose k-leader (greedy)",
    "greedy_naive": "greedy (naive)",
    "exact_1d": "exact (path/ring)",
    "exhaustive": "exhaustive",
    "local_search": "local search",
    # Other readings of choose k-leader (appended, so the markers of the others do not move).
    "eigenvector_greedy": "eigenvector greedy (reading)",
    "top_single": "top single leaders (reading)",
}

METRIC_LABELS = {
    "time": "convergence time (s)",
    "rate": "convergence rate $\\lambda_{\\min}(L_{FF})$ (1/s)",
    "spread": "spread of convergence time, max - min (s)",
    "selection_seconds": "selection time (s)",
    "simulation_seconds": "simulation wall time (s)",
    "settle_time": "settle time: at rest to 1 mm per s (s)",
    "residual_error": "residual error at rest, per-axis norm (m)",
    "feasible": "fraction of runs whose limit is feasible",
}

K_LABEL = "k = number of leaders"

_ORDER = list(METHOD_LABELS)
_MARKERS = "osD^vP*Xh<>pd><"


_COLORS = {
    "random": "tab:blue", "max_degree": "tab:orange", "average_degree": "tab:green", "kmeans": "tab:red",
    "greedy": "tab:purple", "huge_random": "black", "kmeans_max_degree": "tab:brown",
    "agglomerative": "tab:pink", "spectral": "tab:cyan", "greedy_naive": "tab:olive",
    "local_search": "tab:gray", "exhaustive": "gold", "exact_1d": "navy",
    "eigenvector_greedy": "darkgoldenrod", "top_single": "deepskyblue",
}
_SPARE = ("darkgreen", "crimson", "teal", "sienna", "slateblue", "darkkhaki")


def method_color(method):
    """A fixed colour per method, so a method looks the same in every figure."""
    return _COLORS.get(method) or _SPARE[sum(map(ord, method)) % len(_SPARE)]


def _marker(method):
    i = _ORDER.index(method) if method in _ORDER else 0
    return _MARKERS[i % len(_MARKERS)]


# Methods whose curves coincide (greedy and huge random near the optimum) must stay apart
# without colour: each has its own line style, and hollow markers of its own size.
_LINESTYLES = ("-", "--", "-.", ":")


def _style(method, npoints=0):
    i = _ORDER.index(method) if method in _ORDER else sum(map(ord, method))
    style = {"marker": _marker(method), "linestyle": _LINESTYLES[i % len(_LINESTYLES)],
             "ms": 4.5 + 1.5 * (i % 3), "mfc": "none", "mew": 1.3, "color": method_color(method)}
    if npoints > 15:
        # A marker on each of 90 k hides the lines under them; about ten per line, staggered
        # between methods so that lines which coincide still show every marker.
        step = -(-npoints // 10)
        style["markevery"] = (i % step, step)
    return style


def _outside_legend(ax, **kwargs):
    """The legend beside the axes, never over the data (the layout engine makes room)."""
    return ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, **kwargs)


def _axes(ax):
    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(6.4, 4.4))
    return ax


def _select(summary, metric, model):
    s = summary[summary["metric"] == metric]
    if model is not None:
        s = s[s["model"] == model]
    elif s["model"].nunique() > 1:
        raise ValueError(f"summary holds models {sorted(s['model'].unique())}: pass model=")
    return s


def _methods(s, methods):
    present = list(dict.fromkeys(s["method"]))
    if methods is None:
        return sorted(present, key=lambda m: (_ORDER.index(m) if m in _ORDER else 99, m))
    return [m for m in methods if m in present]


def plot_metric_vs_k(summary, metric="time", methods=None, *, model=None, ax=None, band=True,
                     logy=False, title=None):
    """Mean ``metric`` against k, one line per method, with its 95% interval as a band.

    ``summary`` is a long-format summary (see module docstring); ``model`` selects the model when it
    holds several. Methods listed but absent are skipped. Returns ``{method: (line, band)}``
    (``band`` None when ``band=False`` or the interval is undefined).
    """
    ax = _axes(ax)
    s = _select(summary, metric, model)
    drawn = {}
    for m in _methods(s, methods):
        g = s[s["method"] == m].sort_values("k")
        g = g[g["n"] > 0]
        if g.empty:
            continue
        (line,) = ax.plot(g["k"], g["mean"], lw=1.6, label=METHOD_LABELS.get(m, m), **_style(m, len(g)))
        poly = None
        if band and np.isfinite(g["ci_low"]).any():
            poly = ax.fill_between(g["k"], g["ci_low"], g["ci_high"], color=method_color(m), alpha=0.18,
                                   lw=0)
        drawn[m] = (line, poly)
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    if logy:
        ax.set_yscale("log")
    if title:
        ax.set_title(title)
    if drawn:
        _outside_legend(ax, fontsize=8, title="mean, 95% t-interval band" if band else None, title_fontsize=8)
    ax.grid(True, alpha=0.3)
    _integer_ticks(ax)
    return drawn


def plot_spread_vs_k(summary, methods=None, *, model=None, metric="time", ax=None, title=None):
    """Spread (max - min) of convergence time against k, one line per method.

    Uses the ``metric`` rows of ``summary`` (a time: ``time``, or another time such as
    ``settle_time``). Returns ``{method: line}``.
    """
    ax = _axes(ax)
    s = _select(summary, metric, model)
    drawn = {}
    for m in _methods(s, methods):
        g = s[(s["method"] == m) & (s["n"] > 0)].sort_values("k")
        if g.empty:
            continue
        (line,) = ax.plot(g["k"], g["spread"], lw=1.6, label=METHOD_LABELS.get(m, m), **_style(m, len(g)))
        drawn[m] = line
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(METRIC_LABELS["spread"])
    if title:
        ax.set_title(title)
    if drawn:
        _outside_legend(ax, fontsize=8)
    ax.grid(True, alpha=0.3)
    _integer_ticks(ax)
    return drawn


def plot_selection_time(summary, methods=None, *, model=None, ax=None, title=None):
    """Mean wall time of leader selection against k (log scale), with 95% interval error bars.

    Uses the ``selection_seconds`` rows of ``summary``. A time is positive, but a t-interval
    from few repetitions can reach below 0, which a log axis cannot show: there the lower bar is
    left out (the upper bar and the mean are drawn). Returns ``{method: errorbar container}``.
    """
    ax = _axes(ax)
    s = summary[summary["metric"] == "selection_seconds"]
    if model is not None:
        s = s[s["model"] == model]
    drawn = {}
    for m in _methods(s, methods):
        g = s[(s["method"] == m) & (s["n"] > 0)].sort_values("k")
        if g.empty:
            continue
        half = g["ci_half"].fillna(0).to_numpy()
        mean = g["mean"].to_numpy()
        low = g["ci_low"].to_numpy()
        lower = np.where(np.isfinite(low) & (low > 0), half, 0.0)
        drawn[m] = ax.errorbar(g["k"], mean, yerr=[lower, half], lw=1.2, capsize=2, elinewidth=0.8,
                               label=METHOD_LABELS.get(m, m), **_style(m))
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(METRIC_LABELS["selection_seconds"])
    if drawn:
        ax.set_yscale("log")
        _outside_legend(ax, fontsize=8, title="mean, 95% t-interval\n(no lower bar where it\nreaches 0)",
                        title_fontsize=8)
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3, which="both")
    _integer_ticks(ax)
    return drawn


def plot_optimality_gap(gaps, methods=None, *, ax=None, band=True, title=None):
    """Mean gap to the best known leader set against k, one line per method, in percent.

    ``gaps`` is a gap summary (``leaderlab.experiments._optimality.summarize_gaps``: ``method, k,
    mean, ci_low, ci_high, proven``; gaps as fractions). The ks where every network's best set is
    the proven optimum are shaded. Returns ``{method: (line, band)}``; the shading, when drawn,
    is under the key ``"proven"``.
    """
    ax = _axes(ax)
    drawn = {}
    proven_ks = sorted(int(k) for k in gaps.loc[gaps["proven"].astype(bool), "k"].unique())
    if proven_ks:
        drawn["proven"] = ax.axvspan(proven_ks[0] - 0.5, proven_ks[-1] + 0.5, color="0.85", alpha=0.6, lw=0,
                                     label="optimum proven (exhaustive search)")
    present = list(dict.fromkeys(gaps["method"]))
    order = [m for m in (methods or sorted(present, key=lambda m: (_ORDER.index(m) if m in _ORDER else 99, m)))
             if m in present]
    for m in order:
        g = gaps[gaps["method"] == m].sort_values("k")
        (line,) = ax.plot(g["k"], 100 * g["mean"], lw=1.6, label=METHOD_LABELS.get(m, m), **_style(m, len(g)))
        poly = None
        if band and np.isfinite(g["ci_low"]).any():
            poly = ax.fill_between(g["k"], 100 * g["ci_low"], 100 * g["ci_high"], color=method_color(m),
                                   alpha=0.15, lw=0)
        drawn[m] = (line, poly)
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel("gap to the best known rate, 1 - rate / best (%)")
    ax.set_ylim(bottom=0)
    if title:
        ax.set_title(title)
    if order:
        _outside_legend(ax, fontsize=7, title="mean over networks, 95% t-interval band" if band else None,
                        title_fontsize=7)
    ax.grid(True, alpha=0.3)
    _integer_ticks(ax)
    return drawn


def plot_effect_band(effects, *, ax=None, lines=(1.0,), title=None, ylabel="ratio of means"):
    """Paired effects against k with their simultaneous band: one line per comparison.

    ``effects`` is a sequence of dicts (a part's ``effects``,
    :class:`leaderlab.report._decisions.Part`): ``k``, ``a``, ``b``, ``ratio`` (the ratio of
    means a / b) and ``band_low``, ``band_high`` (the band at that k; infinite ends are drawn to
    the axes' edge). ``lines`` are the thresholds the claim reads (dashed). The y range follows
    the estimates and the finite band ends. Returns ``{"a / b": (line, band)}``.
    """
    ax = _axes(ax)
    groups = {}
    for e in effects:
        groups.setdefault((e["a"], e["b"], e.get("kind", "value")), []).append(e)
    finite = [v for e in effects for v in (e["ratio"], e["band_low"], e["band_high"]) if np.isfinite(v)]
    est = [e["ratio"] for e in effects if np.isfinite(e["ratio"])]
    if est:
        lo, hi = min(finite + list(lines)), max(finite + list(lines))
        top = max(max(est), *lines) * 2.0
        hi = min(hi, top)
        pad = 0.05 * (hi - lo or 1.0)
        lo, hi = max(lo - pad, 0.0), hi + pad
    else:
        lo, hi = 0.0, 2.0
    drawn = {}
    palette = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
    for i, ((a, b, kind), rows) in enumerate(groups.items()):
        rows = sorted(rows, key=lambda e: e["k"])
        k = np.array([e["k"] for e in rows], dtype=float)
        r = np.array([e["ratio"] for e in rows], dtype=float)
        bl = np.clip(np.array([e["band_low"] for e in rows], dtype=float), lo, hi)
        bh = np.clip(np.array([e["band_high"] for e in rows], dtype=float), lo, hi)
        # One colour per comparison (several share a method), the marker of its second method.
        style = dict(_style(b, len(rows)), color=palette[i % len(palette)])
        (line,) = ax.plot(k, r, lw=1.5, label=f"{a} / {b}", **style)
        poly = ax.fill_between(k, bl, bh, color=style["color"], alpha=0.12, lw=0)
        drawn[f"{a} / {b}"] = (line, poly)
    for y in lines:
        ax.axhline(y, color="0.3", lw=1.0, ls="--", zorder=0)
    ax.set_ylim(lo, hi)
    ax.set_xlabel(K_LABEL)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10)
    if drawn:
        # Below the axes: panels side by side keep their width.
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7, frameon=False,
                  title="estimate, 95% simultaneous band (shaded)", title_fontsize=7)
    ax.grid(True, alpha=0.3)
    _integer_ticks(ax)
    return drawn


def _integer_ticks(ax):
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def plot_network(net, leaders_by_method=None, clusters=None, *, ax=None, title=None, max_width=3.0):
    """Agents, edges (line width proportional to weight) and each method's leaders.

    ``net`` needs positions (m). ``leaders_by_method`` maps a method name to leader ids; each
    method gets its own marker, drawn hollow and slightly larger per method so that shared leaders
    stay visible. ``clusters`` is an array of cluster labels per agent (e.g. the k-means clusters),
    used to colour the agents. Returns a dict with ``edges`` (LineCollection), ``agents``
    (PathCollection) and ``leaders`` ({method: PathCollection}).
    """
    from matplotlib.collections import LineCollection

    ax = _axes(ax)
    pos = net.positions
    if pos is None:
        raise ValueError("plot_network needs a network with positions")
    u, v, w = net.edges()
    w = np.asarray(w, dtype=float)
    widths = max_width * w / w.max() if w.size and w.max() > 0 else np.ones_like(w)
    segs = np.stack([pos[u], pos[v]], axis=1) if len(u) else np.zeros((0, 2, 2))
    edges = LineCollection(segs, linewidths=widths, colors="0.55", alpha=0.6, zorder=1)
    ax.add_collection(edges)
    if clusters is not None:
        import matplotlib

        labels = np.unique(np.asarray(clusters), return_inverse=True)[1]
        cmap = matplotlib.colormaps["Set2" if labels.max() < 8 else "tab20"]
        agents = ax.scatter(pos[:, 0], pos[:, 1], c=[cmap(i % cmap.N) for i in labels], s=26, edgecolors="0.2",
                            linewidths=0.4, zorder=2, label="agents (colour: k-means cluster)")
    else:
        agents = ax.scatter(pos[:, 0], pos[:, 1], c="0.3", s=14, zorder=2, label="agents")
    leaders = {}
    for i, (m, ids) in enumerate((leaders_by_method or {}).items()):
        ids = np.asarray(ids, dtype=int)
        leaders[m] = ax.scatter(pos[ids, 0], pos[ids, 1], s=70 + 45 * (i % 4), marker=_marker(m),
                                facecolors="none", edgecolors=[method_color(m)], linewidths=1.6,
                                zorder=3 + i, label=f"{METHOD_LABELS.get(m, m)} leaders")
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.autoscale_view()
    if title:
        ax.set_title(title)
    legend = ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0,
                       labelspacing=1.1, borderpad=0.8)
    # The markers on the map grow per method so that shared leaders stay visible; in the legend
    # they are one size, so that they do not overlap each other.
    for handle in legend.legend_handles:
        if hasattr(handle, "set_sizes"):
            handle.set_sizes([50])
    return {"edges": edges, "agents": agents, "leaders": leaders}


#: Leaders are marked by a star of this many points squared above their body or dot, so that
#: they stand out at any scale (a 74 mm disc is 3 px across in a 10 m view).
LEADER_MARK_SIZE = 150


def plot_swarm(positions, leaders, *, ax=None, edges=None, time=None, limits=None, radius=None,
               headings=None):
    """One frame of a swarm: followers as dots, leaders as red stars, optional edges and clock.

    ``positions`` is ``(n, 2)`` in m; ``edges`` an ``(m, 2)`` array of agent pairs; ``time`` in s is
    shown as text; ``limits`` is ``((xmin, xmax), (ymin, ymax))``. With ``radius`` (m) every robot
    is drawn as a disc of that true radius centred at ``positions`` (an EllipseCollection in data
    units: followers blue, leaders red), each leader marked by a gold star on top (a fixed size in
    points, visible at any zoom), and with ``headings`` (``(n,)`` rad) a line from its centre to
    its rim along its heading. Returns a dict ``followers``, ``leaders``, ``marks`` (the leaders'
    stars over their bodies, or None without bodies), ``edges`` (LineCollection or None),
    ``clock`` (Text or None), ``headings`` (LineCollection or None) for an animation to update.
    """
    from matplotlib.collections import EllipseCollection, LineCollection

    ax = _axes(ax)
    positions = np.asarray(positions, dtype=float)
    lead = np.zeros(len(positions), dtype=bool)
    lead[np.asarray(leaders, dtype=int)] = True
    lc = None
    if edges is not None and len(edges):
        e = np.asarray(edges, dtype=int)
        lc = LineCollection(positions[e], colors="0.75", linewidths=0.5, zorder=1)
        ax.add_collection(lc)
    heads = marks = None
    if radius is None:
        fol = ax.scatter(positions[~lead, 0], positions[~lead, 1], s=16, c="tab:blue", zorder=2,
                         label="followers")
        led = ax.scatter(positions[lead, 0], positions[lead, 1], s=110, marker="*", c="tab:red",
                         zorder=3, label="leaders (fixed)")
    else:
        d = 2.0 * float(radius)

        def discs(x, face, label, z):
            c = EllipseCollection(np.full(len(x), d), np.full(len(x), d), np.zeros(len(x)), units="xy",
                                  offsets=x, offset_transform=ax.transData, facecolors=face,
                                  edgecolors="0.15", linewidths=0.4, alpha=0.85, zorder=z, label=label)
            ax.add_collection(c)
            return c

        fol = discs(positions[~lead], "tab:blue", f"followers (bodies, radius {radius * 1000:g} mm)", 2)
        led = discs(positions[lead], "tab:red", "leaders (bodies)", 3)
        if headings is not None:
            heads = LineCollection(_heading_segments(positions, headings, radius), colors="white",
                                   linewidths=0.8, zorder=4)
            ax.add_collection(heads)
        marks = ax.scatter(positions[lead, 0], positions[lead, 1], s=LEADER_MARK_SIZE, marker="*",
                           c="gold", edgecolors="0.1", linewidths=0.6, zorder=5, label="leaders")
        ax.autoscale_view()
    clock = None
    if time is not None:
        clock = ax.text(0.02, 0.97, f"t = {time:.3f} s", transform=ax.transAxes, va="top", fontsize=10,
                        bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    if limits is not None:
        ax.set_xlim(*limits[0])
        ax.set_ylim(*limits[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    if radius is None:
        ax.legend(fontsize=8, loc="lower right")
    else:
        from matplotlib.lines import Line2D

        # Discs have no legend handler: proxies with the same colours.
        ax.legend(handles=[Line2D([], [], marker="o", ls="none", mfc=fol.get_facecolor()[0], mec="0.15",
                                  label=fol.get_label()),
                           Line2D([], [], marker="*", ls="none", mfc="gold", mec="0.1", ms=10,
                                  label="leaders")],
                  fontsize=8, loc="lower right")
    return {"followers": fol, "leaders": led, "marks": marks, "edges": lc, "clock": clock,
            "headings": heads}


def _heading_segments(centres, headings, radius):
    h = np.asarray(headings, dtype=float)
    tip = centres + radius * np.stack([np.cos(h), np.sin(h)], axis=1)
    return np.stack([centres, tip], axis=1)
