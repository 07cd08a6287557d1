"""The decision engine behind the report's claims: paired comparisons of methods and the rules
that turn them into verdicts.

It knows a results table only through :class:`Measure` (the rows of one model, one of their
columns, and which way is better) and methods only as the names it is given; which model plays
which part of a study and what a claim says are the callers' (:mod:`leaderlab.report._claims`
holds the paper's six claims).

Comparisons
-----------
Every method of a sweep runs on the same networks, so two methods are compared on pairs, one per
network (``(repetition, network_seed)``; a value must be usable,
:mod:`leaderlab.experiments._summaries`: a time needs a run that converged, so a pair with one
that did not is dropped and counted). A comparison of A with B is their **ratio of means**
``R = mean(A) / mean(B)`` over the pairs, decided by the paired sign-flip (permutation) test
of :mod:`leaderlab.experiments._paired`: exact for up to 13 networks (every flip), else the
identity and ``RESAMPLES`` = 9,999 seeded random flips, shared by every comparison of the study.
"R > c is shown at level a" is "c lies below the lower end of R's 1 - 2a interval".

Levels
------
- A **direction** (A lower than B, A at least a fraction of B, ...) is a one-sided test at
  ``ALPHA`` = 5%; the interval shown beside it is the 90% interval, whose ends are the two
  one-sided 5% bounds. Both directions are tested, so a cell can be shown either way.
- **Equivalence** (*similar*) is two one-sided tests at 5% (TOST): the 90% interval of the
  ratio inside the margin.
- Inside a cell, a rule that needs *every* one of several comparisons (best: better than each
  other method; similar: every pair) tests each at 5% (an intersection-union test needs no
  correction); a rule that is broken by *any* one (a single loss breaks best) tests each at
  ``5% / m`` (Bonferroni over the m comparisons).
- The **band** of a part (:func:`part`) covers every comparison of the part at every k at once
  with probability ``BAND_LEVEL`` = 95% (max-t over the part's comparisons, from the same flips:
  :func:`leaderlab.experiments._paired.max_t_band`); what it excludes anywhere is shown at
  familywise 5%, over every k and comparison and both directions together.

The rule of a cell (a question at one k; m the number of other methods)
-----------------------------------------------------------------------
- :func:`compare`, *A better than B*: supported when shown, contradicted when the opposite is.
- :func:`at_least`, *A better than at least j of the m others* (``j = m``: *best*; with
  ``worse``: worst): supported by j wins at level ``ALPHA / (m - j + 1)``, contradicted by
  ``m - j + 1`` losses at level ``ALPHA / j``, undecided otherwise. **Joint best**: a rival with
  exactly A's values on every network (the same leaders, e.g. two exact searches at k = 1) ties
  with A; for best and worst (``j = m``) a tie counts as a win, because "best" then means
  "no other method is better": the cell is supported when A beats every rival that is not
  identical to it and the report names the identical ones. For fewer than all (``j < m``) a
  tie counts for neither side.
- :func:`similar`, every pair of a group within the margin ``[1 / (1 + rel), 1 + rel]``:
  supported when every pair's 90% interval lies inside it (TOST), contradicted when some pair's
  interval at ``ALPHA / pairs`` lies outside it, undecided otherwise.
- :func:`within_fraction`, *A at least a fraction f of B* (higher is better; lower: at most
  ``B / f``): supported when shown, contradicted when the opposite is shown.
- :func:`smaller_spread`, *A's spread at most a factor of B's*, for every pair given: a range
  (max - min) has no paired differences and is set by its two most extreme networks, so the
  spread is compared on each network's absolute deviation from its method's median: the ratio
  of mean deviations shown below the factor for every pair (supported), above it for some pair at
  ``ALPHA / pairs`` (contradicted), undecided otherwise.

Each cell's rule is read twice: **pointwise**, on each comparison's own interval at the levels
above (the cell's outcome, with the interval that decided it), and on the **band** (levels
replaced by the band's simultaneous intervals). A part's verdict is read from the band.

Parts and claims
----------------
A part (:func:`part`) is one question asked at several k. Its **status** reads the band's outcome
at every k (:func:`part_status`): it **holds** when the band supports it at every k; **does not
hold** when the band contradicts it at some k and supports it at none; is **mixed** when the band
supports it at some k and contradicts it at others; and is **undecided** otherwise (contradicted
nowhere, supported not everywhere). A claim (:func:`claim_status`) is read the same way over every
k of every evaluable part at once: it holds when every part holds, is mixed when it is shown true
somewhere and false somewhere else, does not hold when shown false somewhere and true nowhere,
and is undecided otherwise. (A claim is a statement about every k: one k where the band shows it
false is enough to say it does not hold there; the status and the sentence say where.) A part
whose data is missing is **not evaluable** (:func:`not_evaluable`); a claim with no evaluable part
is not evaluable.

For an undecided k, :attr:`Part.power` gives about how many networks would decide it in the
direction its estimates point (80% power at the band's level, the observed effect and spread
taken as true: :func:`leaderlab.experiments._paired.networks_needed`).

**Means only** (the rule of earlier releases, kept so a reader sees what the statistics changed):
each cell also says whether its *means* order as the claim says; a part holds at >= 75% such
cells, does not hold at <= 25%, is mixed otherwise (:func:`means_part_status`).
"""

import math
from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np

from ..experiments._paired import SignFlips, max_t_band, networks_needed, ratio_test
from ..experiments._summaries import paired_arrays

