"""Experiment sweeps: every (repetition, k, method) task of a config, run anywhere, stored safely.

``run_sweep`` hands the missing tasks, in groups of one repetition (``_tasks.task_groups``), to
an executor (``_executors``), writes every finished group's rows to the results database
(``_results_db``) in batches, and estimates the duration from the first groups the workers
finish. The tasks and their seeds are defined in ``_tasks``.
"""

import os
import signal
import sys
import threading
import time

import numpy as np

from .._errors import LeaderlabError
from ._tasks import run_tasks, task_groups, tasks_of

__all__ = ["run_sweep"]

# Rows are committed at least this often (seconds) and in batches of at most this many rows.
_FLUSH_SECONDS = 2.0
_FLUSH_ROWS = 500


class _StopRequest:
    """First Ctrl-C (or SIGTERM): stop after the running task, keeping every finished row.

    A second one raises KeyboardInterrupt at once. Installed only in the main thread. Stopping
    between tasks, not inside one, matters: an interrupt inside compiled code (numba) surfaces as
    an unrelated error.
    """

    def __init__(self, quiet):
        self.quiet = quiet
        self.requested = False
        self._old = {}

    def _handler(self, signum, frame):
        if self.requested:
            raise KeyboardInterrupt
        self.requested = True
        _say(self.quiet, "stopping after the running tasks (Ctrl-C again to stop at once)")

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                self._old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)

    def __call__(self):
        return self.requested


def _say(quiet, text):
    if not quiet:
        print(f"leaderlab: {text}", file=sys.stderr, flush=True)


