"""The paper's six claims, each decided on a results table by the rules of
:mod:`leaderlab.report._decisions`.

Basimova & Chebotarev, "Clustering as a means of leader selection in consensus networks", make six
claims about their Figs. 1-3 and their conclusion (:data:`leaderlab._paper.CLAIMS`).
:func:`evaluate_claims` checks each one on our data and returns a :class:`Claim` with a status and
the numbers behind it. The rules (fixed in advance, the same for every data set; not tuned to
agree with the paper) are the engine's; this module says which comparison each word of a claim
is, on which methods and in which role.

Roles
-----
The claims speak of the experiment "without physical limits" and "with physical limits": two
roles (:mod:`leaderlab._roles`), played by default by ``euler`` and ``saturated`` with their
Definition 1 ``time`` (:data:`leaderlab._paper.ROLES`); ``roles=`` rebinds them, e.g. to robots
with bodies and their settle time (:mod:`leaderlab.report._bodies`). A role whose model is absent
(or that nobody plays) leaves the parts that need it not evaluable. The convergence rate does not
depend on the dynamics; it is read from the rows of the first model that plays a role
(:func:`leaderlab.report._rows.rate_model`).

Cells are one role (or the rate) and one k, over the ks of the paper's figures (k = 1..9) when the
data has any of them, otherwise over every k present. "Better" is lower for a time and higher for
the rate.

Each word of a claim, in a cell
-------------------------------
- *best* (claim 1; claim 3's *worst* and claim 4's *best rate* alike): better than each other
  method present (:func:`~leaderlab.report._decisions.at_least` with j = m).
- *good for small k* (claim 3): better than more than half of the others (j = m // 2 + 1) at
  k <= ``SMALL_K`` = 3.
- *similar* (claims 2, 6): every pair's ratio of mean times inside ``[1 / 1.25, 1.25]``
  (``SIMILAR_REL``: the larger mean at most 25% above the smaller; the band is symmetric in the
  two methods).
- *close to* (claim 4): k-means' mean rate above 75% of huge random's (``CLOSE_REL``).
- *much smaller spread* (claim 5): each network's absolute deviation from its method's median at
  most ``MUCH_SMALLER`` = 0.5 times the other's, for every pair of (k-means or huge random,
  choose k-leader or random).
- *worse than* (claim 6): max degree shown better than spectral.

Readings of choose k-leader
---------------------------
The paper gives no definition of choose k-leader beyond its cost; ``reading`` names the method
that stands for it (``greedy``, the exact ascending greedy, by default: see
:data:`HEADLINE_READING`). :func:`evaluate_readings` checks the claims that involve it (1, 2, 4,
5) under each reading present in the data.
"""

from dataclasses import dataclass

import numpy as np

from .._paper import CHOOSE_K_LEADER, CLAIMS, FAST, FIG2, FIGURE_KS, READING_CLAIMS, READINGS, ROLE_TEXT
from .._roles import resolve_roles
from ._decisions import (NOT_EVALUABLE, Evidence, Measure, at_least, claim_status, compare, means_claim_status,
                         not_evaluable, part, similar, smaller_spread, summary_sentence, within_fraction)
from ._rows import rate_model, role_rows

__all__ = ["Claim", "evaluate_claims", "evaluate_readings", "claims_and_readings", "HEADLINE_READING", "HEADLINE_WHY",
           "SIMILAR_REL",
           "CLOSE_REL", "MUCH_SMALLER", "SMALL_K"]

SIMILAR_REL = 0.25
CLOSE_REL = 0.25
MUCH_SMALLER = 0.5
SMALL_K = 3

#: The method that stands for choose k-leader in the headline.
HEADLINE_READING = CHOOSE_K_LEADER
HEADLINE_WHY = (
    "it is the most literal ascending reading of the paper's text (k times: compute the eigenvalues and "
    "keep the candidate leader whose grounded Laplacian has the largest smallest eigenvalue), and its "
    "plain and fast realisations cost exactly the paper's 'between O(kn^3) and O(kn^4)' (O(kn^4) with a "
    "fresh eigenvalue per candidate, as greedy_naive; O(kn^3) with one eigendecomposition per step, as "
    "greedy), where top_single costs O(n^3) whatever k and eigenvector_greedy O(kn^3) only; the other "
    "readings are checked beside it because the paper does not define the method")