__all__ = ["Measure", "Evidence", "Comparison", "Question", "Part", "compare", "at_least", "similar",
           "within_fraction", "smaller_spread", "part", "not_evaluable", "part_status", "means_part_status",
           "claim_status", "means_claim_status", "summary_sentence", "ratio_text", "ks_text", "networks_text", "STATUSES",
           "OUTCOMES", "HOLDS", "FAILS", "MIXED", "UNDECIDED", "NOT_EVALUABLE", "SUPPORTED", "CONTRADICTED",
           "ALPHA", "BAND_LEVEL", "HOLDS_AT", "FAILS_AT", "MARGINS"]

HOLDS = "holds"
FAILS = "does not hold"
MIXED = "mixed"
UNDECIDED = "undecided"
NOT_EVALUABLE = "not evaluable"
STATUSES = (HOLDS, FAILS, MIXED, UNDECIDED, NOT_EVALUABLE)

SUPPORTED, CONTRADICTED = "supported", "contradicted"
OUTCOMES = (SUPPORTED, CONTRADICTED, UNDECIDED)

#: One-sided level of every pointwise decision (the interval shown is the 1 - 2 ALPHA one).
ALPHA = 0.05
#: Simultaneous coverage of a part's band.
BAND_LEVEL = 0.95
#: The means-only rule's thresholds (the old rule).
HOLDS_AT = 0.75
FAILS_AT = 0.25
#: The margins of the sensitivity table of every "similar" and "close to".
MARGINS = (0.10, 0.25, 0.50)


@dataclass(frozen=True)
class Measure:
    """What a comparison reads: the rows of ``model``, their column ``column``, which way is
    better (``"lower"`` or ``"higher"``), and optionally the words for better and worse in the
    report's sentences (``say``, e.g. ``("faster", "slower")``; default "lower in time" ...)."""

    model: str
    column: str
    better: str = "lower"
    say: tuple = None

    @property
    def sign(self):
        """The sign of ``mean(A - B)`` when A is better."""
        return 1 if self.better == "higher" else -1

    @property
    def words(self):
        """``(better, worse)`` in words."""
        if self.say:
            return tuple(self.say)
        low, high = f"lower in {self.column}", f"higher in {self.column}"
        return (low, high) if self.better == "lower" else (high, low)


#: One paired comparison: ``a / b`` on ``measure`` at ``k``; ``kind`` "value" (the measure) or
#: "deviation" (each network's absolute deviation from its method's median).
Comparison = namedtuple("Comparison", "a b measure k kind")


class Evidence:
    """A results table as the rules read it: per-cell statistics, paired values and their tests,
    cached; the sign flips every comparison shares.

    Parameters
    ----------
    results : DataFrame
        A :func:`leaderlab.read_results` table (for the methods and ks present).
    tables : dict
        ``{Measure: rows}``: the rows each measure reads (its model's rows, the measure's column
        as the caller defines it).
    ks : iterable of int, optional
        The cells' ks; default the ks of ``prefer`` present in the data, else every k present.
    prefer : iterable of int
        See ``ks``.
    flips : SignFlips, optional
        Default: built from every network of ``tables`` (:mod:`leaderlab.experiments._paired`).
    """

    def __init__(self, results, tables, *, ks=None, prefer=(), flips=None):
        self.tables = dict(tables)
        self.methods = set(results["method"].unique()) if len(results) else set()
        present = sorted(int(k) for k in results["k"].unique()) if len(results) else []
        if ks is None:
            ks = [k for k in present if k in set(prefer)] or present
        self.ks = [int(k) for k in ks if int(k) in present]
        self._flips = flips
        self._arrays = {}
        self._pairs = {}
        self._tests = {}

    @property
    def flips(self):
        """The study's :class:`~leaderlab.experiments._paired.SignFlips`."""
        if self._flips is None:
            keys = set()
            for rows in self.tables.values():
                if len(rows):
                    keys.update(zip(rows["repetition"].astype("int64"), rows["network_seed"].astype("int64")))
            self._flips = SignFlips(sorted(keys))
        return self._flips

    def has(self, measure):
        """Whether ``measure`` has rows."""
        return measure is not None and measure in self.tables and len(self.tables[measure]) > 0

    def _cell(self, measure, k):
        """``(keys, {method: column}, values, present)`` of one measure at one k."""
        if measure not in self._arrays:
            arrays = paired_arrays(self.tables[measure], model=measure.model, metric=measure.column)
            self._arrays[measure] = {k: (keys, {m: j for j, m in enumerate(methods)}, v, p)
                                     for k, (keys, methods, v, p) in arrays.items()}
        return self._arrays[measure].get(k)

    def means(self, methods, measure, k, stat="mean"):
        """``{method: the cell's stat}`` (``mean``, or ``spread``: max - min) over the usable values
        of the cell, for the methods that have one."""
        cell = self._cell(measure, k)
        out = {}
        if cell is None:
            return out
        _, col, values, _ = cell
        for m in methods:
            if m in col:
                v = values[:, col[m]]
                v = v[np.isfinite(v)]
                if v.size:
                    out[m] = float(v.mean()) if stat == "mean" else float(v.max() - v.min())
        return out

    def _pair(self, a, b, measure, k):
        key = (a, b, measure, k)
        if key not in self._pairs:
            cell = self._cell(measure, k)
            if cell is None or a not in cell[1] or b not in cell[1]:
                seen = 0 if cell is None else int(sum(cell[3][:, cell[1][m]].sum() for m in (a, b) if m in cell[1]))
                self._pairs[key] = (np.zeros(0), np.zeros(0), seen, np.zeros((0, 2), dtype=np.int64))
            else:
                keys, col, values, present = cell
                x, y = values[:, col[a]], values[:, col[b]]
                both = np.isfinite(x) & np.isfinite(y)
                seen = int(np.count_nonzero(present[:, col[a]] | present[:, col[b]]))
                self._pairs[key] = (x[both], y[both], seen - int(both.sum()), keys[both])
        return self._pairs[key]

    def pairs(self, a, b, measure, k):
        """``(x, y, dropped)``: a's and b's values on the networks where both have one, and how
        many networks held one of them without a usable value of each."""
        return self._pair(a, b, measure, k)[:3]

    def values(self, comp):
        """``(x, y, columns)`` of a :data:`Comparison`: the paired values it compares (deviations
        from each method's median for ``kind="deviation"``) and the flips' columns of their
        networks."""
        x, y, _, keys = self._pair(comp.a, comp.b, comp.measure, comp.k)
        if comp.kind == "deviation" and x.size:
            x, y = np.abs(x - np.median(x)), np.abs(y - np.median(y))
        return x, y, self.flips.columns(keys) if len(keys) else np.zeros(0, dtype=np.intp)

    def test(self, comp):
        """The :class:`~leaderlab.experiments._paired.RatioTest` of a comparison (cached)."""
        if comp not in self._tests:
            x, y, cols = self.values(comp)
            self._tests[comp] = ratio_test(x, y, self.flips, cols)
        return self._tests[comp]

    def identical(self, comp):
        """Whether both methods have exactly the same values on every paired network."""
        x, y, _, _ = self._pair(comp.a, comp.b, comp.measure, comp.k)
        return x.size > 0 and bool(np.array_equal(x, y))

    def dropped(self, comp):
        """Networks that held one of the two methods without a usable value of each."""
        return self._pair(comp.a, comp.b, comp.measure, comp.k)[2]

    def missing_methods(self, methods):
        """The methods of ``methods`` absent from the data."""
        return [m for m in methods if m not in self.methods]


