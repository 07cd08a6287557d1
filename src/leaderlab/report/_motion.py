"""The report's section "Leaders that move, robots with inertia": do the paper's claims survive
the two settings its Conclusion left open?

The claims are checked by :func:`leaderlab.report._claims.evaluate_claims` itself, with its
paired rules, once per setting on the same networks and leaders (the ``beyond-paper-motion``
preset), each setting binding the two roles of the paper's experiment to its own models:

- static (the paper's): ``no_limits = euler``, ``limits = saturated``;
- moving leaders (5 cm/s, one direction): ``euler_moving`` and ``saturated_moving``, their time
  Definition 1 against the tracking target ``x_F*(t) - h v``;
- inertia: ``double_integrator`` (no speed limit) and ``saturated_inertia`` (the speed limit
  with an acceleration bound).

A setting whose models are absent from the data is left out. Beside the claims: each method's
lag behind the moving leaders (``lag_max``, measured from the runs) and its time against k
(:func:`motion_figures`).
"""

import math

import numpy as np

from ._claims import evaluate_claims

__all__ = ["SETTINGS", "motion_claims", "motion_figures", "motion_blocks", "plot_by_k"]

#: Setting -> (description, {role: model label}).
SETTINGS = {
    "static": ("the paper's static leaders", {"no_limits": "euler", "limits": "saturated"}),
    "moving": ("leaders moving at 5 cm/s", {"no_limits": "euler_moving", "limits": "saturated_moving"}),
    "inertia": ("followers with inertia", {"no_limits": "double_integrator", "limits": "saturated_inertia"}),
}

_CLAIMS = (1, 2, 3, 4, 5)


def _present(results):
    return set(results["model"]) if len(results) else set()


def motion_claims(results, *, ks=None):
    """``{setting: [Claim, ...]}`` for the settings of :data:`SETTINGS` whose two models are in
    ``results``, claims 1 to 5 by the paired rules (:func:`evaluate_claims`)."""
    present = _present(results)
    out = {}
    for name, (_, roles) in SETTINGS.items():
        if not set(roles.values()) <= present:
            continue
        out[name] = evaluate_claims(results, ks=ks, numbers=_CLAIMS, roles=dict(roles))
    return out


def _by_k(results, model, column):
    """Mean of ``column`` per (method, k) over the model's converged rows: {method: (ks, means)}."""
    rows = results[results["model"] == model]
    out = {}
    for method, g in rows.groupby("method", sort=True):
        v = g.assign(val=g[column].astype(float))
        v = v[np.isfinite(v["val"])]
        m = v.groupby("k")["val"].mean()
        out[method] = (m.index.to_numpy(), m.to_numpy())
    return out


def plot_by_k(summary, *, ax=None, ylabel="", title=""):
    """One line per method of ``summary`` (``{method: (ks, values)}``) against k; returns the
    lines drawn."""
    if ax is None:
        import matplotlib.pyplot as plt

        ax = plt.gca()
    lines = []
    for method, (ks, vals) in summary.items():
        (line,) = ax.plot(ks, vals, marker="o", ms=3, label=method)
        lines.append(line)
    ax.set_xlabel("k (number of leaders)")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    return lines


_FIGURES = (
    ("motion_lag_time", "Leaders moving at 5 cm/s: each method's largest lag behind them and its tracking "
     "time against k, means over the networks (converged runs).", (
         ("euler_moving", "lag_max", "largest lag (m)", "lag behind leaders at 5 cm/s"),
         ("euler_moving", "time", "tracking time (s)", "moving leaders, no limits (euler)"),
         ("saturated_moving", "time", "tracking time (s)", "moving leaders, speed limit (saturated)"))),
    ("inertia_time", "Followers with inertia: each method's convergence time against k (double integrator, "
     "k_p = 1, k_d = 8; speed-limited robots with an acceleration bound) and lambda_min(L_FF) with the "
     "critical value (dashed) above which better leaders no longer speed up the double integrator.", (
         ("double_integrator", "time", "convergence time (s)", "inertia (double integrator)"),
         ("double_integrator", "lambda_min", "lambda_min(L_FF) (1/s)", "the leaders' first-order rate"),
         ("saturated_inertia", "time", "convergence time (s)", "speed limit and acceleration bound"))),
)


