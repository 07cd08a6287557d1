"""Messages that named the wrong thing, and work without a bound (issue 27): each refused before
any work, in one line naming the option, the value and what is allowed."""

import pytest

import leaderlab as ll
from leaderlab.cli import main


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.fixture(scope="module")
def tiny(tmp_path_factory, tiny_sweep_db):
    import shutil

    d = tmp_path_factory.mktemp("msg")
    shutil.copy(tiny_sweep_db, d / "r.sqlite")  # the tiny preset's sweep (tests/cli/conftest.py)
    ll.save_network(ll.random_geometric_network(30, seed=1), d / "net.npz")
    return d


def test_optimality_with_ks_the_database_lacks_is_refused(tiny, capsys):
    code, out, err = run(capsys, "optimality", tiny / "r.sqlite", "--ks", "150", "--executor", "serial")
    assert code == 2 and "ks == 150" in err and "its ks are 1..3" in err, err
    code, out, err = run(capsys, "optimality", tiny / "r.sqlite", "--ks", "2,40,41", "--executor", "serial")
    assert code == 2 and "ks == 40, 41" in err, err


def test_reproduce_out_a_file_names_it(tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("keep")
    code, _, err = run(capsys, "reproduce", "--quick", "--out", f)
    assert code == 2 and "is a file" in err and "File exists" not in err, err
    assert f.read_text() == "keep"


@pytest.mark.parametrize("argv, words", [
    (["--model", "bogus"], "model == 'bogus', must be one of"),
    (["--frames", "1000000"], "max_frames == 1000000, must be an integer from 2 to 10000"),
    (["--record-every", "1"], "at most 100000 are recorded"),
    (["--record-every", "1", "--max-steps", "100000000"], "at most 100000 are recorded"),
])
def test_animate_refuses_before_any_work(tiny, capsys, argv, words):
    code, _, err = run(capsys, "animate", tiny / "net.npz", "--method", "kmeans", "-k", "3", "--seed", "1",
                       *argv, "-o", tiny / "a.gif")
    assert code == 2 and words in err, err
    assert "animating" not in err and not (tiny / "a.gif").exists(), err


def test_report_says_why_there_is_no_bodies_section(tiny_report):
    # `leaderlab report DB --out DIR --no-network --formats png` of the tiny preset's sweep
    # (tests/cli/conftest.py: run once, shared with tests/cli/test_report_cli.py)
    code, _, err, _ = tiny_report
    assert code == 0, err[-2000:]
    assert "no section 'With bodies'" in err and "--bodies DB" in err, err


def test_no_numpy_warnings_with_a_huge_error_or_coincident_positions():
    import warnings

    import numpy as np

    net = ll.random_geometric_network(30, seed=1)
    same = ll.Network(net.weights, positions=np.ones((30, 2)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        huge = ll.simulate(net, [0, 3], model="euler", error=1e300)
        for model in ("euler", "saturated", "epuck2"):
            r = ll.simulate(same, [0, 3], model=model, seed=1)
            assert r.converged and r.steps == 0, (model, r.status)
    # every state starts within 1e300 m of the limit: met at step 0
    assert huge.converged and huge.steps == 0


def test_report_html_shows_code_not_raw_backticks():
    from leaderlab.report._report import render_html

    page = render_html([("h", 1, "t"), ("p", "the `saturated` rows, **bold**, a lone ` tick"),
                        ("table", ["a"], [["`x` <y>"]])])
    assert "<code>saturated</code>" in page and "<strong>bold</strong>" in page
    assert "<code>x</code> &lt;y&gt;" in page and "a lone ` tick" in page
    assert page.count("`") == 1
