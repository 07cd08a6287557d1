"""The paper's claims, decided on synthetic result sets where the answer is known."""

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from leaderlab.experiments._summaries import paired_difference, paired_values, rank_methods, summarize, t_interval
from leaderlab.report._claims import evaluate_claims, evaluate_readings
from leaderlab.report._decisions import CONTRADICTED, OUTCOMES, STATUSES, SUPPORTED, UNDECIDED

from _synthetic import synthetic_results

MODELS = ("euler", "saturated")


def paper_like():
    """Means shaped like the paper's figures: every claim should hold."""
    t = {  # seconds, (euler, saturated)
        "kmeans": (10.0, 20.0), "huge_random": (10.5, 22.0), "random": (14.0, 30.0),
        "greedy": (14.5, 31.0), "average_degree": (15.0, 32.0), "max_degree": (12.0, 45.0),
        "agglomerative": (10.4, 21.0), "spectral": (16.0, 50.0),
    }
    means = {(m, model): v[i] for m, v in t.items() for i, model in enumerate(MODELS)}
    rates = {"huge_random": 1.0, "kmeans": 0.9, "greedy": 0.6, "random": 0.5}
    spreads = {"kmeans": 0.01, "huge_random": 0.01, "random": 0.12, "greedy": 0.12}
    return synthetic_results(means, rates=rates, spreads=spreads, repetitions=50)


def contrary():
    """Means where every claim fails."""
    t = {
        "kmeans": (20.0, 40.0), "huge_random": (19.0, 39.0), "random": (10.0, 20.0),
        "greedy": (5.0, 10.0), "average_degree": (30.0, 60.0), "max_degree": (35.0, 5.0),
        "agglomerative": (60.0, 90.0), "spectral": (4.0, 4.0),
    }
    means = {(m, model): v[i] for m, v in t.items() for i, model in enumerate(MODELS)}
    rates = {"huge_random": 0.5, "kmeans": 0.1, "greedy": 1.0, "random": 0.3}
    spreads = {"kmeans": 0.3, "huge_random": 0.3, "random": 0.01, "greedy": 0.01}
    return synthetic_results(means, rates=rates, spreads=spreads, repetitions=30)


def table(times, *, ks=(1,), rates=None, model="euler"):
    """Rows with the given per-network values: ``times[method]`` is a sequence over networks (the
    same at every k); ``rates[method]`` likewise (default 1 / time)."""
    rows = []
    for method, values in times.items():
        for k in ks:
            for r, t in enumerate(values):
                rate = (rates or {}).get(method)
                rows.append({"run_id": 1, "repetition": r, "k": k, "method": method, "model": model,
                             "network_seed": 1000 + r, "attempt": 0, "leaders": json.dumps(list(range(k))),
                             "rate": float(rate[r]) if rate is not None else 1.0 / t, "time": float(t),
                             "steps": int(t * 1000), "converged": True, "reason": None,
                             "selection_seconds": 1e-4, "simulation_seconds": 1e-3})
    return pd.DataFrame(rows)


def cell(claims, number, part=0):
    return claims[number - 1].parts[part].cells[0]


# -- the decision rules on tables with known answers ----------------------------------------------
NOISE = np.array([0.3, -0.2, 0.1, -0.4, 0.25, -0.1, 0.05, 0.2, -0.15, -0.05])  # mean 0, spread ~0.23


def test_better_far_from_zero_is_decided_in_the_right_direction_for_time():
    # k-means 2 s faster than the others on every network: supported. Slower: contradicted.
    fast = table({"kmeans": 10 + NOISE, "random": 12 + NOISE[::-1], "greedy": 12.5 + NOISE})
    c = cell(evaluate_claims(fast), 1)
    assert c["outcome"] == SUPPORTED and c["supports_means"]
    slow = table({"kmeans": 14 + NOISE, "random": 12 + NOISE[::-1], "greedy": 12.5 + NOISE})
    c = cell(evaluate_claims(slow), 1)
    assert c["outcome"] == CONTRADICTED and not c["supports_means"]
    rec = next(r for r in c["comparisons"] if r["b"] == "random")
    assert rec["low"] > 1 and rec["n"] == 10  # k-means / random > 1: k-means is slower


