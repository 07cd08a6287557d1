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

__all__ = ["SETTINGS", "links_claims", "lost_share", "prediction_share", "links_blocks",
           "links_figure", "rate_over_time", "plot_rate_over_time"]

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


def links_blocks(results, *, ks=None, run_info=None, out_dir=None, formats=("png", "svg")):
    """The section's blocks (as :func:`leaderlab.report._report.render_markdown` takes them): a
    table of the claims' paired statuses per setting, the share of runs that lose a follower,
    the prediction's hit rate and, given ``out_dir`` and the run's ``run_info`` (its config
    redraws the network), the figure of :func:`links_figure`; [] when ``results`` hold no run
    with changing links."""
    claims = links_claims(results, ks=ks)
    if len(claims) < 2:
        # Only the static setting: not a study of changing links.
        return []
    names = list(claims)
    blocks = [("h", 2, "Changing links"),
              ("p", "The paper's claims decided by the same paired rules on the same networks and "
                    "leaders, with the links static (the paper's), following the robots (radius 3 m, "
                    "relinked every step) and with a hysteresis of 0.3 m (a link breaks beyond 3.3 m); "
                    "in each setting euler plays the model without limits and saturated the one with "
                    "limits. A run whose followers are cut off from every leader for good did not "
                    "converge (status disconnected).")]
    first = claims[names[0]]
    rows = [[str(c.number), c.text] + [f"**{claims[n][j].status}**: {claims[n][j].summary}" for n in names]
            for j, c in enumerate(first)]
    blocks.append(("table", ["#", "claim", *names], rows))
    lost = lost_share(results)
    if not lost.empty:
        methods = sorted(lost["method"].unique())
        rows = []
        for model, g in lost.groupby("model", sort=False):
            share = dict(zip(g["method"], g["lost_share"]))
            runs = int(g["runs"].sum())
            rows.append([model, str(runs)] + [f"{100 * share[m]:.1f}%" if m in share else "-" for m in methods])
        blocks += [("p", "Share of runs whose final network has a follower cut off from every leader "
                         "(lost_followers > 0):"), ("table", ["model", "runs", *methods], rows)]
    pred = prediction_share(results)
    if pred:
        blocks.append(("p", "The final network predicted from the initial one (iterate the static limit "
                            "and relink until the links stop changing) was the run's final network in: "
                       + ", ".join(f"{m} {100 * v:.1f}%" for m, v in pred.items()) + " of runs."))
    if out_dir is not None:
        blocks.append(("fig", links_figure(results, run_info, out_dir, formats)))
    return blocks


def links_figure(results, run_info, out_dir, formats=("png", "svg"), *, model="saturated_links"):
    """The figure ``links_rate``: lambda_min(L_FF(t)) along the run of repetition 0's network
    (redrawn from ``run_info``'s config) with each method's leaders for k = 5 (else the middle
    k), the links following the robots as ``model``'s runs had them (re-simulated: the database
    keeps no rate samples). A :class:`~leaderlab.report._figures.FigureRecord`."""
    import json

    from ._figures import FigureRecord, _new_figure, _save, redraw_network

    rec = FigureRecord(name="links_rate", caption="")
    cfg = (run_info or {}).get("config") or {}
    spec = (cfg.get("models") or {}).get(model)
    rows = results[results["model"] == model]
    if not cfg.get("network") or spec is None or rows.empty:
        rec.skipped = f"no network configuration or no {model} rows in the run"
        return rec
    rows = rows[rows["repetition"] == rows["repetition"].min()]
    try:
        k, rows, seed, net = redraw_network(cfg, rows)
    except Exception as exc:  # the picture is optional: say why it is missing
        rec.skipped = f"could not redraw the network: {exc}"
        return rec
    options = {o: spec[o] for o in ("link_radius", "hysteresis", "relink_every", "link_seed") if o in spec}
    for o in ("dt", "error", "max_steps", "criterion"):
        if cfg.get(o) is not None:
            options[o] = cfg[o]
    leaders = {m: json.loads(g["leaders"].iloc[0]) for m, g in rows.groupby("method")}
    series = rate_over_time(net, leaders, model=spec.get("model", "saturated"), **options)
    fig, ax = _new_figure()
    plot_rate_over_time(series, ax=ax)
    ax.set_title(f"Rate over time, links following the robots ({model}), network seed {seed}, k = {k}")
    rec.files = _save(fig, out_dir, "links_rate", formats)
    rec.caption = (f"lambda_min(L_FF(t)) of the network as it changes along the run ({model}: radius "
                   f"{options.get('link_radius')} m, hysteresis {options.get('hysteresis', 0.0)} m), repetition "
                   f"{int(rows['repetition'].iloc[0])}'s network, each method's leaders for k = {k}; a step "
                   "at every sample (t = 0, the first change, a log-spaced time grid of 20 samples a decade from 1 ms "
                   "where the links differ from the last sample, and the final network).")
    return rec


def rate_over_time(net, leader_sets, *, model="saturated", **options):
    """``{label: (times, rates)}``: lambda_min(L_FF(t)) as sampled along a run with changing
    links, for each ``{label: leaders}`` (``options`` go to :func:`simulate`, e.g. ``link_radius``)."""
    from ..dynamics._simulate import simulate

    options.setdefault("link_radius", 3.0)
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
