"""``simulate``: the consensus dynamics of the followers and their convergence time (Definition 1
of the paper). ``convergence_time`` returns just the time; ``simulate_many`` runs many leader sets
of one network, stepping the linear models' runs together, with the results of ``simulate``.

The models live in their own modules, listed by import path in ``_registry``; this module
validates the input, builds the :class:`~leaderlab.dynamics._problem.Problem` every model needs
(followers, limit state, CSR arrays) and assembles the :class:`SimulationResult`.
"""

import dataclasses
import time

import numpy as np

from .._declare import LEADERLESS, NONFINITE, OVERFLOW
from .._errors import LeaderlabError
from .._paper import DT, ERROR, MAX_STEPS as PAPER_MAX_STEPS
from .._threads import blas_threads_for
from ..network._validation import (check_leaders, check_network, check_positive_float, check_positive_int,
                                   check_seed)
from ..spectral._grounded_laplacian import leaderless_mask
from ._formation import check_formation_model, check_rotation, check_shift, formation_task, needs_positions
from ._problem import CRITERIA, build_problem, initial_state
from ._registry import (MODELS, check_model_options, check_observables, model_observables, model_planner,
                        model_runner)
from ._result import SimulationResult
from ._stepping import LinearSteps, step_linear_many

__all__ = ["simulate", "convergence_time", "simulate_many", "MAX_STEPS"]

#: The largest step budget (and ``record_every``): 2**53, so that step counts and ``steps * dt``
#: stay exact in float64 (the closed forms search step counts in floating point). The command
#: line and sweep configs accept the same range, 0..MAX_STEPS.
MAX_STEPS = 2**53