def test_better_far_from_zero_is_decided_in_the_right_direction_for_rate():
    # Claim 4: huge random best *rate*: higher is better.
    times = {m: np.full(10, 10.0) for m in ("huge_random", "kmeans", "random", "greedy")}
    high = {"huge_random": 2.0 + 0.1 * NOISE, "kmeans": 1.0 + 0.1 * NOISE, "random": 0.8 + 0.1 * NOISE[::-1],
            "greedy": 1.2 + 0.1 * NOISE}
    c = cell(evaluate_claims(table(times, rates=high)), 4)
    assert c["outcome"] == SUPPORTED and c["supports_means"]
    low = dict(high, huge_random=0.5 + 0.1 * NOISE)
    c = cell(evaluate_claims(table(times, rates=low)), 4)
    assert c["outcome"] == CONTRADICTED and not c["supports_means"]


def test_a_difference_straddling_zero_is_undecided_though_the_means_order_it():
    # k-means' mean is 0.05 s lower, but the paired differences scatter by +-0.5 s.
    swing = np.array([0.5, -0.5] * 5)
    data = table({"kmeans": 10 - 0.05 + swing + NOISE, "random": 10 + NOISE})
    d = paired_difference(data, a="kmeans", b="random", model="euler", k=1)
    assert d["ci_low"] < 0 < d["ci_high"]
    c = cell(evaluate_claims(data), 1)
    assert c["supports_means"] and c["outcome"] == UNDECIDED
    claim = evaluate_claims(data)[0]
    assert claim.parts[0].means_status == "holds" and claim.parts[0].status == "undecided"


def test_an_equivalent_pair_and_a_distinct_pair():
    # Claim 2 (random, greedy, average degree similar): within 3% of each other, with tight
    # intervals -> similar; greedy twice as slow -> shown outside the band.
    close = table({"random": 10 + NOISE, "greedy": 10.3 + NOISE[::-1], "average_degree": 9.8 + NOISE})
    c = cell(evaluate_claims(close), 2)
    assert c["outcome"] == SUPPORTED
    r = c["comparisons"][0]
    assert 0.8 < r["low"] <= r["ratio"] <= r["high"] < 1.25 and r["interval"] == "90%"
    apart = table({"random": 10 + NOISE, "greedy": 20 + NOISE[::-1], "average_degree": 9.8 + NOISE})
    assert cell(evaluate_claims(apart), 2)["outcome"] == CONTRADICTED
    # 20% apart with a wide scatter: the interval of the ratio straddles 1.25 -> undecided,
    # while the means alone (gap 20% <= 25%) call it similar.
    wide = table({"random": 10 + 8 * NOISE, "greedy": 12 + 8 * NOISE[::-1], "average_degree": 11 + 8 * NOISE})
    c = cell(evaluate_claims(wide), 2)
    assert c["outcome"] == UNDECIDED and c["supports_means"]


def test_equivalence_band_is_symmetric_in_the_two_methods():
    a, b = 10 + NOISE, 12.9 + NOISE[::-1]  # ratio 1.29: outside [0.8, 1.25] either way round
    for first, second in ((a, b), (b, a)):
        c = cell(evaluate_claims(table({"random": first, "greedy": second})), 2)
        assert c["outcome"] == CONTRADICTED


