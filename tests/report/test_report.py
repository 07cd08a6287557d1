"""The report on synthetic results: every file written, images real, HTML self-contained."""

import re

import numpy as np
import pytest

from leaderlab.report._report import write_report

from _synthetic import synthetic_results

PIL = pytest.importorskip("PIL.Image")

METHODS = ("random", "max_degree", "average_degree", "kmeans", "greedy", "huge_random", "spectral")
INFO = {
    "config": {"name": "synthetic", "seed": 3, "repetitions": 4, "ks": [1, 2, 3],
               "network": {"generator": "random_geometric", "n": 20, "side": 4.0, "radius": 1.8,
                           "weights": [0.0, 50.0]}},
    "config_hash": "abc123", "versions": {"numpy": "1.0", "leaderlab": "0.1.0"},
    "started": "2024-01-01T00:00:00", "finished": "2024-01-01T00:01:00", "wall_seconds": 60.0,
}


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    means = {(m, model): 10.0 + i + (5 * i if model == "saturated" else 0)
             for i, m in enumerate(METHODS) for model in ("euler", "saturated")}
    df = synthetic_results(means, ks=[1, 2, 3], repetitions=4)
    df.loc[df.index[0], ["time", "converged", "reason"]] = [np.inf, False, "max_steps"]
    out = tmp_path_factory.mktemp("report")
    return out, write_report(df, out, run_info=INFO)


def _image_ok(path):
    with PIL.open(path) as im:
        im.load()
        a = np.asarray(im.convert("L"), dtype=float)
    assert a.shape[0] > 100 and a.shape[1] > 100
    assert a.var() > 10.0, f"{path} looks blank"


def test_every_paper_figure_and_extra_written(report):
    out, res = report
    names = {f.name for f in res["figures"] if not f.skipped}
    assert {"fig1a", "fig1b", "fig2a", "fig2b", "fig2c", "fig3a", "fig3b", "all_rate", "selection_time",
            "network", "all_time_euler", "all_time_saturated"} <= names
    for f in res["figures"]:
        if f.skipped:
            continue
        assert set(f.files) == {"png", "svg"}
        _image_ok(f.files["png"])
        svg = f.files["svg"].read_text()
        assert "<svg" in svg and "<path" in svg
    assert (out / "report.md").stat().st_size > 1000


def test_html_embeds_every_image_and_references_nothing_external(report):
    out, res = report
    page = (out / "report.html").read_text()
    drawn = [f for f in res["figures"] if not f.skipped]
    assert page.count('src="data:image/png;base64,') == len(drawn)
    assert "http://" not in page and "https://" not in page
    srcs = re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "<link" not in page and "<script" not in page and "url(" not in page


def test_report_contents(report):
    out, _ = report
    md = (out / "report.md").read_text()
    for needle in ("Set-up", "config_hash".replace("_", " "), "abc123", "numpy", "wall time of the sweep", "Claim 1",
                   "Ranking of methods", "Per-k tables", "t-interval", "1 not converged", "network.radius"):
        assert needle in md, needle
    # every figure linked in the Markdown exists on disk
    for link in re.findall(r"\]\(([^)]+)\)", md):
        assert (out / link).exists(), link
    # statuses are reported for each claim; agglomerative absent -> claim 6 partly not evaluable
    assert md.count("### Claim") == 6
    assert "absent from the data: agglomerative" in md
    assert "status over every k" not in md  # only k = 1..3 here


def test_report_for_a_database_without_the_papers_models(tmp_path):
    df = synthetic_results({("kmeans", "epuck2"): 4.0, ("exhaustive", "epuck2"): 3.0}, ks=[2, 12], repetitions=3)
    res = write_report(df, tmp_path, run_info={"n_rows": 100, "rows": len(df)}, formats=("png",), network=False)
    skipped = {f.name: f.skipped for f in res["figures"] if f.skipped}
    assert set(skipped) >= {"fig1a", "fig1b", "fig2b", "fig3b"}
    assert "fig2a" not in skipped  # the rate does not depend on the model: drawn from epuck2's rows
    assert "not in the data" in skipped["fig1a"]
    for f in res["figures"]:
        if not f.skipped:
            _image_ok(f.files["png"])
    assert all(c.status == "not evaluable" for c in res["claims"])
    md = (tmp_path / "report.md").read_text()
    assert "not drawn" in md
    assert f"INCOMPLETE: {len(df)} of 100 result rows" in md
    assert "### Over every k (k = 2, 12)" in md


def test_the_rules_readings_and_preview_are_stated_where_the_verdicts_are(report):
    out, res = report
    md = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    for text in (md, page):
        for needle in ("How the verdicts are decided", "sign-flip (permutation) test", "all 16 sign flips of 4 networks",
                       "one-sided test at 5%", "90% interval", "two one-sided tests at 5% (TOST)",
                       "95% simultaneous band", "Joint best", "Choose k-leader under each reading",
                       "between O(kn^3) and O(kn^4)", "eigenvector_greedy", "top_single", "A preview",
                       "This run has 4 networks per k"):
            assert needle in text, needle
    assert "more networks would decide them" not in md


def test_each_claim_has_its_band_figure_and_sentences_from_its_numbers(report):
    out, res = report
    md = (out / "report.md").read_text()
    figs = {f.name: f for f in res["figures"]}
    for c in res["claims"]:
        if any(p.effects for p in c.parts):
            assert not figs[f"effect_claim{c.number}"].skipped and f"![effect_claim{c.number}]" in md
        for p in c.parts:
            if p.status == "not evaluable":
                continue
            assert p.sentence in md and f"**{p.name}: {p.status.upper()}.**" in md
            counts = p.counts
            assert f"band: {counts['supported']} supported, {counts['contradicted']} contradicted, " \
                   f"{counts['undecided']} undecided of {len(p.cells)} k" in md
    # the margin table of claim 2 (similar) is there, at the three margins
    assert "Margin sensitivity (similar; the claim's margin is 25%)" in md
    assert "| margin 10% | margin 25% | margin 50% |" in md
