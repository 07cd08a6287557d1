"""The reproduction report: ``report.md`` and a self-contained ``report.html``.

The report is assembled once as a list of blocks (heading, paragraph, list, table, figure,
preformatted text) and rendered twice: Markdown (figures linked as files next to it) and HTML
(figures embedded as base64 ``data:`` URIs; no external URL, stylesheet or script).
"""

import base64
import html
import json
import math
import os
import platform
from pathlib import Path

import numpy as np

from .._paper import CHOOSE_K_LEADER_TEXT, FIGURE_KS, READING_CLAIMS, READINGS, ROLE_TEXT
from .._roles import resolve_roles
from ..experiments._summaries import CONFIDENCE, rank_methods, summarize, t_interval
from . import plot
from ._bodies import bodies_blocks, bodies_claims
from ._formations import build_formation_figures, formation_blocks, formation_claims
from ._motion import motion_blocks, motion_claims, motion_figures
from ._claims import (CLOSE_REL, HEADLINE_READING, HEADLINE_WHY, MUCH_SMALLER, SIMILAR_REL, SMALL_K,
                      claims_and_readings)
from ._decisions import (ALPHA, BAND_LEVEL, CONTRADICTED, FAILS, FAILS_AT, HOLDS, HOLDS_AT, MARGINS, MIXED,
                         NOT_EVALUABLE, STATUSES, SUPPORTED, UNDECIDED, networks_text)
from ._figures import build_body_figures, build_claim_figures, build_figures
from ._links import links_blocks
from ._rows import rate_model

#: Runs with fewer networks than this (the paper's smallest number of repetitions) are previews.
PREVIEW_BELOW = 30

__all__ = ["build_report", "write_report", "render_markdown", "render_html"]


def _fmt(x, digits=4):
    if x is None:
        return "-"
    try:
        x = float(x)
    except (TypeError, ValueError):
        return str(x)
    if math.isnan(x):
        return "-"
    if math.isinf(x):
        return "inf"
    if x == 0:
        return "0"
    return f"{x:.{digits}g}"


def _pm(mean, half, n=None):
    s = _fmt(mean)
    if half is not None and not (isinstance(half, float) and math.isnan(half)):
        s += f" ± {_fmt(half, 2)}"
    if n is not None:
        s += f" (n={n})"
    return s


def _flatten(d, prefix=""):
    out = []
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out += _flatten(value, name + ".")
        else:
            out.append((name, json.dumps(value) if not isinstance(value, str) else value))
    return out


def _ks_text(ks):
    ks = sorted(ks)
    if ks and ks == list(range(ks[0], ks[-1] + 1)) and len(ks) > 2:
        return f"{ks[0]}..{ks[-1]}"
    return ", ".join(map(str, ks))


def _bodies_of(results, bodies, roles):
    """The bodies run: ``bodies``, else ``results`` when it holds the bodies' model, else None."""
    if bodies is None and roles["bodies"] is not None and len(results) \
            and roles["bodies"].model in set(results["model"]):
        return results
    return bodies


def build_report(results, out_dir, *, run_info=None, formats=("png", "svg"), title=None, network=True,
                 optimality=None, bodies=None, roles=None, formations=None, formation_roles=None, motion=None):
    """Compute everything and return ``(blocks, figures)`` for :func:`render_markdown`/``render_html``.

    Writes the figure files into ``out_dir`` (via :func:`leaderlab.report._figures.build_figures`).
    ``optimality`` is the database's optimality table, for the distance from the optimum.
    ``bodies``: the results of a run with the model that plays ``bodies`` (``physical``, e.g. the
    ``paper-bodies`` preset) for the section "With bodies"; default: ``results`` itself when it
    holds that model. ``roles``: which model plays each role and which observable is its time,
    over the paper's bindings (:func:`leaderlab._roles.resolve_roles`). ``formations``: the
    results of a formation-task run (``paper-formations``) for the section "With bodies, keeping
    the shape", read with ``formation_roles`` (that run's own, :mod:`leaderlab.report._formations`).
    """
    built = _build(results, out_dir, run_info=run_info, formats=formats, title=title, network=network,
                   optimality=optimality, bodies=bodies, roles=roles, formations=formations,
                   formation_roles=formation_roles, motion=motion)
    return built["blocks"], built["figures"]


def _networks(results):
    if not len(results):
        return 0
    return int(results[["repetition", "network_seed"]].drop_duplicates().shape[0]) \
        if "network_seed" in results else int(results["repetition"].nunique())


def _claim_list(numbers):
    numbers = list(numbers)
    if len(numbers) == 1:
        return f"claim {numbers[0]}"
    return "claims " + ", ".join(map(str, numbers[:-1])) + f" and {numbers[-1]}"


