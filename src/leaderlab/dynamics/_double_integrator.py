"""The ``double_integrator`` model: followers with inertia and damping,
``x_F'' = -k_p (L_FF x_F + L_FL x_L) - k_d x_F'``, optionally with ``|x_F''| <= accel_max``.

States are positions and velocities (the followers start at rest); Definition 1 is applied to
the positions. Stepped by semi-implicit Euler: ``a = -k_p (L x)_i - k_d v_i`` (its norm cut to
``accel_max``), ``v_i <- v_i + dt a``, ``x_i <- x_i + dt v_i`` (``dynamics/_kernels/_tracking.py``).

The rate. Each eigenvalue ``lambda`` of ``L_FF`` gives the quadratic eigenproblem's pair of
roots of ``s^2 + k_d s + k_p lambda = 0``; the decay rate of that mode is ``-max Re s``:
``(k_d - sqrt(k_d^2 - 4 k_p lambda)) / 2`` while ``k_d^2 >= 4 k_p lambda`` (overdamped) and
``k_d / 2`` above. The slowest mode is ``lambda_min``'s, so the model's rate is
``(k_d - sqrt(k_d^2 - 4 k_p lambda_min)) / 2`` below the critical ``lambda_min = k_d^2 / (4
k_p)`` and ``k_d / 2`` above it: past the critical value better leaders stop helping at all.
The result's ``rate`` is this decay rate; ``lambda_min(L_FF)`` and the critical value are the
observables ``lambda_min`` and ``critical_lambda_min``.

Definition 1 on a second-order system. The positions may leave the error ball after entering it
(an underdamped mode overshoots), so the run does not stop at the first entry: it steps on until
a bound proves that the positions stay within ``error`` forever (:func:`certified_step`), and
the time is the last step whose criterion failed, plus one. The bound is on the exact linear
iteration of the steps (``accel_max`` not active: the bound checks that too); the float loop's
own rounding (about 1e-16 of the positions) is far below the error.

Leaders that move (``leader_velocity``, ``waypoints`` with ``leader_speed``, ``leader_path``;
:mod:`._motion`): with a common velocity ``v`` the followers' steady lag is ``(k_d / k_p) h v``
(``h = L_FF^{-1} 1``), in continuous time and in the steps alike; the target is
``x_F*(t) - (k_d / k_p) h v``.
"""

import math

import numpy as np
import scipy.linalg as la

from .._declare import DIVERGED, Interval, Observable
from .._errors import LeaderlabError
from ..network._validation import check_memory
from ._kernels._tracking import SECOND_ORDER
from ._motion import MOTION_OBSERVABLES, MOTION_OPTIONS, check_motion, leader_motion, motion_params
from ._tracking import run_tracking

__all__ = ["run", "OPTIONS", "OBSERVABLES", "K_P", "K_D", "inertia_rate", "mode_rates",
           "critical_lambda_min", "certified_step"]

#: Default gains: ``k_p`` scales the consensus force (1/s^2 per unit of weight), ``k_d`` the
#: damping (1/s).
K_P = 1.0
K_D = 2.0

OPTIONS = {
    "k_p": [Interval(float, 0, None, closed="neither")],
    "k_d": [Interval(float, 0, None, closed="neither")],
    "accel_max": [Interval(float, 0, math.inf, closed="right", inf=True)],
    **MOTION_OPTIONS,
}

OBSERVABLES = (
    Observable("lambda_min", "1/s", "higher", "lambda_min(L_FF), the first-order rate of these leaders"),
    Observable("critical_lambda_min", "1/s", "none", "k_d^2 / (4 k_p): above it the rate is k_d / 2 "
               "whatever the leaders"),
) + MOTION_OBSERVABLES

# The certificate needs every eigenpair of L_FF (dense).
_MAX_FOLLOWERS = 20000


def check_options(options, *, n, dt=None, max_steps=None):
    check_motion(options)
    if n is not None and n > _MAX_FOLLOWERS:
        raise LeaderlabError(f"model 'double_integrator' takes at most {_MAX_FOLLOWERS} agents (its "
                             f"certificate of Definition 1 needs L_FF's dense eigendecomposition), got {n}")


