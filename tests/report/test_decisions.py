"""The decision engine on its own: measures, evidence, questions read pointwise and on the band,
the part and claim rules, and the sentences, power notes and margin tables made from them."""

import math
import re

import numpy as np
import pandas as pd
import pytest

from leaderlab.experiments._paired import SignFlips, max_t_band, networks_needed, ratio_test
from leaderlab.report._decisions import (ALPHA, CONTRADICTED, FAILS, HOLDS, MIXED, NOT_EVALUABLE, SUPPORTED,
                                         UNDECIDED, Comparison, Evidence, Measure, at_least, claim_status, compare,
                                         ks_text, part, part_status, similar, smaller_spread, within_fraction)

NOISE = np.array([0.3, -0.2, 0.1, -0.4, 0.25, -0.1, 0.05, 0.2, -0.15, -0.05])
FLIPS = SignFlips([(r, 100 + r) for r in range(10)])


def _rows(values, *, column="time", model="m", ks=(1,)):
    rows = []
    for method, v in values.items():
        for k in ks:
            vk = v(k) if callable(v) else v
            for r, x in enumerate(vk):
                rows.append({"repetition": r, "network_seed": 100 + r, "k": k, "method": method, "model": model,
                             column: float(x), "converged": True})
    return pd.DataFrame(rows)


def _evidence(values, measure, **kw):
    df = _rows(values, column=measure.column, model=measure.model, **kw)
    return Evidence(df, {measure: df})


def _cell(q, k=1, model="m"):
    return {"model": model, "k": k, "question": q, "supports_means": q.outcome == SUPPORTED}


def test_compare_follows_the_measures_direction_and_prints_the_sign_flip_interval():
    lower, higher = Measure("m", "time", "lower"), Measure("m", "score", "higher")
    a, b = 10 + NOISE, 12 + NOISE[::-1]
    q = compare(_evidence({"a": a, "b": b}, lower), "a", "b", lower, 1)
    rec = q.record(0)
    assert q.outcome == SUPPORTED and (rec["low"], rec["high"]) == ratio_test(a, b, FLIPS).interval(ALPHA)
    assert rec["ratio"] == pytest.approx(a.sum() / b.sum()) and q.evidence().endswith("(n=10, 90%)")
    assert compare(_evidence({"a": a, "b": b}, higher), "a", "b", higher, 1).outcome == CONTRADICTED
    assert Evidence(_rows({"a": a}), {lower: _rows({"a": a})}).flips.keys == FLIPS.keys


def test_within_fraction_in_both_directions():
    b = 10 + NOISE
    higher = Measure("m", "rate", "higher")
    for a, outcome in ((0.9 * b, SUPPORTED), (0.5 * b, CONTRADICTED)):
        assert within_fraction(_evidence({"a": a, "b": b}, higher), "a", "b", higher, 1, 0.75).outcome == outcome
    # Lower is better: "a at least 80% as good as b" is a <= b / 0.8 = 1.25 b.
    lower = Measure("m", "time", "lower")
    for a, outcome in ((1.1 * b + 0.01 * NOISE[::-1], SUPPORTED), (1.5 * b, CONTRADICTED)):
        q = within_fraction(_evidence({"a": a, "b": b}, lower), "a", "b", lower, 1, 0.8)
        lo, hi = ratio_test(a, b, FLIPS).interval(ALPHA)
        assert q.outcome == outcome and (hi < 1.25) == (outcome == SUPPORTED) and (lo > 1.25) == (outcome == CONTRADICTED)


def test_at_least_similar_and_spread_on_known_tables():
    m = Measure("m", "time")
    ev = _evidence({"t": 10 + NOISE, "u": 12 + NOISE[::-1], "v": 9 + NOISE}, m)
    assert at_least(ev, "t", ["u", "v"], m, 1, j=2).outcome == CONTRADICTED  # v is faster
    q = at_least(ev, "t", ["u", "v"], m, 1, j=1)
    assert q.outcome == SUPPORTED and q.reasons == [("t shown lower in time than 1 of the 2 others", None)]
    assert similar(ev, ["t", "v"], m, 1, 0.25).outcome == SUPPORTED
    assert similar(ev, ["t", "u", "v"], m, 1, 0.1).outcome == CONTRADICTED
    tight = _evidence({"t": 10 + 0.05 * NOISE, "u": 10 + 3 * NOISE}, m)
    assert smaller_spread(tight, [("t", "u")], m, 1, 0.5).outcome == SUPPORTED
    assert smaller_spread(tight, [("u", "t")], m, 1, 0.5).outcome == CONTRADICTED
    # The spread is compared on absolute deviations from each method's median.
    x, y, _ = tight.values(Comparison("t", "u", m, 1, "deviation"))
    assert np.array_equal(x, np.abs(0.05 * NOISE - np.median(0.05 * NOISE))) or np.allclose(
        x, np.abs((10 + 0.05 * NOISE) - np.median(10 + 0.05 * NOISE)))