# -- how a rule reads intervals -----------------------------------------------------------------
class _Pointwise:
    """Each comparison on its own interval, at the level the rule asks."""

    band = False

    def __init__(self, tests):
        self.tests = tests

    def above(self, i, c, level):
        return self.tests[i].shown_above(c, level)

    def below(self, i, c, level):
        return self.tests[i].shown_below(c, level)

    def bounds(self, i, level):
        return self.tests[i].interval(level)


class _OnBand:
    """Each comparison on the part's simultaneous band (levels do not apply)."""

    band = True

    def __init__(self, low, high):
        self.low, self.high = low, high

    def above(self, i, c, level=None):
        return bool(self.low[i] > c)

    def below(self, i, c, level=None):
        return bool(self.high[i] < c)

    def bounds(self, i, level=None):
        return float(self.low[i]), float(self.high[i])


def _g(x, digits=3):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return f"{x:.{digits}g}"


def ratio_text(rec, level=None):
    """A comparison record as text: ``a / b: ratio [low, high] (n=, level)``."""
    cover = "" if level is None else f", {level}"
    dev = "deviation " if rec.get("kind") == "deviation" else ""
    return (f"{dev}{rec['a']} / {rec['b']}: {_g(rec['ratio'])} [{_g(rec['low'])}, {_g(rec['high'])}] "
            f"(n={rec['n']}{cover})")


def _cover(level):
    """A one-sided level as the two-sided coverage of its interval: 0.05 -> '90%'."""
    c = 100 * (1 - 2 * level)
    return f"{c:.0f}%" if abs(c - round(c)) < 1e-9 else f"{c:.1f}%"


class Question:
    """One cell's question: the comparisons it reads and how their intervals answer it.

    Built by :func:`compare`, :func:`at_least`, :func:`similar`, :func:`within_fraction` and
    :func:`smaller_spread`. ``outcome`` and ``record`` (the comparison that decided it, with the
    interval at the level that decided it) are the pointwise reading; :func:`part` adds the
    band's (``band_outcome``, ``band_record``, ``band_reasons``) and ``needed`` (networks that
    would decide it, where the band does not). ``kind`` is "direction", "similar", "fraction" or
    "spread"; ``margin`` the margin of "similar" (rel) and "fraction" (1 - fraction).
    """

    kind = "direction"
    margin = None

    def __init__(self, ev, comps):
        self.ev = ev
        self.comps = list(comps)
        self.tests = [ev.test(c) for c in self.comps]
        self.outcome, self.key, self.reasons = self.decide(_Pointwise(self.tests))
        self.band_outcome = self.band_key = self.band_reasons = None
        self.needed = math.nan

    # -- to be given by each rule
    def decide(self, shows, **kw):
        """``(outcome, (index, level) of the comparison that decided, reasons)``."""
        raise NotImplementedError

    def need(self, q):
        """Networks that would decide the question where its estimates point."""
        raise NotImplementedError

    # -- shared
    def record(self, i, shows=None, level=None):
        """Comparison ``i`` as a record: names, n, ratio, interval (pointwise at ``level``, or the band)."""
        comp, t = self.comps[i], self.tests[i]
        if shows is not None and shows.band:
            lo, hi = shows.bounds(i)
            cover = f"{BAND_LEVEL:.0%} band"
        else:
            level = ALPHA if level is None else level
            lo, hi = t.interval(level)
            cover = _cover(level)
        return {"a": comp.a, "b": comp.b, "kind": comp.kind, "n": t.n, "dropped": self.ev.dropped(comp),
                "ratio": t.ratio, "low": lo, "high": hi, "interval": cover}

    def records(self):
        """Every comparison at the pointwise level ``ALPHA`` (the 90% interval)."""
        return [self.record(i) for i in range(len(self.comps))]

    def evidence(self, band=False, shows=None):
        key = self.band_key if band else self.key
        if key is None:
            return ""
        i, level = key
        rec = self.record(i, shows if band else None, level)
        return ratio_text(rec, rec["interval"])

    def _n(self, i, c, q):
        x, y, _ = self.ev.values(self.comps[i])
        return networks_needed(x, y, c, q)

    def smallest_margin(self, shows, level=ALPHA):
        """The smallest margin at which the question is supported (similar and fraction only)."""
        return math.nan