def _verdict_text(claims, run_info, n_networks):
    """The verdict paragraph, every word from the claims' statuses and parts' numbers."""
    by = {s: [c.number for c in claims if c.status == s] for s in STATUSES}
    out = []
    if run_info.get("n_rows") and run_info.get("rows") is not None and run_info["rows"] < run_info["n_rows"]:
        out.append(f"This run is INCOMPLETE: {run_info['rows']} of {run_info['n_rows']} result rows are stored "
                   "(run the same command again to resume); everything below uses the rows present.")
    def each(numbers):
        return "it" if len(numbers) == 1 else "each"

    if by[HOLDS]:
        out.append(f"Our data supports {_claim_list(by[HOLDS])}: the band shows {each(by[HOLDS])} at every k of "
                   "every part.")
    if by[FAILS]:
        out.append(f"Our data contradicts {_claim_list(by[FAILS])}: the band shows {each(by[FAILS])} false at some "
                   "k and true at none.")
    if by[MIXED]:
        out.append(f"{_claim_list(by[MIXED]).capitalize()} {'is' if len(by[MIXED]) == 1 else 'are'} mixed: "
                   f"the band shows {each(by[MIXED])} true at some k and false at others.")
    for c in claims:
        if c.status != UNDECIDED:
            continue
        needs = [cell["needed"] for p in c.parts for cell in p.cells if cell["band_outcome"] == UNDECIDED]
        fin = [n for n in needs if np.isfinite(n)]
        if fin and len(fin) == len(needs):
            why = (f"shown false nowhere and not shown true everywhere; at its observed effects about "
                   f"{networks_text(max(fin))} networks would decide every undecided k (80% power; this run: "
                   f"{n_networks})")
        elif fin:
            why = ("shown false nowhere and not shown true everywhere; some undecided k sit exactly on the "
                   "threshold, where no number of networks decides them")
        else:
            why = "shown false nowhere and not shown true everywhere"
        out.append(f"Claim {c.number} is undecided: {why}.")
    changed = [f"{c.number} ({c.means_status} -> {c.status})" for c in claims if c.means_status != c.status]
    if changed:
        out.append("Against comparing means only, the paired statistics change the verdict of claim(s) "
                   + ", ".join(changed) + ".")
    if by[NOT_EVALUABLE]:
        out.append(f"{_claim_list(by[NOT_EVALUABLE]).capitalize()} cannot be evaluated: the methods or models "
                   "needed are absent from this database.")
    return " ".join(out)


def _preview_text(n_networks):
    if n_networks >= PREVIEW_BELOW:
        return ""
    return (f"**A preview.** This run has {n_networks} networks per k; the paper averaged 30 to 100, and the "
            "statistics below decide few cells on so few: its verdicts are a preview, which more networks "
            "change. The full run, `leaderlab reproduce` (the `paper` preset: 100 networks, k = 1..90), "
            "decides them; its verdicts are in the README's section \"What the reproduction shows\".")


def _rules_blocks(flips_text):
    """How the verdicts are decided, stated where they are."""
    B = [("h", 2, "How the verdicts are decided")]
    B.append(("p", "The rules are fixed in advance, the same for every data set, not tuned to agree with the paper "
                   "(leaderlab/report/_decisions.py and _claims.py; the test in leaderlab/experiments/_paired.py)."))
    B.append(("p", "**Cells and comparisons.** A claim is checked at each k (a cell: one role's model, or the rate, "
                   f"at one k; k = {_ks_text(FIGURE_KS)}, the paper's figures, when present, else every k). Every "
                   "method ran on the same networks, so two methods are compared on pairs, one per network, by "
                   "their **ratio of means** (A / B). A run that did not converge has no time: its network is "
                   "dropped from that comparison and counted."))
    B.append(("p", "**The test.** The paired sign-flip (permutation) test: if two methods did not differ, each "
                   "network's difference would be as likely to have either sign, so the observed sum is compared "
                   f"with its sign-flipped copies: here {flips_text}, the same flips for every comparison. \"A / B "
                   "above c\" has as p-value the share of flips with a sum at least the observed one; inverting it "
                   "gives each comparison's interval exactly. No normality is assumed and no second test has to "
                   "agree."))
    B.append(("p", f"**Levels.** A direction (A lower than B, A at least a fraction of B) is a one-sided test at "
                   f"{ALPHA:.0%}, in each direction; the interval printed beside a cell is the "
                   f"{1 - 2 * ALPHA:.0%} interval, whose ends are the two one-sided {ALPHA:.0%} bounds. Equivalence "
                   f"(\"similar\") is two one-sided tests at {ALPHA:.0%} (TOST): the {1 - 2 * ALPHA:.0%} interval "
                   "inside the margin. Inside a cell, a rule that needs every one of m comparisons (best: better "
                   "than each other method) tests each at 5%; a rule broken by any one (one method better than "
                   "the claimed best) tests each at 5% / m (Bonferroni); the printed interval is at the level that "
                   "decided, and for an undecided cell at the level that would have decided it, so it holds the "
                   "threshold."))
    B.append(("p", f"**The band, and a part's verdict.** A part of a claim (e.g. \"k-means best, with physical "
                   f"limits\") is one question asked at every k. Its {BAND_LEVEL:.0%} simultaneous band covers "
                   "every comparison of the part at every k at once with probability 95% (max-t over the part's "
                   "comparisons from the same sign flips, each comparison's own interval widened to the level at "
                   "which they hold together), so every k where it excludes the threshold is shown at familywise "
                   "5%, whatever the number of k and comparisons. The part's rule is read on the band at each k "
                   "(supported, contradicted, undecided) and the part **holds** when the band supports it at every "
                   "k, **does not hold** when the band contradicts it at some k and supports it at none, is "
                   "**mixed** when it supports it at some k and contradicts it at others, and is **undecided** "
                   "otherwise. A claim is read the same way over every k of all its parts: it holds when every "
                   "part holds, is mixed when it is shown true somewhere and false elsewhere, does not hold when it "
                   "is shown false somewhere and true nowhere, and is undecided otherwise. Cell by cell the "
                   "pointwise tests are printed too: they ask each k alone, at the levels above, and decide more "
                   "cells than the band; the verdicts do not count them."))
    B.append(("p", "**Joint best.** A method with exactly the same values as the claimed best on every network "
                   "(the same leaders: at k = 1 greedy and huge random both find the best single leader) ties with "
                   "it. For \"best\" and \"worst\" a tie counts as a win: the claim is then that no other method is "
                   "better, and the cell says which methods tie. For \"better than more than half\" a tie counts for "
                   "neither side. The ratio of identical methods is exactly 1, so it decides no direction."))
    B.append(("p", f"**The words of the claims.** Best: better than each other method present. Good for small k: "
                   f"better than more than half of the others at k <= {SMALL_K}. Similar: every pair's ratio of "
                   f"mean times inside [1/{1 + SIMILAR_REL:g}, {1 + SIMILAR_REL:g}] (a {SIMILAR_REL:.0%} margin, "
                   f"symmetric in the two methods). Close to: k-means' mean rate above {1 - CLOSE_REL:g} of huge "
                   f"random's (a {CLOSE_REL:.0%} margin). Both margins are choices: the sensitivity table of every "
                   f"similar and close-to part gives the verdict at margins "
                   f"{', '.join(f'{m:.0%}' for m in MARGINS)} and the smallest margin at which each cell holds. "
                   f"Much smaller spread: a range (max - min) has no paired differences and rests on its two most "
                   f"extreme networks, so spread is compared on each network's absolute deviation from its "
                   f"method's median, the ratio of mean deviations below {MUCH_SMALLER}."))
    B.append(("p", "**Undecided parts.** Where the band leaves a k undecided, the report says about how many "
                   "networks would decide it in the direction its estimates point: the observed effect and spread "
                   "taken as true, 80% power at the band's level. It is a planning figure, not a promise; where the "
                   "estimate sits on the threshold no number of networks decides it."))
    B.append(("p", f"**Means only.** The column \"means only (old rule)\" is the rule used before the paired "
                   f"statistics: a cell supports the claim when its means order as the claim says; a part holds at "
                   f">= {HOLDS_AT:.0%} of its cells, does not hold at <= {FAILS_AT:.0%}, is mixed otherwise."))
    return B


