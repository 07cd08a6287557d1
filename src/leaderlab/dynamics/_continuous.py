"""The ``continuous`` model: the ODE ``x_F' = -(L_FF x_F + L_FL x_L)`` in closed form.

With ``L_FF = V diag(lambda) V^T`` the followers' error is ``e(t) = V diag(exp(-lambda t)) c``,
``c = V^T e(0)``, so along every axis ``||e_j(t)||^2 = sum_i exp(-2 lambda_i t) c_ij^2``: a sum
of decreasing exponentials (``L_FF`` is symmetric positive definite when every follower
component has a leader), hence strictly decreasing. The convergence time of Definition 1 is
then the unique root of ``crit(t) = error``, found by Brent's method on ``log crit(t)`` between
0 and ``log(crit(0) / error) / lambda_min`` (where ``crit(t) <= exp(-lambda_min t) crit(0)``
already holds). Nothing is stepped.

Leaders that move at a common velocity (``leader_velocity``) or along ``waypoints`` (with
``leader_speed``; :mod:`._motion`) are solved in closed form too, segment by segment
(:func:`._tracking.continuous_tracking`); a ``leader_path`` callable needs a stepping model.
"""

import numpy as np
import scipy.linalg as la
from scipy.optimize import brentq

from .._declare import CONVERGED, MAX_STEPS
from ._motion import MOTION_OBSERVABLES, MOTION_OPTIONS, check_motion, leader_motion, motion_params
from ._tracking import continuous_tracking, without_motion

__all__ = ["run", "OPTIONS", "OBSERVABLES"]

#: The model's options: the leaders' motion only (:mod:`._motion`).
OPTIONS = {**MOTION_OPTIONS}
#: What the model measures beyond every result's core: the lag behind moving leaders.
OBSERVABLES = MOTION_OBSERVABLES


def check_options(options, *, n, dt=None, max_steps=None):
    check_motion(options)


def run(problem, *, seed=None, validate_only=False, leader_velocity=None, waypoints=None,
        leader_speed=None, leader_path=None):
    """Run the ``continuous`` model; ``max_steps * dt`` is the time horizon.

    Parameters
    ----------
    leader_velocity, waypoints, leader_speed, leader_path
        Leaders that move (:mod:`leaderlab.dynamics._motion`); ``leader_path`` is refused here.
    """
    motion = dict(leader_velocity=leader_velocity, waypoints=waypoints, leader_speed=leader_speed,
                  leader_path=leader_path)
    params = motion_params(motion)
    if validate_only:
        return params
    moving = leader_motion(problem, motion)
    if moving is not None:
        out = continuous_tracking(problem, moving)
        out["params"] = params
        return out
    return without_motion(_static(problem, params))


def _static(problem, params):
    lam, vec = la.eigh(problem.l_ff_dense, check_finite=False)
    rate = float(lam[0])
    c = vec.T @ (problem.x0[problem.followers] - problem.target)
    c2 = c * c
    crit = problem.crit
    error = problem.error

    def value(t):
        return float(crit(np.sqrt(np.exp(-2.0 * t * lam) @ c2)))

    horizon = problem.max_steps * problem.dt
    v0 = value(0.0)
    if v0 <= error:
        t = 0.0
    else:
        hi = np.log(v0 / error) / rate
        # The bound holds in exact arithmetic; widen a hair so the bracket surely changes sign.
        hi = hi * (1 + 1e-12) + 1e-300
        while value(hi) > error:
            hi *= 2.0
        t = brentq(lambda s: np.log(value(s)) - np.log(error), 0.0, hi, xtol=1e-15, rtol=1e-15,
                   maxiter=500)
    converged = t <= horizon
    t_end = t if converged else horizon
    final = problem.x0.copy()
    final[problem.followers] = problem.target + vec @ (np.exp(-lam * t_end)[:, None] * c)
    out = dict(
        converged=bool(converged), time=float(t) if converged else float("inf"), steps=0,
        rate=rate, final_state=final, max_speed=_max_speed(lam, vec, c, t_end, problem.dt),
        status=CONVERGED if converged else MAX_STEPS, reason=None if converged else
        f"convergence time {t:.6g} s is beyond the horizon max_steps * dt = {horizon:.6g} s",
        params=params, info={"time_to_converge": float(t)},
    )
    if problem.record_every is not None:
        ts = np.arange(0.0, t_end, problem.record_every * problem.dt)
        ts = np.append(ts, t_end) if (ts.size == 0 or ts[-1] < t_end) else ts
        traj = np.repeat(problem.x0[None], ts.size, axis=0)
        traj[:, problem.followers] = problem.target[None] + np.matmul(
            vec, np.exp(-np.outer(ts, lam))[:, :, None] * c[None])
        out["trajectory"] = traj
        # Steps of the dt grid; the last entry is the convergence time rounded up to the grid.
        out["trajectory_steps"] = np.ceil(ts / problem.dt - 1e-9).astype(np.int64)
    return out


def _max_speed(lam, vec, c, t_end, dt, block=64):
    """Largest follower speed on the dt grid up to ``t_end`` (exact prefix, then a bound)."""
    lc = lam[:, None] * c
    lc2 = np.sum(lc * lc, axis=1)
    n_grid = int(np.floor(t_end / dt)) + 1
    best = 0.0
    s0 = 0
    while s0 < n_grid:
        ts = np.arange(s0, min(s0 + block, n_grid)) * dt
        vel = np.matmul(vec, np.exp(-np.outer(ts, lam))[:, :, None] * lc[None])
        best = max(best, float(np.sqrt(np.max(np.sum(vel * vel, axis=2)))))
        s0 += block
        if s0 < n_grid and np.sqrt(np.exp(-2.0 * s0 * dt * lam) @ lc2) <= best:
            break
    return best