def critical_lambda_min(k_p, k_d):
    """``k_d^2 / (4 k_p)``: above it the slowest mode is underdamped and decays at ``k_d / 2``."""
    return k_d * k_d / (4.0 * k_p)


def inertia_rate(lam_min, k_p, k_d):
    """The closed form of the model's decay rate from ``lambda_min(L_FF)``.

    >>> inertia_rate(0.5, 1.0, 2.0)  # overdamped: (2 - sqrt(4 - 2)) / 2
    0.2928932188134524
    >>> inertia_rate(2.0, 1.0, 2.0)  # underdamped: k_d / 2
    1.0
    """
    disc = k_d * k_d - 4.0 * k_p * lam_min
    if disc >= 0:
        return (k_d - math.sqrt(disc)) / 2.0
    return k_d / 2.0


def mode_rates(lam, k_p, k_d):
    """The decay rate of every mode from the quadratic eigenproblem ``(s^2 + k_d s + k_p
    lambda) v = 0`` with ``lambda`` the eigenvalues ``lam`` of ``L_FF`` (its eigenvectors
    decouple it): ``-max Re s`` of each pair of roots."""
    lam = np.asarray(lam, dtype=np.float64)
    disc = np.sqrt((k_d * k_d - 4.0 * k_p * lam).astype(complex))
    return np.minimum(-((-k_d + disc) / 2.0).real, -((-k_d - disc) / 2.0).real)


def _step_matrices(lam, k_p, k_d, dt):
    """The semi-implicit Euler step of each mode on (position, velocity): 2x2 matrices."""
    m = np.empty((lam.size, 2, 2))
    m[:, 0, 0] = 1.0 - dt * dt * k_p * lam
    m[:, 0, 1] = dt * (1.0 - dt * k_d)
    m[:, 1, 0] = -dt * k_p * lam
    m[:, 1, 1] = 1.0 - dt * k_d
    return m


def _power_bounds(mats):
    """For each 2x2 matrix M: ``(rho, g, delta)`` with ``||M^m||_2 <= G(m)``, ``G`` from
    Cayley-Hamilton, ``M^m = a_m M - det a_(m-1) I``, ``|a_m| <= min(m rho^(m-1), 2 rho^m / delta)``
    (``delta = |mu_1 - mu_2|``)."""
    tr = mats[:, 0, 0] + mats[:, 1, 1]
    det = mats[:, 0, 0] * mats[:, 1, 1] - mats[:, 0, 1] * mats[:, 1, 0]
    disc = np.sqrt((tr * tr - 4.0 * det).astype(complex))
    mu1, mu2 = (tr + disc) / 2.0, (tr - disc) / 2.0
    rho = np.maximum(np.abs(mu1), np.abs(mu2))
    delta = np.abs(mu1 - mu2)
    norm = np.linalg.norm(mats, ord=2, axis=(1, 2))
    return rho, norm, np.abs(det), delta


def _a_bound(m, rho, delta):
    """A non-increasing bound on ``sup_{m' >= m} |a_m'|`` (arrays over the modes)."""
    m = float(m)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        peak = np.where(rho < 1, -1.0 / np.log(rho), np.inf)
        mm = np.maximum(m, peak)
        lin = np.where(np.isfinite(mm), mm * rho ** (mm - 1.0), np.inf)
        sep = np.where(delta > 0, 2.0 * rho ** m / delta, np.inf)
    return np.minimum(lin, sep)