def test_close_to_is_one_sided():
    times = {m: np.full(10, 10.0) for m in ("huge_random", "kmeans")}
    for kmeans_rate, outcome in ((0.9, SUPPORTED), (0.5, CONTRADICTED)):
        rates = {"huge_random": 1.0 + 0.05 * NOISE, "kmeans": kmeans_rate + 0.05 * NOISE[::-1]}
        assert cell(evaluate_claims(table(times, rates=rates)), 4, part=1)["outcome"] == outcome
    noisy = {"huge_random": 1.0 + NOISE, "kmeans": 0.75 + NOISE[::-1]}
    assert cell(evaluate_claims(table(times, rates=noisy)), 4, part=1)["outcome"] == UNDECIDED


def test_spread_is_decided_on_paired_absolute_deviations():
    tight, loose = 0.05 * NOISE, 3 * NOISE[::-1]
    data = table({"kmeans": 10 + tight, "huge_random": 10 + tight[::-1], "greedy": 10 + loose, "random": 10 + loose})
    c = cell(evaluate_claims(data), 5)
    assert c["outcome"] == SUPPORTED and c["supports_means"]
    flipped = table({"kmeans": 10 + loose, "huge_random": 10 + loose, "greedy": 10 + tight, "random": 10 + tight})
    assert cell(evaluate_claims(flipped), 5)["outcome"] == CONTRADICTED


def test_identical_values_are_a_joint_best():
    # At k = 1 huge random's exact search and greedy pick the same leader on every network.
    times = {m: np.full(10, 10.0) for m in ("huge_random", "kmeans", "random", "greedy")}
    rates = {"huge_random": 2.0 + 0.1 * NOISE, "greedy": 2.0 + 0.1 * NOISE, "kmeans": 1.0 + 0.1 * NOISE,
             "random": 0.8 + 0.1 * NOISE[::-1]}
    c = cell(evaluate_claims(table(times, rates=rates)), 4)
    assert c["outcome"] == SUPPORTED == c["band_outcome"]
    assert "identical to greedy on every network: a joint best" in c["reasons"][0][0]
    rec = next(r for r in c["comparisons"] if r["b"] == "greedy")
    assert (rec["ratio"], rec["low"], rec["high"], rec["band_low"], rec["band_high"]) == (1.0,) * 5
    # ... but not "better than more than half of the others" (claim 3, small k without limits).
    same = table({"max_degree": 10 + NOISE, "random": 10 + NOISE, "average_degree": 10 + NOISE,
                  "kmeans": 10 + NOISE, "greedy": 10 + NOISE})
    assert cell(evaluate_claims(same), 3, part=1)["outcome"] == UNDECIDED


def test_best_needs_every_comparison_and_a_single_clear_loss_contradicts():
    # k-means clearly beats random but ties greedy: undecided, not supported.
    tie = table({"kmeans": 10 + NOISE, "random": 15 + NOISE, "greedy": 10 + NOISE[::-1]})
    assert cell(evaluate_claims(tie), 1)["outcome"] == UNDECIDED
    # ... and clearly loses to greedy: contradicted, though it beats random.
    loss = table({"kmeans": 10 + NOISE, "random": 15 + NOISE, "greedy": 8 + NOISE[::-1]})
    assert cell(evaluate_claims(loss), 1)["outcome"] == CONTRADICTED


def test_pairs_are_networks_and_a_redrawn_network_is_no_pair():
    data = table({"kmeans": 10 + NOISE, "random": 12 + NOISE})
    # repetition 0 of random was redrawn after a timeout: another network, so no pair.
    data.loc[(data.method == "random") & (data.repetition == 0), "network_seed"] = 999
    tab, dropped = paired_values(data, methods=["kmeans", "random"], model="euler", k=1)
    assert len(tab) == 9 and dropped == 2  # rep 0's two networks each hold one method only
    assert 0 not in tab.index.get_level_values("repetition")
    # a run that did not converge leaves no usable time: dropped too.
    data.loc[(data.method == "kmeans") & (data.repetition == 3), ["time", "converged"]] = [math.inf, False]
    tab, dropped = paired_values(data, methods=["kmeans", "random"], model="euler", k=1)
    assert len(tab) == 8 and dropped == 3
    assert paired_difference(data, a="kmeans", b="random", model="euler", k=1)["n"] == 8