#: The roles the claims compare methods in.
_ROLES = ("no_limits", "limits")


@dataclass(frozen=True)
class Claim:
    """A paper claim checked against data.

    ``status`` is one of :data:`~leaderlab.report._decisions.STATUSES` (paired rule),
    ``means_status`` the old means-only verdict; ``parts`` hold the rules and per-cell numbers;
    ``summary`` is one sentence with the counts behind the status (``means_summary`` for the
    means-only rule); ``reading`` is the method that stood for choose k-leader.
    """

    number: int
    text: str
    status: str
    parts: tuple
    summary: str
    means_status: str = NOT_EVALUABLE
    means_summary: str = ""
    reading: str = HEADLINE_READING

    def to_dict(self):
        return {
            "number": self.number, "text": self.text, "status": self.status, "summary": self.summary,
            "means_status": self.means_status, "means_summary": self.means_summary, "reading": self.reading,
            "parts": [p.to_dict() for p in self.parts],
        }


class _Study:
    """The claims' view of a results table: the evidence by role, the method groups under a reading."""

    def __init__(self, results, roles, ks, reading, evidence=None):
        self.roles = resolve_roles(roles)
        self.reading = reading
        self.fast = tuple(reading if m == CHOOSE_K_LEADER else m for m in FAST)
        self.fig2 = tuple(reading if m == CHOOSE_K_LEADER else m for m in FIG2)
        self.models = set(results["model"].unique()) if len(results) else set()
        tables = {}
        self.time = {}
        for name in _ROLES:
            role = self.roles[name]
            if role is not None and role.model in self.models:
                self.time[name] = Measure(role.model, role.time, "lower", say=("faster", "slower"))
                tables[self.time[name]] = role_rows(results, role)
        model = rate_model(self.models, self.roles)
        self.rate = None if model is None else Measure(model, "rate", "higher",
                                                       say=("higher in rate", "lower in rate"))
        if self.rate is not None:
            tables[self.rate] = results[results["model"] == model]
        # The evidence does not depend on the reading: the readings of one table share it.
        self.ev = evidence if evidence is not None else Evidence(results, tables, ks=ks, prefer=FIGURE_KS)
        self.methods = self.ev.methods
        self.ks = self.ev.ks

    def label(self, name):
        role = self.roles[name]
        return role.label if role is not None else ROLE_TEXT[name]

    def model(self, name):
        role = self.roles[name]
        return role.model if role is not None else f"(no model plays {name})"

    def missing(self, methods, roles=()):
        out = self.ev.missing_methods(methods)
        for name in roles:
            if name not in self.time:
                role = self.roles[name]
                out.append(role.model if role is not None else f"a model playing {name}")
        return out

    def without(self, methods):
        missing = self.ev.missing_methods(methods)
        return ("evaluated without " + ", ".join(missing) + " (absent from the data)") if missing else ""


def _claim1(st):
    rule = ("at each k, k-means' mean convergence time is compared with each other fast method's (the ratio "
            "of means, paired by network); supported when it is shown lower than every other's, contradicted "
            "when some other's is shown lower, undecided otherwise")
    means_rule = "a cell supports it when k-means has the lowest mean convergence time of the fast methods present"
    parts = []
    for name in _ROLES:
        label = st.label(name)
        others = [m for m in st.fast if m != "kmeans" and m in st.methods]
        miss = st.missing(["kmeans"], [name])
        if miss or not others:
            parts.append(not_evaluable(label, rule, miss or ["every other fast method"], means_rule))
            continue
        measure = st.time[name]
        cells = []
        for k in st.ks:
            mu = st.ev.means(st.fast, measure, k)
            if "kmeans" not in mu or len(mu) < 2:
                continue
            rivals = [m for m in others if m in mu]
            best_other = min(rivals, key=mu.get)
            cells.append({"model": measure.model, "k": k, "means_s": mu, "best_other": best_other,
                          "question": at_least(st.ev, "kmeans", rivals, measure, k, j=len(rivals)),
                          "supports_means": mu["kmeans"] < mu[best_other]})
        parts.append(part(label, rule, means_rule, cells, st.without(st.fast)))
    return parts