def simulate(net, leaders, *, model="euler", error=ERROR, dt=DT, max_steps=PAPER_MAX_STEPS,
             criterion="per_axis", initial=None, record_every=None, seed=None, formation=None,
             shift=None, rotation=0.0, progress=None, **model_options):
    """Run the leader-follower consensus dynamics until the followers reach their limit.

    Parameters
    ----------
    net : Network
        Edge weights are the gains, in 1/s.
    leaders : sequence of int
        Leader ids. Leaders never move.
    model : {"continuous", "euler", "saturated", "epuck2", "physical"}
        ``"continuous"``: the ODE ``x_F' = -(L_FF x_F + L_FL x_L)`` in closed form.
        ``"euler"``: the paper's experiment without limits, ``x <- x - dt L x``, step count in
        closed form. ``"saturated"``: the paper's experiment with a speed limit.
        ``"epuck2"``: differential-drive e-puck2 robots. ``"physical"``: e-puck2 robots with
        rigid disc bodies, contacts and bounded traction (pymunk). See Notes and the model
        modules.
    error : float
        The convergence error ``e`` of Definition 1, in the state's units (metres). The default
        ``5e-10`` m is the paper's ``5e-8`` cm.
    dt : float
        Time step in seconds (the paper's and Webots' 1 ms). ``continuous`` uses it only for the
        horizon ``max_steps * dt`` and for sampling the trajectory and the speed.
    max_steps : int
        Step budget (the paper's N = 2e6), 0..``MAX_STEPS`` (2**53); 0 asks whether the initial
        state is already within ``error``. Reaching it is reported, not raised.
    criterion : {"per_axis", "norm"}
        ``"per_axis"`` (the paper's rule): for every coordinate axis, the 2-norm over the
        followers of their deviation from the limit is at most ``error``. ``"norm"``: the
        2-norm of all the followers' coordinates together (Frobenius norm) is at most ``error``.
    initial : (n,) or (n, d) array_like, optional
        Initial states of all agents (the leaders' rows are their fixed states). Default: the
        network's positions.
    record_every : int, optional
        Record the state every this many steps (and at the last step) into ``trajectory``.
    seed : None, int, SeedSequence or Generator
        Randomness of the model (the e-puck2 headings); the linear models use none.
    formation : (n, d) array_like, {"initial", "grid", "circle"} or mapping, optional
        Offsets ``d``: the followers run the protocol on ``x - d`` and converge to
        ``d_F - L_FF^{-1} L_FL (x_L - d_L)``, a shape instead of a point. A name computes them
        from the initial positions (``{"shape": "grid", "spacing": 0.3}`` gives a spacing, m);
        see :mod:`leaderlab.dynamics._formation`. Default None: the paper's protocol.
    shift : (dx, dy), optional
        The formation task: the initial layout spread so that no two agents are closer than
        e-puck2 bodies can hold (0.136 m), the formation taken from it, rotated by ``rotation``
        and translated by ``shift`` (m) is the goal; the leaders stand at their goal positions,
        the followers start at the layout, and Definition 1 is to the goal.
        ``result.info["formation"]`` reports the spread, the goal's closest pair and whether
        bodies can hold it.
    rotation : float
        The goal's rotation about the formation's centroid, rad (default 0; nonzero is a task
        too, with ``shift`` (0, 0) if not given).
    progress : callable, optional
        Called as ``progress(steps_done, max_steps)`` from inside a long run, between chunks
        of steps (a fraction of a second each), by the models that step long loops
        (``euler`` and ``saturated`` with static leaders, fixed links and no ``accel_max``;
        ``epuck2``; ``physical``; with ``record_every`` or without); the result is the same
        with or without it. For progress lines of one run (the command
        line's ``simulate``); an exception it raises stops the run.
    **model_options
        ``saturated``: ``v_max`` (m/s, default 0.154), ``cap`` ("norm" or "per_axis").
        ``epuck2``: see :func:`leaderlab.dynamics._epuck2.run`. ``physical``: the ``epuck2``
        options and ``radius, mass, moment, mu, body_friction, arena, settle_tol,
        settle_window, iterations`` (see :mod:`leaderlab.dynamics._physical`). Each model
        declares its options (``OPTIONS`` in its module); values are checked against the
        declaration before anything is computed.

    Returns
    -------
    SimulationResult

    Raises
    ------
    LeaderlabError
        For bad input: unknown model or option, an option value the model's declaration does
        not admit, malformed leaders, a network without positions and no ``initial``. A run
        that does not converge is reported in the result instead.

    Notes
    -----
    The convergence time is Definition 1: the first time after which the error stays at most
    ``error`` forever. For ``continuous``, and for ``euler`` when ``dt * lambda_max(L_FF) < 2``,
    every axis' error norm is non-increasing (``L_FF`` is symmetric positive definite), so it
    is the first time the criterion holds; ``euler`` with a larger step diverges and is reported
    as not converged. The time-stepping models stop at the first step where the criterion
    holds, as the paper's loop does; for ``saturated`` that is Definition 1's time too (see its
    module), for ``epuck2`` it is the first entry into the error ball. The state before the
    first step counts: an initial state within ``error`` converges at time 0.

    ``euler``'s step count equals that of the plain loop ``x = x - dt * (L_g @ x)`` (scipy CSR
    product, ``L_g`` the Laplacian with the leaders' rows zeroed) exactly; it is computed in
    closed form, or by a compiled copy of that loop when the loop's rounding could change it
    (``result.info["counted_by"]``). Option ``method="closed-form"`` gives the exact-arithmetic
    count instead.

    Followers in a connected component without a leader never reach a leader-determined
    limit: the result then has rate 0, ``converged=False`` and a reason, without stepping.

    Examples
    --------
    >>> from leaderlab import random_geometric_network, simulate
    >>> net = random_geometric_network(30, seed=2)
    >>> r = simulate(net, [0, 7], model="euler")
    >>> r.converged, r.steps == round(r.time / 1e-3)
    (True, True)
    """
    if progress is not None and not callable(progress):
        raise LeaderlabError(f"progress == {progress!r}, must be a callable progress(steps_done, max_steps) or None")
    job = _Job(net, leaders, model=model, error=error, dt=dt, max_steps=max_steps,
               criterion=criterion, initial=initial, record_every=record_every, seed=seed,
               model_options=model_options, formation=(formation, shift, rotation))
    if job.done is not None:
        return job.done
    if progress is not None:
        job.problem = dataclasses.replace(job.problem, progress=progress)
    # Small dense problems (the models' eigendecompositions and products) with one BLAS thread.
    with blas_threads_for(job.problem.followers.size):
        out = job.run(job.problem, seed=seed, **job.options)
    return job.result(out)


