"""The ``saturated`` model: the paper's Webots experiment with a speed limit, as explicit Euler.

Every follower's consensus velocity ``u_i = -(L x)_i`` is capped at ``v_max`` before the step
``x_i <- x_i + dt u_i``:

- ``cap="norm"`` (default): ``u_i <- u_i * v_max / ||u_i||`` when ``||u_i|| > v_max``; the
  direction is kept, as for a robot whose speed (not each coordinate) is limited.
- ``cap="per_axis"``: each coordinate clipped to ``[-v_max, v_max]`` (the paper's
  ``min(-L x, 15.4 cm/s)`` read literally, coordinate by coordinate).

``v_max = 0.154`` m/s is the paper's limit, the e-puck2's top speed (wheel radius 0.0205 m times
7.536 rad/s = 0.1545 m/s, Webots' E-puck PROTO). ``v_max=inf`` performs exactly the floating
point operations of ``euler``'s loop.

Leaders that move (``leader_velocity``, ``waypoints`` with ``leader_speed``, ``leader_path``;
:mod:`._motion`) are bounded by the same ``v_max``; inertia: ``accel_max`` (m/s^2, default
``inf``, none) bounds how fast a follower's velocity may change, ``||u_i(t) - u_i(t - dt)|| <=
accel_max dt``, the robots starting at rest. Either runs the tracking loop
(``_kernels/_tracking.py``); with static leaders and ``accel_max = inf`` the model is exactly
the loop below.

Changing links (``link_radius``, ``hysteresis``, ``relink_every``, ``link_seed``; :mod:`._links`) run
the relinking loop (``_kernels/_relink.py``). They are refused, before any work, together with
moving leaders, ``accel_max`` or a formation (``formation_refused``): neither loop does both yet, and neither option is ignored.

Convergence time. The run stops at the first step where the criterion holds. That is
Definition 1's time: while the criterion holds, ``||e||_F <= sqrt(d) error`` and every follower's
speed is at most ``||L_FF e||_2 <= lambda_max sqrt(d) error``; when this is below ``v_max`` (for
the paper: about 1e-6 m/s against 0.154) no follower is capped, the step is the linear Euler
step, and its error is non-increasing when ``dt lambda_max < 2``, so the criterion keeps
holding. ``info["stays_converged"]`` records whether that argument applies.
"""

import math

import numpy as np

from .._declare import Interval, Options
from .._paper import SPEED_LIMIT
from ..spectral._convergence_rate import convergence_rate
from ._kernels._linear import CAP_NONE, CAP_NORM, CAP_PER_AXIS
from ._links import (LINK_OBSERVABLES, LINK_OPTIONS, check_links, formation_refused, link_params, run_moving,
                     with_unmeasured)
from ._motion import MOTION_OBSERVABLES, MOTION_OPTIONS, check_motion, leader_motion, motion_params
from ._stepping import LinearSteps, outcome, run_linear
from ._tracking import run_tracking, without_motion

__all__ = ["run", "plan", "OPTIONS", "V_MAX", "OBSERVABLES", "formation_refused"]

#: What the model measures beyond every result's core: the lag behind moving leaders, and with
#: changing links, the links' (each None when not measured).
OBSERVABLES = MOTION_OBSERVABLES + LINK_OBSERVABLES

#: The paper's speed limit, m/s (15.4 cm/s, the e-puck2's top speed).
V_MAX = SPEED_LIMIT

_CAPS = {"norm": CAP_NORM, "per_axis": CAP_PER_AXIS}

#: The model's options (see :func:`run`); ``v_max = inf`` means no limit.
OPTIONS = {
    "v_max": [Interval(float, 0, math.inf, closed="right", inf=True)],
    "cap": [Options(_CAPS)],
    "accel_max": [Interval(float, 0, math.inf, closed="right", inf=True)],
    **MOTION_OPTIONS,
    **LINK_OPTIONS,
}


def check_options(options, *, n, dt=None, max_steps=None):
    check_motion(options)
    check_links(options)


def _params(v_max, cap, accel_max=math.inf, motion=None):
    out = {"v_max": float(v_max), "cap": cap}
    if accel_max != math.inf:
        out["accel_max"] = float(accel_max)
    return {**out, **motion_params(motion or {})}


