"""Runs whose target moves (leaders that move, :mod:`._motion`) or whose followers have inertia
(an acceleration bound, the double integrator): the stepping driver, the ``continuous`` model's
closed form for moving leaders, and the observables both give.

The time (Definition 1 against the tracking target of :mod:`._motion`; the static limit when the
leaders do not move) is ``(last step whose criterion failed + 1) * dt``. A first-order run stops
at the first step where the criterion holds once the target is steady (for waypoints: after the
last leader has stopped): without bounds its deviation from the target obeys the static
iteration ``d <- (I - dt L_FF) d`` (module docstring of ``_motion``), whose error never grows
again when ``dt lambda_max < 2``. A second-order run (``certify`` given) may leave the error ball
again after entering it, so it steps on until ``certify`` proves, from the state, that the
positions stay within ``error`` forever (``_double_integrator.certified_step``), recording every
step where the criterion fails on the way.
"""

import math

import numpy as np

from .._declare import CONVERGED, MAX_STEPS
from ._kernels._tracking import tracking_steps
from ._stepping import not_converged_reason

__all__ = ["run_tracking", "continuous_tracking", "motion_observables", "no_motion_observables", "without_motion"]

_CHUNK_VALUES = 2**21  # numbers in one chunk's target (16 MiB)


def no_motion_observables():
    """The motion observables of a run whose leaders do not move: not measured."""
    return {"lag_max": None, "lag_mean": None, "tracking_time": None, "tracking_error": None}


def motion_observables(lag, time, error):
    """The motion observables from the per-follower lag (m), the tracking time and the final
    tracking error."""
    lag = np.asarray(lag, dtype=np.float64)
    return {"lag_max": float(lag.max()) if lag.size else 0.0,
            "lag_mean": float(lag.mean()) if lag.size else 0.0,
            "tracking_time": float(time), "tracking_error": float(error)}


def _lag(problem, motion, x):
    """Each follower's distance from its instantaneous limit ``A x_L`` in the state ``x``."""
    dev = x[problem.followers] - motion.limit_of(x[problem.leaders])
    return np.sqrt(np.sum(dev * dev, axis=1))


