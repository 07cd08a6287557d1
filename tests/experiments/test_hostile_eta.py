"""The sweep's ETA once its estimate is printed (issue 27, the newcomer's list: estimates from
measured work and within 30% once printed). On a loaded machine the estimate printed from the
first groups was followed by an ETA about 3x short for the rest of the run: the ETA now is the
estimate's model for the tasks left times the pace observed since (wall seconds of the recent
groups over what the model predicted for them). Replayed here on a fake clock: a schedule of
scripted task costs on two workers, each group's result observed when it ends."""

import heapq
import io

import numpy as np
import pytest

from leaderlab.experiments import _progress
from leaderlab.experiments._config import load_config
from leaderlab.experiments._progress import Progress
from leaderlab.experiments._sweep import _Estimate, _Missing, run_sweep
from leaderlab.experiments._tasks import task_groups, tasks_of

WORKERS = 2
CONFIG = {
    "name": "eta", "seed": 1, "repetitions": 40, "ks": [1, 2, 3, 4],
    "network": {"generator": "random_geometric", "n": 10, "side": 3.0, "radius": 1.5},
    "methods": {"random": {}, "max_degree": {}, "greedy": {}},
    "models": ["euler"], "error": 1e-4, "max_steps": 1000,
}
# Scripted seconds of a task: by method and k (greedy's grow with k), times its network's factor.
BASE = {"random": 0.2, "max_degree": 0.3, "greedy": 1.0}


def cost(task, spread, base=BASE):
    rep, k, method = task
    network = 1.0 + spread * np.sin(1.7 * rep)  # networks differ by up to +-spread
    return base[method] * (1 + 0.5 * k) * network


def schedule(cfg, spread, slow_from=np.inf, factor=1.0):
    """Each group to the first free worker, in the sweep's order; a group started at or after
    ``slow_from`` takes ``factor`` times its cost. Returns [(end, group, seconds)] by end."""
    free = [0.0] * WORKERS
    heapq.heapify(free)
    events = []
    tasks = tasks_of(cfg)
    for group in task_groups(cfg, _Missing(tasks, set(), len(tasks))):
        start = heapq.heappop(free)
        seconds = sum(cost(t, spread) for t in group) * (factor if start >= slow_from else 1.0)
        events.append((start + seconds, group, seconds))
        heapq.heappush(free, start + seconds)
    return sorted(events, key=lambda e: e[0])


def replay(cfg, events):
    """Observe the events on a fake clock; return the estimate, the print's index and the ETA
    after each event [(now, left)]."""
    now = [0.0]
    tasks = tasks_of(cfg)
    est = _Estimate(cfg, _Missing(tasks, set(), len(tasks)), WORKERS, True, "processes", None,
                    clock=lambda: now[0])
    lefts, printed_at = [], None
    for i, (end, group, seconds) in enumerate(events):
        now[0] = end
        task_seconds = [cost(t, 0.0) for t in group]  # the split inside a group does not matter
        est.observe(group, {"seconds": seconds, "task_seconds": [s * seconds / sum(task_seconds)
                                                                 for s in task_seconds]})
        if est.printed and printed_at is None:
            printed_at = i
        lefts.append((end, est.left()))
    return est, printed_at, lefts


@pytest.fixture(scope="module")
def cfg():
    return load_config(CONFIG)


def model_left(est):
    return est.predicted() / WORKERS


def test_an_idle_machine_keeps_the_estimates_eta(cfg):
    # Costs exactly those of the model (no spread between networks): the pace is 1 and every ETA
    # after the print is the model's, as before.
    events = schedule(cfg, spread=0.0)
    est, printed_at, lefts = replay(cfg, events)
    assert printed_at is not None and printed_at < 8
    for i in range(printed_at, len(events)):  # at every group after the print, the model's ETA
        _, left = replay(cfg, events[:i + 1])[2][-1]
        assert left == pytest.approx(model_left(replay(cfg, events[:i + 1])[0]), rel=1e-12)
    assert est.pace() == pytest.approx(1.0, rel=1e-12)
    n_groups = len(events)
    assert len(est.paced) == n_groups - printed_at - 1