class _Direction(Question):
    """target better (or worse) than at least j of others."""

    joint = True  # a rival identical on every network ties: a joint best (for j = m)

    def __init__(self, ev, target, others, measure, k, j, worse=False):
        self.target, self.others, self.measure, self.j, self.worse = target, list(others), measure, j, worse
        self.identical = [self.joint and ev.identical(Comparison(target, o, measure, k, "value"))
                          for o in self.others]
        super().__init__(ev, [Comparison(target, o, measure, k, "value") for o in self.others])

    def _good(self, shows, i, level):
        # The ratio target / other on the side the claim wants: lower is better for a time.
        want_low = (self.measure.better == "lower") != self.worse
        return shows.below(i, 1.0, level) if want_low else shows.above(i, 1.0, level)

    def _bad(self, shows, i, level):
        want_low = (self.measure.better == "lower") != self.worse
        return shows.above(i, 1.0, level) if want_low else shows.below(i, 1.0, level)

    def _estimate_good(self, i):
        want_low = (self.measure.better == "lower") != self.worse
        r = self.tests[i].ratio
        return r < 1 if want_low else r > 1

    def decide(self, shows, **kw):
        m, j = len(self.others), self.j
        sup, con = ALPHA / (m - j + 1), ALPHA / j
        good = [self._good(shows, i, sup) for i in range(m)]
        bad = [self._bad(shows, i, con) for i in range(m)]
        tie = [self.identical[i] and j == m for i in range(m)]
        wins = sum(g or t for g, t in zip(good, tie))
        losses = sum(bad)
        better, worse = self.measure.words
        want, opposite = (worse, better) if self.worse else (better, worse)
        if wins >= j:
            beaten = [i for i in range(m) if good[i]]
            key = (max(beaten, key=lambda i: self._p(i)), sup) if beaten else (tie.index(True), sup)
            ties = [self.others[i] for i in range(m) if tie[i]]
            what = ("every other" if m > 1 else self.others[0]) if j == m else f"{wins} of the {m} others"
            reason = f"{self.target} shown {want} than {what}"
            if ties:
                reason += f" (identical to {', '.join(ties)} on every network: a joint {'worst' if self.worse else 'best'})"
            return SUPPORTED, key, [(reason, None)]
        if losses >= m - j + 1:
            lost = [i for i in range(m) if bad[i]]
            key = (min(lost, key=lambda i: self._p(i, bad=True)), con)
            return CONTRADICTED, key, [(f"{self.target} shown {opposite} than {{}}", self.others[i]) for i in lost]
        # Undecided: the comparisons that kept it from support, shown at the level that would
        # have decided them (so the interval shown holds 1).
        open_ = [i for i in range(m) if not (good[i] or tie[i])]
        i = max(open_, key=lambda i: self._p(i))
        level = sup if self._estimate_good(i) else con
        return UNDECIDED, (i, level), [(f"{self.target} not shown {want} than {{}}", self.others[i]) for i in open_]

    def _p(self, i, bad=False):
        t = self.tests[i]
        want_low = (self.measure.better == "lower") != self.worse
        low = want_low != bad
        return t.p_below(1.0) if low else t.p_above(1.0)

    def need(self, q):
        m, j = len(self.others), self.j
        n = [0.0 if (self.identical[i] and j == m) else self._n(i, 1.0, q) for i in range(m)]
        good = [self._estimate_good(i) or (self.identical[i] and j == m) for i in range(m)]
        if sum(good) >= j:
            return max(sorted(n[i] for i in range(m) if good[i])[:j])
        against = sorted(n[i] for i in range(m) if not good[i] and not self.identical[i])
        return max(against[:m - j + 1]) if len(against) >= m - j + 1 else math.inf


