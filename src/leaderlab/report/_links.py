"""The section "Changing links" (issue 23): the paper's claims under each link setting by the
paired rules (the same engine, with the setting's models playing the roles), which claims
survive, how often each method's leaders lose a follower, how often the final network was
predicted, and the figure of the rate lambda_min(L_FF(t)) over time for one network.

A setting is a pair of model labels of the results, ``(no_limits, limits)``: ``static``
(``euler``, ``saturated``), ``links`` (``euler_links``, ``saturated_links``) and ``hysteresis``
(``euler_hysteresis``, ``saturated_hysteresis``), as the ``links`` presets name them.
"""

import numpy as np

from ._claims import evaluate_claims

__all__ = ["SETTINGS", "links_claims", "lost_share", "prediction_share", "links_section",
           "rate_over_time", "plot_rate_over_time"]

SETTINGS = {
    "static links": ("euler", "saturated"),
    "links follow the robots": ("euler_links", "saturated_links"),
    "with hysteresis 0.3 m": ("euler_hysteresis", "saturated_hysteresis"),
}


def _present(results, labels):
    return all((results["model"] == m).any() for m in labels)


def links_claims(results, *, ks=None, settings=SETTINGS):
    """``{setting: [Claim]}``: :func:`evaluate_claims` with the setting's models as the roles
    (settings whose models have no rows are left out)."""
    out = {}
    for name, (free, limited) in settings.items():
        if _present(results, (free, limited)):
            out[name] = evaluate_claims(results, ks=ks, roles={"no_limits": free, "limits": limited})
    return out


def lost_share(results, *, settings=SETTINGS):
    """A table: per setting's model and method, the share of runs whose final network has a
    follower without a path to a leader (``lost_followers > 0``)."""
    import pandas as pd

    rows = []
    for name, labels in settings.items():
        for label in labels:
            sub = results[results["model"] == label]
            if sub.empty or "lost_followers" not in sub:
                continue
            lost = pd.to_numeric(sub["lost_followers"], errors="coerce").fillna(0) > 0
            for method, g in lost.groupby(sub["method"]):
                rows.append({"setting": name, "model": label, "method": method,
                             "runs": int(g.size), "lost_share": float(g.mean())})
    return pd.DataFrame(rows)


def prediction_share(results):
    """Per model with changing links: the share of runs whose final network is the one
    :func:`leaderlab.spectral._moving.predict_final_network` predicted."""
    if "prediction_right" not in results:
        return {}
    sub = results[results["prediction_right"].notna()]
    return {m: float(g["prediction_right"].astype(bool).mean()) for m, g in sub.groupby("model")}


def links_section(results, *, ks=None):
    """The section's Markdown lines: a table of the claims' paired statuses per setting, the
    share of runs that lose a follower, the prediction's hit rate."""
    claims = links_claims(results, ks=ks)
    if not claims:
        return []
    names = list(claims)
    lines = ["## Changing links", "",
             "The paper's claims decided by the same paired rules, with the links static (the "
             "paper's), following the robots (radius 3 m, relinked every step) and with a "
             "hysteresis of 0.3 m:", "",
             "| # | claim | " + " | ".join(names) + " |", "|---|---|" + "---|" * len(names)]
    first = claims[names[0]]
    for j, c in enumerate(first):
        cells = [f"**{claims[n][j].status}**: {claims[n][j].summary}" for n in names]
        lines.append(f"| {c.number} | {c.text} | " + " | ".join(cells) + " |")
    lost = lost_share(results)
    if not lost.empty:
        lines += ["", "Share of runs whose final network has a follower cut off from every leader:", "",
                  "| model | " + " | ".join(sorted(lost["method"].unique())) + " |",
                  "|---|" + "---|" * lost["method"].nunique()]
        for model, g in lost.groupby("model", sort=False):
            share = dict(zip(g["method"], g["lost_share"]))
            lines.append(f"| {model} | " + " | ".join(f"{100 * share.get(m, np.nan):.1f}%"
                                                       for m in sorted(lost["method"].unique())) + " |")
    pred = prediction_share(results)
    if pred:
        lines += ["", "The final network predicted by iterating the static limit and relinking was "
                  "right in: " + ", ".join(f"{m} {100 * v:.1f}%" for m, v in pred.items()) + " of runs."]
    return lines + [""]


def rate_over_time(net, leader_sets, *, model="saturated", **options):
    """``{label: (times, rates)}``: lambda_min(L_FF(t)) as sampled along a run with changing
    links, for each ``{label: leaders}`` (``options`` go to :func:`simulate`, e.g. ``radius``)."""
    from ..dynamics._simulate import simulate

    options.setdefault("radius", 3.0)
    out = {}
    for label, leaders in leader_sets.items():
        r = simulate(net, leaders, model=model, **options)
        links = r.info.get("links", {})
        out[label] = (np.asarray(links.get("times", [0.0])), np.asarray(links.get("rates", [r.rate])))
    return out


def plot_rate_over_time(series, *, ax=None):
    """Step lines of each series ``{label: (times, rates)}`` (from :func:`rate_over_time`);
    returns the lines drawn."""
    import matplotlib.pyplot as plt

    if ax is None:
        ax = plt.gca()
    lines = []
    for label, (t, r) in series.items():
        (line,) = ax.step(t, r, where="post", label=label)
        lines.append(line)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("lambda_min(L_FF(t)) (1/s)")
    ax.legend(fontsize="small")
    return lines
