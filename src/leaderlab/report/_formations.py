"""The report's section on the formation task ("With bodies, keeping the shape"): do the paper's
physical-limit claims (1 to 3) survive when the swarm keeps its shape, for points and for bodies?

The data is a run of the formation task (``paper-formations``: the initial layout, spread for
bodies, moved 5 m; :mod:`leaderlab.dynamics._formation`), where every model runs on the same
networks and leaders. Each claim is checked by :func:`leaderlab.report._claims.evaluate_claims`
itself, once per model of the run, with that model playing "with physical limits" and its
Definition 1 time (the formation's goal is reachable by bodies, so no settle time is needed; a
run that did not converge counts as not converged). The verdict compares the points' model of
the ``limits`` role (``saturated``) with the bodies' of the ``bodies`` role (``physical`` with
avoidance in ``paper-formations``), on the same cells, with the paired rules.
"""

import math

import numpy as np

from .._paper import LIMIT_CLAIMS
from .._roles import Role, resolve_roles
from ..dynamics._formation import CLEARANCE
from ..experiments._summaries import summarize
from . import plot
from ._bodies import _fmt, _limits_text, _verdict, readings_blocks, readings_rows
from ._claims import evaluate_claims
from ._decisions import ks_text
from ._figures import FigureRecord, _new_figure, _save

__all__ = ["formation_claims", "formation_blocks", "build_formation_figures"]


def _models(results):
    present = list(dict.fromkeys(results["model"])) if len(results) else []
    order = ["saturated", "epuck2", "physical", "physical_avoid"]
    return [m for m in order if m in present] + [m for m in present if m not in order]


def formation_claims(results, *, ks=None):
    """``{model: {number: Claim}}``: claims 1 to 3 with each model of ``results`` playing "with
    physical limits" by its Definition 1 time (the roles without limits played by nobody)."""
    only = dict.fromkeys(resolve_roles(None))
    out = {}
    for model in _models(results):
        claims = evaluate_claims(results, ks=ks, numbers=LIMIT_CLAIMS,
                                 roles={**only, "limits": Role("limits", model)})
        out[model] = {c.number: c for c in claims}
    return out


def _methods(results):
    present = set(results["method"])
    return [m for m in plot.METHOD_LABELS if m in present] + sorted(present - set(plot.METHOD_LABELS))


def build_formation_figures(results, out_dir, *, formats=("png", "svg")):
    """Figures of a formation run: each model's convergence time against k (one panel per model,
    same networks and leaders) and the bodies' contacts against k; [] without rows."""
    if results is None or not len(results):
        return []
    models = _models(results)
    methods = _methods(results)
    summary = summarize(results, metrics=("time",))
    from matplotlib.figure import Figure

    fig = Figure(figsize=(4.2 * len(models) + 1.6, 4.4), dpi=110, layout="constrained")
    # Own y-ranges: the bodies' times run 6-9 s above the points', whose 1% differences a shared
    # axis flattens.
    axes = np.atleast_1d(fig.subplots(1, len(models)))
    for ax, model in zip(axes, models):
        plot.plot_metric_vs_k(summary, "time", methods, model=model, ax=ax, title=f"{model}: time to the goal")
        if ax is not axes[-1] and ax.get_legend() is not None:
            ax.get_legend().remove()
    records = [FigureRecord(
        name="formation_time", files=_save(fig, out_dir, "formation_time", formats),
        caption="The formation task, same networks and leaders: convergence "
                "time (Definition 1 to the formation at the goal) against k for the speed-limited points, the "
                "e-puck2 points and the e-puck2 bodies. Mean with a 95% t-interval band over the runs that "
                "converged (the others are counted in the table).")]
    bodies = [m for m in models if "contacts" in results and results.loc[results["model"] == m, "contacts"].notna().any()]
    if bodies:
        fig, ax = _new_figure((7.2, 4.8))
        rows = results[results["model"].isin(bodies)]
        cs = summarize(rows.assign(contacts=rows["contacts"].astype(float)), metrics=("contacts",))
        for model, style in zip(bodies, ("-", "--", ":", "-.")):
            drawn = plot.plot_metric_vs_k(cs, "contacts", methods, model=model, ax=ax, band=False)
            for line, _ in drawn.values():
                line.set_linestyle(style)
                line.set_label(f"{line.get_label()} ({model})")
        if ax.get_legend() is not None:
            ax.get_legend().remove()
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
        ax.set_title("Bodies: pairs of robots ever in contact on the way")
        records.append(FigureRecord(
            name="formation_contacts", files=_save(fig, out_dir, "formation_contacts", formats),
            caption="The formation task with bodies: mean number of pairs of robots that touched during the run, "
                    "against k, " + " and ".join(f"`{m}`" for m in bodies) + " (line styles in that order)."))
    return records