def test_an_idle_machine_with_networks_that_differ_stays_near_the_estimate(cfg):
    events = schedule(cfg, spread=0.2)
    est, printed_at, lefts = replay(cfg, events)
    end = events[-1][0]
    # From the print until two groups per worker are left, within 30% of the time that was left.
    checked = [(left, end - now) for now, left in lefts[printed_at:-2 * WORKERS]]
    assert len(checked) >= 20
    worst = max(abs(left / truth - 1) for left, truth in checked)
    assert worst < 0.3


def test_a_machine_that_slows_3x_after_the_estimate_gets_an_eta_within_30_percent(cfg):
    idle = schedule(cfg, spread=0.2)
    idle_est, printed_at, _ = replay(cfg, idle)
    t_print = idle[printed_at][0]
    events = schedule(cfg, spread=0.2, slow_from=t_print, factor=3.0)
    est, printed_again, lefts = replay(cfg, events)
    assert printed_again == printed_at  # the same estimate: the slowdown comes after it
    end = events[-1][0]
    # Without the pace (the model alone, as before), the ETA stays about 3x short.
    truth_then = end - events[printed_at + 1][0]
    assert model_left_after(cfg, events, printed_at + 1) < 0.5 * truth_then
    # With it: within 30% from the fourth group finished after the print (the pace is measured
    # once 2 groups per worker have finished since; the first of them ran at the old speed) until
    # two groups per worker are left; until then the ETA is the model's, 60% short.
    after = printed_at + 2 * WORKERS
    checked = [(left, end - now) for now, left in lefts[after:-2 * WORKERS]]
    assert len(checked) >= 25
    errors = [abs(left / truth - 1) for left, truth in checked]
    assert max(errors) < 0.3
    assert all(left / (end - now) < 0.5 for now, left in lefts[printed_at:after])
    # the pace is 3 times the idle run's (which is the model's error on these networks, 0.9)
    assert est.pace() == pytest.approx(3 * idle_est.pace(), rel=0.05)


def model_left_after(cfg, events, i):
    """The model's ETA (no pace) after event i."""
    est, _, _ = replay(cfg, events[:i + 1])
    return model_left(est)