def test_evidence_prefers_the_given_ks_and_drops_unusable_pairs():
    m = Measure("m", "time")
    df = _rows({"a": 10 + NOISE, "b": 11 + NOISE}, ks=(1, 2, 12))
    df.loc[(df.method == "a") & (df.repetition == 0) & (df.k == 1), ["time", "converged"]] = [np.inf, False]
    ev = Evidence(df, {m: df}, prefer=range(1, 10))
    assert ev.ks == [1, 2] and Evidence(df, {m: df}, prefer=()).ks == [1, 2, 12]
    x, y, dropped = ev.pairs("a", "b", m, 1)
    assert x.size == 9 and dropped == 1 and ev.means(["a", "b"], m, 1)["a"] == pytest.approx((10 + NOISE)[1:].mean())
    assert ev.means(["a"], m, 2, stat="spread")["a"] == pytest.approx(np.ptp(NOISE))
    assert not ev.has(Measure("other", "time")) and ev.missing_methods(["a", "z"]) == ["z"]
    # The pair's networks are the flips' columns 1..9: the test is the one of those networks.
    t = ev.test(Comparison("a", "b", m, 1, "value"))
    assert t.interval(0.05) == ratio_test(x, y, ev.flips, np.arange(1, 10)).interval(0.05)


def test_a_displayed_interval_holds_the_threshold_exactly_when_undecided():
    # Many random tables, best-of-three: the pointwise interval shown decides the cell as shown.
    rng = np.random.default_rng(5)
    m = Measure("m", "time")
    for _ in range(40):
        base = 10 + rng.standard_normal(10)
        vals = {name: base * (1 + d) + rng.standard_normal(10) * s
                for name, d, s in (("t", 0.0, 0.3), ("u", rng.normal(0, 0.05), 0.3), ("v", rng.normal(0, 0.05), 0.3))}
        q = at_least(_evidence(vals, m), "t", ["u", "v"], m, 1, j=2)
        i, level = q.key
        rec = q.record(i, level=level)
        holds = rec["low"] <= 1 <= rec["high"]
        assert holds == (q.outcome == UNDECIDED), (q.outcome, rec)
        if q.outcome == SUPPORTED:
            assert rec["high"] < 1 and level == ALPHA
        if q.outcome == CONTRADICTED:
            assert rec["low"] > 1 and level == ALPHA / 2


def _part_over_ks(effect, ks=range(1, 10), noise=NOISE):
    m = Measure("m", "time", say=("faster", "slower"))
    ev = _evidence({"a": lambda k: 10 * effect(k) + noise, "b": lambda k: 10 + noise[::-1]}, m, ks=tuple(ks))
    return part("p", "rule", "means rule", [_cell(compare(ev, "a", "b", m, k), k) for k in ks]), ev, m


def test_the_band_is_one_family_over_every_k_and_the_sentence_says_what_it_shows():
    p, ev, m = _part_over_ks(lambda k: 0.8 if k <= 3 else 1.0 if k <= 6 else 1.25)
    comps = [Comparison("a", "b", m, k, "value") for k in range(1, 10)]
    band = max_t_band([ev.values(c) for c in comps], ev.flips)
    assert p.band["q"] == band.q and p.band["comparisons"] == 9
    for c, lo, hi in zip(p.cells, band.low, band.high):
        r = c["comparisons"][0]
        assert (r["band_low"], r["band_high"]) == (lo, hi)
        expect = SUPPORTED if hi < 1 else CONTRADICTED if lo > 1 else UNDECIDED
        assert c["band_outcome"] == expect
    assert p.status == MIXED and [c["band_outcome"] for c in p.cells] == [SUPPORTED] * 3 + [UNDECIDED] * 3 + \
        [CONTRADICTED] * 3
    # Every k the sentence names for each outcome is a k with that outcome.
    for verb, outcome in (("supports it", SUPPORTED), ("contradicts it", CONTRADICTED),
                          ("leaves it undecided", UNDECIDED)):
        ks = re.search(verb + r" at [^(]*\(k = ([0-9., ]+):", p.sentence).group(1)
        assert ks == ks_text(c["k"] for c in p.cells if c["band_outcome"] == outcome)
    assert "a shown faster than b" in p.sentence and "a shown slower than b" in p.sentence
    assert "a / b is shown below 1 at k = 1..3 and above 1 at k = 7..9: the effect changes sign" in p.sentence
    # The band is wider than each k's own interval.
    assert all(c["comparisons"][0]["band_low"] < c["comparisons"][0]["low"] for c in p.cells)


