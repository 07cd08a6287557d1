"""Driving the compiled step loops: chunks of ``record_every`` steps, recording blocks, and the
linear (capped or plain Euler) stepping that ``euler`` and ``saturated`` share, for one run
(:func:`step_linear`) or many on one network (:func:`step_linear_many`)."""

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .._declare import CONVERGED, MAX_STEPS
from ._kernels._linear import linear_loop, linear_record
from ._kernels._linear_batch import linear_batch

__all__ = ["run_chunks", "progress_chunk", "PROGRESS_WORK", "run_recorded", "step_linear", "step_linear_many", "LinearSteps",
           "run_linear", "not_converged_reason", "outcome", "RECORD_BLOCK_BYTES"]


#: About this many entry updates (Laplacian entries and agents, per step) between two calls of a
#: run's ``progress``: a chunk of a fraction of a second, and one Python round trip per chunk.
PROGRESS_WORK = 2**24


def progress_chunk(problem):
    """Steps between two calls of ``problem.progress``: :data:`PROGRESS_WORK` over one step's
    work (Laplacian entries and agents), at least 64."""
    return max(64, PROGRESS_WORK // (int(problem.indices.size) + problem.n))


def run_chunks(problem, kernel_call, state):
    """Drive a compiled loop to ``max_steps``, in chunks of ``record_every`` steps when a
    trajectory is recorded (so nothing is preallocated for ``max_steps``), or of
    :func:`progress_chunk` steps with ``problem.progress`` (called after each).

    ``kernel_call(state, n_steps) -> (steps_done, met, max_speed, new_state)``. Returns
    ``(steps, met, max_speed, state, trajectory, trajectory_steps)``.
    """
    r = problem.record_every
    total = 0
    vmax = 0.0
    if r is None and problem.progress is not None:
        # The loops stop and resume exactly: the chunks step the same states as one call.
        chunk = progress_chunk(problem)
        while True:
            steps, met, sp_, state = kernel_call(state, min(chunk, problem.max_steps - total))
            total += steps
            vmax = max(vmax, sp_)
            problem.progress(total, problem.max_steps)
            if met or total >= problem.max_steps or steps == 0:
                return total, met, vmax, state, None, None
    if r is None:
        steps, met, sp_, state = kernel_call(state, problem.max_steps)
        return steps, met, sp_, state, None, None
    records = [state.copy()]
    rec_steps = [0]
    met = False
    while True:
        budget = problem.max_steps - total
        steps, met, sp_, state = kernel_call(state, min(r, budget))
        total += steps
        vmax = max(vmax, sp_)
        if met or total >= problem.max_steps or steps == 0:
            if total != rec_steps[-1]:
                records.append(state.copy())
                rec_steps.append(total)
            break
        records.append(state.copy())
        rec_steps.append(total)
    return total, met, vmax, state, np.stack(records), np.asarray(rec_steps, dtype=np.int64)


#: Bytes of recorded states one call of a recording kernel fills at most.
RECORD_BLOCK_BYTES = 16 * 2**20


def run_recorded(problem, first, block_call):
    """Drive a recording kernel (``linear_record``, ``unicycle_record``) to ``max_steps``: it
    runs chunks of ``record_every`` steps and records after each one, into preallocated blocks
    of at most :data:`RECORD_BLOCK_BYTES`, so a short ``record_every`` costs no Python round
    trip per chunk (and still nothing is preallocated for ``max_steps``). The records are those
    of one call per chunk: the initial state, after every chunk, and the last step.

    With ``problem.progress``, a call covers at most :func:`progress_chunk` steps (fewer
    records per block; a ``record_every`` longer than that is stepped in parts, the records of
    the parts before its end dropped), and ``progress(steps_done, max_steps)`` is called after
    each: the kernels resume exactly where they returned, so the records are the same.

    ``first`` are the arrays recorded at step 0 (copied); ``block_call(budget, bufs, steps)``
    fills ``bufs[j][:m]`` and ``steps[:m]`` (from 0 at its start) and returns ``(steps_done,
    met, m, stats)``. Returns ``(steps, met, [stacked records per array], record_steps,
    [stats of every call])``.
    """
    r = problem.record_every
    per = sum(a.nbytes for a in first)
    m = int(max(1, min(problem.max_steps // r + 1, RECORD_BLOCK_BYTES // max(per, 1))))
    chunk = None
    if problem.progress is not None:
        chunk = progress_chunk(problem)
        m = max(1, min(m, chunk // r))
    bufs = [np.empty((m,) + a.shape, dtype=a.dtype) for a in first]
    steps_buf = np.empty(m, dtype=np.int64)
    parts = [[a.copy()[None]] for a in first]
    step_parts = [np.zeros(1, dtype=np.int64)]
    stats = []
    total = 0
    since = 0  # steps since the last record (when a record's steps are stepped in parts)
    met = False
    while True:
        left = problem.max_steps - total
        if chunk is not None and r > chunk:
            steps, met, nrec, st = block_call(min(chunk, r - since, left), bufs, steps_buf)
            since += steps
            # A part's record is kept only where one call per record_every steps records.
            if nrec and not (met or since >= r or total + steps >= problem.max_steps):
                nrec = 0
            if nrec:
                since = 0
            done = met or total + steps >= problem.max_steps or steps == 0
        else:
            steps, met, nrec, st = block_call(left, bufs, steps_buf)
            done = met or total + steps >= problem.max_steps or nrec < m
        stats.append(st)
        for part, b in zip(parts, bufs):
            part.append(b[:nrec].copy())
        step_parts.append(steps_buf[:nrec] + total)
        total += steps
        if problem.progress is not None:
            problem.progress(total, problem.max_steps)
        if done:
            break
    return (total, met, [np.concatenate(part) for part in parts], np.concatenate(step_parts),
            stats)


def not_converged_reason(problem):
    """The reason, for people, of a run that used its whole step budget (status ``max_steps``)."""
    return f"criterion not met within max_steps == {problem.max_steps} steps"


def outcome(problem, met):
    """``{"status": ..., "reason": ...}`` of a stepped run that met the criterion or ran out of
    steps: the two ends every stepping model shares."""
    if met:
        return {"status": CONVERGED, "reason": None}
    return {"status": MAX_STEPS, "reason": not_converged_reason(problem)}


def step_linear(problem, mode, v_max):
    """Explicit Euler steps ``x <- x - dt * cap(L x)`` until the criterion holds or
    ``max_steps``, by the compiled loop (``mode`` CAP_NONE with ``v_max = inf`` is plain Euler).

    Returns ``(steps, met, max_speed, final_state, trajectory, trajectory_steps)``.
    """
    x = problem.x0.copy()
    buf = np.empty_like(x)
    if problem.record_every is None:
        def call(state, n):
            other = buf if state is not buf else x
            return linear_loop(problem.indptr, problem.indices, problem.data, state, other,
                               problem.followers, problem.target, problem.dt, problem.error,
                               problem.use_norm, n, mode, v_max)

        return run_chunks(problem, call, x)
    # The recording kernel runs the chunks itself (no Python round trip per chunk).
    cur = [x, buf]

    def block(budget, bufs, rec_steps):
        a, b = cur
        steps, met, sp, out, nrec = linear_record(
            problem.indptr, problem.indices, problem.data, a, b, problem.followers,
            problem.target, problem.dt, problem.error, problem.use_norm,
            problem.record_every, budget, mode, v_max, bufs[0], rec_steps)
        if out is not a:
            cur.reverse()
        return steps, met, nrec, sp

    steps, met, (traj,), tsteps, speeds = run_recorded(problem, [x], block)
    return steps, met, max(speeds), cur[0], traj, tsteps


@dataclass(frozen=True)
class LinearSteps:
    """A model's request for the linear stepping loop (``mode``, ``v_max`` as for
    :func:`step_linear`), and ``finish``, which turns the loop's outcome ``(steps, met,
    max_speed, final_state, trajectory, trajectory_steps)`` into the model's result. A model's
    ``plan`` returns one instead of stepping, so that many runs can be stepped together."""

    mode: int
    v_max: float
    finish: Callable


def run_linear(problem, request):
    """Step one run as ``request`` asks and finish it."""
    return request.finish(*step_linear(problem, request.mode, request.v_max))


def _batchable(problem):
    return problem.d == 2 and problem.record_every is None


def step_linear_many(problems, requests):
    """:func:`step_linear` for many runs, each with its request: runs of one network with the
    same stepping parameters and no trajectory go through :func:`linear_batch`, the others one
    by one. Returns one ``step_linear`` outcome per run, each identical to its own
    ``step_linear(problem, request.mode, request.v_max)``."""
    outs = [None] * len(problems)
    groups = {}
    for j, (pb, rq) in enumerate(zip(problems, requests)):
        if _batchable(pb):
            key = (id(pb.net), pb.dt, pb.error, pb.use_norm, pb.max_steps, int(rq.mode), float(rq.v_max))
            groups.setdefault(key, []).append(j)
        else:
            outs[j] = step_linear(pb, rq.mode, rq.v_max)
    for key, idx in groups.items():
        if len(idx) == 1:
            j = idx[0]
            outs[j] = step_linear(problems[j], requests[j].mode, requests[j].v_max)
            continue
        for j, res in zip(idx, _step_batch([problems[j] for j in idx], key[5], key[6])):
            outs[j] = res
    return outs


def _step_batch(problems, mode, v_max):
    first = problems[0]
    net = first.net
    lap = net.laplacian
    R, n = len(problems), net.n
    x0 = np.empty((R, n, 2))
    target = np.empty((R, n, 2))
    follower = np.zeros((R, n), dtype=bool)
    for r, pb in enumerate(problems):
        x0[r] = pb.x0
        target[r] = pb.limit_full
        follower[r, pb.followers] = True
    # Runs with more followers first (they tend to run longer), so few lanes idle at the end.
    order = np.argsort(-follower.sum(axis=1), kind="stable").astype(np.int64)
    steps = np.zeros(R, dtype=np.int64)
    met = np.zeros(R, dtype=bool)
    speed = np.zeros(R)
    final = np.empty((R, n, 2))
    linear_batch(np.ascontiguousarray(lap.indptr, dtype=np.int64),
                 np.ascontiguousarray(lap.indices, dtype=np.int64),
                 np.ascontiguousarray(lap.data, dtype=np.float64), x0, target, follower, order,
                 first.dt, first.error, first.use_norm, first.max_steps, mode, v_max, steps, met,
                 speed, final)
    return [(int(steps[r]), bool(met[r]), float(speed[r]), final[r], None, None) for r in range(R)]