def motion_figures(results, out_dir, *, formats=("png",)):
    """The figures ``motion_lag_time`` (moving leaders: each method's lag, ``lag_max`` measured
    from the runs, and its tracking time against k) and ``inertia_time`` (the double integrator's
    and the acceleration-bounded robots' times, and lambda_min against the critical value), means
    over the networks. Returns a list of :class:`~leaderlab.report._figures.FigureRecord`,
    without the figures whose models the data lacks."""
    from matplotlib.figure import Figure

    from ._figures import FigureRecord, _save

    present = _present(results)
    records = []
    for name, caption, panels in _FIGURES:
        panels = [p for p in panels if p[0] in present]
        if not panels:
            continue
        fig = Figure(figsize=(4.6 * len(panels), 3.9), dpi=110, layout="constrained")
        axes = fig.subplots(1, len(panels), squeeze=False)[0]
        for ax, (model, col, lab, title) in zip(axes, panels):
            plot_by_k(_by_k(results, model, col), ax=ax, ylabel=lab, title=title)
            if col == "lambda_min" and "critical_lambda_min" in results:
                crit = results.loc[results["model"] == model, "critical_lambda_min"].astype(float)
                if crit.notna().any():
                    ax.axhline(float(crit.dropna().iloc[0]), ls="--", color="k", lw=1)
        # One legend for every panel, outside them: inside, it covered the lines of the last.
        handles, labels = axes[-1].get_legend_handles_labels()
        fig.legend(handles, labels, fontsize=7, loc="outside right upper")
        records.append(FigureRecord(name=name, caption=caption, files=_save(fig, out_dir, name, formats)))
    return records


def _fmt(x, digits=3):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}g}"


def motion_blocks(results, figures=(), *, claims=None):
    """The blocks (see :mod:`leaderlab.report._report`) of the section; [] without its models.
    ``claims``: :func:`motion_claims` of ``results`` when already evaluated (else evaluated here)."""
    claims = motion_claims(results) if claims is None else claims
    if not any(k != "static" for k in claims):
        return []
    B = [("h", 2, "Leaders that move, robots with inertia")]
    n_net = results["repetition"].nunique() if len(results) else 0
    B.append(("p", (
        f"The paper's networks ({n_net} of them), methods and readings, on the same networks and leaders "
        "in three settings: the paper's static leaders; every leader moving at 5 cm/s in one direction "
        "(the followers' time is Definition 1 against their steady tracking trajectory x_F*(t) - h v, "
        "h = L_FF^{-1} 1); and followers with inertia (the double integrator at k_p = 1, k_d = 8, whose "
        "critical lambda_min = 16 1/s lies inside the rates the methods reach, and the speed-limited "
        "robots with an acceleration bound of 0.5 m/s^2). Each claim is checked by the same paired "
        "rules as above, each setting's two models playing \"without\" and \"with physical limits\".")))
    header = ["#", "claim"] + [f"{SETTINGS[s][0]}" for s in claims]
    rows = []
    by_num = {s: {c.number: c for c in cs} for s, cs in claims.items()}
    for n in _CLAIMS:
        first = next((by_num[s][n] for s in claims if n in by_num[s]), None)
        if first is None:
            continue
        cells = [by_num[s][n].status if n in by_num[s] else "-" for s in claims]
        rows.append([str(n), first.text] + cells)
    B.append(("h", 3, "Which of the paper's claims survive"))
    B.append(("table", header, rows))
    k1 = [f"{SETTINGS[s][0]}: claim 1 {by_num[s][1].status} ({by_num[s][1].summary})"
          for s in claims if 1 in by_num[s]]
    B.append(("p", "**Does k-means still win?** " + " ".join(k1)))
    readings = [[SETTINGS[s][0], part.name, part.status, part.sentence, part.power or "(decided at every k)"]
                for s in claims if 1 in by_num[s] for part in by_num[s][1].parts if part.status != "not evaluable"]
    if readings:
        B.append(("p", "Where claim 1's verdicts come from, and how many networks would decide the cells left "
                       "undecided (the observed effects and spreads taken as true, 80% power at the band's "
                       "level): undecided here means these networks cannot settle it, not that it is false."))
        B.append(("table", ["setting", "part", "status", "the 95% band, by k", "networks that would decide the rest"],
                  readings))
    # The lag per method: the objective and the measurement side by side.
    present = _present(results)
    if "euler_moving" in present:
        lag = results[results["model"] == "euler_moving"]
        table = []
        for method, g in lag.groupby("method", sort=True):
            table.append([method, _fmt(float(g["lag_max"].astype(float).mean())),
                          _fmt(float(g["lag_mean"].astype(float).mean())),
                          _fmt(float(g["time"].astype(float).replace(np.inf, np.nan).mean()))])
        B.append(("h", 3, "The lag behind leaders at 5 cm/s, by method (every k)"))
        B.append(("table", ["method", "mean largest lag (m)", "mean lag (m)", "mean tracking time (s)"], table))
    for rec in figures:
        B.append(("fig", rec))
    return B
