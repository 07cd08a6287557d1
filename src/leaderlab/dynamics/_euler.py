"""The ``euler`` model: the paper's experiment without physical limits, ``x <- x - dt L x``.

The number of steps is found in closed form from the eigendecomposition
``L_FF = V diag(lambda) V^T``: with ``mu = 1 - dt lambda`` the followers' error after ``s``
steps is ``e(s) = V diag(mu^s) V^T e(0)``, so along every axis

    ||e_j(s)||^2 = sum_i mu_i^(2 s) c_ij^2,    c = V^T e(0),

which is non-increasing in ``s`` when every ``|mu_i| <= 1``, i.e. ``dt lambda_max < 2`` (for
``1 < dt lambda < 2`` the mode alternates in sign but its magnitude still shrinks). The first
step where the criterion holds is then found by exponential and binary search on ``s``.

The result must be the step count of the plain loop, which runs in floating point. The loop
converges to its own fixed point, not to the computed limit state: the two differ by about the
limit solve's rounding, ``u |x| lambda_max / lambda_min``, a noticeable fraction of one step's
decrease at the threshold. The closed form therefore models the loop's error as
``delta + V diag(mu^s) c``, with ``delta`` the rounding of the computed limit (one step of
iterative refinement with an extended-precision residual) and ``c`` taken about the refined
limit. What remains is the loop's own rounding, which no closed form can know: every step
rounds every coordinate by up to half an ulp, and those roundings decay with the modes, so the
loop's error wanders from the model by a random walk of about ``u |x| F``,
``F = sqrt(sum_i 1 / (1 - mu_i^2))``, with heavy tails (runs of coherent rounding). Where the
last steps' increments are only a few ulps, or ``dt lambda_min`` is small, rounding stagnates
and the drift is far larger. The closed form therefore decides only inside the regime where
this drift was measured (``band_halfwidth``: 4,201 runs, ``benchmarks/calibrate_euler_band.py``)
and only when the threshold lies outside ``TAU_MARGIN`` times the worst drift seen there, on
both sides of the stopping step. Otherwise the compiled loop (the plain loop's floating-point
operations) is run. Either way the step count is the
plain loop's; ``info["counted_by"]`` says which way it was found.

Leaders that move (``leader_velocity``, ``waypoints`` with ``leader_speed``, ``leader_path``;
:mod:`._motion`) are stepped by the plain loop with the leaders moved every step (compiled,
``_kernels/_tracking.py``), bit for bit that loop; the time is Definition 1 against the tracking
target (the first entry: the deviation from it obeys the static iteration).

Changing links (``link_radius``, ``hysteresis``, ``relink_every``, ``link_seed``; :mod:`._links`) run
the relinking loop (``_kernels/_relink.py``). They are refused, before any work, together with
moving leaders or a formation (one ``LeaderlabError`` line naming both options): neither loop does both yet,
and neither option is ignored.
"""

import numpy as np
import scipy.linalg as la

from .._declare import DIVERGED, Options
from ..spectral._convergence_rate import convergence_rate
from ._kernels._linear import CAP_NONE
from ._links import (LINK_OBSERVABLES, LINK_OPTIONS, check_links, formation_refused, link_params, run_moving,
                     with_unmeasured)
from ._motion import MOTION_OBSERVABLES, MOTION_OPTIONS, check_motion, leader_motion, motion_params
from ._stepping import LinearSteps, outcome, run_linear
from ._tracking import no_motion_observables, run_tracking, without_motion

__all__ = ["run", "plan", "OPTIONS", "CLOSED_FORM_MAX", "band_halfwidth", "OBSERVABLES", "formation_refused"]

#: The model's options (see :func:`run`): the leaders' motion (:mod:`._motion`) and changing
#: links (:mod:`._links`).
OPTIONS = {"method": [Options(("auto", "closed-form", "loop"))], **MOTION_OPTIONS, **LINK_OPTIONS}
#: What the model measures beyond every result's core: the lag behind moving leaders, and with
#: changing links, the links' (each None when not measured).
OBSERVABLES = MOTION_OBSERVABLES + LINK_OBSERVABLES


def check_options(options, *, n, dt=None, max_steps=None):
    check_motion(options)
    check_links(options)