def _readings_blocks(readings):
    """The readings of choose k-leader: their definitions, the paper's text, the claims under each."""
    from ..selection import METHOD_INFO

    B = [("h", 3, "Choose k-leader under each reading")]
    B.append(("p", f"The paper's whole description of choose k-leader: \"{CHOOSE_K_LEADER_TEXT}\" (its pseudocode is "
                   "in a reference we do not have). The readings that stand for it:"))
    items = []
    for r in READINGS:
        info = METHOD_INFO.get(r, {})
        text = info.get("description", "")
        if r == HEADLINE_READING and "greedy_naive" in METHOD_INFO:
            # greedy's own description is "greedy_naive's choices, faster": say what they are.
            text = f"{METHOD_INFO['greedy_naive']['description']} ({text})"
        head = " (the headline)" if r == HEADLINE_READING else ""
        items.append(f"`{r}`{head}: {text}; {info.get('complexity', '')}.")
    B.append(("list", items))
    B.append(("p", f"Why the headline uses {HEADLINE_READING}: {HEADLINE_WHY}."))
    if len(readings) > 1 or (readings and HEADLINE_READING not in readings):
        B.append(("p", "The claims that involve it, under each reading present (the band's k supported / "
                       "contradicted / undecided per part; claims 1, 2, 5: without, then with physical limits; "
                       "claim 4: huge random best rate, then k-means close to it):"))
        head = ["reading"] + [f"claim {n}" for n in READING_CLAIMS]
        rows = []
        for reading, rc in readings.items():
            row = [plot.METHOD_LABELS.get(reading, reading) + (" (headline)" if reading == HEADLINE_READING else "")]
            for c in rc:
                counts = "; ".join(f"{p.counts[SUPPORTED]}/{p.counts[CONTRADICTED]}/{p.counts[UNDECIDED]}"
                                   for p in c.parts if p.status != NOT_EVALUABLE)
                row.append(f"{c.status.upper()} ({counts})" if counts else c.status.upper())
            rows.append(row)
        B.append(("table", head, rows))
    return B


