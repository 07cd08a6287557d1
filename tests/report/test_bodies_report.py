"""The report's section "With bodies": claims 1 to 3 on the bodies' settle times, body figures."""

import math

import numpy as np
import pytest

from leaderlab._roles import resolve_roles
from leaderlab.report._bodies import bodies_claims
from leaderlab.report._claims import evaluate_claims
from leaderlab.report._report import write_report
from leaderlab.report._rows import role_rows

from _synthetic import synthetic_results

FAST = ("random", "max_degree", "average_degree", "kmeans", "greedy")


def _bodies_results(settle_means, *, seed=0):
    """Saturated rows where k-means is best and max degree worst (the paper's claims 1 and 3),
    and physical rows whose settle times have the given means."""
    sat = {(m, "saturated"): t for m, t in zip(FAST, (40.0, 60.0, 41.0, 30.0, 42.0))}
    df = synthetic_results(sat, ks=[1, 2, 3], repetitions=12, seed=seed)
    phys = synthetic_results({(m, "physical"): settle_means[m] for m in FAST}, ks=[1, 2, 3], repetitions=12,
                             seed=seed + 1)
    phys["settle_time"] = phys["time"]
    phys["time"] = math.inf
    phys["converged"] = False
    phys["reason"] = "limit infeasible with bodies"
    phys["feasible"] = False
    phys["residual_error"] = 0.1
    phys["contacts"] = 20.0
    phys["min_distance"] = 0.0738
    phys["leader_displacement"] = 0.01
    for col in ("feasible", "settle_time", "residual_error", "contacts", "min_distance", "leader_displacement"):
        if col not in df:
            df[col] = None if col == "feasible" else np.nan
    import pandas as pd

    return pd.concat([df, phys], ignore_index=True)


def _rewritten(df):
    """The bodies' rows as the limits model, as the report made them before roles: model
    ``saturated``, ``time`` the settle time (the Definition 1 time where a run met it first),
    ``converged`` whether there is one. A reference for the roles, written out here."""
    b = df[df["model"] == "physical"].copy()
    settle = b["settle_time"].astype(float).to_numpy()
    met = b["converged"].astype(bool).to_numpy()
    b["time"] = np.where(np.isfinite(settle), settle, np.where(met, b["time"].astype(float), np.inf))
    b["converged"] = np.isfinite(b["time"])
    b["model"] = "saturated"
    return b


def test_the_bodies_time_is_the_settle_time_or_a_first_definition_1_time():
    df = _bodies_results({m: 50.0 for m in FAST})
    phys = df.index[df["model"] == "physical"]
    df.loc[phys[-1], "settle_time"] = math.inf  # did not settle
    df.loc[phys[0], ["settle_time", "time", "converged"]] = [math.inf, 12.5, True]  # converged first
    role = resolve_roles()["bodies"]
    assert (role.model, role.time) == ("physical", "settle_time")
    rows = role_rows(df, role)
    assert list(rows.index) == list(phys) and (rows["model"] == "physical").all()
    assert rows.loc[phys[0], "settle_time"] == 12.5 and rows.loc[phys[-1], "settle_time"] == math.inf
    assert np.array_equal(rows.loc[phys[1:-1], "settle_time"], df.loc[phys[1:-1], "settle_time"])
    assert np.array_equal(rows["time"], df.loc[phys, "time"])  # the other columns as they are
    assert role_rows(df, resolve_roles()["limits"]).equals(df[df["model"] == "saturated"])  # time: as it is
    # The claims read that time directly: the same verdicts, cells and numbers as the rows rewritten
    # into the limits model (the report before roles).
    by_roles = {n: b for n, _, _, b in bodies_claims(df)}
    rewritten = {c.number: c for c in evaluate_claims(_rewritten(df), numbers=[1, 2, 3])}
    for n, claim in by_roles.items():
        old = rewritten[n]
        assert claim.status == old.status and claim.means_status == old.means_status, n
        for new_part, old_part in zip(claim.parts, old.parts):
            if old_part.status == "not evaluable":
                continue
            assert new_part.counts == old_part.counts and new_part.status == old_part.status
            for c_new, c_old in zip(new_part.cells, old_part.cells):
                assert c_new["model"] == "physical" and c_old["model"] == "saturated"
                drop = {"model": None, "question": None}  # the question objects are not the same objects
                assert {**c_new, **drop} == {**c_old, **drop}


