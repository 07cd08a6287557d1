"""End to end on the tiny preset: reproduce -> database -> report; report from a DB; animate; errors."""

import re

import numpy as np
import pytest

from leaderlab.cli import main

PIL = pytest.importorskip("PIL.Image")


# tiny_run (the reproduction) and tiny_report (a report of the tiny sweep): tests/cli/conftest.py


def test_reproduce_writes_db_figures_and_report(tiny_run, capsys):
    out = tiny_run
    assert (out / "results.sqlite").exists()
    md = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    for name in ("fig1a", "fig1b", "fig3a", "fig3b", "network", "selection_time", "all_rate"):
        png = out / f"{name}.png"
        assert png.exists() and (out / f"{name}.svg").exists(), name
        with PIL.open(png) as im:
            a = np.asarray(im.convert("L"), dtype=float)
        assert a.var() > 10, name
    # tiny has no greedy/huge_random: fig2 is still drawn from the methods it has
    assert "tiny" in md and "config hash" in md and "preset" in md
    assert "http://" not in page and "https://" not in page
    srcs = re.findall(r'(?:src|href)\s*=\s*"([^"]*)"', page)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert md.count("### Claim") == 6


def test_reproduce_again_resumes_and_report_from_db(tiny_run, tiny_report):
    from leaderlab.experiments._presets import preset
    from leaderlab.experiments._sweep import run_sweep

    db = tiny_run / "results.sqlite"
    # reproduce hands this database to the engine again: nothing is recomputed
    assert run_sweep(preset("tiny"), db, executor="serial", quiet=True)["tasks_computed"] == 0
    # `leaderlab report DB --out again --formats png --no-network` of the same sweep's rows (the
    # tiny preset's, run once and shared: tests/cli/conftest.py)
    code, text, _, again = tiny_report
    assert code == 0
    assert "claim 1:" in text and "report.html" in text
    assert (again / "report.html").exists()
    assert (again / "fig1a.png").exists() and not (again / "fig1a.svg").exists()


def test_animate_with_method(tmp_path, capsys):
    pytest.importorskip("leaderlab.selection")
    net = tmp_path / "n.npz"
    assert main(["network", "generate", "--n", "15", "--side", "3", "--radius", "1.5", "--seed", "2",
                 "-o", str(net)]) == 0
    gif = tmp_path / "swarm.gif"
    assert main(["animate", str(net), "--method", "kmeans", "-k", "3", "--model", "euler", "--error", "1e-3",
                 "--seed", "1", "--frames", "8", "-o", str(gif)]) == 0
    with PIL.open(gif) as im:
        assert 2 <= im.n_frames <= 8


def test_cli_errors_are_one_line_exit_2(tmp_path, capsys):
    assert main(["report", str(tmp_path / "missing.sqlite"), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("leaderlab: error:") and "\n" not in err
    assert main(["reproduce", "--quick", "--preset", "tiny", "--out", str(tmp_path)]) == 2
    net = tmp_path / "n.npz"
    main(["network", "generate", "--n", "10", "--side", "3", "--radius", "1.5", "--seed", "2", "-o", str(net)])
    assert main(["animate", str(net), "--leaders", "0", "-o", str(tmp_path / "x.avi")]) == 2
    assert main(["animate", str(net), "--method", "kmeans", "-o", str(tmp_path / "x.gif")]) == 2


@pytest.mark.slow
def test_reproduce_quick_end_to_end(tmp_path):
    """The README's main command (minutes on 2 cores): every paper figure drawn, claims 1-5 evaluated."""
    from leaderlab.report._reproduce import reproduce

    out = reproduce(tmp_path, quick=True, quiet=True)
    drawn = {f.name for f in out["figures"] if not f.skipped}
    assert {"fig1a", "fig1b", "fig2a", "fig2b", "fig2c", "fig3a", "fig3b", "network"} <= drawn
    assert [c.status != "not evaluable" for c in out["claims"]] == [True] * 5 + [False]
    assert {"bodies_time", "bodies_residual", "bodies_feasible"} <= drawn
    assert [n for n, *_ in out["bodies_claims"]] == [1, 2, 3]
    assert {"formation_time", "formation_contacts"} <= drawn
    assert set(out["formation_claims"]) == {"saturated", "epuck2", "physical_avoid"}


def test_report_with_a_bodies_database_and_animate_bodies(tiny_run, tmp_path, capsys):
    from leaderlab.experiments._sweep import run_sweep

    db = tiny_run / "results.sqlite"
    cfg = {"name": "bodies", "seed": 3, "repetitions": 2, "ks": [1, 2], "models": ["saturated", "physical"],
           "error": 1e-6, "max_steps": 3000, "network": {"generator": "random_geometric", "n": 10, "side": 3.0},
           "methods": {"random": {}, "kmeans": {}, "max_degree": {}}}
    bodies = tmp_path / "bodies.sqlite"
    run_sweep(cfg, bodies, executor="serial", quiet=True)
    out = tmp_path / "rep"
    assert main(["report", str(db), "--out", str(out), "--no-network", "--formats", "png", "--bodies",
                 str(bodies)]) == 0
    text = capsys.readouterr().out
    assert "claim 1 with bodies:" in text and "claim 3 with bodies:" in text
    md = (out / "report.md").read_text()
    assert "## With bodies" in md and (out / "bodies_time.png").stat().st_size > 5000
    assert main(["report", str(db), "--out", str(out), "--bodies", str(tmp_path / "none.sqlite")]) == 2
    net = tmp_path / "net.npz"
    assert main(["network", "generate", "--n", "12", "--side", "2", "--radius", "1.0", "--seed", "2",
                 "-o", str(net)]) == 0
    gif = tmp_path / "bodies.gif"
    assert main(["animate", str(net), "--leaders", "0", "--model", "physical", "--record-every", "500",
                 "--max-steps", "3000", "--frames", "8", "-o", str(gif)]) == 0
    assert "model physical" in capsys.readouterr().out and gif.stat().st_size > 1000