def _build(results, out_dir, *, run_info=None, formats=("png", "svg"), title=None, network=True,
           optimality=None, bodies=None, roles=None, formations=None, formation_roles=None, motion=None):
    """Everything the report holds: ``blocks``, ``figures``, ``claims``, ``bodies_claims``,
    ``formation_claims``, ``motion_claims``."""
    run_info = run_info or {}
    cfg = run_info.get("config") or {}
    roles = resolve_roles(roles)
    figures = build_figures(results, out_dir, run_info=run_info, formats=formats, network=network,
                            optimality=optimality, roles=roles)
    bodies = _bodies_of(results, bodies, roles)
    body_figures = build_body_figures(bodies, out_dir, formats=formats, roles=roles) if bodies is not None else []
    b_claims = bodies_claims(bodies, roles=roles) if bodies is not None else []
    formation_figures = (build_formation_figures(formations, out_dir, formats=formats)
                         if formations is not None else [])
    motion_figs = motion_figures(motion, out_dir, formats=formats) if motion is not None else []
    f_claims = formation_claims(formations) if formations is not None else {}
    m_claims = motion_claims(motion) if motion is not None else {}
    summary = summarize(results, metrics=("time", "rate", "selection_seconds"))
    claims, readings = claims_and_readings(results, roles=roles)
    claim_figures = build_claim_figures(claims, out_dir, formats=formats)
    figures = figures + body_figures + formation_figures + motion_figs + claim_figures
    models = sorted(results["model"].unique()) if len(results) else []
    methods = [m for m in plot.METHOD_LABELS if m in set(results["method"])] + sorted(
        set(results["method"]) - set(plot.METHOD_LABELS)) if len(results) else []
    ks = sorted(int(k) for k in results["k"].unique()) if len(results) else []
    n_networks = _networks(results)
    flips_text = next((p.band.get("flips_text") for c in claims for p in c.parts if p.band), None) \
        or "sign flips of the networks"
    B = []
    B.append(("h", 1, title or f"leaderlab reproduction report: {cfg.get('name', 'results')}"))
    B.append(("p", "Reproduction of Basimova & Chebotarev, \"Clustering as a means of leader selection in "
                   "consensus networks\": the paper's figures rebuilt from our own sweep, and its six claims "
                   "checked one by one against our data."))
    preview = _preview_text(n_networks)
    if preview:
        B.append(("p", preview))

    # --- verdict -------------------------------------------------------------------------
    B.append(("h", 2, "The paper's claims against our data"))
    rows = [[str(c.number), c.text, c.status.upper(), c.means_status, c.summary] for c in claims]
    B.append(("table", ["#", "claim", "status", "means only (old rule)",
                        f"per part: the {BAND_LEVEL:.0%} band's k supported, contradicted, undecided"], rows))
    B.append(("p", _verdict_text(claims, run_info, n_networks)))
    B += _rules_blocks(flips_text)
    B += _readings_blocks(readings)

    if ks and ks[-1] > FIGURE_KS[-1] and any(k in FIGURE_KS for k in ks):
        wide, wide_readings = claims_and_readings(results, ks=ks, roles=roles)
        B.append(("h", 3, f"Over every k (k = {_ks_text(ks)})"))
        B.append(("p", f"The paper says results for larger k are similar to k = {_ks_text(FIGURE_KS)}. The same "
                       f"claims over every k in the data, each part's band now simultaneous over all its k:"))
        B.append(("table", ["#", "status over every k", "means only (old rule)", "per part: the band's k"],
                  [[str(c.number), c.status.upper(), c.means_status, c.summary] for c in wide]))
        for c in wide:
            for p in c.parts:
                if p.status != NOT_EVALUABLE:
                    B.append(("p", f"Claim {c.number}, {p.name}: {p.sentence}" + (f" {p.power}" if p.power else "")))
        if len(wide_readings) > 1:
            B.append(("table", ["reading"] + [f"claim {n}, every k" for n in READING_CLAIMS],
                      [[plot.METHOD_LABELS.get(r, r)] + [
                          f"{c.status.upper()} (" + "; ".join(
                              f"{p.counts[SUPPORTED]}/{p.counts[CONTRADICTED]}/{p.counts[UNDECIDED]}"
                              for p in c.parts if p.status != NOT_EVALUABLE) + ")" for c in rc]
                       for r, rc in wide_readings.items()]))

    # --- set-up ----------------------------------------------------------------------------
    B.append(("h", 2, "Set-up"))
    n_rows = len(results)
    n_fail = int((~results["converged"].astype(bool)).sum()) if n_rows else 0
    # One line per fact, each said once: rows (one per task and model) are not tasks, and the
    # sweep's time of this invocation is measured like the summed time (by run_sweep).
    expected_rows = run_info.get("n_rows")
    facts = [
        ["result rows (one per task and model)",
         f"{n_rows}" + (f" of {expected_rows} expected" if expected_rows else "")],
    ]
    if run_info.get("n_tasks") is not None:
        facts.append(["tasks (repetition, k, method)",
                      f"{run_info['n_tasks']}, each run under {len(models)} model{'s' if len(models) != 1 else ''}"])
    facts += [
        ["runs that did not converge", f"{n_fail}" + (f" ({n_fail / n_rows:.1%})" if n_rows else "")],
        ["methods", ", ".join(methods)],
        ["models", ", ".join(models)],
        ["roles (model: its time)", "; ".join(f"{ROLE_TEXT[n]}: {r.model} ({r.time})"
                                              for n, r in roles.items() if r is not None) or "none"],
        ["k", _ks_text(ks)],
        ["repetitions (networks)", str(results["repetition"].nunique()) if n_rows else "0"],
    ]
    labels = {"name": "run", "config_hash": "config hash", "started": "started (UTC)",
              "finished": "finished (UTC)", "preset": "preset", "executor": "executor",
              "workers": "worker processes"}
    for key, label in labels.items():
        if key in run_info:
            v = run_info[key]
            if key == "finished" and v is None:
                v = "not yet (incomplete)"
            facts.append([label, str(v)])
    if run_info.get("wall_seconds") is not None:
        facts.append(["wall time of the sweep, summed over its invocations (s)", _fmt(run_info["wall_seconds"], 6)])
    if run_info.get("sweep_seconds_this_invocation") is not None:
        facts.append(["wall time of the sweep in this invocation (s)",
                      _fmt(run_info["sweep_seconds_this_invocation"], 6)])
    if "attempt" in results and n_rows and (results["attempt"] > 0).any():
        facts.append(["networks redrawn after a timeout", str(int((results["attempt"] > 0).sum()))])
    B.append(("table", ["", "value"], facts))
    if cfg:
        B.append(("h", 3, "Every configuration parameter"))
        B.append(("table", ["parameter", "value"], [[k, v] for k, v in _flatten(cfg)]))
    versions = dict(run_info.get("versions") or {})
    if versions:
        B.append(("h", 3, "Library versions (recorded with the run)"))
        B.append(("table", ["library", "version"], [[k, str(v)] for k, v in sorted(versions.items())]))
    B.append(("p", f"Report built with Python {platform.python_version()} on {platform.system()} "
                   f"{platform.machine()}."))
    B.append(("p", f"Statistics: each cell is one (method, model, k) over its repetitions. Convergence time "
                   f"(s) is averaged over the runs that converged (the others are counted, not averaged); "
                   f"the interval is the two-sided {CONFIDENCE:.0%} t-interval of the mean, "
                   f"mean ± t(0.975, n-1)·s/√n. Convergence rate is the smallest eigenvalue of the grounded "
                   f"Laplacian (1/s); it does not depend on the dynamics model. Spread is max - min."))

    # --- figures ---------------------------------------------------------------------------
    B.append(("h", 2, f"The paper's figures (k = {_ks_text(FIGURE_KS)})"))
    for rec in figures:
        if rec.name.startswith("fig"):
            B.append(("fig", rec))
    B.append(("h", 2, "Beyond the paper: every k, every method, selection time, one network"))
    for rec in figures:
        if not rec.name.startswith(("fig", "bodies_", "formation_", "motion_", "inertia_", "effect_")) \
                and rec.name != "optimality_gap":
            B.append(("fig", rec))
    B += _optimality_blocks(optimality, figures)
    if bodies is not None:
        B += bodies_blocks(bodies, body_figures, roles=roles, claims=b_claims)
    if formations is not None:
        B += formation_blocks(formations, formation_figures, roles=formation_roles, rendezvous=bodies,
                              claims=f_claims)
    if motion is not None:
        B += motion_blocks(motion, motion_figs, claims=m_claims)
    B += links_blocks(results, run_info=run_info, out_dir=out_dir, formats=formats)

    # --- claims in detail ------------------------------------------------------------------
    B.append(("h", 2, "The claims in detail"))
    claim_figs = {rec.name: rec for rec in claim_figures}
    for c in claims:
        B.append(("h", 3, f"Claim {c.number}: {c.status}"))
        B.append(("p", c.text))
        rec = claim_figs.get(f"effect_claim{c.number}")
        if rec is not None:
            B.append(("fig", rec))
        for part in c.parts:
            if part.status == NOT_EVALUABLE:
                B.append(("p", f"**{part.name}: NOT EVALUABLE.** Rule: {part.rule}."
                          + (f" Note: {part.note}." if part.note else "")))
                continue
            n = part.cell_counts
            B.append(("p", f"**{part.name}: {part.status.upper()}.** {part.sentence}"
                      + (f" {part.power}" if part.power else "")
                      + f" Pointwise (each k alone): {n[SUPPORTED]} supported, {n[CONTRADICTED]} contradicted, "
                        f"{n[UNDECIDED]} undecided; means only: {part.means_status}, "
                        f"{part.means_support[0]} of {part.means_support[1]}. Rule: {part.rule}. Means-only rule: "
                        f"{part.means_rule}." + (f" Note: {part.note}." if part.note else "")))
            if part.margins:
                B += _margin_blocks(part)
            B.append(_cells_table(part.cells))

    # --- ranking ---------------------------------------------------------------------------
    B.append(("h", 2, "Ranking of methods"))
    B.append(("p", "Paired ranking: on every (model, k, network) holding all the methods, the methods are ranked by "
                   "convergence time (1 = fastest; a run that did not converge ranks last) and by rate "
                   "(1 = largest); ranks are averaged over every k and network."))
    for metric in ("time", "rate"):
        use = models if metric == "time" else [rate_model(models, roles)] if models else []
        r = rank_methods(results, metric=metric, models=use)
        if r.empty:
            continue
        unit = "s" if metric == "time" else "1/s"
        B.append(("h", 3, "By convergence time (every model)" if metric == "time" else
                  f"By convergence rate (model {use[0]}; the rate does not depend on the model)"))
        rows = [[m, plot.METHOD_LABELS.get(x.method, x.method), _fmt(x.mean_rank, 3), str(x.wins), str(x.blocks),
                 _fmt(x.mean_metric)] for m, x in zip(r["model"], r.itertuples())]
        B.append(("table", ["model", "method", "mean rank", "ranked first", "blocks", f"mean {metric} ({unit})"],
                  rows))

    # --- per-k tables ----------------------------------------------------------------------
    B.append(("h", 2, "Per-k tables: mean ± 95% half-width"))
    rmodels = [rate_model(models, roles)] if models else []
    for metric, unit, mlist in (("time", "s", models), ("rate", "1/s", rmodels), ("selection_seconds", "s", rmodels)):
        for model in mlist:
            s = summary[(summary["metric"] == metric) & (summary["model"] == model)]
            if s.empty:
                continue
            cols = [m for m in methods if m in set(s["method"])]
            label = {"time": "Convergence time", "rate": "Convergence rate",
                     "selection_seconds": "Selection time"}[metric]
            B.append(("h", 3, f"{label} ({unit}), model {model}"))
            rows = []
            for k in ks:
                row = [str(k)]
                for m in cols:
                    c = s[(s["method"] == m) & (s["k"] == k)]
                    if c.empty or c["n"].iloc[0] == 0:
                        row.append("-")
                    else:
                        x = c.iloc[0]
                        txt = _pm(x["mean"], x["ci_half"])
                        if metric == "time" and x["n_failed"]:
                            txt += f" [{int(x['n_failed'])} not converged]"
                        row.append(txt)
                rows.append(row)
            B.append(("table", ["k"] + [plot.METHOD_LABELS.get(m, m) for m in cols], rows))
    B += _measured_blocks(results, methods, ks)
    return {"blocks": B, "figures": figures, "claims": claims, "bodies_claims": b_claims,
            "formation_claims": f_claims, "motion_claims": m_claims}