def _claim2(st):
    group = ("random", st.reading, "average_degree")
    rule = (f"at each k, every pair of random, {st.reading} and average_degree is compared by its ratio of mean "
            f"convergence times; supported when every pair's ratio is shown inside [1/{1 + SIMILAR_REL:g}, "
            f"{1 + SIMILAR_REL:g}] (equivalence), contradicted when some pair's is shown outside it, undecided "
            "otherwise")
    means_rule = (f"a cell supports it when the means of random, {st.reading} and average_degree convergence "
                  f"time lie within {SIMILAR_REL:.0%} of each other ((max - min) / min <= {SIMILAR_REL})")
    parts = []
    for name in _ROLES:
        label = st.label(name)
        present = [m for m in group if m in st.methods]
        if name not in st.time or len(present) < 2:
            parts.append(not_evaluable(label, rule, st.missing(group, [name]), means_rule))
            continue
        measure = st.time[name]
        cells = []
        for k in st.ks:
            mu = st.ev.means(present, measure, k)
            if len(mu) < 2:
                continue
            lo, hi = min(mu.values()), max(mu.values())
            gap = (hi - lo) / lo if lo > 0 else np.inf
            cells.append({"model": measure.model, "k": k, "means_s": mu, "relative_gap": gap,
                          "question": similar(st.ev, [m for m in present if m in mu], measure, k, SIMILAR_REL),
                          "supports_means": bool(gap <= SIMILAR_REL)})
        parts.append(part(label, rule, means_rule, cells, st.without(group)))
    return parts


