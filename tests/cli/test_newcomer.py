"""What a newcomer trips over (issue 11, items 18, 21, 22): progress lines in logs, start-up
imports, the report's Set-up table, summary's negative bounds, the README's Python example."""

import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import leaderlab as ll
from leaderlab.cli import main
from leaderlab.experiments._progress import Heartbeat, Progress

ROOT = Path(__file__).resolve().parents[2]


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_progress_prints_a_line_every_interval_when_not_a_terminal():
    out, clock = io.StringIO(), Clock()
    p = Progress(100, 10, stream=out, clock=clock, log_interval=20)
    for _ in range(60):
        clock.t += 1.0
        p.update(1)
    p.close()
    lines = out.getvalue().splitlines()
    # 60 s of work: a line at 20 s and at 40 s (and 60 s), none in between, no bar redraws.
    assert [l.split(" tasks")[0] for l in lines] == ["leaderlab: 30/100", "leaderlab: 50/100", "leaderlab: 70/100"]
    assert "ETA" in lines[0] and "\r" not in out.getvalue()
    quiet = io.StringIO()
    q = Progress(100, stream=quiet, clock=clock, quiet=True, log_interval=0)
    q.update(50)
    assert quiet.getvalue() == ""


def test_heartbeat_lines():
    out = io.StringIO()
    with Heartbeat("working", stream=out, interval=0.05) as beat:
        beat.status = "half way"
        import time

        time.sleep(0.3)  # a few beats; the count is not asserted, only their form
    lines = out.getvalue().splitlines()
    assert lines[0] == "leaderlab: working" and lines[-1].startswith("leaderlab: working: done in")
    assert any("half way" in l and "so far" in l for l in lines[1:-1])


def test_demo_loads_no_heavy_library():
    code = ("import sys, io, contextlib\nfrom leaderlab.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n    main(['demo'])\n"
            "print(sorted(m for m in ('numba', 'sklearn', 'matplotlib', 'pandas', 'networkx', 'pyamg') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("seed", range(6))
def test_leaderless_followers_match_a_traversal(seed):
    def reached_from(w, sources):
        # Plain breadth-first search from every leader through the follower subgraph's edges.
        seen = np.zeros(w.shape[0], dtype=bool)
        queue = list(sources)
        seen[queue] = True
        while queue:
            u = queue.pop()
            for v in w.indices[w.indptr[u]:w.indptr[u + 1]]:
                if not seen[v]:
                    seen[v] = True
                    queue.append(v)
        return seen

    rng = np.random.default_rng(seed)
    net = ll.random_geometric_network(80, radius=1.3, seed=seed, connected="allow")
    assert not net.is_connected
    for k in (1, 3, 10):
        leaders = np.sort(rng.choice(80, k, replace=False))
        followers = np.setdiff1d(np.arange(80), leaders)
        expected = ~reached_from(net.weights, leaders)[followers]
        assert np.array_equal(ll.leaderless_followers(net, leaders), expected)


def _made_up_db(path, reps=2):
    from leaderlab.experiments._config import config_hash
    from leaderlab.experiments._presets import preset
    from leaderlab.experiments._results_db import ResultsDB
    from leaderlab.experiments._tasks import tasks_of

    cfg = preset("tiny")
    tasks = tasks_of(cfg)
    rows = []
    for r, k, m in tasks:
        for model in cfg["models"]:
            rows.append({"repetition": r, "k": k, "method": m, "model": model, "network_seed": 1, "attempt": 0,
                         "leaders": json.dumps(list(range(k))), "rate": 1.0 + r, "time": 1.0 + 9 * r,
                         "steps": 5, "converged": True, "reason": None, "selection_seconds": 0.01,
                         "simulation_seconds": 0.1, "max_speed": 0.1})
    with ResultsDB(path) as db:
        db.open_run(cfg, config_hash(cfg), n_tasks=len(tasks), n_rows=2 * len(tasks))
        db.write(rows)
        db.add_wall_seconds(12.5, finished=True)
    return cfg, tasks


def test_summary_explains_negative_lower_bounds(tmp_path, capsys):
    _made_up_db(tmp_path / "r.sqlite")
    assert main(["summary", str(tmp_path / "r.sqlite")]) == 0
    out = capsys.readouterr().out
    lows = [float(v) for v in re.findall(r"\s(-\d+\.?\d*)\s", out)]
    assert lows and min(lows) < 0  # 2 runs of 1 s and 10 s: the t-interval reaches below 0
    assert "note:" in out and "t(0.975, 1) = 12.7" in out


def test_report_set_up_table_says_each_fact_once(tmp_path):
    from leaderlab.report._reproduce import report_from_db

    cfg, tasks = _made_up_db(tmp_path / "r.sqlite")
    out = report_from_db(tmp_path / "r.sqlite", tmp_path / "rep", formats=("png",), network=False,
                         extra_info={"preset": "tiny", "executor": "processes", "workers": "2",
                                     "sweep_seconds_this_invocation": 12.5}, quiet=True)
    md = Path(out["report_md"]).read_text()
    setup = md.split("## Set-up", 1)[1].split("\n#", 1)[0]
    rows = [line.split("|")[1].strip() for line in setup.splitlines() if line.startswith("| ") and "---" not in line]
    labels = rows[1:]
    assert len(labels) == len(set(labels))  # "n rows" and "rows" twice, before
    facts = dict((l.split("|")[1].strip(), l.split("|")[2].strip()) for l in setup.splitlines()
                 if l.startswith("| ") and "---" not in l)
    assert facts["result rows (one per task and model)"] == f"{2 * len(tasks)} of {2 * len(tasks)} expected"
    assert facts["tasks (repetition, k, method)"] == f"{len(tasks)}, each run under 2 models"
    assert facts["worker processes"] == "2" and "default" not in setup
    summed = float(facts["wall time of the sweep, summed over its invocations (s)"])
    this = float(facts["wall time of the sweep in this invocation (s)"])
    assert this <= summed


def test_readme_python_example_prints_formatted_numbers():
    text = (ROOT / "README.md").read_text()
    code = text.split("## Python example", 1)[1].split("```python", 1)[1].split("```", 1)[0]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    line = out.stdout.strip()
    assert re.fullmatch(r"rate \d+\.?\d* 1/s, time \d+\.\d{3} s without limits, \d+\.\d{3} s with "
                        r"\(converged: True\)", line), line


def test_progress_lines_come_while_no_task_finishes():
    # Workers starting or a task that runs for minutes: a log still gets a line every interval.
    import time

    out = io.StringIO()
    p = Progress(10, 0, stream=out, log_interval=0.05, ticker=True)
    time.sleep(0.5)
    p.close()
    lines = out.getvalue().splitlines()
    assert lines and all(l.startswith("leaderlab: 0/10 tasks (0.0%), none finished yet") for l in lines), lines


def test_progress_eta_is_the_measured_estimate_or_none():
    out, clock = io.StringIO(), Clock()
    left = {"s": None}
    p = Progress(100, 0, stream=out, clock=clock, log_interval=20, eta=lambda: left["s"])
    clock.t = 21.0
    p.update(1)  # before the estimate: no number made up from the start-up's rate
    left["s"] = 60.0
    clock.t = 42.0
    p.update(1)
    lines = out.getvalue().splitlines()
    assert lines[0].endswith("ETA once the first tasks are timed") and lines[1].endswith("ETA 1m 00s"), lines