def _optimality_blocks(optimality, figures):
    """The distance from the optimum: its figure and a table of mean (max) gaps by method and k."""
    from ..experiments._optimality import EXHAUSTIVE_MAX_SETS, summarize_gaps

    B = [("h", 2, "Distance from the optimum")]
    B += [("fig", rec) for rec in figures if rec.name == "optimality_gap"]
    if optimality is None or not len(optimality):
        B.append(("p", "Not computed for this database: `leaderlab optimality DB` computes it (`leaderlab "
                       "reproduce` does so itself) and stores it in the database."))
        return B
    gaps = summarize_gaps(optimality)
    ks = sorted(int(k) for k in gaps["k"].unique())
    present = set(gaps["method"])
    methods = [m for m in plot.METHOD_LABELS if m in present] + sorted(present - set(plot.METHOD_LABELS))
    proven = sorted(int(k) for k in gaps.loc[gaps["proven"], "k"].unique())
    B.append(("p", "Each method's gap to the best leader set known for the same network and k, 1 - rate / best "
                   "(in %, mean over the networks, and in brackets the largest). The best set is the proven "
                   f"optimum where an exhaustive search over all C(n, k) sets is affordable (C(n, k) <= "
                   f"{EXHAUSTIVE_MAX_SETS:,}: k = {_ks_text(proven) if proven else 'none here'}), and elsewhere the "
                   "best of every method's leaders and of local search (swaps while the rate improves) started "
                   "from each of them: a lower bound on the optimum, so those gaps are lower bounds on the "
                   "distance from the optimum. Networks per k: "
                   + ", ".join(f"{k}: {int(gaps[gaps['k'] == k]['n'].max())}" for k in ks) + "."))
    rows = []
    for m in methods:
        row = [plot.METHOD_LABELS.get(m, m)]
        for k in ks:
            g = gaps[(gaps["method"] == m) & (gaps["k"] == k)]
            row.append("-" if g.empty else f"{100 * g['mean'].iloc[0]:.1f} ({100 * g['max'].iloc[0]:.0f})")
        rows.append(row)
    B.append(("table", ["method"] + [f"k = {k}" + (" (proven)" if k in proven else "") for k in ks], rows))
    return B