class _Job:
    """One run of :func:`simulate`, validated, its Problem built (``done`` holds the result when
    nothing is to be computed); :meth:`result` assembles the SimulationResult from the model's
    output."""

    def __init__(self, net, leaders, *, model, error, dt, max_steps, criterion, initial,
                 record_every, seed, model_options, formation=(None, None, 0.0)):
        net = check_network(net)
        leaders = check_leaders(leaders, net.n)
        if model not in MODELS:
            raise LeaderlabError(f"model == {model!r}, must be one of {', '.join(MODELS)}")
        run = model_runner(model)
        if criterion not in CRITERIA:
            raise LeaderlabError(f"criterion == {criterion!r}, must be one of {', '.join(CRITERIA)}")
        error = check_positive_float(error, "error")
        dt = check_positive_float(dt, "dt")
        max_steps = check_positive_int(max_steps, "max_steps", minimum=0, maximum=MAX_STEPS)
        model_options = check_model_options(model, model_options, n=net.n, dt=dt, max_steps=max_steps)
        if record_every is not None:
            record_every = check_positive_int(record_every, "record_every", maximum=MAX_STEPS)
        check_seed(seed)
        x0 = initial_state(net, initial)
        self.task, self.back = None, None
        if formation[0] is None:
            # The paper's protocol: exactly the code path without formations.
            check_shift(formation[1])
            if formation[1] is not None or check_rotation(formation[2]) != 0.0:
                raise LeaderlabError("shift and rotation set a formation task: give a formation too "
                                     "(formation='initial' keeps the initial shape)")
            problem = build_problem(net, leaders, x0, error=error, dt=dt, max_steps=max_steps,
                                    criterion=criterion, record_every=record_every)
        else:
            check_formation_model(model, model_options)
            self.task = task = formation_task(x0, leaders, formation[0], shift=formation[1],
                                              rotation=formation[2])
            if needs_positions(model, model_options):
                problem = build_problem(net, leaders, task.initial, error=error, dt=dt, max_steps=max_steps,
                                        criterion=criterion, record_every=record_every, offsets=task.offsets,
                                        task=task.goal is not None)
            else:
                # An exact change of coordinates: the model runs on z = x - d.
                self.back = task.offsets
                problem = build_problem(net, leaders, task.initial - task.offsets, error=error, dt=dt,
                                        max_steps=max_steps, criterion=criterion, record_every=record_every)
        self.leaders = leaders
        followers, x0, limit_full = problem.followers, self.positions(problem.x0), self.positions(problem.limit_full)
        params = {"error": error, "dt": dt, "max_steps": max_steps, "criterion": criterion,
                  "record_every": record_every, "seed": seed if _plain_seed(seed) else repr(seed)}
        self.model, self.run, self.problem, self.params = model, run, problem, params
        self.options = model_options
        self.leaders, self.limit_full = leaders, limit_full
        self.done = None
        leaderless = leaderless_mask(net, leaders, followers)
        if leaderless.any():
            # The options are still validated, so a bad option fails the same way on every network.
            opts = run(problem, seed=seed, validate_only=True, **model_options)
            params.update(opts)
            cnt = int(leaderless.sum())
            self.done = SimulationResult(
                converged=False, time=float("inf"), steps=0, rate=0.0, limit_state=limit_full,
                final_state=x0.copy(), max_speed=0.0,
                reason=f"{cnt} follower{'s' if cnt != 1 else ''} in components without a leader "
                       "never converge to the leaders (rate 0)",
                status=LEADERLESS, model=model, params=params, leaders=leaders,
                observables=self.unmeasured(),
            )
            return
        too_large = _overflow_reason(problem)
        if too_large:
            from ..spectral._convergence_rate import convergence_rate

            params.update(run(problem, seed=seed, validate_only=True, **model_options))
            self.done = SimulationResult(
                converged=False, time=float("inf"), steps=0, rate=convergence_rate(net, leaders),
                limit_state=limit_full, final_state=x0.copy(), max_speed=0.0, reason=too_large,
                status=OVERFLOW, model=model, params=params, leaders=leaders,
                observables=self.unmeasured(),
            )

    def positions(self, z):
        """States of the model's coordinates as positions (``z + d`` on ``x - d``)."""
        if self.back is None:
            return z
        x = z + self.back
        # Where d is 0, x is z itself (-0.0 + 0.0 would be 0.0): zero offsets give today's states.
        np.copyto(x, z, where=self.back == 0.0)
        # The leaders never move: their rows are their positions, not (x - d) + d rounded.
        x[..., self.leaders, :] = self.task.initial[self.leaders]
        return x

    def unmeasured(self):
        """The model's observables for a run that was not stepped: every one missing (None)."""
        return {o.name: None for o in model_observables(self.model)}

    def result(self, out):
        params = dict(self.params)
        params.update(out.pop("params"))
        # A model may move the leaders before its first step (physical: overlapping bodies).
        limit = out.pop("limit_state", self.limit_full)
        observables = check_observables(self.model, out.pop("observables", {}))
        if self.task is not None:
            out["final_state"] = self.positions(out["final_state"])
            if out.get("trajectory") is not None:
                out["trajectory"] = self.positions(out["trajectory"])
            info = out["info"] = dict(out.get("info") or {})
            info["formation"] = self.task.to_dict()
        final = np.asarray(out.get("final_state"))
        if final.dtype.kind == "f" and not np.isfinite(final).all():
            # Whatever a model's own test said, a run whose states are no longer numbers has
            # neither converged nor run out of steps.
            bad = int(np.count_nonzero(~np.isfinite(final).all(axis=-1) if final.ndim > 1 else ~np.isfinite(final)))
            out.update(converged=False, time=float("inf"), status=NONFINITE,
                       reason=f"the states became non-finite ({bad} of {final.shape[0]} agents)")
        return SimulationResult(model=self.model, params=params, leaders=self.leaders,
                                limit_state=limit, observables=observables, **out)