class _Similar(Question):
    kind = "similar"

    def __init__(self, ev, methods, measure, k, rel):
        self.margin = rel
        pairs = [(a, b) for i, a in enumerate(methods) for b in methods[i + 1:]]
        super().__init__(ev, [Comparison(a, b, measure, k, "value") for a, b in pairs])

    def decide(self, shows, margin=None):
        rel = self.margin if margin is None else margin
        lo, hi = 1.0 / (1.0 + rel), 1.0 + rel
        p = len(self.comps)
        inside = [shows.above(i, lo, ALPHA) and shows.below(i, hi, ALPHA) for i in range(p)]
        outside = [shows.above(i, hi, ALPHA / p) or shows.below(i, lo, ALPHA / p) for i in range(p)]
        band = f"[{lo:.3g}, {hi:.3g}]"
        name = lambda i: f"{self.comps[i].a} / {self.comps[i].b}"  # noqa: E731
        if all(inside):
            i = max(range(p), key=lambda i: max(self.tests[i].p_above(lo), self.tests[i].p_below(hi)))
            return SUPPORTED, (i, ALPHA), [(f"every pair's ratio shown inside {band}", None)]
        if any(outside):
            out = [i for i in range(p) if outside[i]]
            return CONTRADICTED, (out[0], ALPHA / p), [(f"{{}} shown outside {band}", name(i)) for i in out]
        open_ = [i for i in range(p) if not inside[i]]
        i = open_[0]
        r = self.tests[i].ratio
        level = ALPHA if lo < r < hi else ALPHA / p
        return UNDECIDED, (i, level), [(f"{{}} not shown inside {band}", name(i)) for i in open_]

    def need(self, q, margin=None):
        rel = self.margin if margin is None else margin
        lo, hi = 1.0 / (1.0 + rel), 1.0 + rel
        n_in, n_out = [], []
        for i, t in enumerate(self.tests):
            if lo < t.ratio < hi:
                n_in.append(max(self._n(i, lo, q), self._n(i, hi, q)))
            else:
                n_out.append(self._n(i, hi if t.ratio >= hi else lo, q))
        return min(n_out) if n_out else max(n_in) if n_in else math.inf

    def smallest_margin(self, shows, level=ALPHA):
        worst = 0.0
        for i in range(len(self.comps)):
            lo, hi = shows.bounds(i, level)
            if not (lo > 0 and np.isfinite(hi)):
                return math.inf
            worst = max(worst, hi - 1.0, 1.0 / lo - 1.0)
        return worst


class _Fraction(Question):
    kind = "fraction"

    def __init__(self, ev, a, b, measure, k, fraction):
        self.measure = measure
        self.margin = 1.0 - fraction
        super().__init__(ev, [Comparison(a, b, measure, k, "value")])

    def _threshold(self, margin=None):
        f = 1.0 - (self.margin if margin is None else margin)
        return f if self.measure.better == "higher" else 1.0 / f

    def decide(self, shows, margin=None):
        c = self._threshold(margin)
        hi = self.measure.better == "higher"
        good = shows.above(0, c, ALPHA) if hi else shows.below(0, c, ALPHA)
        bad = shows.below(0, c, ALPHA) if hi else shows.above(0, c, ALPHA)
        comp = self.comps[0]
        word = "above" if hi else "below"
        if good:
            return SUPPORTED, (0, ALPHA), [(f"{comp.a} / {comp.b} shown {word} {c:.3g}", None)]
        if bad:
            return CONTRADICTED, (0, ALPHA), [(f"{comp.a} / {comp.b} shown {'below' if hi else 'above'} {c:.3g}", None)]
        return UNDECIDED, (0, ALPHA), [(f"{comp.a} / {comp.b} not shown {word} {c:.3g}", None)]

    def need(self, q, margin=None):
        return self._n(0, self._threshold(margin), q)

    def smallest_margin(self, shows, level=ALPHA):
        lo, hi = shows.bounds(0, level)
        if self.measure.better == "higher":
            return max(0.0, 1.0 - lo) if np.isfinite(lo) else math.inf
        return max(0.0, 1.0 - 1.0 / hi) if hi > 0 and np.isfinite(hi) else math.inf


class _Spread(Question):
    kind = "spread"

    def __init__(self, ev, pairs, measure, k, factor):
        self.factor = factor
        super().__init__(ev, [Comparison(a, b, measure, k, "deviation") for a, b in pairs])

    def decide(self, shows, **kw):
        p, f = len(self.comps), self.factor
        below = [shows.below(i, f, ALPHA) for i in range(p)]
        above = [shows.above(i, f, ALPHA / p) for i in range(p)]
        name = lambda i: f"{self.comps[i].a} / {self.comps[i].b}"  # noqa: E731
        if all(below):
            i = max(range(p), key=lambda i: self.tests[i].p_below(f))
            return SUPPORTED, (i, ALPHA), [(f"every pair's deviation ratio shown below {f:g}", None)]
        if any(above):
            out = [i for i in range(p) if above[i]]
            return CONTRADICTED, (out[0], ALPHA / p), [(f"the deviation ratio {{}} shown above {f:g}", name(i))
                                                       for i in out]
        open_ = [i for i in range(p) if not below[i]]
        i = open_[0]
        level = ALPHA if self.tests[i].ratio < f else ALPHA / p
        return UNDECIDED, (i, level), [(f"the deviation ratio {{}} not shown below {f:g}", name(i)) for i in open_]

    def need(self, q):
        n = [self._n(i, self.factor, q) for i in range(len(self.comps))]
        up = [n[i] for i, t in enumerate(self.tests) if t.ratio >= self.factor]
        return min(up) if up else max(n) if n else math.inf


class _Compare(_Direction):
    joint = False  # "a better than b": the same values are no answer

    def __init__(self, ev, a, b, measure, k):
        super().__init__(ev, a, [b], measure, k, j=1)