def _declarations(results):
    """What ``results`` measures beyond the core columns: the declarations its database holds
    (``read_results`` puts them in ``attrs``), else those of the registered models its model
    labels name."""
    declared = results.attrs.get("declarations")
    if declared is not None:
        return [d for d in declared if d["name"] in results.columns]
    from ..dynamics._registry import MODEL_MODULES, model_observables

    out = []
    for label in sorted(set(results["model"])) if len(results) else []:
        if label in MODEL_MODULES:
            out += [dict(o.to_dict(), model=label, role="observable") for o in model_observables(label)
                    if o.name in results.columns]
    return out


def _measured_cell(values, kind, time):
    """One cell of a measurement: the share of yes for a flag, else mean ± 95% half-width (n),
    with the runs where it is infinite (a time: never reached) or missing counted."""
    v = values.dropna()
    if kind == "bool":
        return "-" if not len(v) else f"{100 * v.astype(bool).mean():.0f}% yes (n={len(v)})"
    x = v.astype(float).to_numpy()
    finite = x[np.isfinite(x)]
    mean, half = t_interval(finite)
    text = _pm(mean, half, len(finite)) if finite.size else "-"
    if finite.size < x.size:
        text += f" [{x.size - finite.size} {'never' if time else 'infinite'}]"
    return text