# -- the statistical primitives --------------------------------------------------------------------
def test_a_cells_interval_is_the_sign_flip_interval_of_the_ratio_of_means():
    from leaderlab.experiments._paired import SignFlips, ratio_test

    data = table({"kmeans": 10 + NOISE, "random": 12 + NOISE[::-1], "greedy": 12.5 + NOISE})
    c = cell(evaluate_claims(data), 1)
    rec = next(r for r in c["comparisons"] if r["b"] == "random")
    t = ratio_test(10 + NOISE, 12 + NOISE[::-1], SignFlips([(r, 1000 + r) for r in range(10)]))
    assert rec["ratio"] == pytest.approx((10 + NOISE).sum() / (12 + NOISE[::-1]).sum())
    assert (rec["low"], rec["high"]) == t.interval(0.05) and rec["interval"] == "90%"


# -- parts, claims and the means-only column --------------------------------------------------------
def test_every_claim_holds_on_paper_like_data():
    claims = evaluate_claims(paper_like())
    assert [c.number for c in claims] == [1, 2, 3, 4, 5, 6]
    for c in claims:
        assert c.status == "holds", (c.number, c.summary)
        assert c.means_status == "holds", (c.number, c.means_summary)
        assert all(p.cells for p in c.parts)


def test_every_claim_fails_on_contrary_data():
    for c in evaluate_claims(contrary()):
        assert c.status == "does not hold", (c.number, c.summary)
        assert c.means_status == "does not hold", (c.number, c.means_summary)


def test_a_part_holds_only_where_the_band_shows_it_at_every_k():
    # 4 of 9 k clearly supported (k <= 4), 5 a tie: undecided (shown nowhere false, not everywhere true).
    swing = np.array([0.5, -0.5] * 5)
    rows = []
    for k in range(1, 10):
        km = 10 + NOISE if k <= 4 else 10 + swing + NOISE
        rows.append(table({"kmeans": km, "random": 12 + NOISE if k <= 4 else 10 + NOISE}, ks=(k,)))
    part = evaluate_claims(pd.concat(rows, ignore_index=True))[0].parts[0]
    assert part.counts == {SUPPORTED: 4, CONTRADICTED: 0, UNDECIDED: 5} and part.status == "undecided"
    assert "supports it at 4 of 9 k (k = 1..4" in part.sentence and "undecided at 5 of 9 k (k = 5..9" in part.sentence
    # with the 5 others contradicted it is mixed: shown true at some k, false at others.
    rows[4:] = [table({"kmeans": 14 + NOISE, "random": 10 + NOISE}, ks=(k,)) for k in range(5, 10)]
    part = evaluate_claims(pd.concat(rows, ignore_index=True))[0].parts[0]
    assert part.status == "mixed" and "contradicts it at 5 of 9 k (k = 5..9: kmeans shown slower than random)" \
        in part.sentence
    # 7 of 9 supported and 2 contradicted is still mixed (the old 75% rule said it holds) ...
    rows[4:7] = [table({"kmeans": 10 + NOISE, "random": 12 + NOISE}, ks=(k,)) for k in range(5, 8)]
    part = evaluate_claims(pd.concat(rows, ignore_index=True))[0].parts[0]
    assert part.counts[SUPPORTED] == 7 and part.status == "mixed" and part.means_status == "holds"
    # ... it holds when the band shows it at every k.
    rows[7:] = [table({"kmeans": 10 + NOISE, "random": 12 + NOISE}, ks=(k,)) for k in range(8, 10)]
    part = evaluate_claims(pd.concat(rows, ignore_index=True))[0].parts[0]
    assert part.counts[SUPPORTED] == 9 and part.status == "holds" and not part.power
    # Shown false at one k and undecided elsewhere: does not hold.
    rows = [table({"kmeans": 10 + swing + NOISE, "random": 10 + NOISE}, ks=(k,)) for k in range(1, 9)]
    rows.append(table({"kmeans": 14 + NOISE, "random": 10 + NOISE}, ks=(9,)))
    part = evaluate_claims(pd.concat(rows, ignore_index=True))[0].parts[0]
    assert part.status == "does not hold" and part.counts[CONTRADICTED] == 1


