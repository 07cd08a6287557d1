"""The reproduction report: ``report.md`` and a self-contained ``report.html``.

The report is assembled once as a list of blocks (heading, paragraph, list, table, figure,
preformatted text) and rendered twice: Markdown (figures linked as files next to it) and HTML
(figures embedded as base64 ``data:`` URIs; no external URL, stylesheet or script).
"""

import base64
import html
import json
import math
import platform
from pathlib import Path

import numpy as np

from .._paper import FIGURE_KS, READING_CLAIMS, ROLE_TEXT
from .._roles import resolve_roles
from ..experiments._summaries import CONFIDENCE, rank_methods, summarize, t_interval
from . import plot
from ._bodies import bodies_blocks, bodies_claims
from ._claims import (CLOSE_REL, HEADLINE_READING, HEADLINE_WHY, MUCH_SMALLER, SIMILAR_REL, SMALL_K,
                      evaluate_claims, evaluate_readings)
from ._decisions import FAILS_AT, HOLDS_AT
from ._figures import build_body_figures, build_figures
from ._links import links_blocks
from ._rows import rate_model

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
                 optimality=None, bodies=None, roles=None):
    """Compute everything and return ``(blocks, figures)`` for :func:`render_markdown`/``render_html``.

    Writes the figure files into ``out_dir`` (via :func:`leaderlab.report._figures.build_figures`).
    ``optimality`` is the database's optimality table, for the distance from the optimum.
    ``bodies``: the results of a run with the model that plays ``bodies`` (``physical``, e.g. the
    ``paper-bodies`` preset) for the section "With bodies"; default: ``results`` itself when it
    holds that model. ``roles``: which model plays each role and which observable is its time,
    over the paper's bindings (:func:`leaderlab._roles.resolve_roles`).
    """
    run_info = run_info or {}
    cfg = run_info.get("config") or {}
    roles = resolve_roles(roles)
    figures = build_figures(results, out_dir, run_info=run_info, formats=formats, network=network,
                            optimality=optimality, roles=roles)
    bodies = _bodies_of(results, bodies, roles)
    body_figures = build_body_figures(bodies, out_dir, formats=formats, roles=roles) if bodies is not None else []
    figures = figures + body_figures
    summary = summarize(results, metrics=("time", "rate", "selection_seconds"))
    claims = evaluate_claims(results, roles=roles)
    models = sorted(results["model"].unique()) if len(results) else []
    methods = [m for m in plot.METHOD_LABELS if m in set(results["method"])] + sorted(
        set(results["method"]) - set(plot.METHOD_LABELS)) if len(results) else []
    ks = sorted(int(k) for k in results["k"].unique()) if len(results) else []
    B = []
    B.append(("h", 1, title or f"leaderlab reproduction report: {cfg.get('name', 'results')}"))
    B.append(("p", "Reproduction of Basimova & Chebotarev, \"Clustering as a means of leader selection in "
                   "consensus networks\": the paper's figures rebuilt from our own sweep, and its six claims "
                   "checked one by one against our data."))

    # --- verdict -------------------------------------------------------------------------
    B.append(("h", 2, "The paper's claims against our data"))
    rows = [[str(c.number), c.text, c.status.upper(), c.means_status, c.summary] for c in claims]
    B.append(("table", ["#", "claim", "status (paired)", "means only (old rule)", "numbers behind it (paired)"],
              rows))
    fails = [c.number for c in claims if c.status == "does not hold"]
    mixed = [c.number for c in claims if c.status == "mixed"]
    holds = [c.number for c in claims if c.status == "holds"]
    undecided = [c.number for c in claims if c.status == "undecided"]
    na = [c.number for c in claims if c.status == "not evaluable"]
    verdict = []
    if holds:
        verdict.append(f"Our data supports claim(s) {', '.join(map(str, holds))}.")
    if fails:
        verdict.append(f"Our data contradicts the paper on claim(s) {', '.join(map(str, fails))}: "
                       "they do not hold here.")
    if mixed:
        verdict.append(f"Claim(s) {', '.join(map(str, mixed))} hold only in part (mixed).")
    if undecided:
        verdict.append(f"Claim(s) {', '.join(map(str, undecided))} are undecided: too many of their cells "
                       "have paired intervals that cannot tell the methods apart (more networks would decide "
                       "them).")
    failed_parts = [f"claim {c.number}, {p.name}" for c in claims if c.status in ("mixed", "undecided")
                    for p in c.parts if p.status == "does not hold"]
    if failed_parts:
        verdict.append("Where our data contradicts the paper within a mixed or undecided claim: "
                       + "; ".join(failed_parts) + " (does not hold).")
    changed = [f"{c.number} ({c.means_status} -> {c.status})" for c in claims if c.means_status != c.status]
    if changed:
        verdict.append("The paired statistics changed the verdict of claim(s) " + ", ".join(changed)
                       + " against comparing means only.")
    if na:
        verdict.append(f"Claim(s) {', '.join(map(str, na))} cannot be evaluated: the methods or models they "
                       "need are absent from this database.")
    if run_info.get("n_rows") and run_info.get("rows") is not None and run_info["rows"] < run_info["n_rows"]:
        verdict.insert(0, f"This run is INCOMPLETE: {run_info['rows']} of {run_info['n_rows']} result rows are stored "
                          "(run the same command again to resume); everything below uses the rows present.")
    B.append(("p", " ".join(verdict)))
    B.append(("p", "How a claim is decided (fixed in advance, not tuned to agree with the paper; the full rules "
                   "are in leaderlab/report/_decisions.py and _claims.py): claims are checked cell by cell, a "
                   "cell being one model (in its role: without or with physical limits) and one k, over "
                   f"k = {_ks_text(FIGURE_KS)} (the paper's figures) when present, else over every k. Every method "
                   "ran on the same networks, so methods are compared by paired differences, one per network, "
                   f"with a {CONFIDENCE:.0%} t-interval of their mean (where the differences are far from normal, "
                   "Shapiro-Wilk p < 0.01, the exact sign test must agree). A cell is supported when the "
                   "intervals show what the claim says, contradicted when they show the opposite, undecided "
                   "when they cannot tell. 'Best' needs a win over every other method; one clear loss "
                   "(Bonferroni-corrected) contradicts it. "
                   f"'Similar' is an equivalence test: the interval of the ratio of means inside "
                   f"[1/{1 + SIMILAR_REL:g}, {1 + SIMILAR_REL:g}]; 'close to' means above {1 - CLOSE_REL:.0%} of "
                   f"the reference; 'much smaller spread' compares each network's absolute deviation from its "
                   f"method's median, at most {MUCH_SMALLER} times; 'small k' is k <= {SMALL_K}. A part holds "
                   f"when at least {HOLDS_AT:.0%} of its cells are supported, does not hold when at least "
                   f"{HOLDS_AT:.0%} are contradicted, is mixed when at least {FAILS_AT:.0%} are supported and "
                   f"{FAILS_AT:.0%} contradicted, and is undecided otherwise: undecided cells count neither "
                   "way. A claim holds when all its evaluable parts hold, is mixed when some part holds or is "
                   "mixed and another does not hold or is mixed, does not hold when a part does not hold and "
                   "none holds, and is undecided otherwise. The 'means only' column is the rule used before: "
                   "a cell supports the claim when the cell means order as it says, a part holds at "
                   f">= {HOLDS_AT:.0%} of its cells and does not hold at <= {FAILS_AT:.0%}."))

    readings = evaluate_readings(results, roles=roles)
    if len(readings) > 1 or (readings and HEADLINE_READING not in readings):
        B.append(("h", 3, "Choose k-leader under each reading"))
        B.append(("p", "The paper defines choose k-leader only by its cost (\"between O(kn^3) and O(kn^4) due to "
                       "the need to calculate the eigenvalues of the Laplacian matrix and then choose the smallest "
                       "eigenvalue k times\"). The claims that involve it, checked with each reading standing in "
                       "for it (paired rule; cells supported / contradicted / undecided):"))
        head = ["reading"] + [f"claim {n}" for n in READING_CLAIMS]
        rows = []
        for reading, rc in readings.items():
            row = [plot.METHOD_LABELS.get(reading, reading) + (" (headline)" if reading == HEADLINE_READING else "")]
            for c in rc:
                counts = "; ".join(
                    f"{p.counts['supported']}/{p.counts['contradicted']}/{p.counts['undecided']}"
                    for p in c.parts if p.status != "not evaluable")
                row.append(f"{c.status.upper()} ({counts})" if counts else c.status.upper())
            rows.append(row)
        B.append(("table", head, rows))
        B.append(("p", "Each count triple is one part of the claim (claims 1, 2, 5: without, then with physical "
                       "limits; claim 4: huge random best rate, then k-means close to it). Why the headline "
                       f"uses {HEADLINE_READING}: {HEADLINE_WHY}."))

    if ks and ks[-1] > FIGURE_KS[-1] and any(k in FIGURE_KS for k in ks):
        wide = evaluate_claims(results, ks=ks, roles=roles)
        B.append(("p", f"The paper says results for larger k are similar to k = {_ks_text(FIGURE_KS)}. The same claims "
                       f"over every k "
                       f"in the data (k = {_ks_text(ks)}):"))
        B.append(("table", ["#", "status over every k (paired)", "means only (old rule)", "numbers behind it"],
                  [[str(c.number), c.status.upper(), c.means_status, c.summary] for c in wide]))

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
        if not rec.name.startswith(("fig", "bodies_")) and rec.name != "optimality_gap":
            B.append(("fig", rec))
    B += _optimality_blocks(optimality, figures)
    if bodies is not None:
        B += bodies_blocks(bodies, body_figures, roles=roles)
    B += links_blocks(results, run_info=run_info, out_dir=out_dir, formats=formats)

    # --- claims in detail ------------------------------------------------------------------
    B.append(("h", 2, "The claims in detail"))
    for c in claims:
        B.append(("h", 3, f"Claim {c.number}: {c.status}"))
        B.append(("p", c.text))
        for part in c.parts:
            line = f"{part.name}: {part.status.upper()}"
            if part.status != "not evaluable":
                n = part.counts
                s_means, total = part.means_support
                line += (f" ({n['supported']} supported, {n['contradicted']} contradicted, {n['undecided']} "
                         f"undecided of {total} cells; means only: {part.means_status}, {s_means} of {total})")
            B.append(("p", f"**{line}.** Rule: {part.rule}. Means-only rule: {part.means_rule}."
                      + (f" Note: {part.note}." if part.note else "")))
            if part.cells:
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
    return B, figures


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
    header = ["model", "k"] + [plot.METHOD_LABELS.get(m, m) for m in methods] + [e.replace("_", " ") for e in extra] \
        + ["paired evidence (95%)", "paired", "means only"]
    rows = []
    for c in cells:
        row = [c["model"], str(c["k"])] + [_fmt((c.get(inner) or {}).get(m)) for m in methods]
        for e in extra:
            v = c.get(e)
            if isinstance(v, (list, tuple)):
                row.append(f"{_fmt(v[0])} [{_fmt(v[1], 3)}, {_fmt(v[2], 3)}]")
            elif isinstance(v, str):
                row.append(plot.METHOD_LABELS.get(v, v))
            else:
                row.append(_fmt(v, 3))
        row += [c.get("evidence", ""), c["outcome"], "yes" if c["supports_means"] else "no"]
        rows.append(row)
    return ("table", header, rows)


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
    s = html.escape(str(text))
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
                           f"</strong> {html.escape(rec.caption)}</figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out)


