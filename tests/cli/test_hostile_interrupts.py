"""Hostile interrupts and faults of the machine (issue 27): worker processes end with their
parent, and ``reproduce`` stops on the first Ctrl-C in every stage, with exit status 130 and no
orphaned worker. Every case sends a real signal to a real process."""

import os
import signal
import subprocess
import sys
import time

import psutil  # installed with dask[distributed], in the test extra
import pytest

# A group of tasks that computes for minutes: robots with bodies, one leader, the default step
# budget (the bodies never settle within it).
LONG_BODIES = ('name = "long"\nseed = 1\nrepetitions = 2\nks = [1]\nmodels = ["physical"]\n'
               '[network]\ngenerator = "random_geometric"\nn = 100\n[methods.random]\n')


def _workers(pid):
    """The worker processes of ``pid`` (not multiprocessing's resource tracker)."""
    try:
        return [c for c in psutil.Process(pid).children(recursive=True)
                if "resource_tracker" not in " ".join(c.cmdline())]
    except psutil.Error:
        return []


def _wait_busy(proc, n, cpu=4.0, timeout=300):
    """Wait until ``n`` workers of ``proc`` have used ``cpu`` seconds (past their imports)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            busy = [w for w in _workers(proc.pid) if sum(w.cpu_times()[:2]) >= cpu]
        except psutil.Error:
            busy = []
        if len(busy) >= n:
            return busy
        time.sleep(0.1)
    raise AssertionError(f"{n} busy workers never appeared (exit {proc.poll()})")


def _gone(procs, timeout):
    """Wait up to ``timeout`` seconds for every process to end; the ones still running."""
    _, alive = psutil.wait_procs(procs, timeout=timeout)
    return alive


def test_workers_end_when_their_parent_is_killed(tmp_path):
    # kill -9 of the main process alone, as the OOM killer does: its workers must not go on
    # computing for a dead parent (they did, for the rest of their group: minutes here).
    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG_BODIES)
    proc = subprocess.Popen([sys.executable, "-m", "leaderlab", "run", str(cfg), "--db",
                             str(tmp_path / "r.sqlite"), "--workers", "2", "--quiet"],
                            stderr=subprocess.DEVNULL, start_new_session=True)
    workers = []
    try:
        workers = _wait_busy(proc, 2)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        alive = _gone(workers, timeout=20)
        assert not alive, f"workers {[p.pid for p in alive]} outlived their parent"
    finally:
        for p in _workers(proc.pid) + workers:
            try:
                p.kill()
            except psutil.Error:
                pass
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)


def _default_sigint():
    # Ctrl-C as a terminal gives it: a suite started in the background by a non-interactive shell
    # (`cmd &`) inherits SIGINT ignored, and a Python started so keeps it ignored (rightly: the
    # report stage then never sees Ctrl-C; this test failed so when CI ran under `nohup ... &`).
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _reproduce_until(tmp_path, marker, *argv):
    """Start ``leaderlab reproduce`` in its own session (stderr to a file) and wait until a line
    of its stderr contains ``marker``; ``(proc, log)``."""
    log = tmp_path / "stderr.log"
    fh = open(log, "w")
    proc = subprocess.Popen([sys.executable, "-m", "leaderlab", "reproduce", "--out", str(tmp_path / "out"),
                             "--workers", "2", *argv], stdout=subprocess.DEVNULL, stderr=fh,
                            start_new_session=True, preexec_fn=_default_sigint)
    fh.close()
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None:
        if marker in log.read_text():
            return proc, log
        time.sleep(0.05)
    raise AssertionError(f"{marker!r} never came (exit {proc.poll()}): {log.read_text()[-2000:]}")


def _ctrl_c(proc, log, *, settle=1.0):
    """Ctrl-C as a terminal sends it (SIGINT to the whole process group), once; the exit status,
    stderr, and the processes of the run still alive after it ended."""
    time.sleep(settle)
    family = _workers(proc.pid)
    os.killpg(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=120)  # a hang guard, not a time limit: a hang fails the test
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        raise AssertionError(f"reproduce did not stop on the first Ctrl-C: {log.read_text()[-2000:]}") from None
    return proc.returncode, log.read_text(), _gone(family, timeout=10)


def test_reproduce_stops_on_the_first_ctrl_c_in_the_sweep(tmp_path):
    proc, log = _reproduce_until(tmp_path, "step 1:", "--quick")
    try:
        _wait_busy(proc, 2, cpu=2.0)
        code, err, alive = _ctrl_c(proc, log, settle=0.5)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert code == 130 and "interrupted" in err and "Traceback" not in err, err[-2000:]
    assert not alive, f"orphaned workers {[p.pid for p in alive]}"


def test_reproduce_stops_on_the_first_ctrl_c_in_the_report(tmp_path, tiny_sweep_db):
    # The tiny preset's sweep already stored (tests/cli/conftest.py): reproduce resumes it (no
    # task left), computes each method's distance from the optimum on its 2 worker processes,
    # which must be gone by then, then the report (figures for a few seconds).
    import shutil

    (tmp_path / "out").mkdir()
    shutil.copy(tiny_sweep_db, tmp_path / "out" / "results.sqlite")
    proc, log = _reproduce_until(tmp_path, "building the report", "--preset", "tiny")
    code, err, alive = _ctrl_c(proc, log, settle=0.5)
    assert code == 130 and "interrupted" in err and "Traceback" not in err, err[-2000:]
    assert not alive
    out = tmp_path / "out"
    # Written whole or not at all: no report, no figure, no staging folder left behind.
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith("results.sqlite")) == [], \
        sorted(p.name for p in out.iterdir())


@pytest.fixture(scope="module")
def quick_db(tmp_path_factory):
    """A finished paper-quick sweep (without its optimality tables)."""
    d = tmp_path_factory.mktemp("quick")
    subprocess.run([sys.executable, "-m", "leaderlab", "run", "--preset", "paper-quick", "--db",
                    str(d / "results.sqlite"), "--quiet"], check=True)
    return d / "results.sqlite"


@pytest.mark.slow
@pytest.mark.parametrize("stage", ["optimality", "bodies"])
def test_reproduce_stops_on_the_first_ctrl_c_in_a_resumed_run(tmp_path, quick_db, stage):
    import shutil

    (tmp_path / "out").mkdir()
    shutil.copy(quick_db, tmp_path / "out" / "results.sqlite")
    if stage == "bodies":  # the optimality step done: the run resumes into the bodies study
        subprocess.run([sys.executable, "-m", "leaderlab", "optimality", str(tmp_path / "out" / "results.sqlite"),
                        "--quiet"], check=True)
    marker = {"optimality": "step 2:", "bodies": "side study 'paper-bodies"}[stage]
    proc, log = _reproduce_until(tmp_path, marker, "--quick")
    try:
        _wait_busy(proc, 1, cpu=2.0)
        code, err, alive = _ctrl_c(proc, log, settle=2.0)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert code == 130 and "interrupted" in err and "Traceback" not in err, err[-2000:]
    assert not alive, f"orphaned workers {[p.pid for p in alive]}"