def test_claims_with_bodies_follow_the_settle_times():
    # Bodies reverse the ranking: k-means slowest to settle, max degree fastest.
    df = _bodies_results({"random": 50.0, "max_degree": 20.0, "average_degree": 51.0, "kmeans": 90.0,
                          "greedy": 52.0})
    out = {n: (p, b) for n, _, p, b in bodies_claims(df)}
    assert set(out) == {1, 2, 3}
    assert out[1][0].status == "holds" and out[1][1].status == "does not hold"
    assert out[2][0].status == "holds" and out[2][1].status == "holds"
    assert out[3][0].status == "holds" and out[3][1].status == "does not hold"
    # The same ranking as the points: every verdict unchanged.
    same = _bodies_results({"random": 80.0, "max_degree": 120.0, "average_degree": 81.0, "kmeans": 60.0,
                            "greedy": 82.0})
    for _, _, p, b in bodies_claims(same):
        assert p.status == b.status == "holds"


def test_report_has_the_bodies_section_and_figures(tmp_path):
    df = _bodies_results({"random": 50.0, "max_degree": 20.0, "average_degree": 51.0, "kmeans": 90.0,
                          "greedy": 52.0})
    res = write_report(df, tmp_path, run_info={"config": {}}, network=False, formats=("png",))
    md = (tmp_path / "report.md").read_text()
    assert "## With bodies" in md and "changes: holds for points, does not hold with bodies" in md
    figs = {f.name: f for f in res["figures"]}
    for name in ("bodies_time", "bodies_residual", "bodies_feasible"):
        assert not figs[name].skipped and figs[name].files["png"].stat().st_size > 5000
        assert f"![{name}]({name}.png)" in md
    assert [n for n, *_ in res["bodies_claims"]] == [1, 2, 3]


def test_feasible_fraction_and_its_interval():
    from leaderlab.report._figures import feasible_summary

    df = _bodies_results({m: 50.0 for m in FAST})
    mask = (df["model"] == "physical") & (df["method"] == "kmeans") & (df["k"] == 1)
    idx = df.index[mask]
    df = df.drop(idx[6:])  # six runs in the cell
    df.loc[idx[:3], "feasible"] = True
    s = feasible_summary(df, model="physical")
    row = s[(s["method"] == "kmeans") & (s["k"] == 1)].iloc[0]
    assert row["n"] == 6 and row["mean"] == pytest.approx(0.5)
    # Wilson interval for 3 of 6 at 95%: 0.1876 .. 0.8124.
    assert row["ci_low"] == pytest.approx(0.18761, abs=1e-4) and row["ci_high"] == pytest.approx(0.81239, abs=1e-4)


def _with_avoidance(push_means, avoid_means, *, feasible_rate=None):
    """Bodies rows twice: ``physical`` (pushing) and ``physical_avoid`` with other settle means;
    optionally feasible_rate rows (settle time ``feasible_rate`` s on every network) in both."""
    import pandas as pd

    df = _bodies_results(push_means)
    avoid = _bodies_results(avoid_means, seed=7)
    avoid = avoid[avoid["model"] == "physical"].assign(model="physical_avoid")
    df = pd.concat([df, avoid], ignore_index=True)
    if feasible_rate is not None:
        extra = df[(df["method"] == "kmeans") & df["model"].isin(["physical", "physical_avoid", "saturated"])].copy()
        extra["method"] = "feasible_rate"
        extra.loc[extra["model"] != "saturated", "settle_time"] = feasible_rate
        extra.loc[extra["model"] != "saturated", "feasible"] = True
        df = pd.concat([df, extra], ignore_index=True)
    df["status"] = "converged"
    return df


def test_every_body_model_is_checked_and_a_changed_verdict_depends_on_pushing(tmp_path):
    from leaderlab.report._bodies import body_roles

    # Pushing bodies reverse the ranking; with avoidance the points' ranking comes back.
    push = {"random": 50.0, "max_degree": 20.0, "average_degree": 51.0, "kmeans": 90.0, "greedy": 52.0}
    avoid = {"random": 80.0, "max_degree": 120.0, "average_degree": 81.0, "kmeans": 60.0, "greedy": 82.0}
    df = _with_avoidance(push, avoid)
    roles = body_roles(df)
    assert [(r.model, r.time) for r in roles] == [("physical", "settle_time"), ("physical_avoid", "settle_time")]
    pushed = {n: b.status for n, _, _, b in bodies_claims(df)}
    avoided = {n: b.status for n, _, _, b in bodies_claims(df, body=roles[1])}
    assert pushed == {1: "does not hold", 2: "holds", 3: "does not hold"}
    assert avoided == {1: "holds", 2: "holds", 3: "holds"}
    write_report(df, tmp_path, run_info={"config": {}}, network=False, formats=("png",))
    md = (tmp_path / "report.md").read_text()
    assert md.count("`physical_avoid`: holds (depends on how hard a stalled robot pushes)") == 2
    assert md.count("the same with `physical_avoid`") == 1
    assert "claim 1 does not hold, with `physical_avoid` holds (points: holds)" in md


