"""The report's "With bodies" section: do the paper's physical-limit claims (1 to 3) survive
robots that cannot overlap?

The claims are checked by :func:`leaderlab.report._claims.evaluate_claims` itself, with
whatever decision rules it has, twice on the same networks and leaders, each time with one model
playing the role "with physical limits": the speed-limited points (the ``limits`` role,
``saturated`` with its convergence time) and the bodies (the ``bodies`` role, ``physical`` with
its **settle time**: with bodies the exact limit is usually unreachable, so a run's time is the
first time after which no robot moves more than 1 mm over the next second; a run that did not
settle within its budget counts as a run that did not converge, one that met Definition 1 first
keeps that time, :mod:`leaderlab.report._rows`). The parts without limits are left out: bodies
say nothing about the ideal protocol.

A run may hold more than one model of bodies (``paper-bodies``: ``physical``, whose stalled
robots push, and ``physical_avoid``, the same bodies with collision avoidance, which do not):
every label whose rows have settle times is checked the same way (:func:`body_roles`), and a
claim whose verdict differs between them is one that depends on how hard a stalled robot pushes
(the pushing bodies are the optimistic end, ``physical``'s docstring; avoidance the end where
nobody pushes). Leader sets are described by their limit's feasibility for bodies and, where the
run stores it, their ``spacing`` objective; ``feasible_rate`` (leaders chosen for bodies) is
compared with the paper's methods on the same networks by paired differences
(:func:`leaderlab.report._decisions.compare`).
"""

import math

import numpy as np

from .._paper import ALGORITHMS, LIMIT_CLAIMS
from .._roles import Role, resolve_roles
from ._claims import evaluate_claims
from ._decisions import CONTRADICTED, SUPPORTED, Evidence, Measure, compare
from ._rows import role_rows

__all__ = ["bodies_claims", "bodies_blocks", "body_roles", "feasibility_table", "feasible_rate_table"]

#: The method that chooses leaders for bodies (``selection._feasible``).
FEASIBLE = "feasible_rate"


def body_roles(results, roles=None):
    """The roles of bodies in ``results``: the ``bodies`` role, then every other model label
    whose rows have settle times (e.g. ``physical_avoid``), each read by its settle time."""
    roles = resolve_roles(roles)
    body = roles["bodies"]
    if body is None or not len(results):
        return []
    out = [body] if body.model in set(results["model"]) else []
    if "settle_time" in results.columns:
        timed = results[np.isfinite(results["settle_time"].astype(float))]
        for label in sorted(set(timed["model"]) - {body.model}):
            if roles["limits"] is None or label != roles["limits"].model:
                out.append(Role("bodies", label, "settle_time"))
    return out


def bodies_claims(results, *, ks=None, roles=None, body=None):
    """``[(number, text, points_claim, bodies_claim)]`` for claims 1 to 3, each a
    :class:`~leaderlab.report._claims.Claim` evaluated with one role only, "with physical
    limits", played by the points (``roles["limits"]``) and by the bodies (``roles["bodies"]``);
    ``roles`` over the paper's bindings as in :func:`~leaderlab.report._claims.evaluate_claims`.
    A claim is None where its model has no rows. ``body``: another :class:`Role` to play the
    bodies (one of :func:`body_roles`)."""
    roles = resolve_roles(roles)
    if body is not None:
        roles = {**roles, "bodies": body}
    present = set(results["model"]) if len(results) else set()
    only = dict.fromkeys(roles)

    def claims(role):
        if role is None or role.model not in present:
            return {}
        return {c.number: c for c in evaluate_claims(results, ks=ks, numbers=LIMIT_CLAIMS,
                                                     roles={**only, "limits": role})}

    pc, bc = claims(roles["limits"]), claims(roles["bodies"])
    out = []
    for n in LIMIT_CLAIMS:
        c = bc.get(n) or pc.get(n)
        if c is None:
            continue
        out.append((n, c.text, pc.get(n), bc.get(n)))
    return out


def _verdict(points, bodies):
    if bodies is None or bodies.status == "not evaluable":
        return "not evaluable with bodies"
    if points is None or points.status == "not evaluable":
        return f"{bodies.status} with bodies (no points to compare)"
    if points.status == bodies.status:
        return f"unchanged: {bodies.status} for points and for bodies"
    return f"changes: {points.status} for points, {bodies.status} with bodies"


def _limits_text(claim):
    """The claim's status and its evaluable parts (those with limits: nobody plays the role
    without limits here, so those parts are not evaluable and left out)."""
    if claim is None:
        return "-"
    bits = []
    for part in getattr(claim, "parts", ()):
        if part.status == "not evaluable":
            continue
        s, n = part.support
        bits.append(f"{part.name}: {part.status} (the band supports it at {s} of {n} k)")
    return claim.status.upper() + (": " + "; ".join(bits) if bits else "")