# -- the cell rules -----------------------------------------------------------------------------
def compare(ev, a, b, measure, k):
    """*a better than b* at ``k``: a :class:`Question` (supported when shown at one-sided
    ``ALPHA``, contradicted when the opposite is, undecided otherwise)."""
    return _Compare(ev, a, b, measure, k)


def at_least(ev, target, others, measure, k, j, worse=False):
    """``target`` better (``worse``: worse) than at least ``j`` of ``others``: a :class:`Question`
    (module rules; a rival identical on every network is a joint best for ``j = m``)."""
    return _Direction(ev, target, others, measure, k, j, worse)


def similar(ev, methods, measure, k, rel):
    """Every pair of ``methods`` within ``[1 / (1 + rel), 1 + rel]``: a :class:`Question`."""
    return _Similar(ev, list(methods), measure, k, rel)


def within_fraction(ev, a, b, measure, k, fraction):
    """``a`` at least ``fraction`` of ``b`` (higher is better; lower: at most ``b / fraction``):
    a :class:`Question`."""
    return _Fraction(ev, a, b, measure, k, fraction)


def smaller_spread(ev, pairs, measure, k, factor):
    """For every ``(a, b)`` of ``pairs``, a's spread at most ``factor`` times b's, on paired
    absolute deviations from each method's median: a :class:`Question`."""
    return _Spread(ev, list(pairs), measure, k, factor)


# -- statuses ---------------------------------------------------------------------------------
def part_status(outcomes):
    """A status from outcomes (the band's at each k of a part, or of every part of a claim):
    holds when all are supported, mixed when some are supported and some contradicted, does
    not hold when some are contradicted and none supported, undecided otherwise; not evaluable
    without outcomes. Accepts outcome strings or cells (dicts with ``band_outcome``)."""
    outs = [o["band_outcome"] if isinstance(o, dict) else o for o in outcomes]
    if not outs:
        return NOT_EVALUABLE
    s = any(o == SUPPORTED for o in outs)
    c = any(o == CONTRADICTED for o in outs)
    if all(o == SUPPORTED for o in outs):
        return HOLDS
    if s and c:
        return MIXED
    if c:
        return FAILS
    return UNDECIDED


def claim_status(parts):
    """A claim's status: :func:`part_status` over the band's outcome at every k of every
    evaluable part (module rules)."""
    return part_status([c for p in parts for c in p.cells])


def means_part_status(cells):
    """The means-only status of a part from its cells' ``supports_means`` (the old rule)."""
    if not cells:
        return NOT_EVALUABLE
    frac = sum(bool(c["supports_means"]) for c in cells) / len(cells)
    if frac >= HOLDS_AT:
        return HOLDS
    if frac <= FAILS_AT:
        return FAILS
    return MIXED


def means_claim_status(statuses):
    """The means-only status of a claim from its parts' (the old rule: holds when every part
    holds; mixed when some part holds or is mixed and some part does not hold or is mixed; does
    not hold when some part does not hold and none holds or is mixed)."""
    st = [s for s in statuses if s != NOT_EVALUABLE]
    if not st:
        return NOT_EVALUABLE
    if all(s == HOLDS for s in st):
        return HOLDS
    some_for = any(s in (HOLDS, MIXED) for s in st)
    some_against = any(s in (FAILS, MIXED) for s in st)
    if some_for and some_against:
        return MIXED
    if FAILS in st:
        return FAILS
    return UNDECIDED


# -- parts ------------------------------------------------------------------------------------
def ks_text(ks):
    """``[1, 2, 3, 5, 7, 8, 9]`` as ``"1..3, 5, 7..9"``."""
    ks = sorted(int(k) for k in ks)
    runs, i = [], 0
    while i < len(ks):
        j = i
        while j + 1 < len(ks) and ks[j + 1] == ks[j] + 1:
            j += 1
        runs.append(str(ks[i]) if j == i else f"{ks[i]}, {ks[j]}" if j == i + 1 else f"{ks[i]}..{ks[j]}")
        i = j + 1
    return ", ".join(runs)


def networks_text(n):
    """A number of networks, rounded up to two significant digits (``inf``: 'no number')."""
    if not np.isfinite(n):
        return "no number"
    if n > 1e6:
        return "more than a million"
    n = max(int(math.ceil(n)), 2)
    digits = len(str(n))
    step = 10 ** max(digits - 2, 0)
    return f"{int(math.ceil(n / step) * step):,}"