# Above this many followers the O(nf^3) eigendecomposition costs more than stepping.
CLOSED_FORM_MAX = 2000
# Where and how far the float loop's criterion value strays from the refined model (see the
# module docstring), in units of u max|x|. Measured by benchmarks/calibrate_euler_band.py on its
# default 5,300 runs (4,201 converged; half in the paper's setting, the rest n = 10..100,
# dt = 1e-4..2e-3, weights up to 1, 5 or 50, errors 1e-12..1e-8, k = 1..5). Inside the regime
# dt lambda_min >= RANDOM_REGIME and iota >= IOTA_MIN (3,197 runs) the drift was at most
# 2.52 F and at most 1.61e-3 S (99% of runs: below 1.1 F); outside it, rounding stagnates and the
# drift reached 190 F, so the closed form decides nothing there. The band is TAU_MARGIN times
# the worst seen. tests/test_dynamics.py::test_euler_band_covers_loop_rounding (marked slow)
# re-measures runs the calibration never saw.
RANDOM_REGIME = 1e-3
IOTA_MIN = 100.0
SEEN_F = 2.6
SEEN_S = 1.7e-3
TAU_MARGIN = 5.0
_U = np.finfo(np.float64).eps / 2


def run(problem, *, seed=None, validate_only=False, method="auto", leader_velocity=None,
        waypoints=None, leader_speed=None, leader_path=None, link_radius=None, hysteresis=0.0,
        relink_every=1, link_seed=None):
    """Run the ``euler`` model (see the module docstring).

    Parameters
    ----------
    method : {"auto", "closed-form", "loop"}
        "auto": closed form when it can decide and the followers number at most
        ``CLOSED_FORM_MAX`` and no trajectory is asked for; else the compiled loop.
        "loop" always steps. "closed-form" never falls back (its count may then differ
        from the loop's by a step near the threshold; for studies of that effect).
    leader_velocity, waypoints, leader_speed, leader_path
        Leaders that move (:mod:`leaderlab.dynamics._motion`): a common velocity (vx, vy) in
        m/s, waypoints per leader with their speed, or a callable ``t -> (k, d)`` positions. The
        run is then the plain loop with the leaders moved every step (compiled,
        ``dynamics/_kernels/_tracking.py``), its time Definition 1 against the tracking target.
    link_radius, hysteresis, relink_every, link_seed
        Changing links (:mod:`leaderlab.dynamics._links`, which documents each): the range in m
        (None, the default: the network stays fixed), the hysteresis in m (0), the steps between
        relinks (1) and the key of new pairs' weights (None: a digest of the network). Refused
        with moving leaders or a formation.
    """
    motion = dict(leader_velocity=leader_velocity, waypoints=waypoints, leader_speed=leader_speed,
                  leader_path=leader_path)
    links = link_params(link_radius, hysteresis, relink_every, link_seed)
    params = {**_params(method, motion), **links}
    if validate_only:
        return params
    out = plan(problem, seed=seed, method=method, **motion, **links)
    return run_linear(problem, out) if isinstance(out, LinearSteps) else out


def _params(method, motion=None):
    return {"method": method, **motion_params(motion or {})}


def plan(problem, *, seed=None, method="auto", leader_velocity=None, waypoints=None, leader_speed=None,
         leader_path=None, link_radius=None, hysteresis=0.0, relink_every=1, link_seed=None):
    """What :func:`run` computes, except that when the compiled loop must count the steps, a
    :class:`LinearSteps` request is returned for the caller to step."""
    motion = dict(leader_velocity=leader_velocity, waypoints=waypoints, leader_speed=leader_speed,
                  leader_path=leader_path)
    links = link_params(link_radius, hysteresis, relink_every, link_seed)
    check_links({**motion, **links})
    if link_radius is not None:
        def static():
            out = _plan(problem, method=method, links=links)
            return run_linear(problem, out) if isinstance(out, LinearSteps) else out

        out = run_moving(problem, static=static, mode=CAP_NONE, v_max=np.inf, check_stability=True, **links)
        out["params"] = {**_params(method), **links}
        return without_motion(out)
    moving = leader_motion(problem, motion)
    if moving is not None:
        return with_unmeasured(_moving(problem, moving, {**_params(method, motion), **links}))
    return with_unmeasured(without_motion(_plan(problem, method=method, links=links)))


def _moving(problem, motion, params):
    """A run with moving leaders: the plain loop with the leaders moved (``_tracking``)."""
    rate = convergence_rate(problem.net, problem.leaders)
    bound = float(np.max(np.abs(problem.l_ff).sum(axis=1)))  # Gershgorin
    if problem.dt * bound >= 2.0:
        lam_max = _lambda_max_sparse(problem.l_ff) if problem.followers.size > 1 else bound
        if problem.dt * lam_max >= 2.0:
            out = _unstable(problem, rate, lam_max, params)
            out["observables"] = no_motion_observables()
            return out
    out = run_tracking(problem, motion, order=1, rate=rate)
    out["params"] = params
    out["info"]["counted_by"] = "tracking loop"
    return out