def readings_rows(number, claims):
    """Rows of the readings table for claim ``number``: one per evaluable part of each
    ``(model, Claim)``, its status, the band's sentence and the networks that would decide it."""
    return [[str(number), f"`{who}`", part.status, part.sentence, part.power or "(decided at every k)"]
            for who, c in claims for part in getattr(c, "parts", ()) if part.status != "not evaluable"]


def readings_blocks(rows):
    """The readings table and its lead paragraph; [] without rows."""
    if not rows:
        return []
    return [("p", "Where each model's verdict comes from, and how many networks would decide the cells "
                  "left undecided (the observed effects and spreads taken as true, 80% power at the "
                  "band's level; `networks_needed`): a claim undecided here is one these networks "
                  "cannot settle, not one shown false."),
            ("table", ["#", "model", "status", "the 95% band, by k", "networks that would decide the rest"], rows)]


def _fmt(x, digits=3):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "inf"
    return f"{x:.{digits}g}"


def feasibility_table(results, roles=None):
    """Rows ``[k, method, sets, feasible, median spacing]``: how many of each method's leader
    sets (one per network) have a limit that fits the bodies (the bodies model's ``feasible``
    observable) and their limit's median ``spacing`` (m, where the run stores it); for
    ``feasible_rate``, sets are the networks where it found one."""
    roles = resolve_roles(roles)
    body = roles["bodies"]
    if body is None or not len(results):
        return []
    first = results[results["model"] == body.model]
    out = []
    for (k, method), g in first.groupby(["k", "method"], sort=True):
        chosen = g[g["status"] != "selection_failed"] if "status" in g.columns else g
        spacing = chosen["spacing"].astype(float) if "spacing" in chosen.columns else None
        out.append([int(k), method, len(chosen), int(chosen["feasible"].astype(bool).sum()), len(g),
                    float(spacing.median()) if spacing is not None and len(spacing) else math.nan])
    return out


def feasible_rate_table(results, roles=None):
    """Rows ``[model, k, runs, usable, (paired record against each paper method)...]``:
    ``feasible_rate``'s time (the role's: settle time, or Definition 1's where it was met first)
    against each of the paper's methods on the networks where both have one: ``{method: Question}``
    by :func:`~leaderlab.report._decisions.compare` (supported: feasible_rate shown faster, by the
    paired sign-flip test of the ratio of mean times at one-sided ``ALPHA``)."""
    out = []
    if not len(results) or FEASIBLE not in set(results["method"]):
        return out
    for role in body_roles(results, roles):
        rows = role_rows(results, role)
        measure = Measure(role.model, role.time, "lower")
        ev = Evidence(rows, {measure: rows})
        for k in ev.ks:
            mine = rows[(rows["method"] == FEASIBLE) & (rows["k"] == k)]
            ran = mine[mine["status"] != "selection_failed"] if "status" in mine.columns else mine
            if not len(ran):
                continue
            recs = {m: compare(ev, FEASIBLE, m, measure, k) for m in ALGORITHMS if m in ev.methods}
            out.append([role.model, int(k), len(ran), int(np.isfinite(ran[role.time].astype(float)).sum()),
                        int(ran["converged"].astype(bool).sum()), recs])
    return out


def _ratio_cell(q):
    """An undecided comparison's ratio and 90% interval (``evidence`` names only deciding ones)."""
    rec = q.records()[0]
    return f"{rec['a']} / {rec['b']}: {rec['ratio']:.3g} [{rec['low']:.3g}, {rec['high']:.3g}] (n={rec['n']}, {rec['interval']})"