def test_the_power_note_speaks_of_undecided_ks_only_and_says_how_many_networks():
    p, ev, m = _part_over_ks(lambda k: 0.8 if k <= 7 else 0.99)
    und = [c for c in p.cells if c["band_outcome"] == UNDECIDED]
    assert [c["k"] for c in und] == [8, 9] and p.status == UNDECIDED
    for c in p.cells:
        if c["band_outcome"] != UNDECIDED:
            assert math.isnan(c["needed"])
            continue
        x, y, _ = ev.values(Comparison("a", "b", m, c["k"], "value"))
        assert c["needed"] == pytest.approx(networks_needed(x, y, 1.0, p.band["q"]))
        assert c["needed"] > 10
    n = re.search(r"about ([0-9,]+) networks would decide k = 8, 9\.", p.power).group(1)
    assert n == f"{int(math.ceil(und[0]['needed'])):,}" and "This run has 10 networks" in p.power
    # An estimate exactly on the threshold (the same values): no number of networks decides it.
    m = Measure("m", "time")
    ev = _evidence({"a": 10 + NOISE, "b": 10 + NOISE}, m)
    tie = part("p", "rule", "means rule", [_cell(compare(ev, "a", "b", m, 1))])
    assert tie.cells[0]["needed"] == math.inf and "no number of networks would decide k = 1" in tie.power
    held, _, _ = _part_over_ks(lambda k: 0.5)
    assert held.status == HOLDS and held.power == ""


def test_the_margin_table_of_a_similar_part():
    m = Measure("m", "time")
    ev = _evidence({"a": lambda k: 10 * (1 + 0.03 * k) + NOISE, "b": lambda k: 10 + NOISE[::-1]}, m,
                   ks=tuple(range(1, 10)))
    p = part("similar", "rule", "means rule", [_cell(similar(ev, ["a", "b"], m, k, 0.25), k) for k in range(1, 10)])
    mg = p.margins
    assert mg["kind"] == "similar" and mg["margin"] == 0.25 and set(mg["status"]) == {"0.1", "0.25", "0.5"}
    for row in mg["rows"]:
        t = ev.test(Comparison("a", "b", m, row["k"], "value"))
        lo, hi = t.interval(ALPHA)
        assert row["smallest"] == pytest.approx(max(hi - 1, 1 / lo - 1))
        for key, margin in (("0.1", 0.1), ("0.25", 0.25), ("0.5", 0.5)):
            cell, band = row[key]
            assert (cell == SUPPORTED) == (margin > row["smallest"])
            assert (band == SUPPORTED) == (margin > row["smallest_band"])
    assert mg["status"]["0.5"] == HOLDS and mg["status"]["0.1"] in (FAILS, MIXED, UNDECIDED)
    assert p.margins["status"]["0.25"] == p.status


def test_part_and_claim_statuses():
    assert part_status([SUPPORTED] * 3) == HOLDS and part_status([SUPPORTED, UNDECIDED]) == UNDECIDED
    assert part_status([SUPPORTED, CONTRADICTED, UNDECIDED]) == MIXED and part_status([UNDECIDED, CONTRADICTED]) == FAILS
    assert part_status([]) == NOT_EVALUABLE
    p, _, _ = _part_over_ks(lambda k: 0.5)
    q, _, _ = _part_over_ks(lambda k: 2.0)
    assert claim_status([p]) == HOLDS and claim_status([p, q]) == MIXED and claim_status([q]) == FAILS
    assert claim_status([]) == NOT_EVALUABLE
    assert part("empty", "rule", "means", []).status == NOT_EVALUABLE