def _plan(problem, *, method, links):
    params = {**_params(method), **links}
    nf = problem.followers.size
    dt = problem.dt
    dense = problem.l_ff_dense if nf <= CLOSED_FORM_MAX else None
    info = {}
    closed = None
    if method != "loop" and dense is not None:
        # The divide-and-conquer driver: 1.5x faster than the default at n = 100.
        lam, vec = la.eigh(dense, check_finite=False, driver="evd")
        rate = float(lam[0])
        if dt * lam[-1] >= 2.0:
            return _unstable(problem, rate, float(lam[-1]), params)
        if problem.record_every is None:
            closed = _closed_form(problem, lam, vec)
            info.update(closed["info"])
    else:
        rate = convergence_rate(problem.net, problem.leaders)
        # Gershgorin: |lambda| <= max row sum of |L_FF|, enough to skip the eigensolve for
        # stability.
        lam_max_bound = float(np.max(np.abs(dense if dense is not None else problem.l_ff).sum(axis=1)))
        if dt * lam_max_bound >= 2.0:
            lam_max = (float(la.eigh(dense, eigvals_only=True, subset_by_index=[nf - 1, nf - 1])[0])
                       if dense is not None else _lambda_max_sparse(problem.l_ff))
            if dt * lam_max >= 2.0:
                return _unstable(problem, rate, lam_max, params)
    if closed is not None and (closed["decided"] or method == "closed-form"):
        s = closed["steps"]
        converged = closed["converged"]
        final = problem.x0.copy()
        final[problem.followers] = closed["final"]
        return dict(
            converged=converged, time=s * dt if converged else float("inf"), steps=s,
            rate=rate, final_state=final, max_speed=closed["max_speed"], **outcome(problem, converged),
            info=dict(info, counted_by="closed form"), params=params,
        )

    def finish(*stepped):
        out = _loop_result(problem, *stepped)
        out.update(rate=rate, params=params)
        out["info"] = dict(info, counted_by="compiled loop")
        return out

    return LinearSteps(CAP_NONE, np.inf, finish)


def _lambda_max_sparse(l_ff):
    import scipy.sparse.linalg as spla

    v0 = np.random.default_rng(0).standard_normal(l_ff.shape[0])
    return float(spla.eigsh(l_ff, k=1, which="LA", v0=v0, return_eigenvectors=False)[0])


def _unstable(problem, rate, lam_max, params):
    return dict(
        converged=False, time=float("inf"), steps=0, rate=rate, final_state=problem.x0.copy(),
        max_speed=0.0, status=DIVERGED,
        reason=f"explicit Euler is unstable: dt * lambda_max(L_FF) = {problem.dt * lam_max:.6g}"
               " >= 2, the iteration diverges (lower dt)",
        params=params, info={},
    )


def _loop_result(problem, steps, met, vmax, state, traj, tsteps):
    return dict(
        converged=bool(met), time=steps * problem.dt if met else float("inf"), steps=int(steps),
        final_state=state.copy(), max_speed=float(vmax), **outcome(problem, met),
        trajectory=traj, trajectory_steps=tsteps,
    )


def refined_limit_offset(problem, lam, vec):
    """``delta = x* - target``: the rounding of the computed limit, from one refinement step
    with the residual ``W_FL x_L - L_FF target`` in extended precision."""
    # The residual is -(L y)_F with y the leaders' states and the followers' computed limit:
    # summed over the grounded rows' nonzeros only, in long double.
    y = problem.x0.astype(np.longdouble)
    y[problem.followers] = problem.target
    f = problem.followers
    starts = problem.indptr[f]
    ends = problem.indptr[f + 1]
    nonempty = ends > starts
    terms = problem.data.astype(np.longdouble)[:, None] * y[problem.indices]
    sums = np.zeros((f.size, y.shape[1]), dtype=np.longdouble)
    if nonempty.any():
        # reduceat sums terms[starts[r]:starts[r + 1]]: the follower rows are contiguous in the
        # grounded CSR arrays (the leaders' rows are empty), so each segment is one row.
        sums[nonempty] = np.add.reduceat(terms, starts[nonempty], axis=0)
    resid = (-sums).astype(np.float64)
    return vec @ ((vec.T @ resid) / lam[:, None])