@dataclass(frozen=True)
class Part:
    """One part of a claim, asked at several k (cells).

    ``status`` reads the part's simultaneous band at every cell (module rules); ``counts``
    (``support``) counts the band's outcomes, ``cell_counts`` the pointwise ones. Each cell (a
    dict) has ``outcome`` and ``evidence`` (pointwise: the decisive comparison and its interval
    at the level that decided), ``band_outcome`` and ``band_evidence``, ``band_reasons``,
    ``needed`` (networks that would decide an undecided band cell), ``supports_means`` and the
    claim's numbers. ``sentence`` is the verdict in words, ``power`` the note on undecided cells,
    ``effects`` the rows of the band figure, ``margins`` the sensitivity table of a "similar" or
    "close to" part (else empty), ``band`` the band's critical value and size.
    """

    name: str
    status: str
    rule: str
    cells: list = field(default_factory=list)
    note: str = ""
    means_status: str = NOT_EVALUABLE
    means_rule: str = ""
    sentence: str = ""
    power: str = ""
    effects: list = field(default_factory=list)
    margins: dict = field(default_factory=dict)
    band: dict = field(default_factory=dict)

    def _count(self, key):
        out = dict.fromkeys(OUTCOMES, 0)
        for c in self.cells:
            out[c[key]] += 1
        return out

    @property
    def counts(self):
        """``{"supported": s, "contradicted": c, "undecided": u}``: the band's outcome per cell."""
        return self._count("band_outcome")

    @property
    def cell_counts(self):
        """The pointwise outcomes per cell (each cell's own test at its stated levels)."""
        return self._count("outcome")

    @property
    def support(self):
        """``(cells the band supports, cells)``."""
        return self.counts[SUPPORTED], len(self.cells)

    @property
    def means_support(self):
        """``(supporting cells, cells)`` under the means-only rule."""
        return sum(bool(c["supports_means"]) for c in self.cells), len(self.cells)

    def to_dict(self):
        cells = [{k: v for k, v in c.items() if k != "question"} for c in self.cells]
        return {"name": self.name, "status": self.status, "means_status": self.means_status, "rule": self.rule,
                "means_rule": self.means_rule, "note": self.note, "counts": self.counts,
                "cell_counts": self.cell_counts, "sentence": self.sentence, "power": self.power,
                "band": self.band, "margins": self.margins, "cells": cells}


def _join(items):
    items = list(items)
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def _reasons_text(sel, where):
    """The reasons of a group of cells: ``(template, name)`` pairs, names gathered per template
    with the cells they hold at (left out where one name holds at every cell of the group)."""
    by = {}
    for c in sel:
        for template, name in c["band_reasons"]:
            by.setdefault(template, {}).setdefault(name, []).append(c)
    out = []
    for template, names in by.items():
        if list(names) == [None]:
            cs = names[None]
            out.append(template if len(cs) == len(sel) else f"{template} at {where(cs)}")
            continue
        if all(len(cs) == len(sel) for cs in names.values()):
            out.append(template.format(_join(names)))
            continue
        out.append(template.format(_join(f"{n} ({where(cs)})" for n, cs in names.items())))
    return "; ".join(out)


def _sentence(status, cells, mixed_models):
    """The part's verdict in words, from the band's outcome and reasons at each cell."""
    def where(sel):
        if mixed_models:
            by = {}
            for c in sel:
                by.setdefault(c["model"], []).append(c["k"])
            return "; ".join(f"{m} k = {ks_text(ks)}" for m, ks in by.items())
        return "k = " + ks_text([c["k"] for c in sel])

    n = len(cells)
    bits = []
    for outcome, verb in ((SUPPORTED, "supports it"), (CONTRADICTED, "contradicts it"),
                          (UNDECIDED, "leaves it undecided")):
        sel = [c for c in cells if c["band_outcome"] == outcome]
        if not sel:
            continue
        count = f"all {n}" if len(sel) == n and n > 2 else f"{len(sel)} of {n}"
        bits.append(f"{verb} at {count} k ({where(sel)}: {_reasons_text(sel, where)})")
    return f"The {BAND_LEVEL:.0%} simultaneous band {_join(bits)}."


def _sign_changes(questions, cells):
    """Comparisons whose band shows the ratio on both sides of 1 at different k."""
    seen = {}
    for q, c in zip(questions, cells):
        if q.kind != "direction":
            continue
        shows = c["_band"]
        for i, comp in enumerate(q.comps):
            lo, hi = shows.bounds(i)
            side = "below" if hi < 1 else "above" if lo > 1 else None
            if side:
                seen.setdefault((comp.a, comp.b), {}).setdefault(side, []).append(c)
    out = []
    for (a, b), sides in seen.items():
        if len(sides) == 2:
            out.append(f"{a} / {b} is shown below 1 at k = {ks_text(x['k'] for x in sides['below'])} and above 1 "
                       f"at k = {ks_text(x['k'] for x in sides['above'])}: the effect changes sign with k")
    return out


def _power(cells, n_networks):
    """The note on the band's undecided cells: about how many networks would decide each."""
    und = [c for c in cells if c["band_outcome"] == UNDECIDED]
    if not und:
        return ""
    fin = sorted((c for c in und if np.isfinite(c["needed"])), key=lambda c: c["needed"])
    never = [c for c in und if not np.isfinite(c["needed"])]
    bits = []
    groups = {}
    for c in fin:
        groups.setdefault(networks_text(c["needed"]), []).append(c["k"])
    if len(groups) <= 4:
        bits += [f"about {n} networks would decide k = {ks_text(ks)}" for n, ks in groups.items()]
    else:
        lo, hi = fin[0], fin[-1]
        bits.append(f"the undecided k would need from about {networks_text(lo['needed'])} (k = {lo['k']}) to "
                    f"{networks_text(hi['needed'])} (k = {hi['k']}) networks")
    if never:
        bits.append(f"no number of networks would decide k = {ks_text(c['k'] for c in never)} (the estimate sits "
                    "exactly on the threshold)")
    return ("At the observed effects and spreads (taken as true; 80% power at the band's level): "
            + "; ".join(bits) + f". This run has {n_networks} networks.")