def formation_blocks(results, figures, *, roles=None, rendezvous=None, claims=None):
    """The blocks of the section (see :mod:`leaderlab.report._report`); ``roles`` the formation
    run's (its ``[report.roles]``: ``limits`` the points, ``bodies`` the bodies), ``rendezvous``
    the rows of the rendezvous bodies study for the comparison, or None; ``claims``
    :func:`formation_claims` of ``results`` when already evaluated."""
    if results is None or not len(results):
        return []
    roles = resolve_roles(roles)
    models = _models(results)
    points = roles["limits"].model if roles["limits"] is not None else models[0]
    body = roles["bodies"].model if roles["bodies"] is not None else models[-1]
    B = [("h", 2, "With bodies, keeping the shape: the formation task")]
    reps = results["repetition"].nunique()
    ks = sorted(int(k) for k in results["k"].unique())
    task = results.attrs.get("formation") or {}
    shape = task.get("shape") or "given offsets"
    shift = task.get("shift")
    moved = (f"translated by ({shift[0]:g}, {shift[1]:g}) m" if shift else "in place") + (
        f" and rotated {task['rotation']:g} rad" if task.get("rotation") else "")
    B.append(("p", (
        f"The paper's task with its shape kept: the formation (`{shape}`; a layout is first spread so that no two "
        f"robots are closer than {CLEARANCE:g} m) {moved} is the goal; the leaders stand at it; the followers start "
        f"at the layout and run the protocol on x - d (offsets d), whose rate is the paper's lambda_min(L_FF) and "
        f"whose limit is the formation at the goal. {reps} networks, k = {ks_text(ks)}, "
        f"{results['method'].nunique()} methods, the same networks and leaders for every model; the time is "
        "Definition 1's, to the goal, with the paper's error.")))
    table = []
    for model in models:
        g = results[results["model"] == model]
        conv = g["converged"].astype(bool)
        t = g["time"].astype(float)
        c = g["contacts"].astype(float) if "contacts" in g else None
        table.append([f"`{model}`", str(len(g)), f"{conv.mean():.0%}", _fmt(float(t[conv].mean()) if conv.any() else math.nan),
                      "-" if c is None or c.isna().all() else _fmt(float(c.mean())),
                      "-" if "leader_displacement" not in g or g["leader_displacement"].isna().all()
                      else _fmt(float(g["leader_displacement"].astype(float).max()))])
    B.append(("table", ["model", "runs", "converged", "mean time (s)", "mean contact pairs",
                        "largest leader displacement (m)"], table))
    if rendezvous is not None and len(rendezvous) and "feasible" in rendezvous:
        rv = rendezvous[rendezvous["model"] == "physical"] if "physical" in set(rendezvous["model"]) else rendezvous
        B.append(("p", (
            f"Beside it, the rendezvous (no offsets) study of the section \"With bodies\": of its {len(rv)} body runs "
            f"{int(rv['feasible'].astype(bool).sum())} had a limit bodies can hold and "
            f"{int(rv['converged'].astype(bool).sum())} met Definition 1. That is why formations are needed: "
            "without them the paper's limit is not a place bodies can be.")))
    claims = formation_claims(results) if claims is None else claims
    rows, said, readings = [], [], []
    for n in LIMIT_CLAIMS:
        pc, bc = claims.get(points, {}).get(n), claims.get(body, {}).get(n)
        if pc is None and bc is None:
            continue
        text = (bc or pc).text
        rows.append([str(n), text, *[_limits_text(claims[m].get(n)) for m in models], _verdict(pc, bc)])
        readings += readings_rows(n, [(m, claims[m].get(n)) for m in models])
        said.append(f"claim {n}: {_verdict(pc, bc)}")
    B.append(("h", 3, "The paper's physical-limit claims, points against bodies, keeping the shape"))
    B.append(("p", "Each claim checked by the same paired rules as the other claims (`evaluate_claims`), with one "
                   "model at a time playing \"with physical limits\" by its convergence time; the verdict compares "
                   f"`{points}` (points) with `{body}` (bodies)."))
    B.append(("table", ["#", "claim", *[f"`{m}`" for m in models], f"verdict ({points} against {body})"], rows))
    B += readings_blocks(readings)
    c1p, c1b = claims.get(points, {}).get(1), claims.get(body, {}).get(1)
    if c1p is not None and c1b is not None:
        B.append(("p", (
            f"**Does k-means still have the best convergence time when the swarm keeps its shape? Points "
            f"(`{points}`): {_limits_text(c1p)}. Bodies (`{body}`): {_limits_text(c1b)}.** "
            + ("; ".join(said) + ".").capitalize())))
    for rec in figures:
        if rec.name.startswith("formation_"):
            B.append(("fig", rec))
    return B