def test_feasible_rate_against_the_paper_methods_by_paired_ratios():
    from leaderlab.report._bodies import feasibility_table, feasible_rate_table
    from leaderlab.report._decisions import CONTRADICTED, SUPPORTED, UNDECIDED

    push = {"random": 50.0, "max_degree": 20.0, "average_degree": 51.0, "kmeans": 90.0, "greedy": 52.0}
    df = _with_avoidance(push, push, feasible_rate=35.0)
    rows = feasible_rate_table(df)
    assert [(m, k) for m, k, *_ in rows] == [(mod, k) for mod in ("physical", "physical_avoid") for k in (1, 2, 3)]
    n_networks = df["repetition"].nunique()
    for model, k, ran, usable, conv, recs in rows:
        assert ran == usable == n_networks
        mine = df[(df["model"] == model) & (df["k"] == k) & (df["method"] == "feasible_rate")]
        for method, q in recs.items():
            other = df[(df["model"] == model) & (df["k"] == k) & (df["method"] == method)]
            rec = q.records()[0]
            # The ratio of the paired means, from the rows themselves.
            assert rec["ratio"] == pytest.approx(mine["settle_time"].astype(float).mean()
                                                 / other["settle_time"].astype(float).mean())
            assert rec["low"] <= rec["ratio"] <= rec["high"] and rec["n"] == n_networks
            # Decided by the 90% interval of the ratio (one-sided 5%), undecided where it holds 1.
            assert q.outcome == (SUPPORTED if rec["high"] < 1 else CONTRADICTED if rec["low"] > 1 else UNDECIDED)
    # max degree (20 s) is faster than feasible_rate's 35 s; k-means' 90 s slower.
    assert rows[0][5]["max_degree"].outcome == CONTRADICTED and rows[0][5]["kmeans"].outcome == SUPPORTED
    feas = {(k, m): (a, f, t) for k, m, a, f, t, _ in feasibility_table(df)}
    N = n_networks
    assert feas[(1, "feasible_rate")] == (N, N, N) and feas[(1, "kmeans")] == (N, 0, N)


def test_each_models_reading_and_the_networks_that_would_decide_it(tmp_path):
    from leaderlab.report._bodies import body_roles

    # Pushing bodies with k-means and greedy alike (claim 1 cannot be decided by 12 networks);
    # with avoidance the points' ranking.
    push = {"random": 50.0, "max_degree": 80.0, "average_degree": 51.0, "kmeans": 45.0, "greedy": 45.5}
    avoid = {"random": 80.0, "max_degree": 120.0, "average_degree": 81.0, "kmeans": 60.0, "greedy": 82.0}
    df = _with_avoidance(push, avoid)
    write_report(df, tmp_path, run_info={"config": {}}, network=False, formats=("png",))
    md = (tmp_path / "report.md").read_text()
    rows = [line for line in md.splitlines() if line.startswith("| 1 | `") or line.startswith("| 2 | `")
            or line.startswith("| 3 | `")]
    # One row per claim and model (saturated points, physical, physical_avoid), each the part's
    # own sentence and power note.
    assert len(rows) == 9
    models = {"saturated": None, "physical": None, "physical_avoid": body_roles(df)[1]}
    undecided = 0
    for model, role in models.items():
        claims = {n: (p if model == "saturated" else b) for n, _, p, b in bodies_claims(df, body=role)}
        for n, c in claims.items():
            (part,) = [p for p in c.parts if p.status != "not evaluable"]
            (row,) = [r for r in rows if r.startswith(f"| {n} | `{model}` |")]
            assert f"| {part.status} | {part.sentence} |" in row
            if part.status == "undecided":
                undecided += 1
                assert part.power and part.power in row and "networks would decide" in part.power
            else:
                assert row.endswith("| (decided at every k) |")
    assert undecided >= 1