def _margins(questions, cells, shows_list):
    """The sensitivity table of a "similar" or "close to" part."""
    if not questions or questions[0].kind not in ("similar", "fraction"):
        return {}
    rows = []
    by_margin = {m: [] for m in MARGINS}
    for q, c, band in zip(questions, cells, shows_list):
        row = {"model": c["model"], "k": c["k"]}
        for m in MARGINS:
            o_cell = q.decide(_Pointwise(q.tests), margin=m)[0]
            o_band = q.decide(band, margin=m)[0]
            row[f"{m:g}"] = (o_cell, o_band)
            by_margin[m].append(o_band)
        row["smallest"] = q.smallest_margin(_Pointwise(q.tests))
        row["smallest_band"] = q.smallest_margin(band)
        rows.append(row)
    return {"kind": questions[0].kind, "margin": questions[0].margin, "rows": rows,
            "status": {f"{m:g}": part_status(by_margin[m]) for m in MARGINS}}


def part(name, rule, means_rule, cells, note=""):
    """A :class:`Part` decided from ``cells``: dicts with ``k``, ``model``, ``question`` (a
    :class:`Question`), ``supports_means`` and any numbers. Adds to each cell the pointwise
    ``outcome`` and ``evidence``, the band's ``band_outcome``, ``band_evidence`` and
    ``band_reasons``, and ``needed``; builds the simultaneous band over every comparison of every
    cell (one family), the status, the sentence, the power note, the figure's rows and the
    margin table."""
    questions = [c["question"] for c in cells]
    if not questions:
        return Part(name=name, status=NOT_EVALUABLE, rule=rule, cells=[], note=note or "no cell with data",
                    means_status=NOT_EVALUABLE, means_rule=means_rule)
    ev = questions[0].ev
    index, comps = {}, []
    for q in questions:
        for comp in q.comps:
            if comp not in index:
                index[comp] = len(comps)
                comps.append(comp)
    vals = [ev.values(comp) for comp in comps]
    band = max_t_band(vals, ev.flips, level=BAND_LEVEL)
    out_cells, shows_list, effects = [], [], []
    for q, c in zip(questions, cells):
        idx = [index[comp] for comp in q.comps]
        shows = _OnBand(band.low[idx], band.high[idx])
        outcome, key, reasons = q.decide(shows)
        q.band_outcome, q.band_key, q.band_reasons = outcome, key, reasons
        q.needed = q.need(band.q) if outcome == UNDECIDED else math.nan
        cell = dict(c)
        cell.update(outcome=q.outcome, evidence=q.evidence(), reasons=q.reasons, band_outcome=outcome,
                    band_evidence=q.evidence(band=True, shows=shows), band_reasons=reasons, needed=q.needed,
                    comparisons=[dict(q.record(i), band_low=float(shows.low[i]), band_high=float(shows.high[i]))
                                 for i in range(len(q.comps))], _band=shows)
        out_cells.append(cell)
        shows_list.append(shows)
        for i, comp in enumerate(q.comps):
            effects.append({"model": c["model"], "k": c["k"], "a": comp.a, "b": comp.b, "kind": comp.kind,
                            "ratio": q.tests[i].ratio, "band_low": float(shows.low[i]),
                            "band_high": float(shows.high[i])})
    status = part_status(out_cells)
    mixed_models = len({c["model"] for c in out_cells}) > 1
    sentence = _sentence(status, out_cells, mixed_models)
    changes = _sign_changes(questions, out_cells)
    if changes:
        sentence += " Where the effect changes sign: " + "; ".join(changes) + "."
    n_networks = max((t.n for q in questions for t in q.tests), default=0)
    margins = _margins(questions, out_cells, shows_list)
    for cell in out_cells:
        del cell["_band"]
    nulls = sorted({1.0} | ({1 - questions[0].margin} if questions[0].kind == "fraction" else set())
                   | ({1 + questions[0].margin, 1 / (1 + questions[0].margin)} if questions[0].kind == "similar"
                      else set()) | ({questions[0].factor} if questions[0].kind == "spread" else set()))
    return Part(name=name, status=status, rule=rule, cells=out_cells, note=note,
                means_status=means_part_status(out_cells), means_rule=means_rule, sentence=sentence,
                power=_power(out_cells, n_networks), effects=effects, margins=margins,
                band={"level": BAND_LEVEL, "q": band.q, "comparisons": band.comparisons, "flips": ev.flips.flips,
                      "exact": ev.flips.exact, "flips_text": ev.flips.describe(), "kind": questions[0].kind,
                      "lines": nulls})


def not_evaluable(name, rule, missing, means_rule=""):
    """A :class:`Part` that cannot be evaluated: ``missing`` lists what the data lacks."""
    return Part(name=name, status=NOT_EVALUABLE, rule=rule, note="absent from the data: " + ", ".join(missing),
                means_status=NOT_EVALUABLE, means_rule=means_rule)


def summary_sentence(parts, means=False):
    """One sentence: each part's status and the counts behind it (the band's, or ``means`` only)."""
    bits = []
    for p in parts:
        status = p.means_status if means else p.status
        if status == NOT_EVALUABLE:
            bits.append(f"{p.name}: not evaluable ({p.note})" if p.note else f"{p.name}: not evaluable")
            continue
        note = f"; {p.note}" if p.note else ""
        if means:
            s, n = p.means_support
            bits.append(f"{p.name}: {status} ({s} of {n} cells support it by their means{note})")
        else:
            c = p.counts
            bits.append(f"{p.name}: {status} (band: {c[SUPPORTED]} supported, {c[CONTRADICTED]} contradicted, "
                        f"{c[UNDECIDED]} undecided of {len(p.cells)} k{note})")
    return "; ".join(bits) + "."
