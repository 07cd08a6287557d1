"""Progress from inside one long run (issue 27, the newcomer's list: a ``physical`` run with one
leader and the default budget stepped for minutes with no output). The stepping loops run in
chunks and call ``progress(steps_done, max_steps)`` between them; the result is the same, bit for
bit, as one call; ``leaderlab simulate`` prints a line every 20 s of its clock (a fake clock here,
never the wall) on stderr, none with ``--quiet``."""

import io

import numpy as np
import pytest

import leaderlab as ll
from leaderlab.cli import main
from leaderlab.dynamics._stepping import progress_chunk
from leaderlab.experiments import _progress
from leaderlab.experiments._progress import RunProgress


@pytest.fixture(scope="module")
def net():
    return ll.random_geometric_network(30, seed=3)


def same(a, b):
    assert (a.status, a.steps, a.converged, a.time) == (b.status, b.steps, b.converged, b.time)
    assert np.array_equal(a.final_state, b.final_state) and a.max_speed == b.max_speed
    assert a.observables == b.observables
    for key in ("final_centres", "final_headings"):
        if key in a.info:
            assert np.array_equal(a.info[key], b.info[key])


@pytest.mark.parametrize("model, steps, extra", [
    ("saturated", 40_000, {}),
    ("physical", 3_000, {}),
    ("physical", 3_000, {"record_every": 700}),
])
def test_progress_from_inside_a_run_changes_nothing(net, model, steps, extra):
    calls = []
    plain = ll.simulate(net, [0], model=model, max_steps=steps, seed=1, **extra)
    told = ll.simulate(net, [0], model=model, max_steps=steps, seed=1, **extra,
                       progress=lambda done, budget: calls.append((done, budget)))
    same(plain, told)
    done = [c[0] for c in calls]
    assert {c[1] for c in calls} == {steps} and done == sorted(done) and done[-1] == plain.steps
    chunk = extra.get("record_every") or progress_chunk(told_problem(net, steps))
    # one call per chunk of steps, the last where the run ended
    assert done[:-1] == [chunk * (i + 1) for i in range(len(done) - 1)]
    assert len(done) == -(-plain.steps // chunk)


def told_problem(net, steps):
    from leaderlab.dynamics._problem import build_problem

    leaders = np.array([0])
    return build_problem(net, leaders, net.positions.copy(), error=5e-10, dt=1e-3, max_steps=steps)


def test_a_progress_that_is_not_callable_is_refused(net):
    with pytest.raises(ll.LeaderlabError, match="progress == 3, must be a callable"):
        ll.simulate(net, [0], model="saturated", progress=3)


def test_run_progress_prints_a_line_every_interval_of_its_clock():
    out, now = io.StringIO(), [0.0]
    tell = RunProgress(1e-3, stream=out, clock=lambda: now[0], log_interval=20)
    for k in range(1, 61):  # 60 s of a run, a call every second
        now[0] = float(k)
        tell(1000 * k, 2_000_000)
    lines = out.getvalue().splitlines()
    assert len(lines) == 3 and tell.lines == 3  # at 20, 40 and 60 s
    assert lines[0] == ("leaderlab: simulating: 20 s of 2000 s simulated (1.0%), 1e+03 steps/s, "
                        "at most 33m 00s left")
    quiet = io.StringIO()
    hush = RunProgress(1e-3, stream=quiet, clock=lambda: now[0], quiet=True)
    now[0] = 1e6
    hush(5, 10)
    assert quiet.getvalue() == ""


class FastClock(RunProgress):
    """RunProgress whose clock moves 30 s at every call: every chunk prints a line."""

    def __init__(self, dt, **kw):
        t = [0.0]

        def clock():
            t[0] += 30.0
            return t[0]

        super().__init__(dt, clock=clock, **kw)


@pytest.mark.parametrize("quiet", [False, True])
def test_simulate_prints_progress_on_stderr_unless_quiet(tmp_path, capsys, monkeypatch, quiet):
    path = tmp_path / "net.npz"
    ll.save_network(ll.random_geometric_network(30, seed=3), path)
    monkeypatch.setattr(_progress, "RunProgress", FastClock)
    argv = ["simulate", str(path), "--leaders", "0", "--model", "physical", "--seed", "1",
            "--max-steps", "2000", "--json"] + (["--quiet"] if quiet else [])
    assert main(argv) == 0
    out = capsys.readouterr()
    lines = [l for l in out.err.splitlines() if l.startswith("leaderlab: simulating: ")]
    assert "simulating" not in out.out
    if quiet:
        assert lines == []
    else:
        # 2,000 steps in chunks of progress_chunk(...) steps (1 s of the run at most), a line each
        assert len(lines) >= 1 and lines[-1].startswith("leaderlab: simulating: 2 s of 2 s simulated (100.0%)")


# -- epuck2, and the runs that record a trajectory (saturated, euler, epuck2) --------------------
def identical(a, b):
    """Every field of two results, arrays and info entries bit for bit (NaN equal to NaN)."""
    from dataclasses import fields

    def eq(x, y):
        if isinstance(x, np.ndarray) or isinstance(y, np.ndarray):
            return np.array_equal(np.asarray(x), np.asarray(y), equal_nan=True)
        if isinstance(x, dict) and isinstance(y, dict):
            return x.keys() == y.keys() and all(eq(x[k], y[k]) for k in x)
        if isinstance(x, float) and isinstance(y, float) and x != x and y != y:
            return True
        return x == y

    for f in fields(a):
        assert eq(getattr(a, f.name), getattr(b, f.name)), f.name


@pytest.fixture
def small_chunks(monkeypatch):
    """Chunks of 64 steps (the least), so that short runs make many of them."""
    from leaderlab.dynamics import _stepping

    monkeypatch.setattr(_stepping, "PROGRESS_WORK", 1)
    return 64


@pytest.mark.parametrize("model, steps, extra", [
    ("epuck2", 3_000, {}),
    ("epuck2", 3_000, {"avoidance": "barrier"}),                    # the barrier's state carried
    ("epuck2", 3_000, {"avoidance": "barrier", "shift": (0.5, 0.0)}),  # and a formation's offsets
    ("epuck2", 3_000, {"wheel_accel": 20.0}),
    ("epuck2", 3_000, {"record_every": 20}),     # several records per call
    ("epuck2", 3_000, {"record_every": 150}),    # a record's steps in parts
    ("saturated", 3_000, {"record_every": 20}),
    ("saturated", 3_000, {"record_every": 150}),
    ("saturated", 3_001, {"record_every": 150, "cap": "per_axis"}),  # the last record off the grid
    ("euler", 3_000, {"record_every": 150}),
])
def test_epuck2_and_recorded_runs_tell_their_progress_and_change_nothing(net, small_chunks, model, steps, extra):
    extra = dict(extra)
    shift = extra.pop("shift", None)
    kw = dict(model=model, max_steps=steps, seed=1, **extra)
    if shift is not None:
        kw.update(formation="initial", shift=shift)
    plain = ll.simulate(net, [0], **kw)
    calls = []
    told = ll.simulate(net, [0], **kw, progress=lambda done, budget: calls.append((done, budget)))
    identical(plain, told)
    assert plain.steps == steps  # the whole budget: every chunk was stepped
    done = [c[0] for c in calls]
    assert {c[1] for c in calls} == {steps} and done[-1] == plain.steps
    r = extra.get("record_every")
    # a call at least every chunk of steps (64 here), never more often than a record's steps
    gaps = np.diff([0] + done)
    assert gaps.max() <= small_chunks and gaps.min() > 0
    if r is not None and r < small_chunks:
        assert set(gaps[:-1]) == {r * (small_chunks // r)}  # 3 records per call
    if r is not None:
        assert np.array_equal(told.trajectory_steps, np.r_[0:steps:r, steps] if steps % r else np.r_[0:steps + 1:r])


def test_epuck2_progress_stops_where_the_run_converges(net):
    calls = []
    plain = ll.simulate(net, [0, 5, 9], model="epuck2", error=1e-3, seed=2)
    told = ll.simulate(net, [0, 5, 9], model="epuck2", error=1e-3, seed=2,
                       progress=lambda done, budget: calls.append(done))
    identical(plain, told)
    assert plain.converged and calls[-1] == plain.steps < 2_000_000


@pytest.mark.parametrize("quiet", [False, True])
def test_simulate_prints_epuck2_progress_on_stderr_unless_quiet(tmp_path, capsys, monkeypatch, quiet):
    path = tmp_path / "net.npz"
    ll.save_network(ll.random_geometric_network(30, seed=3), path)
    monkeypatch.setattr(_progress, "RunProgress", FastClock)
    from leaderlab.dynamics import _stepping

    monkeypatch.setattr(_stepping, "PROGRESS_WORK", 1)
    argv = ["simulate", str(path), "--leaders", "0", "--model", "epuck2", "--seed", "1",
            "--max-steps", "1000", "--json"] + (["--quiet"] if quiet else [])
    assert main(argv) == 0
    out = capsys.readouterr()
    lines = [l for l in out.err.splitlines() if l.startswith("leaderlab: simulating: ")]
    if quiet:
        assert lines == []
    else:
        # 1,000 steps in chunks of 64: a line at each (the fake clock moves 30 s a call)
        assert len(lines) == 16 and lines[-1].startswith("leaderlab: simulating: 1 s of 1 s simulated (100.0%)")