def run_tracking(problem, motion, *, order=1, cap_mode=0, vmax=math.inf, amax=math.inf, k_p=1.0,
                 k_d=1.0, lag_factor=1.0, certify=None, rate=None):
    """Step a run with moving leaders (``motion``, a LeaderMotion, or None for static ones) or
    inertia; returns the result's fields (``observables`` the motion observables, None when the
    leaders do not move; ``info`` with the steps run and the steps with a bound active)."""
    p = problem
    F, Ld = p.followers, p.leaders
    nf, d = F.size, p.d
    c = lag_factor
    cur = p.x0.copy()
    nxt = p.x0.copy()
    vel = np.zeros((nf, d))
    top = np.zeros(2)
    tgt_now = motion.initial_target(c) if motion is not None else p.target
    last_fail = 0 if p.crit(np.sqrt(np.sum((cur[F] - tgt_now) ** 2, axis=0))) > p.error else -1
    met = last_fail < 0
    stop_from = 0 if motion is None else int(math.ceil(motion.settle_time / p.dt - 1e-9))
    lag_step = stop_from if (motion is not None and motion.kind == "waypoints") else None
    lag = None
    chunk = max(1, min(8192, _CHUNK_VALUES // max(1, nf * d)))
    static = None
    if motion is None:
        static = (np.ascontiguousarray(np.broadcast_to(cur[Ld], (chunk,) + cur[Ld].shape)),
                  np.ascontiguousarray(np.broadcast_to(p.target, (chunk,) + p.target.shape)))
    traj, tsteps = ([p.x0.copy()], [0]) if p.record_every is not None else (None, None)
    s = 0
    cert = None  # the step from which the certificate proves the positions stay in the ball
    if met and lag_step == 0:
        lag = _lag(p, motion, cur)
    done = False
    if met and stop_from == 0:
        if certify is None:
            done = True
        else:
            cert = certify(cur, vel, s, tgt_now)
            done = cert <= s
    while not done and s < p.max_steps and (cert is None or math.isfinite(cert)):
        m = min(chunk, p.max_steps - s)
        if lag_step is not None and s < lag_step:
            m = min(m, lag_step - s)
        if cert is not None:
            m = min(m, cert - s)
        if p.record_every is not None:
            m = min(m, p.record_every - s % p.record_every)
        if static is not None:
            lpos, tgt = static[0][:m], static[1][:m]
        else:
            lpos, tgt = motion.chunk(s, m, c)
        # With a certificate the run goes on to its step, whatever the criterion says meanwhile.
        until = 2**62 if cert is not None else stop_from
        steps, met, last_fail, odd = tracking_steps(
            p.indptr, p.indices, p.data, cur, nxt, vel, F, Ld, lpos, tgt, s, until, p.dt,
            p.error, p.use_norm, order, cap_mode, vmax, amax, k_p, k_d, top, last_fail)
        if odd:
            cur, nxt = nxt, cur
        s += steps
        tgt_now = tgt[steps - 1]
        if traj is not None and s % p.record_every == 0:
            traj.append(cur.copy())
            tsteps.append(s)
        if lag_step is not None and s == lag_step and lag is None:
            lag = _lag(p, motion, cur)
        if cert is not None:
            done = s >= cert
        elif met and s >= stop_from:
            if certify is None:
                done = True
            else:
                cert = certify(cur, vel, s, tgt_now)
                done = cert <= s
    ok = bool(done and met)
    if traj is not None and tsteps[-1] != s:
        traj.append(cur.copy())
        tsteps.append(s)
    err_end = float(p.crit(np.sqrt(np.sum((cur[F] - tgt_now) ** 2, axis=0))))
    time = (last_fail + 1) * p.dt if ok else math.inf
    out = dict(
        converged=ok, time=time, steps=int(s), rate=rate, final_state=cur.copy(),
        max_speed=float(np.sqrt(top[0])),
        status=CONVERGED if ok else MAX_STEPS, reason=None if ok else not_converged_reason(p),
        info={"steps_run": int(s), "bound_steps": int(top[1]), "last_outside": int(last_fail)},
    )
    if traj is not None:
        out["trajectory"] = np.asarray(traj)
        out["trajectory_steps"] = np.asarray(tsteps, dtype=np.int64)
    if motion is not None:
        if lag is None:
            lag = _lag(p, motion, cur)
        out["info"]["lag"] = lag
        out["observables"] = motion_observables(lag, time, err_end)
        full = cur.copy()
        full[F] = tgt_now
        out["limit_state"] = full
    else:
        out["observables"] = no_motion_observables()
    return out


def continuous_tracking(problem, motion, *, rate=None):
    """The ``continuous`` model with moving leaders, in closed form segment by segment.

    On a segment ``[t0, t1)`` of constant leader velocities the deviation from that segment's
    target obeys ``d' = -L_FF d``: ``d(t) = V exp(-Lambda (t - t0)) V^T d(t0)``, and every axis'
    error norm decreases. Definition 1's time is found backwards from the last segment (on which
    the target is steady): in the last segment whose start is outside the error ball, the root
    of the decreasing norm (Brent's method); at the start of a segment whose predecessor ends
    outside it, that start (the target jumped into reach); 0 if none. A ``leader_path`` needs a
    stepping model."""
    import scipy.linalg as la
    from scipy.optimize import brentq

    from .._errors import LeaderlabError

    p = problem
    if motion.kind == "path":
        raise LeaderlabError("model 'continuous' takes leader_velocity or waypoints; a leader_path "
                             "callable needs a stepping model (euler, saturated, double_integrator)")
    lam, vec = la.eigh(p.l_ff_dense, check_finite=False)
    rate = float(lam[0]) if rate is None else rate
    F = p.followers
    segs = motion.segments
    crit, error = p.crit, p.error
    starts, coefs, terms = [], [], []
    x = p.x0[F].copy()
    for j, (t0, t1, _x0, _v) in enumerate(segs):
        t0_, ax0, av, lag = motion.segment_terms(j, 1.0)
        dev = x - (ax0 - lag)
        cj = vec.T @ dev
        starts.append(x)
        coefs.append(cj)
        terms.append((t0, ax0, av, lag))
        if math.isfinite(t1):
            x = (ax0 - lag) + av * (t1 - t0) + vec @ (np.exp(-lam * (t1 - t0))[:, None] * cj)

    def value(j, tau):
        return float(crit(np.sqrt(np.exp(-2.0 * tau * lam) @ (coefs[j] * coefs[j]))))

    def root(j, tau_max):
        v0 = value(j, 0.0)
        hi = math.log(v0 / error) / rate * (1 + 1e-12) + 1e-300
        hi = min(hi, tau_max) if math.isfinite(tau_max) else hi
        while math.isinf(tau_max) and value(j, hi) > error:
            hi *= 2.0
        if value(j, hi) > error:
            return tau_max
        return brentq(lambda s: math.log(value(j, s)) - math.log(error), 0.0, hi, xtol=1e-15,
                      rtol=1e-15, maxiter=500)

    t_e = 0.0
    for j in range(len(segs) - 1, -1, -1):
        t0, t1 = segs[j][0], segs[j][1]
        if value(j, 0.0) > error:
            t_e = t0 + root(j, t1 - t0)
            break
        if j > 0 and value(j - 1, segs[j - 1][1] - segs[j - 1][0]) > error:
            t_e = t0
            break
    horizon = p.max_steps * p.dt
    converged = t_e <= horizon
    t_end = t_e if converged else horizon
    j = int(np.searchsorted([s[0] for s in segs], t_end, side="right") - 1)
    t0, ax0, av, lag = terms[j]
    tgt = (ax0 - lag) + av * (t_end - t0)
    xf = tgt + vec @ (np.exp(-lam * (t_end - t0))[:, None] * coefs[j])
    final = p.x0.copy()
    final[p.leaders] = motion.positions(np.zeros(1, dtype=np.int64))[0] if t_end == 0 else _leaders_at(motion, t_end)
    final[F] = xf
    if motion.kind == "waypoints":
        last = len(segs) - 1
        at_stop = starts[last]
        xl_stop = segs[last][2]
        lag_vec = at_stop - motion.limit_of(xl_stop)
    else:
        lag_vec = xf - motion.limit_of(final[p.leaders])
    err_end = float(crit(np.sqrt(np.sum((xf - tgt) ** 2, axis=0))))
    limit = final.copy()
    limit[F] = tgt
    return dict(
        converged=bool(converged), time=float(t_e) if converged else math.inf, steps=0, rate=rate,
        final_state=final, max_speed=math.nan, limit_state=limit,
        status=CONVERGED if converged else MAX_STEPS,
        reason=None if converged else f"convergence time {t_e:.6g} s is beyond the horizon "
                                      f"max_steps * dt = {horizon:.6g} s",
        observables=motion_observables(np.sqrt(np.sum(lag_vec * lag_vec, axis=1)),
                                       t_e if converged else math.inf, err_end),
        info={"time_to_converge": float(t_e), "lag": np.sqrt(np.sum(lag_vec * lag_vec, axis=1))},
    )


def _leaders_at(motion, t):
    """The leaders' positions at time ``t`` (constant velocity and waypoints)."""
    segs = motion.segments
    j = int(np.searchsorted([s[0] for s in segs], t, side="right") - 1)
    t0, _, x0, v = segs[j]
    return x0 + v * (t - t0)


def without_motion(out):
    """A static-leader result (a dict, or a ``LinearSteps`` request whose ``finish`` makes one)
    with the motion observables added as not measured; its numbers untouched."""
    from ._stepping import LinearSteps

    if isinstance(out, LinearSteps):
        finish = out.finish
        return LinearSteps(out.mode, out.v_max, lambda *stepped: without_motion(finish(*stepped)))
    out["observables"] = {**out.get("observables", {}), **no_motion_observables()}
    return out