def test_a_machine_that_slows_late_is_followed_within_its_window(cfg):
    # Slowed 3x half way through the groups after the print: the pace's window (at most 20
    # groups per worker) catches up before the end.
    idle = schedule(cfg, spread=0.2)
    _, printed_at, _ = replay(cfg, idle)
    half = idle[(printed_at + len(idle)) // 2][0]
    events = schedule(cfg, spread=0.2, slow_from=half, factor=3.0)
    est, _, lefts = replay(cfg, events)
    end = events[-1][0]
    late = [(left, end - now) for now, left in lefts if now > half]
    idle_est, _, _ = replay(cfg, idle)
    assert est.pace() == pytest.approx(3 * idle_est.pace(), rel=0.05)
    # the last ETAs before the tail are within 30%
    assert all(abs(left / truth - 1) < 0.3 for left, truth in late[-3 * WORKERS:-2 * WORKERS])


def test_no_eta_before_the_estimate_and_none_for_a_scheduler(cfg):
    tasks = tasks_of(cfg)
    est = _Estimate(cfg, _Missing(tasks, set(), len(tasks)), None, True, "dask", "tcp://x:1",
                    clock=lambda: 0.0)
    assert est.left() is None and est.pace() == 1.0


def test_a_resumed_runs_rate_counts_only_this_session():
    # 600 of 1000 tasks stored before; this session started at 40 s of the clock, the bar at 50 s
    # (after the workers started), and a task finishes every 0.5 s: the line at 150 s says 200
    # tasks over 110 s, not 800 over 110 (with the stored ones) nor 200 over 100 (from the bar).
    out, now = io.StringIO(), [50.0]
    bar = Progress(1000, 600, stream=out, clock=lambda: now[0], start=40.0, log_interval=20)
    for i in range(1, 201):
        now[0] = 50.0 + 0.5 * i
        bar.update(1)
    lines = out.getvalue().splitlines()
    assert lines[-1] == "leaderlab: 800/1000 tasks (80.0%), 1.82/s, ETA 1m 50s"


def _task(config, item):
    if item[0] == 1 and config.get("description") == "fail":
        from leaderlab import LeaderlabError

        raise LeaderlabError("scripted failure")
    return {"rows": [{"repetition": item[0], "k": item[1], "method": item[2], "model": model,
                      "network_seed": 1, "attempt": 0, "leaders": "[0]", "rate": 1.0, "time": 1.0,
                      "steps": 1, "converged": True, "reason": None, "selection_seconds": 0.0,
                      "simulation_seconds": 0.0, "max_speed": 0.0} for model in config["models"]],
            "seconds": 0.0}


def test_a_resumed_sweep_times_its_rate_from_this_sessions_start(tmp_path, monkeypatch):
    from leaderlab import LeaderlabError

    seen = []

    class Spy(Progress):
        def __init__(self, total, done=0, **kw):
            seen.append((total, done, kw.get("start"), _progress.time.perf_counter()))
            super().__init__(total, done, **kw)

    monkeypatch.setattr(_progress, "Progress", Spy)
    small = dict(CONFIG, repetitions=2, ks=[1, 2])
    db = tmp_path / "r.sqlite"
    with pytest.raises(LeaderlabError, match="scripted failure"):
        run_sweep(dict(small, description="fail"), db, executor="serial", quiet=True, _task_fn=_task)
    # the description is not part of the run's identity: the same run resumes
    run_sweep(small, db, executor="serial", quiet=True, _task_fn=_task)
    (total, done, start, made), = seen[1:]
    assert (total, done) == (12, 6)  # this session's rate counts from the 6 stored before
    assert start is not None and start <= made


# -- the quick studies' estimates -----------------------------------------------------------------
def test_a_sweep_of_few_repetitions_is_shared_out_by_method(cfg):
    from leaderlab.experiments._presets import preset
    from leaderlab.experiments._sweep import _method_groups

    motion = preset("beyond-paper-motion-quick")  # 2 repetitions of 45 tasks: 2 groups
    assert _method_groups(motion, len(tasks_of(motion)), 2)
    assert not _method_groups(motion, len(tasks_of(motion)), 1)      # one worker: as before
    assert not _method_groups(motion, len(tasks_of(motion)), None)   # a scheduler's: unknown
    quick = preset("paper-quick")  # 10 groups of a repetition: 5 per worker, as before
    assert not _method_groups(quick, len(tasks_of(quick)), 2) and _method_groups(quick, 100, 2)
    bodies = preset("paper-formations-quick")  # already one method's ks per group
    assert not _method_groups(bodies, len(tasks_of(bodies)), 2)


def _replay_in_all(cfg, per_method, base, spread=0.2):
    """(the printed "in all", the schedule's end, the share of groups finished at the print)."""
    most = len(cfg["ks"]) if per_method else None
    free = [0.0] * WORKERS
    events = []
    tasks = tasks_of(cfg)
    for group in task_groups(cfg, _Missing(tasks, set(), len(tasks)), most=most):
        start = heapq.heappop(free)
        seconds = sum(cost(t, spread, base) for t in group)
        events.append((start + seconds, group, seconds))
        heapq.heappush(free, start + seconds)
    events.sort(key=lambda e: e[0])
    now = [0.0]
    est = _Estimate(cfg, _Missing(tasks, set(), len(tasks)), WORKERS, True, "processes", None,
                    per_method=per_method, clock=lambda: now[0])
    for i, (end, group, seconds) in enumerate(events):
        now[0] = end
        est.observe(group, {"seconds": seconds, "task_seconds": [cost(t, spread, base) for t in group]})
        if est.printed:
            return end + est.left(), events[-1][0], (i + 1) / len(events)


def test_the_motion_quick_studys_estimate_comes_early_and_within_30_percent():
    from leaderlab.experiments._presets import preset

    motion = preset("beyond-paper-motion-quick")
    # its nine methods cost about the same (18-34 s of a repetition's runs, measured)
    base = dict.fromkeys(motion["methods"], 1.0)
    in_all, end, share = _replay_in_all(motion, per_method=False, base=base)
    assert share == 1.0  # as before: the estimate once everything is done
    in_all, end, share = _replay_in_all(motion, per_method=True, base=base)
    assert share <= 0.25 and abs(in_all / end - 1) < 0.3
