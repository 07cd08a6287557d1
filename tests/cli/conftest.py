"""What several command-line test modules read, computed once per test session: the tiny preset's
sweep, a ``leaderlab report`` of it, and its reproduction (``leaderlab reproduce --preset tiny``).
A test that writes into one of these databases takes a copy."""

import contextlib
import io

import pytest


@pytest.fixture(scope="session")
def tiny_sweep_db(tmp_path_factory):
    """The tiny preset's sweep alone (serial: no optimality tables, no report)."""
    import leaderlab as ll
    from leaderlab.experiments._presets import preset

    path = tmp_path_factory.mktemp("tiny-sweep") / "r.sqlite"
    ll.run_sweep(preset("tiny"), path, executor="serial", quiet=True)
    return path


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    """``leaderlab reproduce --preset tiny --executor serial --quiet``: the directory it wrote."""
    pytest.importorskip("leaderlab.selection")
    from leaderlab.cli import main

    out = tmp_path_factory.mktemp("tiny")
    code = main(["reproduce", "--preset", "tiny", "--out", str(out), "--executor", "serial", "--quiet"])
    assert code == 0
    return out


@pytest.fixture(scope="session")
def tiny_report(tiny_sweep_db, tmp_path_factory):
    """``leaderlab report DB --out DIR --formats png --no-network`` of the tiny preset's sweep, run
    once: ``(status, stdout, stderr, DIR)``."""
    from leaderlab.cli import main

    out = tmp_path_factory.mktemp("tiny-report") / "again"
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["report", str(tiny_sweep_db), "--out", str(out), "--formats", "png", "--no-network"])
    return code, stdout.getvalue(), stderr.getvalue(), out