def bodies_blocks(results, figures, *, roles=None, claims=None):
    """The blocks (see :mod:`leaderlab.report._report`) of the "With bodies" section, from a run
    holding the model that plays ``bodies`` (``physical``); [] when it holds none. ``claims``:
    :func:`bodies_claims` of the same run, when the caller has them."""
    roles = resolve_roles(roles)
    body, points = roles["bodies"], roles["limits"]
    if body is None or not len(results) or body.model not in set(results["model"]):
        return []
    phys = results[results["model"] == body.model]
    time = body.time.replace("_", " ")
    beside = f"the `{points.model}` rows beside them" if points is not None else "the other rows"
    B = [("h", 2, "With bodies: e-puck2 robots that cannot overlap")]
    n_runs = len(phys)
    settled = np.isfinite(phys["settle_time"].astype(float))
    B.append(("p", (
        f"{n_runs} runs of the `{body.model}` model (e-puck2 robots as rigid discs of radius 37 mm, "
        f"0.13 kg, bounded traction, in pymunk) on the same networks and leaders as {beside}. "
        f"{int(phys['feasible'].astype(bool).sum())} of {n_runs} had a feasible "
        f"limit (no two limit positions closer than 74 mm); {int(phys['converged'].sum())} met "
        f"Definition 1; {int(settled.sum())} settled (no robot moving more than 1 mm over the next "
        f"second) within the step budget. A body run's time below is its {time}; one that met "
        f"Definition 1 first keeps that time, one with neither counts as not converged.")))
    rows = []
    readings = []
    said = []
    others = body_roles(results, roles)[1:]
    other_claims = {r.model: {n: bc for n, _, _, bc in bodies_claims(results, roles=roles, body=r)}
                    for r in others}
    for n, text, pc, bc in (claims if claims is not None else bodies_claims(results, roles=roles)):
        row = [str(n), text, _limits_text(pc), _limits_text(bc)]
        verdict = _verdict(pc, bc)
        for r in others:
            oc = other_claims[r.model].get(n)
            row.append(_limits_text(oc))
            if oc is not None and bc is not None:
                verdict += ("; " if verdict else "") + (
                    f"the same with `{r.model}`" if oc.status == bc.status else
                    f"`{r.model}`: {oc.status} (depends on how hard a stalled robot pushes)")
        rows.append(row + [verdict])
        readings += readings_rows(n, [(points.model if points else "-", pc), (body.model, bc)] + [
            (r.model, other_claims[r.model].get(n)) for r in others])
        said.append(f"claim {n} {bc.status if bc else 'is not evaluable'}"
                    + "".join(f", with `{r.model}` {other_claims[r.model][n].status}" for r in others
                              if other_claims[r.model].get(n) is not None)
                    + (f" (points: {pc.status})" if pc else ""))
    if said:
        B.append(("p", "**With bodies, from these data: " + "; ".join(said) + ".** (Only the parts "
                       "with physical limits are checked: bodies say nothing about the ideal protocol.)"))
    B.append(("h", 3, "The paper's physical-limit claims, points against bodies"))
    B.append(("p", "Each claim checked by the same rules as the other claims (`evaluate_claims`), with one "
                   "model playing \"with physical limits\": the speed-limited points and their convergence "
                   f"time, then the bodies and their {time}."))
    B.append(("table", ["#", "claim", f"points ({points.spec if points else '-'})",
                        f"bodies ({body.model}, {time})"] + [f"bodies ({r.model}, {time})" for r in others]
              + ["verdict"], rows))
    B += readings_blocks(readings)
    feas = feasibility_table(results, roles)
    if feas:
        B.append(("h", 3, "Which leader sets fit the bodies"))
        B.append(("p", "A set fits when no two of its limit positions, leaders included, are closer than "
                       "two body radii (74 mm): per k and method, how many of its sets (one per network) "
                       f"fit, and the median closest pair of their limit. `{FEASIBLE}` runs only where it "
                       "found a fitting set (it fails, `selection_failed`, elsewhere)."))
        B.append(("table", ["k", "method", "sets", "fit the bodies", "of networks", "median spacing (m)"],
                  [[str(k), m, str(a), str(f), str(t), _fmt(sp, 3)] for k, m, a, f, t, sp in feas]))
    fr = feasible_rate_table(results, roles)
    if fr:
        B.append(("h", 3, f"`{FEASIBLE}` against the paper's methods, with bodies"))
        B.append(("p", f"The ratio of mean times (`{FEASIBLE}` over the other method; below 1: `{FEASIBLE}` "
                       "faster) on the networks where both have a time, with its 90% paired sign-flip "
                       "interval (one-sided 5%, the report's rule for a direction); 'faster'/'slower' where "
                       "the interval excludes 1."))
        table = []
        for model, k, ran, usable, conv, recs in fr:
            cells = []
            for m, q in recs.items():
                word = {SUPPORTED: "faster", CONTRADICTED: "slower"}.get(q.outcome, "undecided")
                cells.append(f"{m}: {word}, " + (q.evidence() or _ratio_cell(q)))
            table.append([model, str(k), str(ran), str(usable), str(conv), "<br>".join(cells)])
        B.append(("table", ["model", "k", f"{FEASIBLE} runs", "with a time", "met Definition 1",
                            "against each method"], table))
    # Per method: what bodies do, over every k.
    B.append(("h", 3, "What the bodies did, by method (every k)"))
    table = []
    for method, g in phys.groupby("method", sort=True):
        st = g["settle_time"].astype(float)
        fin = st[np.isfinite(st)]
        table.append([method, str(len(g)), f"{g['feasible'].astype(bool).mean():.0%}",
                      f"{np.isfinite(st).mean():.0%}", _fmt(float(fin.mean()) if len(fin) else math.nan),
                      _fmt(float(g["residual_error"].mean())), _fmt(float(g["contacts"].mean())),
                      _fmt(float(g["min_distance"].min()), 5),
                      _fmt(float(g["leader_displacement"].mean())),
                      _fmt(float(g["leader_displacement"].max()))])
    B.append(("table", ["method", "runs", "feasible", "settled", "mean settle time (s)",
                        "mean residual error (m)", "mean contact pairs", "smallest centre distance (m)",
                        "mean leader displacement (m)", "largest (m)"], table))
    for rec in figures:
        if rec.name.startswith("bodies_"):
            B.append(("fig", rec))
    return B