def test_a_claim_is_read_over_every_k_of_its_parts():
    # k-means best without limits, worst with them: shown true and false -> mixed (old rule too).
    means = {("kmeans", "euler"): 5.0, ("random", "euler"): 10.0,
             ("kmeans", "saturated"): 50.0, ("random", "saturated"): 10.0}
    c1 = evaluate_claims(synthetic_results(means))[0]
    assert c1.status == c1.means_status == "mixed"
    assert [p.status for p in c1.parts] == ["holds", "does not hold"]
    # fails without limits, a tie with them -> does not hold (shown false, true nowhere).
    swing = np.array([0.5, -0.5] * 5)
    data = pd.concat([table({"kmeans": 14 + NOISE, "random": 10 + NOISE}),
                      table({"kmeans": 10 + swing, "random": 10 + NOISE}, model="saturated")])
    c1 = evaluate_claims(data)[0]
    assert [p.status for p in c1.parts] == ["does not hold", "undecided"] and c1.status == "does not hold"
    # holds without limits, a tie with them -> undecided.
    data = pd.concat([table({"kmeans": 8 + NOISE, "random": 10 + NOISE}),
                      table({"kmeans": 10 + swing, "random": 10 + NOISE}, model="saturated")])
    assert evaluate_claims(data)[0].status == "undecided"
    # An undecided part that is shown true at some k and a part that does not hold: mixed.
    rows = [table({"kmeans": 8 + NOISE, "random": 10 + NOISE}, ks=(1,)),
            table({"kmeans": 10 + swing, "random": 10 + NOISE}, ks=(2,)),
            table({"kmeans": 14 + NOISE, "random": 10 + NOISE}, ks=(1, 2), model="saturated")]
    c1 = evaluate_claims(pd.concat(rows, ignore_index=True))[0]
    assert [p.status for p in c1.parts] == ["undecided", "does not hold"] and c1.status == "mixed"


def test_not_evaluable_when_methods_absent():
    claims = evaluate_claims(synthetic_results({("random", "euler"): 3.0}))
    for c in claims:
        assert c.status == "not evaluable" and c.means_status == "not evaluable"
        assert "absent" in c.summary or "not evaluable" in c.summary
    assert all(c.status in STATUSES for c in claims)


def test_claims_use_only_paper_ks_by_default_and_all_otherwise():
    means = {("kmeans", "euler"): lambda k: 5.0 if k <= 9 else 50.0, ("random", "euler"): 10.0}
    df = synthetic_results(means, ks=range(1, 20))
    assert evaluate_claims(df)[0].parts[0].status == "holds"
    assert evaluate_claims(df, ks=range(10, 20))[0].parts[0].status == "does not hold"
    only_big = synthetic_results(means, ks=range(10, 13))
    assert evaluate_claims(only_big)[0].parts[0].support == (0, 3)


def test_claims_to_dict_carries_numbers_and_both_verdicts():
    d = evaluate_claims(paper_like())[0].to_dict()
    c = d["parts"][0]["cells"][0]
    assert set(c["means_s"]) >= {"kmeans", "random"} and c["supports_means"] is True
    assert c["outcome"] in OUTCOMES and c["evidence"].startswith("kmeans / ")
    assert d["means_status"] == "holds" and d["parts"][0]["counts"][SUPPORTED] == 9