def write_report(results, out_dir, *, run_info=None, formats=("png", "svg"), network=True, optimality=None,
                 bodies=None, roles=None):
    """Write the figures, ``report.md`` and ``report.html`` into ``out_dir``.

    ``optimality`` is the database's optimality table
    (:func:`leaderlab.experiments._optimality.read_optimality`), or None. Returns a dict
    ``report_md``, ``report_html`` (paths), ``figures`` (list of FigureRecord), ``claims`` (list
    of Claim) and ``bodies_claims`` (claims 1 to 3 for points and for bodies, see
    :func:`leaderlab.report._bodies.bodies_claims`; [] without a bodies run). ``bodies`` and
    ``roles`` as in :func:`build_report`.
    """
    if "png" not in formats:
        formats = ("png", *formats)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    roles = resolve_roles(roles)
    blocks, figures = build_report(results, out_dir, run_info=run_info, formats=formats, network=network,
                                   optimality=optimality, bodies=bodies, roles=roles)
    md = out_dir / "report.md"
    md.write_text(render_markdown(blocks), encoding="utf-8")
    page = out_dir / "report.html"
    page.write_text(render_html(blocks, title=blocks[0][2]), encoding="utf-8")
    bodies = _bodies_of(results, bodies, roles)
    return {"report_md": md, "report_html": page, "figures": figures, "claims": evaluate_claims(results, roles=roles),
            "bodies_claims": bodies_claims(bodies, roles=roles) if bodies is not None else []}