def band_halfwidth(lam, dt, xscale, error):
    """Half-width (in the units of ``xscale``) of the band around the threshold within which
    the closed form cannot tell the float loop's stopping step, or None outside the regime
    where the loop's rounding was calibrated (the loop must then run).

    ``F = sqrt(sum_i 1 / (1 - mu_i^2))`` is the size of a random walk of one rounding per step
    decaying by ``mu_i`` in mode i; ``S = sqrt(nf) / (dt lambda_min)^2`` the coherent
    (stagnating) drift; ``iota = dt lambda_min error / (sqrt(nf) u max|x|)`` the last steps'
    increments in rounding units.
    """
    dl = dt * lam
    nf = lam.size
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        # a huge error or coincident states (xscale 0) give iota = inf: far inside the regime
        iota = float(dl[0]) * error / (np.sqrt(nf) * _U * xscale)
    if dl[0] < RANDOM_REGIME or iota < IOTA_MIN:
        return None
    f = float(np.sqrt(np.sum(1.0 / (dl * (2.0 - dl)))))
    stag = float(np.sqrt(nf) / dl[0] ** 2)
    return _U * xscale * TAU_MARGIN * min(SEEN_F * f, SEEN_S * stag)


def modal_model(problem, lam, vec):
    """The closed form's model of the float loop: ``(mu, delta, c, g)``, its error after ``s``
    steps being ``g + diag(mu^s) c`` in the eigenbasis, with ``delta`` the computed limit's
    rounding (:func:`refined_limit_offset`), ``c`` the initial error about the refined limit and
    ``g = V^T delta``."""
    mu = 1.0 - problem.dt * lam
    delta = refined_limit_offset(problem, lam, vec)
    c = vec.T @ ((problem.x0[problem.followers] - problem.target) - delta)
    g = vec.T @ delta
    return mu, delta, c, g


def _closed_form(problem, lam, vec):
    dt, error = problem.dt, problem.error
    mu, delta, c, g = modal_model(problem, lam, vec)
    c2 = c * c
    with np.errstate(divide="ignore"):
        log_mu2 = 2.0 * np.log(np.abs(mu))

    def decay(s):
        # mu^(2s) without overflow; mu == 0 modes vanish after the first step.
        if s == 0:
            return np.ones_like(mu)
        return np.exp(s * log_mu2)

    def model_norms(s):
        """Per-axis norms of the monotone part ||diag(mu^s) c_j||."""
        return np.sqrt(decay(s) @ c2)

    def loop_norms(s):
        """Per-axis norms of the modelled loop error g + diag(mu^s) c."""
        p = np.power(mu, s)[:, None] * c
        return np.sqrt(np.sum((g + p) ** 2, axis=0))

    crit = problem.crit
    gnorm = float(crit(np.sqrt(np.sum(g * g, axis=0))))
    xscale = max(float(np.max(np.abs(problem.x0))), float(np.max(np.abs(problem.target))))
    tau = band_halfwidth(lam, dt, xscale, error)
    smax = problem.max_steps

    def holds(s):
        return crit(model_norms(s)) <= error

    if holds(0):
        s = 0
    else:
        lo, hi = _search_bracket(mu, c, error, crit, smax, holds)
        if not holds(hi):
            s = None
        else:
            while hi - lo > 1:
                mid = (lo + hi) // 2
                if holds(mid):
                    hi = mid
                else:
                    lo = mid
            s = hi
    info = {"closed_form_band": float("inf") if tau is None else tau}
    if tau is None:
        tau = np.inf  # outside the calibrated regime nothing is decided here
    if s is None:
        # Certain only if even the worst-case rounding leaves the error above the bound.
        decided = float(crit(model_norms(smax))) - gnorm - _worst_rounding(problem, mu, xscale) > error
        return dict(decided=decided, steps=smax, converged=False,
                    final=problem.target + delta + vec @ (np.power(mu, smax)[:, None] * c),
                    max_speed=_max_speed(lam, vec, mu, c, smax), info=info)
    # The loop's modelled error includes the limit's rounding g, which can move the crossing
    # by a step from the monotone part's.
    # (g is far smaller than one step's decrease at any threshold the closed form can decide;
    # a few moves at most, else the band check below fails and the loop decides.)
    at = float(crit(loop_norms(s)))
    for _ in range(8):
        if at <= error or s >= smax:
            break
        s += 1
        at = float(crit(loop_norms(s)))
    for _ in range(8):
        if s == 0 or float(crit(loop_norms(s - 1))) > error:
            break
        s -= 1
        at = float(crit(loop_norms(s)))
    # The loop must not stop before s: at s - 1 by the modelled error itself, earlier by the
    # monotone part (the rounding offset g can shift the error by at most gnorm).
    before = float(crit(loop_norms(s - 1))) if s > 0 else np.inf
    earlier = float(crit(model_norms(s - 2))) - gnorm if s > 1 else np.inf
    decided = at <= error - tau and min(before, earlier) > error + tau
    # How far the threshold lies from the modelled error on either side of the stopping step.
    info["closed_form_margin"] = min(error - at, min(before, earlier) - error)
    final = problem.target + delta + vec @ (np.power(mu, s)[:, None] * c)
    return dict(decided=decided, steps=int(s), converged=True, final=final,
                max_speed=_max_speed(lam, vec, mu, c, s), info=info)