def _measured_blocks(results, methods, ks):
    """The report's generic tables: per model, the mean of every observable it declares, by
    method and k; per selection objective, its mean by k and method (one value per task). Read
    from the declarations, so a new model's observables appear without a change here."""
    declared = _declarations(results) if len(results) else []
    # An observable no run of its model measured (the lag of leaders that never moved) is left out.
    declared = [d for d in declared if d["role"] != "observable" or (
        d["name"] in results and results.loc[results["model"] == d["model"], d["name"]].notna().any())]
    if not declared:
        return []
    B = [("h", 2, "What the models measured"),
         ("p", "Every quantity the runs recorded beyond the convergence time and rate, as its model or "
               "objective declares it: mean ± 95% half-width of the t-interval (n = runs where measured; "
               "infinite values, a time never reached, are counted apart), and for yes/no quantities the "
               "share of yes."),
         ("table", ["name", "model", "unit", "better", "description"],
          [[d["name"], d["model"] or "(every row: a selection objective)", d["unit"] or "-", d["better"],
            d["description"]] for d in declared])]
    observables = [d for d in declared if d["role"] == "observable"]
    for label in dict.fromkeys(d["model"] for d in observables):
        own = [d for d in observables if d["model"] == label]
        rows_of = results[results["model"] == label]
        if not len(rows_of):
            continue
        B.append(("h", 3, f"Observables of model {label}"))
        rows = []
        for m in methods:
            for k in ks:
                g = rows_of[(rows_of["method"] == m) & (rows_of["k"] == k)]
                if len(g):
                    rows.append([plot.METHOD_LABELS.get(m, m), str(k)]
                                + [_measured_cell(g[d["name"]], d["kind"], d["time"]) for d in own])
        B.append(("table", ["method", "k"] + [f"{d['name']} ({d['unit']})" if d["unit"] else d["name"]
                                              for d in own], rows))
    tasks = results.drop_duplicates(["repetition", "k", "method"])
    for d in (d for d in declared if d["role"] == "objective"):
        B.append(("h", 3, f"Selection objective {d['name']}" + (f" ({d['unit']})" if d["unit"] else "")
                  + f", {d['better']} is better"))
        rows = [[str(k)] + [_measured_cell(tasks[(tasks["method"] == m) & (tasks["k"] == k)][d["name"]],
                                           d["kind"], False) for m in methods] for k in ks]
        B.append(("table", ["k"] + [plot.METHOD_LABELS.get(m, m) for m in methods], rows))
    return B


def _cells_table(cells):
    keys = [k for k in ("means_s", "mean_rates_per_s", "spreads_s") if k in cells[0]]
    inner = keys[0] if keys else None
    methods = []
    for c in cells:
        for m in (c.get(inner) or {}):
            if m not in methods:
                methods.append(m)
    extra = [k for k in ("best_other", "relative_gap", "ratio", "median_s") if k in cells[0]]
    what = {"means_s": "mean time (s)", "mean_rates_per_s": "mean rate (1/s)", "spreads_s": "spread (s)"}
    header = ["model", "k"] + [plot.METHOD_LABELS.get(m, m) + (f", {what[inner]}" if i == 0 else "")
                               for i, m in enumerate(methods)] + [e.replace("_", " ") for e in extra] \
        + ["pointwise (each k alone): outcome, the comparison that decided", f"{BAND_LEVEL:.0%} band: outcome",
           "means only"]
    rows = []
    for c in cells:
        row = [c["model"], str(c["k"])] + [_fmt((c.get(inner) or {}).get(m)) for m in methods]
        for e in extra:
            v = c.get(e)
            if isinstance(v, str):
                row.append(plot.METHOD_LABELS.get(v, v))
            else:
                row.append(_fmt(v, 3))
        row += [f"{c['outcome']}: {c.get('evidence', '')}", f"{c['band_outcome']}: {c.get('band_evidence', '')}",
                "yes" if c["supports_means"] else "no"]
        rows.append(row)
    return ("table", header, rows)


def _margin_text(m):
    if not np.isfinite(m):
        return "none"
    return f"{100 * m:.1f}%"


def _margin_blocks(part):
    """The sensitivity table of a "similar" or "close to" part: its verdict at each margin."""
    mg = part.margins
    kind = "similar" if mg["kind"] == "similar" else "close to"
    B = [("p", f"Margin sensitivity ({kind}; the claim's margin is {mg['margin']:.0%}): the outcome at each "
               "margin, pointwise / band, and the smallest margin at which the cell holds (pointwise, "
               f"{1 - 2 * ALPHA:.0%} interval; band). The part's status at each margin (band): "
               + ", ".join(f"{float(m):.0%}: {st}" for m, st in mg["status"].items()) + ".")]
    header = ["model", "k"] + [f"margin {float(m):.0%}" for m in mg["status"]] + ["smallest margin (pointwise)",
                                                                                  "smallest margin (band)"]
    rows = []
    for r in mg["rows"]:
        rows.append([r["model"], str(r["k"])] + [f"{r[m][0]} / {r[m][1]}" for m in mg["status"]]
                    + [_margin_text(r["smallest"]), _margin_text(r["smallest_band"])])
    B.append(("table", header, rows))
    return B


def _md_cell(text):
    return str(text).replace("|", "\\|").replace("\n", " ")


def render_markdown(blocks):
    """Markdown text; figures are linked as the PNG files written next to the report."""
    out = []
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append("#" * b[1] + " " + b[2])
        elif kind == "p":
            out.append(b[1])
        elif kind == "list":
            out += [f"- {item}" for item in b[1]]
        elif kind == "table":
            header, rows = b[1], b[2]
            out.append("| " + " | ".join(_md_cell(h) for h in header) + " |")
            out.append("|" + "|".join("---" for _ in header) + "|")
            out += ["| " + " | ".join(_md_cell(c) for c in r) + " |" for r in rows]
        elif kind == "fig":
            rec = b[1]
            if rec.skipped:
                out.append(f"*{rec.name}: not drawn ({rec.skipped}).*")
            else:
                png = rec.files.get("png") or next(iter(rec.files.values()))
                links = ", ".join(f"[{fmt.upper()}]({Path(p).name})" for fmt, p in rec.files.items())
                out.append(f"![{rec.name}]({Path(png).name})\n\n**{rec.name}.** {rec.caption} ({links})")
        out.append("")
    return "\n".join(out)