def test_readings_replace_choose_k_leader_in_claims_1_2_4_5():
    t = {"kmeans": 10.0, "random": 14.0, "average_degree": 14.5, "max_degree": 20.0, "huge_random": 10.5,
         "greedy": 5.0, "top_single": 14.2, "eigenvector_greedy": 14.1}
    means = {(m, "euler"): v for m, v in t.items()}
    rates = {"huge_random": 1.0, "kmeans": 0.9, "random": 0.5, "greedy": 2.0, "top_single": 0.55,
             "eigenvector_greedy": 0.5}
    by = evaluate_readings(synthetic_results(means, rates=rates, repetitions=30))
    assert list(by) == ["greedy", "eigenvector_greedy", "top_single"]
    assert [c.number for c in by["greedy"]] == [1, 2, 4, 5]
    # greedy (much faster than random) breaks claim 1 and 2; the slow readings keep them.
    assert by["greedy"][0].parts[0].status == "does not hold"
    assert by["greedy"][1].parts[0].status == "does not hold"
    for r in ("top_single", "eigenvector_greedy"):
        assert by[r][0].parts[0].status == "holds", r
        assert by[r][1].parts[0].status == "holds", r
        assert by[r][2].parts[0].status == "holds", r  # huge random best rate
        assert by[r][0].reading == r and r in by[r][0].text


# -- summaries ------------------------------------------------------------------------------------
def test_t_interval_matches_formula():
    x = [1.0, 2.0, 3.0, 4.0]
    mean, half = t_interval(x)
    assert mean == 2.5
    assert half == pytest.approx(3.182446305284263 * np.std(x, ddof=1) / 2)
    assert math.isnan(t_interval([1.0])[1])


def test_summarize_excludes_unconverged_times_and_counts_them():
    df = synthetic_results({("kmeans", "euler"): 2.0}, ks=[1], repetitions=4)
    df.loc[0, ["time", "converged"]] = [math.inf, False]
    s = summarize(df)
    t = s[s.metric == "time"].iloc[0]
    r = s[s.metric == "rate"].iloc[0]
    assert (t.n, t.n_failed, r.n) == (3, 1, 4)
    assert t["max"] - t["min"] == pytest.approx(t.spread)
    assert t.ci_low < t["mean"] < t.ci_high


def test_paired_difference_and_ranking():
    df = paper_like()
    d = paired_difference(df, a="kmeans", b="random", model="euler", k=3)
    assert d["significant"] and d["mean"] < 0 and d["n"] == 50
    r = rank_methods(df, metric="time", models=["euler"])
    assert r.iloc[0].method == "kmeans" and r.iloc[0].mean_rank < 2
    rr = rank_methods(df[df.method.isin(["kmeans", "huge_random", "random"])], metric="rate")
    assert rr[rr.model == "euler"].iloc[0].method == "huge_random"


@pytest.mark.slow
def test_the_quick_runs_decided_cells_keep_their_outcomes(tmp_path):
    # The paper-quick run again (bit for bit the baseline's on this machine): every cell the rules
    # before the sign-flip test decided keeps its outcome; the cells that change were undecided
    # (tests/report/data/paper_quick_old_cells.json says why).
    from pathlib import Path

    from leaderlab.experiments import preset, read_results, run_sweep

    record = json.loads((Path(__file__).parent / "data" / "paper_quick_old_cells.json").read_text())
    db = tmp_path / "quick.sqlite"
    run_sweep(preset("paper-quick"), db, executor="serial", quiet=True)
    results = read_results(db)
    new = {}
    for reading, claims in [("greedy", evaluate_claims(results))] + [
            (r, cl) for r, cl in evaluate_readings(results).items() if r != "greedy"]:
        for c in claims:
            for p in c.parts:
                for x in p.cells:
                    new[(reading, c.number, p.name, x["model"], x["k"])] = x["outcome"]
    changed = []
    for reading, number, name, model, k, old in record["cells"]:
        now = new[(reading, number, name, model, k)]
        if old != UNDECIDED:
            assert now == old, (reading, number, name, model, k, old, now)
        elif now != old:
            changed.append([reading, number, name, model, k, old, now])
    assert changed == record["changes"]