def _worst_rounding(problem, mu, xscale):
    """A worst-case bound on how far the float loop's error can stray from the exact iteration.

    One step ``x_i <- x_i - dt (L x)_i`` rounds by at most ``u |x_i| + u dt |(L x)_i| +
    dt gamma_m sum_j |L_ij| |x_j|`` (``m`` terms in the row), at most
    ``u X (1 + 2 dt L_ii (m + 2))`` while every coordinate stays within ``X`` of the origin,
    which holds when ``dt L_ii <= 1`` (each step is then a convex combination). The roundings
    decay by at most ``max|mu|`` per step, so their sum is at most ``||rho|| / (1 - max|mu|)``.
    Infinite when the premise fails.
    """
    f = problem.followers
    diag = problem.net.laplacian.diagonal()[f]
    m = (problem.indptr[f + 1] - problem.indptr[f]).astype(float)
    a = float(np.max(np.abs(mu)))
    if problem.dt * diag.max() > 1.0 or a >= 1.0:
        return np.inf
    rho = _U * xscale * (1.0 + 2.0 * problem.dt * diag * (m + 2.0)) * 1.01
    return float(np.sqrt(np.sum(rho * rho)) / (1.0 - a))


def _search_bracket(mu, c, error, crit, smax, holds):
    """``(lo, hi)`` with ``holds(lo)`` false and ``hi`` the first step where it holds, if any
    at or before ``smax``.

    The error norms are squeezed between the slowest mode alone and every mode decaying at the
    largest ``|mu|``: ``|mu_1|^s crit(|c_1|) <= crit(norms(s)) <= max|mu|^s crit(||c||)``
    (``crit`` is monotone and homogeneous), which brackets the step to within a few hundred;
    the doubling search from 0 is the fallback if rounding puts a bound on the wrong side.
    """
    a = np.abs(mu)
    m1, mmax = float(a[0]), float(a.max())
    lo_c = float(crit(np.abs(c[0])))
    hi_c = float(crit(np.sqrt(np.sum(c * c, axis=0))))
    lo, hi = 0, 1
    if 0.0 < m1 < 1.0 and mmax < 1.0 and lo_c > 0.0 and error > 0.0:
        s_lo = int(np.floor(np.log(error / lo_c) / np.log(m1))) - 1 if lo_c > error else 0
        s_hi = int(np.ceil(np.log(error / hi_c) / np.log(mmax))) + 1 if hi_c > error else 1
        s_lo = min(max(s_lo, 0), smax)
        s_hi = min(max(s_hi, s_lo + 1), smax)
        if (s_lo == 0 or not holds(s_lo)) and holds(s_hi):
            return s_lo, s_hi
    while hi < smax and not holds(hi):
        lo, hi = hi, min(2 * hi, smax)
    return lo, hi


def _max_speed(lam, vec, mu, c, steps):
    """Largest follower speed over the steps 0..steps-1: exact on a prefix of steps, the rest
    bounded by the non-increasing Frobenius norm ``||diag(lambda mu^s) c||`` of all speeds."""
    if steps == 0:
        return 0.0
    lc = lam[:, None] * c
    lc2 = np.sum(lc * lc, axis=1)
    with np.errstate(divide="ignore"):
        log_mu2 = 2.0 * np.log(np.abs(mu))
    best = 0.0
    nf, d = c.shape
    s0, block = 0, 32
    while s0 < steps:
        s = np.arange(s0, min(s0 + block, steps))
        pw = np.power(mu[None, :], s[:, None])               # (b, nf)
        # One product for the whole block: (nf, nf) @ (nf, d b), axes last so sums are contiguous.
        modal = (lc[:, :, None] * pw.T[:, None, :]).reshape(nf, d * s.size)
        vel = (vec @ modal).reshape(nf, d, s.size)
        sq = vel[:, 0] * vel[:, 0]
        for j in range(1, d):
            sq += vel[:, j] * vel[:, j]
        best = max(best, float(np.sqrt(sq.max())))
        s0 = int(s[-1]) + 1
        if s0 >= steps or np.sqrt(np.exp(s0 * log_mu2) @ lc2) <= best:
            break
        block = min(2 * block, 256)
    return best