def _claim3(st):
    parts = []
    limits, no_limits = st.model("limits"), st.model("no_limits")
    rule_a = (f"at each k ({limits} model), max_degree's mean convergence time is compared with each other fast "
              "method's; supported when it is shown higher than every other's, contradicted when it is shown "
              "lower than some other's, undecided otherwise")
    means_rule_a = (f"a cell ({limits} model) supports it when max_degree has the highest mean convergence time "
                    "of the fast methods present")
    miss = st.missing(["max_degree"], ["limits"])
    others = [m for m in st.fast if m != "max_degree" and m in st.methods]
    name_a = "worst " + st.label("limits")
    if miss or not others:
        parts.append(not_evaluable(name_a, rule_a, miss or ["every other fast method"], means_rule_a))
    else:
        measure = st.time["limits"]
        cells = []
        for k in st.ks:
            mu = st.ev.means(st.fast, measure, k)
            if "max_degree" not in mu or len(mu) < 2:
                continue
            rivals = [m for m in others if m in mu]
            cells.append({"model": measure.model, "k": k, "means_s": mu,
                          "question": at_least(st.ev, "max_degree", rivals, measure, k, j=len(rivals), worse=True),
                          "supports_means": mu["max_degree"] >= max(mu.values())})
        parts.append(part(name_a, rule_a, means_rule_a, cells, st.without(st.fast)))
    rule_b = (f"at each k <= {SMALL_K} ({no_limits} model), max_degree's mean convergence time is compared with "
              "each other fast method's; supported when it is shown lower than more than half of the others' "
              "(j = m // 2 + 1 of the m), contradicted when it is shown higher than so many that it cannot be "
              "(m - j + 1), undecided otherwise")
    means_rule_b = (f"a cell ({no_limits} model, k <= {SMALL_K}) supports it when max_degree's mean convergence "
                    "time is below the median of the fast methods' means")
    name_b = f"good for small k (k <= {SMALL_K}) " + st.label("no_limits")
    miss = st.missing(["max_degree"], ["no_limits"])
    if miss or not others:
        parts.append(not_evaluable(name_b, rule_b, miss or ["every other fast method"], means_rule_b))
    else:
        measure = st.time["no_limits"]
        cells = []
        for k in [k for k in st.ks if k <= SMALL_K]:
            mu = st.ev.means(st.fast, measure, k)
            if "max_degree" not in mu or len(mu) < 2:
                continue
            rivals = [m for m in others if m in mu]
            med = float(np.median(list(mu.values())))
            cells.append({"model": measure.model, "k": k, "means_s": mu, "median_s": med,
                          "question": at_least(st.ev, "max_degree", rivals, measure, k, j=len(rivals) // 2 + 1),
                          "supports_means": mu["max_degree"] < med})
        note = st.without(st.fast) if cells else f"no k <= {SMALL_K} in the data"
        parts.append(part(name_b, rule_b, means_rule_b, cells, note))
    return parts


def _claim4(st):
    rate = st.rate
    rule_a = (f"at each k, huge_random's mean convergence rate is compared with each of kmeans, {st.reading} "
              "and random present; supported when it is shown higher than every other's (a method identical to it "
              "on every network ties: a joint best), contradicted when one of them is shown higher, undecided "
              "otherwise")
    means_rule_a = (f"a cell supports it when huge_random has the highest mean convergence rate (1/s) of kmeans, "
                    f"{st.reading}, random, huge_random present")
    rule_b = (f"at each k, supported when the ratio of k-means' mean rate to huge_random's is shown above "
              f"{1 - CLOSE_REL:g} (k-means within {CLOSE_REL:.0%} of it), contradicted when shown below, undecided "
              "otherwise")
    means_rule_b = f"a cell supports it when k-means' mean rate is at least {1 - CLOSE_REL:.0%} of huge_random's"
    parts = []
    miss = st.missing(["huge_random"])
    others = [m for m in st.fig2 if m != "huge_random" and m in st.methods]
    if miss or not others or rate is None:
        parts.append(not_evaluable("huge random best rate", rule_a, miss or ["every other method of Fig. 2"],
                                   means_rule_a))
    else:
        cells = []
        for k in st.ks:
            mu = st.ev.means(st.fig2, rate, k)
            if "huge_random" not in mu or len(mu) < 2:
                continue
            rivals = [m for m in others if m in mu]
            cells.append({"model": rate.model, "k": k, "mean_rates_per_s": mu,
                          "question": at_least(st.ev, "huge_random", rivals, rate, k, j=len(rivals)),
                          "supports_means": mu["huge_random"] >= max(mu.values())})
        parts.append(part("huge random best rate", rule_a, means_rule_a, cells, st.without(st.fig2)))
    miss = st.missing(["huge_random", "kmeans"])
    if miss or rate is None:
        parts.append(not_evaluable("k-means close to it", rule_b, miss, means_rule_b))
    else:
        cells = []
        for k in st.ks:
            mu = st.ev.means(["kmeans", "huge_random"], rate, k)
            if len(mu) < 2 or mu["huge_random"] <= 0:
                continue
            ratio = mu["kmeans"] / mu["huge_random"]
            cells.append({"model": rate.model, "k": k, "mean_rates_per_s": mu, "ratio": ratio,
                          "question": within_fraction(st.ev, "kmeans", "huge_random", rate, k, 1.0 - CLOSE_REL),
                          "supports_means": bool(ratio >= 1 - CLOSE_REL)})
        parts.append(part("k-means close to it", rule_b, means_rule_b, cells))
    return parts


def _claim5(st):
    good = [m for m in ("kmeans", "huge_random") if m in st.methods]
    bad = [m for m in (st.reading, "random") if m in st.methods]
    rule = (f"at each k, for every pair of (kmeans or huge_random, {st.reading} or random), the ratio of their mean "
            "absolute deviations of convergence time from each method's median (paired by network); supported when "
            f"every pair's is shown below {MUCH_SMALLER}, contradicted when some pair's is shown above it, "
            "undecided otherwise")
    means_rule = (f"a cell supports it when the larger spread (max - min of convergence time) of "
                  f"kmeans/huge_random is at most {MUCH_SMALLER} x the smaller spread of {st.reading}/random")
    parts = []
    for name in _ROLES:
        label = st.label(name)
        if name not in st.time or not good or not bad:
            parts.append(not_evaluable(label, rule, st.missing(["kmeans", "huge_random", st.reading, "random"],
                                                               [name]), means_rule))
            continue
        measure = st.time[name]
        cells = []
        for k in st.ks:
            sp = st.ev.means(good + bad, measure, k, stat="spread")
            g = [m for m in good if m in sp]
            b = [m for m in bad if m in sp]
            if not g or not b:
                continue
            cells.append({"model": measure.model, "k": k, "spreads_s": sp,
                          "question": smaller_spread(st.ev, [(p, q) for p in g for q in b], measure, k, MUCH_SMALLER),
                          "supports_means": bool(max(sp[m] for m in g) <= MUCH_SMALLER * min(sp[m] for m in b))})
        note = st.without(("kmeans", "huge_random", st.reading, "random"))
        parts.append(part(label, rule, means_rule, cells, note))
    return parts


def _claim6(st):
    measures = list(dict.fromkeys(st.time[n] for n in _ROLES if n in st.time))
    rule_a = (f"at each k, supported when the ratio of agglomerative's to k-means' mean convergence time is shown "
              f"inside [1/{1 + SIMILAR_REL:g}, {1 + SIMILAR_REL:g}] (equivalence), contradicted when shown outside, "
              "undecided otherwise")
    means_rule_a = f"a cell supports it when agglomerative's mean convergence time is within {SIMILAR_REL:.0%} of k-means'"
    rule_b = ("at each k, supported when spectral's mean convergence time is shown higher than max_degree's, "
              "contradicted when shown lower, undecided otherwise")
    means_rule_b = "a cell supports it when spectral's mean convergence time is larger than max_degree's"
    parts = []
    no_models = [] if measures else st.missing([], _ROLES)
    miss = st.missing(["agglomerative", "kmeans"]) or no_models
    if miss:
        parts.append(not_evaluable("agglomerative similar to k-means", rule_a, miss, means_rule_a))
    else:
        cells = []
        for measure in measures:
            for k in st.ks:
                mu = st.ev.means(["agglomerative", "kmeans"], measure, k)
                if len(mu) < 2 or mu["kmeans"] <= 0:
                    continue
                rel = abs(mu["agglomerative"] - mu["kmeans"]) / mu["kmeans"]
                cells.append({"model": measure.model, "k": k, "means_s": mu, "relative_gap": rel,
                              "question": similar(st.ev, ["agglomerative", "kmeans"], measure, k, SIMILAR_REL),
                              "supports_means": bool(rel <= SIMILAR_REL)})
        parts.append(part("agglomerative similar to k-means", rule_a, means_rule_a, cells))
    miss = st.missing(["spectral", "max_degree"]) or no_models
    if miss:
        parts.append(not_evaluable("spectral worse than max degree", rule_b, miss, means_rule_b))
    else:
        cells = []
        for measure in measures:
            for k in st.ks:
                mu = st.ev.means(["spectral", "max_degree"], measure, k)
                if len(mu) < 2:
                    continue
                cells.append({"model": measure.model, "k": k, "means_s": mu,
                              "question": compare(st.ev, "max_degree", "spectral", measure, k),
                              "supports_means": mu["spectral"] > mu["max_degree"]})
        parts.append(part("spectral worse than max degree", rule_b, means_rule_b, cells))
    return parts


_CHECKS = {1: _claim1, 2: _claim2, 3: _claim3, 4: _claim4, 5: _claim5, 6: _claim6}


def _text(number, reading):
    text = CLAIMS[number]
    if reading != HEADLINE_READING and number in READING_CLAIMS:
        text += f" (choose-k-leader read as {reading})"
    return text


def evaluate_claims(results, *, ks=None, reading=HEADLINE_READING, numbers=None, roles=None):
    """Check the paper's claims on ``results`` (a :func:`read_results` DataFrame).

    Parameters
    ----------
    results : DataFrame
    ks : iterable of int, optional
        The cells' ks (default: k = 1..9 as in the paper's figures when present, otherwise every
        k in the data).
    reading : str
        The method that stands for choose k-leader (default ``greedy``).
    numbers : iterable of int, optional
        The claims to check (default all six).
    roles : dict, optional
        ``{role: Role, "MODEL[:OBSERVABLE]" or None}`` over the paper's bindings
        (:func:`leaderlab._roles.resolve_roles`): which model plays "without physical limits"
        (``no_limits``) and "with physical limits" (``limits``), and which observable is its time.

    Returns
    -------
    list of Claim
        In the paper's order. The rules are in this module's and
        :mod:`leaderlab.report._decisions`' docstrings.

    Examples
    --------
    k-means about one second faster than random on each of eight networks, without physical
    limits only (so the part with limits is not evaluable):

    >>> import pandas as pd
    >>> t = [1.0, 1.2, 0.9, 1.1, 1.0, 0.8, 1.3, 0.95]
    >>> d = [1.0, 1.1, 0.9, 1.05, 0.95, 1.0, 1.2, 0.85]
    >>> rows = pd.DataFrame({"repetition": list(range(8)) * 2, "network_seed": list(range(8)) * 2,
    ...                      "k": 1, "model": "euler", "method": ["kmeans"] * 8 + ["random"] * 8,
    ...                      "time": t + [x + e for x, e in zip(t, d)], "converged": True, "rate": 1.0})
    >>> claim = evaluate_claims(rows, numbers=[1])[0]
    >>> claim.status, [p.status for p in claim.parts]
    ('holds', ['holds', 'not evaluable'])
    >>> evaluate_claims(rows, numbers=[1], roles={"no_limits": None})[0].status
    'not evaluable'
    """
    return _evaluate(_Study(results, roles, ks, reading), numbers)


def _evaluate(st, numbers=None):
    claims = []
    for number, check in _CHECKS.items():
        if numbers is not None and number not in numbers:
            continue
        parts = tuple(check(st))
        claims.append(Claim(number=number, text=_text(number, st.reading),
                            status=claim_status(parts), parts=parts,
                            summary=summary_sentence(parts),
                            means_status=means_claim_status(p.means_status for p in parts),
                            means_summary=summary_sentence(parts, means=True), reading=st.reading))
    return claims


def evaluate_readings(results, *, ks=None, roles=None):
    """The claims that involve choose k-leader (:data:`leaderlab._paper.READING_CLAIMS`) under
    each reading present.

    Returns ``{reading: [Claim, ...]}`` for the methods of :data:`leaderlab._paper.READINGS` in
    ``results``, the headline reading first.
    """
    return claims_and_readings(results, ks=ks, roles=roles, headline=False)[1]


def claims_and_readings(results, *, ks=None, roles=None, headline=True):
    """``(claims, readings)``: :func:`evaluate_claims` (every claim, the headline reading; None
    when not ``headline``) and :func:`evaluate_readings`, on one shared evidence (the readings'
    tests are the same comparisons)."""
    present = set(results["method"].unique()) if len(results) else set()
    first = _Study(results, roles, ks, HEADLINE_READING)
    claims = _evaluate(first) if headline else None
    readings = {}
    for r in READINGS:
        if r not in present:
            continue
        st = first if r == HEADLINE_READING else _Study(results, roles, ks, r, evidence=first.ev)
        if claims is not None and r == HEADLINE_READING:
            readings[r] = [c for c in claims if c.number in READING_CLAIMS]
        else:
            readings[r] = _evaluate(st, READING_CLAIMS)
    return claims, readings