def run(problem, *, seed=None, validate_only=False, v_max=V_MAX, cap="norm", accel_max=math.inf,
        leader_velocity=None, waypoints=None, leader_speed=None, leader_path=None, link_radius=None,
        hysteresis=0.0, relink_every=1, link_seed=None):
    """Run the ``saturated`` model.

    Parameters
    ----------
    v_max : float
        The speed limit, m/s, > 0 (default 0.154, the paper's); ``inf`` for none (then exactly
        ``euler``'s loop).
    cap : {"norm", "per_axis"}
        How the limit applies: to the norm of each follower's velocity, or to each coordinate.
    accel_max : float
        The acceleration bound, m/s^2, > 0 (default ``inf``: none); the followers start at rest.
    leader_velocity, waypoints, leader_speed, leader_path
        Leaders that move (:mod:`leaderlab.dynamics._motion`), at most ``v_max`` fast.
    link_radius, hysteresis, relink_every, link_seed
        Links that follow the positions, as for ``euler`` (:mod:`leaderlab.dynamics._links`);
        refused with moving leaders, a finite ``accel_max`` or a formation.
    """
    motion = dict(leader_velocity=leader_velocity, waypoints=waypoints, leader_speed=leader_speed,
                  leader_path=leader_path)
    links = link_params(link_radius, hysteresis, relink_every, link_seed)
    params = {**_params(v_max, cap, accel_max, motion), **links}
    if validate_only:
        return params
    out = plan(problem, seed=seed, v_max=v_max, cap=cap, accel_max=accel_max, **motion, **links)
    return run_linear(problem, out) if isinstance(out, LinearSteps) else out


def plan(problem, *, seed=None, v_max=V_MAX, cap="norm", accel_max=math.inf, leader_velocity=None,
         waypoints=None, leader_speed=None, leader_path=None, link_radius=None, hysteresis=0.0, relink_every=1,
         link_seed=None):
    """What :func:`run` computes, with the stepping left to the caller (a :class:`LinearSteps`)."""
    motion = dict(leader_velocity=leader_velocity, waypoints=waypoints, leader_speed=leader_speed,
                  leader_path=leader_path)
    links = link_params(link_radius, hysteresis, relink_every, link_seed)
    check_links({**motion, **links, "accel_max": accel_max})
    if link_radius is not None:
        v = float(v_max)
        mode = CAP_NONE if np.isinf(v) else _CAPS[cap]
        out = run_moving(problem, static=lambda: run_linear(problem, _plan(problem, v_max=v_max, cap=cap,
                                                                            links=links)),
                         mode=mode, v_max=v, check_stability=False, **links)
        out["params"] = {**_params(v_max, cap), **links}
        return without_motion(out)
    moving = leader_motion(problem, motion, v_max=float(v_max))
    if moving is not None or accel_max != math.inf:
        out = run_tracking(problem, moving, order=1, cap_mode=CAP_NONE if np.isinf(v_max) else _CAPS[cap],
                           vmax=float(v_max), amax=float(accel_max),
                           rate=convergence_rate(problem.net, problem.leaders))
        out["params"] = {**_params(v_max, cap, accel_max, motion), **(moving.params if moving else {}), **links}
        return with_unmeasured(out)
    return with_unmeasured(without_motion(_plan(problem, v_max=v_max, cap=cap, links=links)))


def _plan(problem, *, v_max, cap, links):
    params = {**_params(v_max, cap), **links}
    v_max = params["v_max"]
    rate = convergence_rate(problem.net, problem.leaders)
    mode = CAP_NONE if np.isinf(v_max) else _CAPS[cap]

    def finish(steps, met, vmax, state, traj, tsteps):
        lam_max_bound = float(np.max(np.abs(problem.l_ff).sum(axis=1)))  # Gershgorin
        speed_bound = lam_max_bound * np.sqrt(problem.d) * problem.error
        return dict(
            converged=bool(met), time=steps * problem.dt if met else float("inf"), steps=int(steps),
            rate=rate, final_state=state.copy(), max_speed=float(vmax), **outcome(problem, met),
            trajectory=traj, trajectory_steps=tsteps, params=params,
            info={"stays_converged": bool(speed_bound < v_max and problem.dt * lam_max_bound < 2)},
        )

    return LinearSteps(mode, v_max, finish)