def simulate_many(net, leader_sets, *, seeds=None, model="euler", error=ERROR, dt=DT,
                  max_steps=PAPER_MAX_STEPS, criterion="per_axis", initial=None, record_every=None,
                  seconds_out=None, formation=None, shift=None, rotation=0.0, **model_options):
    """``[simulate(net, leaders, seed=seed, ...) for leaders, seed in zip(leader_sets, seeds)]``,
    with the linear models' stepping batched.

    Runs of ``euler`` (those its closed form leaves to the loop) and ``saturated`` on planar
    states without a trajectory are advanced together, :data:`~leaderlab.dynamics._kernels.LANES`
    at a time, by :func:`~leaderlab.dynamics._kernels.linear_batch`, whose every run performs
    the single-run loop's floating-point operations in the same order: each result equals
    ``simulate``'s bit for bit. Other models run one by one. ``seeds`` (one per leader set,
    default None for all) are the runs' ``seed``; the other options are ``simulate``'s. A list
    given as ``seconds_out`` receives each run's compute time: its own work plus its share, by
    follower-steps, of the batched stepping.

    Returns
    -------
    list of SimulationResult
        One per leader set, in order.

    Examples
    --------
    >>> from leaderlab import random_geometric_network, simulate
    >>> net = random_geometric_network(30, seed=2)
    >>> sets = [[0], [0, 7], [3, 9, 20]]
    >>> many = simulate_many(net, sets, model="saturated", error=1e-6)
    >>> [r.steps for r in many] == [simulate(net, s, model="saturated", error=1e-6).steps for s in sets]
    True
    """
    leader_sets = list(leader_sets)
    seeds = [None] * len(leader_sets) if seeds is None else list(seeds)
    if len(seeds) != len(leader_sets):
        raise LeaderlabError(f"seeds has {len(seeds)} entries for {len(leader_sets)} leader sets")
    plan = model_planner(model) if model in MODELS else None
    results, pending = [None] * len(leader_sets), []
    jobs, secs = [], []
    for j, (leaders, seed) in enumerate(zip(leader_sets, seeds)):
        t0 = time.perf_counter()
        job = _Job(net, leaders, model=model, error=error, dt=dt, max_steps=max_steps,
                   criterion=criterion, initial=initial, record_every=record_every, seed=seed,
                   model_options=model_options, formation=(formation, shift, rotation))
        jobs.append(job)
        if job.done is not None:
            results[j] = job.done
        else:
            with blas_threads_for(job.problem.followers.size):
                out = (plan or job.run)(job.problem, seed=seed, **job.options)
            if isinstance(out, LinearSteps):
                pending.append((j, out))
            else:
                results[j] = job.result(out)
        secs.append(time.perf_counter() - t0)
    if pending:
        t0 = time.perf_counter()
        stepped = step_linear_many([jobs[j].problem for j, _ in pending], [rq for _, rq in pending])
        t_batch = time.perf_counter() - t0
        work = np.array([max(o[0], 1) * jobs[j].problem.followers.size
                         for (j, _), o in zip(pending, stepped)], dtype=float)
        for ((j, rq), outcome), share in zip(zip(pending, stepped), work / work.sum()):
            t0 = time.perf_counter()
            with blas_threads_for(jobs[j].problem.followers.size):
                results[j] = jobs[j].result(rq.finish(*outcome))
            secs[j] += time.perf_counter() - t0 + t_batch * share
    if seconds_out is not None:
        seconds_out.extend(secs)
    return results


def _overflow_reason(problem):
    """Why float64 cannot run these states, or None.

    The models square deviations and velocities: a follower's speed is up to 2 max_degree |x|
    and the criterion sums n d squared deviations of up to 2 |x|, so beyond the bound below
    the norms overflow to inf (the run would raise or give nonsense): reported instead.
    """
    scale = max(float(np.max(np.abs(problem.x0))), float(np.max(np.abs(problem.target))))
    deg = float(problem.net.degrees.max())
    bound = np.sqrt(np.finfo(np.float64).max) / (4.0 * max(2.0, 2.0 * deg) * np.sqrt(problem.n * problem.d))
    if scale <= bound:
        return None
    return (f"the states are too large for float64 arithmetic: max |x| == {scale:.3g}, above "
            f"{bound:.3g} (squared deviations and speeds would overflow); rescale the states")


def _plain_seed(seed):
    return seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool))


def convergence_time(net, leaders, **options):
    """The convergence time in seconds (``inf`` when not converged); see :func:`simulate`.

    Examples
    --------
    >>> from leaderlab import complete_network, convergence_time
    >>> import numpy as np
    >>> x = np.zeros((4, 1)); x[1:] = 1.0   # three followers 1 m from the leader
    >>> t = convergence_time(complete_network(4), [0], model="continuous", initial=x, error=1e-6)
    >>> bool(np.isclose(t, np.log(np.sqrt(3) / 1e-6)))
    True
    """
    return simulate(net, leaders, **options).time