def certified_step(problem, lam, vec, k_p, k_d, amax, motion, c):
    """``certify(x, vel, s)`` for :func:`~._tracking.run_tracking`: the first step ``s* >= s``
    from which the positions provably stay within ``error`` of the target (and, if ``amax`` is
    finite, the accelerations below it), from the state ``x`` (n, d), velocities ``vel`` and target ``tgt`` (nf, d)
    at step ``s``. Bounds each mode's future by ``||M^m z|| <= (|a_m| ||M|| + |det| |a_(m-1)|)
    ||z||`` (non-increasing in ``m``), so the first ``m`` where the bound is within the error is
    found by bisection; ``inf`` when the modes do not decay."""
    mats = _step_matrices(lam, k_p, k_d, problem.dt)
    rho, norm, det, delta = _power_bounds(mats)
    F = problem.followers

    def certify(x, vel, s, tgt):
        if np.any(rho >= 1.0):
            return math.inf
        tv = motion.target_velocity(s) if motion is not None else 0.0
        p = vec.T @ (x[F] - tgt)          # (nf, d): modal positions per axis
        w = vec.T @ (vel - tv)
        z = np.sqrt(p * p + w * w)        # per mode and axis

        def bound(m):
            g = _a_bound(m, rho, delta) * norm + det * _a_bound(m - 1, rho, delta)
            b = g[:, None] * z
            pos = problem.crit(np.sqrt(np.sum(b * b, axis=0)))
            if pos > problem.error:
                return False
            if math.isfinite(amax):
                acc = (k_p * lam + k_d)[:, None] * b
                return float(np.sqrt(np.sum(acc * acc))) <= amax
            return True

        if bound(1):
            return s + 1
        lo, hi = 1, 2
        while not bound(hi):
            lo, hi = hi, hi * 2
            if hi > 2**62:
                return math.inf
        while hi - lo > 1:
            mid = (lo + hi) // 2
            if bound(mid):
                hi = mid
            else:
                lo = mid
        return s + hi

    return certify


def run(problem, *, seed=None, validate_only=False, k_p=K_P, k_d=K_D, accel_max=math.inf,
        leader_velocity=None, waypoints=None, leader_speed=None, leader_path=None):
    """Run the ``double_integrator`` model (module docstring).

    Parameters
    ----------
    k_p : float
        The consensus gain, > 0: the acceleration is ``-k_p (L x)_i``, so in 1/s^2 per unit of
        edge weight (default 1).
    k_d : float
        The damping, 1/s, > 0 (default 2).
    accel_max : float
        A bound on each follower's acceleration, m/s^2 (default ``inf``: none).
    leader_velocity, waypoints, leader_speed, leader_path
        Leaders that move (:mod:`leaderlab.dynamics._motion`).
    """
    motion_opts = dict(leader_velocity=leader_velocity, waypoints=waypoints, leader_speed=leader_speed,
                       leader_path=leader_path)
    params = {"k_p": float(k_p), "k_d": float(k_d), "accel_max": float(accel_max), **motion_params(motion_opts)}
    if validate_only:
        return params
    p = problem
    nf = p.followers.size
    check_memory(8 * nf * nf * 3, "the double integrator's eigendecomposition of L_FF")
    lam, vec = la.eigh(p.l_ff_dense, check_finite=False)
    lam_min = float(lam[0])
    rate = float(np.min(mode_rates(lam, k_p, k_d)))
    own = {"lambda_min": lam_min, "critical_lambda_min": critical_lambda_min(k_p, k_d)}
    motion = leader_motion(p, motion_opts)
    c = k_d / k_p
    mats = _step_matrices(lam, k_p, k_d, p.dt)
    rho = _power_bounds(mats)[0]
    if np.any(rho >= 1.0):
        return dict(
            converged=False, time=math.inf, steps=0, rate=rate, final_state=p.x0.copy(), max_speed=0.0,
            status=DIVERGED, reason=f"the semi-implicit Euler step is unstable (spectral radius "
                                    f"{float(rho.max()):.6g} >= 1 for some mode): lower dt",
            params=params, info={}, observables={**own, "lag_max": None, "lag_mean": None,
                                                 "tracking_time": None, "tracking_error": None})
    certify = certified_step(p, lam, vec, k_p, k_d, accel_max, motion, c)
    out = run_tracking(p, motion, order=SECOND_ORDER, amax=float(accel_max), k_p=float(k_p),
                       k_d=float(k_d), lag_factor=c, certify=certify, rate=rate)
    out["params"] = params
    out["observables"] = {**own, **out["observables"]}
    out["info"]["mode_rates_min"] = rate
    return out