_CSS = """
body{font-family:-apple-system,Segoe UI,Helvetica,Arial,sans-serif;max-width:1100px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
table{border-collapse:collapse;margin:.6em 0 1.2em;font-size:.85em}
th,td{border:1px solid #ccc;padding:3px 7px;text-align:left;vertical-align:top}
th{background:#f3f3f3} figure{margin:1.2em 0} img{max-width:100%;border:1px solid #eee}
figcaption{font-size:.9em;color:#444} .st-holds{color:#176117;font-weight:bold}
.st-does-not-hold{color:#a01010;font-weight:bold} .st-mixed{color:#8a5a00;font-weight:bold}
.st-not-evaluable{color:#666;font-weight:bold} .st-undecided{color:#3a4f8a;font-weight:bold}
"""


def _inline(text):
    """Markdown's inline ``**bold**`` and ```code``` as HTML (the text escaped first)."""
    s = html.escape(str(text))
    parts = s.split("`")
    if len(parts) % 2 == 0:  # an unpaired backtick is a backtick
        parts[-2:] = ["`".join(parts[-2:])]
    s = "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))
    parts = s.split("**")
    return "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))


def _html_cell(text):
    s = str(text)
    low = s.lower()
    if low in ("holds", "does not hold", "mixed", "not evaluable", "undecided"):
        return f'<span class="st-{low.replace(" ", "-")}">{html.escape(s)}</span>'
    return _inline(s)


def render_html(blocks, *, title="leaderlab report"):
    """A self-contained HTML page: PNG figures embedded as base64 data URIs, no external reference."""
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>{html.escape(title)}</title>", f"<style>{_CSS}</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append(f"<h{b[1]}>{html.escape(b[2])}</h{b[1]}>")
        elif kind == "p":
            out.append(f"<p>{_inline(b[1])}</p>")
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{_inline(item)}</li>" for item in b[1]) + "</ul>")
        elif kind == "table":
            out.append("<table><thead><tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in b[1])
                       + "</tr></thead><tbody>")
            out += ["<tr>" + "".join(f"<td>{_html_cell(c)}</td>" for c in r) + "</tr>" for r in b[2]]
            out.append("</tbody></table>")
        elif kind == "fig":
            rec = b[1]
            if rec.skipped:
                out.append(f"<p><em>{html.escape(rec.name)}: not drawn ({html.escape(rec.skipped)}).</em></p>")
            elif "png" in rec.files:
                data = base64.b64encode(Path(rec.files["png"]).read_bytes()).decode("ascii")
                out.append(f'<figure id="{html.escape(rec.name)}"><img alt="{html.escape(rec.name)}" '
                           f'src="data:image/png;base64,{data}"><figcaption><strong>{html.escape(rec.name)}.'
                           f"</strong> {_inline(rec.caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


# The hidden directory a report is written into before its files are moved into place.
_STAGING = ".leaderlab-report-"


def write_report(results, out_dir, *, run_info=None, formats=("png", "svg"), network=True, optimality=None,
                 bodies=None, roles=None, formations=None, formation_roles=None, motion=None):
    """Write the figures, ``report.md`` and ``report.html`` into ``out_dir``.

    ``optimality`` is the database's optimality table
    (:func:`leaderlab.experiments._optimality.read_optimality`), or None. Returns a dict
    ``report_md``, ``report_html`` (paths), ``figures`` (list of FigureRecord), ``claims`` (list
    of Claim) and ``bodies_claims`` (claims 1 to 3 for points and for bodies, see
    :func:`leaderlab.report._bodies.bodies_claims`; [] without a bodies run) and
    ``formation_claims`` (claims 1 to 3 per model of the formation run,
    :func:`leaderlab.report._formations.formation_claims`; {} without one) and ``motion_claims``
    (``{setting: [Claim]}`` of a ``beyond-paper-motion`` run, :func:`leaderlab.report._motion.motion_claims`;
    {} without one), each evaluated once. ``bodies``, ``roles``, ``formations``,
    ``formation_roles`` and ``motion`` as in :func:`build_report`.
    """
    import shutil
    import tempfile

    if "png" not in formats:
        formats = ("png", *formats)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    import shutil
    import tempfile

    roles = resolve_roles(roles)
    # Written whole or not at all: every file goes into a hidden directory inside out_dir first
    # and is moved into place (renames, the report last) only once all are written; a full
    # disk or an interrupt leaves out_dir as it was. Leftovers of killed writes are removed.
    for old in out_dir.glob(f"{_STAGING}*"):
        shutil.rmtree(old, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(prefix=_STAGING, dir=out_dir))
    try:
        built = _build(results, stage, run_info=run_info, formats=formats, network=network, optimality=optimality,
                       bodies=bodies, roles=roles, formations=formations, formation_roles=formation_roles,
                       motion=motion)
        blocks, figures = built["blocks"], built["figures"]
        (stage / "report.md").write_text(render_markdown(blocks), encoding="utf-8")
        (stage / "report.html").write_text(render_html(blocks, title=blocks[0][2]), encoding="utf-8")
        names = [p.name for p in stage.iterdir() if p.name not in ("report.md", "report.html")]
        for name in [*sorted(names), "report.md", "report.html"]:
            os.replace(stage / name, out_dir / name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    for rec in figures:
        rec.files = {fmt: out_dir / Path(p).name for fmt, p in rec.files.items()}
    md, page = out_dir / "report.md", out_dir / "report.html"
    return {"report_md": md, "report_html": page, "figures": figures, "claims": built["claims"],
            "bodies_claims": built["bodies_claims"], "formation_claims": built["formation_claims"],
            "motion_claims": built["motion_claims"]}