class _Estimate:
    """The duration estimate, from the first groups the real workers finish.

    Task costs vary 100-fold with the method and k, from one network to another by tens of
    percent, and a busy machine, or workers sharing too few cores, slows every task: so the
    estimate waits for groups that time every method of the missing tasks on two networks (one
    if there is one), at least one group per worker, timed where and while they ran (in the
    workers, on the machine as it is). Each remaining task is predicted by the timed tasks of
    its method and k (interpolated in k, else the method's mean), and the sum is divided by the
    number of workers. Printed once; ``leaderlab: ... about`` on stderr.

    After that, the time left (:meth:`left`, the progress lines' ETA) is the model's prediction
    for the tasks left times the pace observed since (:meth:`pace`): the wall seconds the recent
    groups took where they ran over the seconds the model predicted for them. The model keeps
    what sets the costs apart (method and k); the pace measures the machine as it is now (users'
    machines are never idle: other programs start and stop during a long sweep).
    """

    #: The pace is measured on the most recent half of the groups finished since the estimate,
    #: at least this many per worker (before that many have finished, the pace is 1) ...
    PACE_MIN_GROUPS = 2
    #: ... and at most this many per worker (so that a machine that slows late is seen soon).
    PACE_MAX_GROUPS = 20

    def __init__(self, cfg, missing, n_workers, quiet, executor, scheduler, *, per_method=False,
                 clock=time.perf_counter):
        self.quiet = quiet
        self.clock = clock
        self.cfg = cfg
        self.workers = max(1, int(n_workers)) if n_workers else None
        self.executor = executor
        self.scheduler = scheduler
        # Missing tasks per (method, k), counted without listing them (the list is lazy).
        tl = missing.tasks
        stored = {}
        for t in missing.done:
            stored[t[2], t[1]] = stored.get((t[2], t[1]), 0) + 1
        self.remaining = {(m, k): tl.repetitions - stored.get((m, k), 0) for m in tl.methods for k in tl.ks}
        self.n_tasks = len(missing)
        self.methods = {m for (m, _), c in self.remaining.items() if c > 0}
        self.networks_needed = 2 if tl.repetitions > 1 else 1
        # Groups of one method's ks (robots with bodies, or a sweep of few repetitions cut so,
        # _method_groups): a group costs minutes, and the simulation, not the method, sets its
        # cost; waiting for every method on two networks would print the estimate at the end.
        # The first groups (two per worker) stand for the others.
        from ._tasks import UNBATCHED_MODELS

        self.per_method_groups = per_method or bool({e["model"] for e in cfg["models"].values()}
                                                    & UNBATCHED_MODELS)
        self.networks = {}
        self.t0 = clock()
        self.costs = {}
        self.overlapped = {}  # times of the groups left out (used only if nothing else is timed)
        self.done_groups = 0
        self.done_tasks = 0
        self.printed = False
        self.per_task, self.overall = {}, 0.0
        self.paced = []  # (wall seconds, predicted seconds) of each group finished since printed

    def observe(self, group, result, helped_until=None):
        """Count a finished group; time it unless it ran beside this process's own help while
        the workers started (3 processes on the cores make every time then too long)."""
        if self.printed:
            for t in group:  # kept up to date for the progress lines' ETA
                self.remaining[t[2], t[1]] -= 1
            # The group's own wall time where it ran (a worker's clock, not this process's: no
            # time in a queue), against what the model predicted for its tasks.
            spent = result.get("seconds")
            if spent is None:
                spent = sum(result.get("task_seconds") or ())
            self.paced.append((float(spent), sum(self.per_task.get((t[2], t[1]), self.overall)
                                                 for t in group)))
            return
        overlapped = ((self.executor != "serial" and result.get("pid") == os.getpid())
                      or (helped_until is not None and result.get("started", np.inf) < helped_until))
        seconds = result.get("task_seconds") or [result["seconds"] / max(len(group), 1)] * len(group)
        if not overlapped:
            self.done_groups += 1
        for t, sec in zip(group, seconds):
            costs = self.overlapped if overlapped else self.costs
            costs.setdefault(t[2], {}).setdefault(t[1], []).append(float(sec))
            self.remaining[t[2], t[1]] -= 1
            if not overlapped:
                self.networks.setdefault(t[2], set()).add(t[0])
            self.done_tasks += 1
        enough_groups = self.done_groups >= (self.workers or 1)
        covered = all(len(self.networks.get(m, ())) >= self.networks_needed for m in self.methods)
        if self.per_method_groups:
            covered = self.done_groups >= 2 * (self.workers or 1)
        if (covered and enough_groups) or self.done_tasks >= self.n_tasks:
            self._print()

    def predicted(self):
        """The summed predicted seconds of the tasks not done yet."""
        if not self.costs:
            self.costs = self.overlapped
        overall = float(np.mean([v for m in self.costs.values() for vs in m.values() for v in vs]))
        total = 0.0
        per_task = {}
        for m in sorted({m for m, _ in self.remaining}):
            ks = np.array([k for (mm, k), c in self.remaining.items() if mm == m and c > 0], dtype=float)
            counts = np.array([c for (mm, k), c in self.remaining.items() if mm == m and c > 0], dtype=float)
            if not ks.size:
                continue
            by_k = self.costs.get(m)
            if by_k:
                kk = sorted(by_k)
                per = np.interp(ks, np.array(kk, dtype=float), np.array([np.mean(by_k[k]) for k in kk]))
            else:
                per = np.full(ks.size, overall)
            per_task.update(zip(((m, int(k)) for k in ks), per.tolist()))
            total += float(per @ counts)
        if not self.printed:
            # What the printed estimate predicts for each (method, k): the pace's yardstick.
            self.per_task, self.overall = per_task, overall
        return total

    def pace(self):
        """Wall seconds per predicted second of the groups finished since the estimate was
        printed: the most recent half of them, at least :data:`PACE_MIN_GROUPS` and at most
        :data:`PACE_MAX_GROUPS` per worker (1.0 before the fewest have finished)."""
        w = self.workers or 1
        n = len(self.paced)
        if n < self.PACE_MIN_GROUPS * w:
            return 1.0
        size = min(n, max(self.PACE_MIN_GROUPS * w, min(n // 2, self.PACE_MAX_GROUPS * w)))
        spent = sum(s for s, _ in self.paced[n - size:])
        predicted = sum(p for _, p in self.paced[n - size:])
        return spent / predicted if predicted > 0 else 1.0

    def left(self):
        """Seconds left: the printed estimate's model for the tasks not done yet, at the pace
        observed since (None before it is printed, or when the workers are a scheduler's)."""
        if not self.printed or self.workers is None:
            return None
        return self.predicted() / self.workers * self.pace()

    def _print(self):
        from ._progress import format_duration

        compute = self.predicted()
        self.printed = True
        elapsed = self.clock() - self.t0
        timed = sum(len(v) for by_k in self.costs.values() for v in by_k.values())
        head = (f"{self.n_tasks} tasks to run ({len(self.cfg['models'])} models each); from "
                f"{timed} timed tasks ({format_duration(elapsed)}): about ")
        if self.workers is None:
            _say(self.quiet, head + f"{format_duration(compute)} more of compute, divided by the "
                                    f"workers of {self.scheduler}")
            return
        left = compute / self.workers
        _say(self.quiet, head + f"{format_duration(elapsed + left)} in all ({format_duration(left)} "
                                f"left) with {self.workers} worker{'s' if self.workers != 1 else ''} "
                                f"({self.executor})")


class _EachTask:
    """A function of one task run over a group's tasks, with :func:`run_tasks`'s result."""

    def __init__(self, fn):
        self.fn = fn

    def __call__(self, config, group):
        rows, seconds = [], []
        for item in group:
            result = self.fn(config, item)
            rows += result["rows"]
            seconds.append(result["seconds"])
        return {"rows": rows, "seconds": sum(seconds), "tasks": len(group), "task_seconds": seconds}


#: Workers sharing a sweep whose repetitions would make fewer groups than this per worker get
#: groups of one method's ks instead: whole repetitions would leave the progress lines at 0 and
#: the estimate for the end (beyond-paper-motion-quick, 2 repetitions of 45 tasks on 2 workers:
#: one group each, 4 minutes long).
MIN_GROUPS_PER_WORKER = 4


def _method_groups(cfg, n_missing, parallel):
    """Whether the missing tasks are handed out one method's ks at a time (the rows do not
    depend on the grouping); never for one worker, or a scheduler's unknown number."""
    from ._tasks import group_size

    if not parallel or parallel < 2:
        return False
    per_rep = len(cfg["ks"]) * len(cfg["methods"])
    size = group_size(cfg)
    if size <= len(cfg["ks"]):
        return False  # already so
    groups = -(-n_missing // per_rep) * -(-per_rep // size)
    return groups < MIN_GROUPS_PER_WORKER * parallel


def _parallelism(ex, executor, scheduler, workers):
    """How many tasks run at once (None: the workers of a scheduler, not known here)."""
    if executor == "serial":
        return 1
    if executor == "dask":
        threads = getattr(ex, "_threads", None)
        if ex._client is not None and threads is not None:
            return threads()
        return None if scheduler and workers is None else workers
    return ex.workers


# Resident memory of one worker process with its libraries loaded and a first task run
# (ru_maxrss of a process that imported numpy, scipy, scikit-learn, numba and leaderlab and ran
# a selection and a simulation at n = 100: 295 MB), rounded up.
WORKER_BASE_BYTES = 320 * 10**6
# On-disk bytes of one result row (SQLite page overhead and its index included), rounded up.
ROW_BYTES = 250


def check_sweep_resources(cfg, db_path, ex):
    """Refuse, before anything is computed, a sweep whose processes cannot fit in this machine's
    memory (each holds its libraries and up to two networks) or whose rows cannot fit on the
    database's disk; the message says how much it would need."""
    import shutil
    from pathlib import Path

    from ..network._generators import generator_bytes
    from ..network._validation import check_memory, format_bytes

    net = cfg["network"]
    name = net["generator"]
    n = int(net["rows"]) * int(net["cols"]) if name == "grid" else int(net["n"])
    size = {k: net[k] for k in ("side", "radius", "p") if k in net}
    per_process = WORKER_BASE_BYTES + 2 * generator_bytes(name, n, **size)
    local_workers = 0 if ex.name == "serial" or getattr(ex, "scheduler", None) else ex.workers
    processes = 1 + local_workers
    what = (f"this sweep ({local_workers} worker process{'es' if local_workers != 1 else ''} and this one, "
            f"each with networks of n == {n})" if local_workers else f"this sweep (networks of n == {n})")
    try:
        check_memory(processes * per_process, what)
    except LeaderlabError as exc:
        hint = "; use fewer --workers" if local_workers > 1 else ""
        raise LeaderlabError(f"{exc}{hint}") from None
    rows = len(tasks_of(cfg)) * len(cfg["models"])
    directory = Path(db_path).resolve().parent
    try:
        free = shutil.disk_usage(directory).free
    except OSError:
        return
    existing = Path(db_path).stat().st_size if Path(db_path).is_file() else 0
    need = rows * ROW_BYTES - existing
    if need > free:
        raise LeaderlabError(f"this sweep's {rows} result rows would need about {format_bytes(need)} of disk "
                             f"for {str(db_path)!r}; {format_bytes(free)} is free in {str(directory)!r}")


class _Missing:
    """The tasks not stored yet, in task order, computed on demand (a sweep's task list can be
    far larger than memory): ``len``, iteration, :meth:`pick` and :meth:`without`."""

    def __init__(self, tasks, done_tasks, count, skip=()):
        self.tasks = tasks
        self.done = done_tasks
        self.count = count
        self.skip = set(skip)

    def __len__(self):
        return self.count

    def __bool__(self):
        return self.count > 0

    def __iter__(self):
        for t in self.tasks:
            if t not in self.done and t not in self.skip:
                yield t

    def pick(self, indices):
        """The missing tasks at these (sorted) positions, in one pass."""
        if not self.done and not self.skip:
            return [self.tasks[i] for i in indices]
        want = iter(indices)
        nxt = next(want, None)
        out = []
        for i, t in enumerate(self):
            if nxt is None:
                break
            if i == nxt:
                out.append(t)
                nxt = next(want, None)
        return out

    def without(self, items):
        items = set(items) - self.skip
        return _Missing(self.tasks, self.done, self.count - len(items), self.skip | items)


def _done_tasks(done_keys, tasks, models):
    """Tasks of this config whose every model's row is stored."""
    per_task = {}
    for r, k, m, model in done_keys:
        if model in models:
            per_task[(r, k, m)] = per_task.get((r, k, m), 0) + 1
    need = len(models)
    return {t for t, c in per_task.items() if c == need and t in tasks}


def run_sweep(config, db_path, *, executor="processes", workers=None, scheduler=None, quiet=False,
              estimate=True, _task_fn=None):
    """Run every task of ``config`` that ``db_path`` does not hold yet, and store the rows.

    Parameters
    ----------
    config : dict, str or Path
        A config (TOML path or dict, validated by :func:`leaderlab.experiments._config.load_config`).
    db_path : str or Path
        The SQLite results database, created if missing. If it holds a run of the same config,
        only the missing tasks are computed (resume); a different config is refused.
    executor : {"serial", "processes", "dask"}
        ``processes`` (default) uses ``workers`` processes (default: every core); ``dask`` uses
        the scheduler at ``scheduler`` (``tcp://HOST:PORT``) or a new ``LocalCluster``.
    quiet : bool
        No estimate, progress bar or messages on stderr.
    estimate : bool
        Print the estimated duration, from the first groups of tasks computed.

    Returns
    -------
    dict
        ``run_id, db, config_hash, tasks, tasks_stored_before, tasks_computed, rows,
        seconds, finished, interrupted``.

    Notes
    -----
    Only this process writes the database, in transactions of finished tasks. On Ctrl-C (or
    SIGTERM) the running tasks finish (processes: are dropped), the finished rows are committed
    and ``KeyboardInterrupt`` is raised; a second Ctrl-C raises at once.
    """
    from ._config import config_hash, load_config
    from ._executors import make_executor
    from ._progress import Progress, format_duration
    from ._results_db import ResultsDB, library_versions

    cfg = load_config(config)
    chash = config_hash(cfg)
    ex = make_executor(executor, workers=workers, scheduler=scheduler)  # validates before any I/O
    check_sweep_resources(cfg, db_path, ex)
    # ``_task_fn`` (for tests): a function of one task, given the tasks one at a time.
    task_fn = run_tasks if _task_fn is None else _EachTask(_task_fn)
    tasks = tasks_of(cfg)
    models = list(cfg["models"])
    versions = library_versions()
    t_session = time.perf_counter()
    with ResultsDB(db_path) as db:
        run_id = db.open_run(cfg, chash, n_tasks=len(tasks), n_rows=len(tasks) * len(models),
                             versions=versions)
        stored_versions = db.stored_versions()
        # A library the stored record does not name (recorded by later releases) is no change.
        changed = sorted(k for k in set(versions) & set(stored_versions)
                         if versions.get(k) != stored_versions.get(k))
        if changed:
            _say(quiet, f"warning: library versions differ from the run's start ({', '.join(changed)}); "
                        "results may not be identical to the stored ones")
        done_tasks = _done_tasks(db.done_keys(), tasks, models)
        n_before = len(done_tasks)
        missing = _Missing(tasks, done_tasks, len(tasks) - n_before)
        summary = {"run_id": run_id, "db": str(db_path), "config_hash": chash, "tasks": len(tasks),
                   "tasks_stored_before": n_before, "tasks_computed": 0, "rows": 0, "seconds": 0.0,
                   "finished": False, "interrupted": False}
        if n_before:
            _say(quiet, f"resuming run {cfg['name']!r}: {n_before} of {len(tasks)} tasks already stored")
        buffer, last_flush = [], time.monotonic()
        pending_tasks = 0
        stored = 0  # tasks whose rows are committed in this session

        def flush():
            nonlocal buffer, last_flush, pending_tasks, stored
            if buffer:
                rows, n = buffer, pending_tasks
                buffer, pending_tasks = [], 0  # a failed write is not retried: its error stands
                summary["rows"] += db.write(rows)
                stored += n
            last_flush = time.monotonic()

        def accept(result):
            nonlocal pending_tasks
            buffer.extend(result["rows"])
            pending_tasks += result.get("tasks", 1)
            summary["tasks_computed"] += result.get("tasks", 1)
            if len(buffer) >= _FLUSH_ROWS or time.monotonic() - last_flush >= _FLUSH_SECONDS:
                flush()

        def close_session(finished):
            # After a failure (a full disk, a broken database) these may fail too: the first
            # error is the one reported, and every committed row stays as it is.
            for step in (flush, lambda: db.add_wall_seconds(time.perf_counter() - t_session,
                                                            finished=finished)):
                try:
                    step()
                except (LeaderlabError, OSError):
                    pass

        stop = _StopRequest(quiet)
        try:
            with stop, ex:
                # The executor is entered first: a dask scheduler is contacted (with a timeout)
                # before anything is computed here.
                parallel = _parallelism(ex, executor, scheduler, workers)
                by_method = _method_groups(cfg, len(missing), parallel)
                est = (_Estimate(cfg, missing, parallel, quiet, executor, scheduler, per_method=by_method)
                       if missing and estimate and not quiet else None)
                # The progress lines' ETA is the estimate's (measured costs of the tasks left), and
                # none before it is printed: one estimate, not two that disagree.
                progress = Progress(len(tasks), len(tasks) - len(missing), quiet=quiet, ticker=True,
                                    eta=None if est is None else est.left, start=t_session)
                try:
                    if missing and not stop():
                        groups = (task_groups(cfg, missing, most=len(cfg["ks"]) if by_method else None)
                                  if _task_fn is None else ([t] for t in missing))
                        for group, result in ex.run(task_fn, cfg, groups, should_stop=stop):
                            accept(result)
                            progress.update(result.get("tasks", len(group)))
                            if est is not None:
                                est.observe(group, result, getattr(ex, "helped_until", None))
                    flush()
                finally:
                    progress.close()
                if stop():
                    raise KeyboardInterrupt
        except BaseException as exc:
            # SIGTERM sent to the whole process group (what `timeout` and job schedulers do) also
            # kills the workers; the executor's error that follows is part of the same stop.
            interrupted = isinstance(exc, KeyboardInterrupt) or stop()
            close_session(finished=False)
            if not interrupted:
                if isinstance(exc, LeaderlabError) and stored:
                    raise LeaderlabError(f"{exc} ({stored} tasks stored in this session are kept; "
                                         "run the same command again to resume)") from None
                raise
            summary["interrupted"] = True
            _say(quiet, f"interrupted: {stored} tasks stored in this session; "
                        "run the same command again to resume")
            if isinstance(exc, KeyboardInterrupt):
                raise
            raise KeyboardInterrupt from None
        complete = len(_done_tasks(db.done_keys(), tasks, models)) == len(tasks)
        seconds = time.perf_counter() - t_session
        db.add_wall_seconds(seconds, finished=complete)
    summary["seconds"] = seconds
    summary["finished"] = complete
    _say(quiet, f"run {cfg['name']!r}: {summary['tasks_computed']} tasks computed in "
                f"{format_duration(seconds)}; {len(tasks)} of {len(tasks)} tasks stored in {db_path}"
         if complete else f"run {cfg['name']!r}: incomplete")
    return summary
