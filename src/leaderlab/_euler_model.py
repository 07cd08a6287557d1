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
limit. What remains is the loop's own rounding. Its worst kind is stagnation: near the limit a
coordinate moves by ``dt lambda |e_i|`` per step, a few ulps when ``dt lambda_min`` is small,
and the rounding of every such increment biases the decay; the loop's error then drifts from
the exact one, by up to about ``1e-4 u |x| sqrt(nf) / (dt lambda_min)^2`` in our measurements.
When the threshold lies within ``u |x| max(16, 5e-4 sqrt(nf) / (dt lambda_min)^2)`` of the
modelled error at the stopping step or the step before, the closed form cannot decide and the
compiled loop
(the plain loop's floating-point operations) is run instead. Either way the step count is the
plain loop's; ``info["counted_by"]`` says which way it was found.
"""

import numpy as np
import scipy.linalg as la

from ._dynamics_kernels import CAP_NONE
from ._simulate import not_converged_reason

__all__ = ["run", "CLOSED_FORM_MAX", "TAU_FACTOR"]

# Above this many followers the O(nf^3) eigendecomposition costs more than stepping.
CLOSED_FORM_MAX = 2000
# Half-width of the undecidable band around the threshold: u max|x| times
# max(TAU_FLOOR, TAU_FACTOR sqrt(nf) / (dt lambda_min)^2). Over 32 networks (n 10..100, dt 1e-4
# to 2e-3, weights up to 1, 5, 50) the plain loop's deviation from the refined model at the
# stopping step was at most 1.8 u max|x| when dt lambda_min > 0.01, and at most
# 9e-5 u max|x| sqrt(nf) / (dt lambda_min)^2 below: the band is 5x the worst seen
# (tests/test_dynamics.py::test_euler_band_covers_loop_rounding, marked slow, re-measures it).
TAU_FLOOR = 16.0
TAU_FACTOR = 5e-4
_U = np.finfo(np.float64).eps / 2


def run(problem, *, seed=None, validate_only=False, method="auto"):
    """Run the ``euler`` model (see the module docstring).

    Options
    -------
    method : {"auto", "closed-form", "loop"}
        "auto": closed form when it can decide and the followers number at most
        ``CLOSED_FORM_MAX`` and no trajectory is asked for; else the compiled loop.
        "loop" always steps. "closed-form" never falls back (its count may then differ
        from the loop's by a step near the threshold; for studies of that effect).
    """
    if method not in ("auto", "closed-form", "loop"):
        from ._errors import LeaderlabError

        raise LeaderlabError(f"method == {method!r}, must be one of auto, closed-form, loop")
    params = {"method": method}
    if validate_only:
        return params
    nf = problem.followers.size
    dt = problem.dt
    # Gershgorin: |lambda| <= max row sum of |L_FF|, enough to skip the eigensolve for stability.
    lam_max_bound = float(np.max(np.abs(problem.l_ff).sum(axis=1)))
    dense = problem.l_ff.toarray() if nf <= CLOSED_FORM_MAX else None
    info = {}
    closed = None
    if method != "loop" and nf <= CLOSED_FORM_MAX:
        lam, vec = la.eigh(dense, check_finite=False)
        rate = float(lam[0])
        if dt * lam[-1] >= 2.0:
            return _unstable(problem, rate, float(lam[-1]), params)
        if problem.record_every is None:
            closed = _closed_form(problem, dense, lam, vec)
            info.update(closed["info"])
    else:
        from ._convergence_rate import convergence_rate

        rate = convergence_rate(problem.net, problem.leaders)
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
            rate=rate, final_state=final, max_speed=closed["max_speed"],
            reason=None if converged else not_converged_reason(problem),
            info=dict(info, counted_by="closed form"), params=params,
        )
    out = _loop(problem)
    out.update(rate=rate, params=params)
    out["info"] = dict(info, counted_by="compiled loop")
    return out


def _lambda_max_sparse(l_ff):
    import scipy.sparse.linalg as spla

    v0 = np.random.default_rng(0).standard_normal(l_ff.shape[0])
    return float(spla.eigsh(l_ff, k=1, which="LA", v0=v0, return_eigenvectors=False)[0])


def _unstable(problem, rate, lam_max, params):
    return dict(
        converged=False, time=float("inf"), steps=0, rate=rate, final_state=problem.x0.copy(),
        max_speed=0.0,
        reason=f"explicit Euler is unstable: dt * lambda_max(L_FF) = {problem.dt * lam_max:.6g}"
               " >= 2, the iteration diverges (lower dt)",
        params=params, info={},
    )


def _loop(problem):
    from ._saturated_model import step_linear

    steps, met, vmax, state, traj, tsteps = step_linear(problem, CAP_NONE, np.inf)
    return dict(
        converged=bool(met), time=steps * problem.dt if met else float("inf"), steps=int(steps),
        final_state=state.copy(), max_speed=float(vmax),
        reason=None if met else not_converged_reason(problem),
        trajectory=traj, trajectory_steps=tsteps,
    )


def refined_limit_offset(problem, lam, vec):
    """``delta = x* - target``: the rounding of the computed limit, from one refinement step
    with the residual ``W_FL x_L - L_FF target`` in extended precision."""
    from ._convergence_rate import _dense_laplacian

    full = _dense_laplacian(problem.net)
    f, ld = problem.followers, problem.leaders
    lq = full[np.ix_(f, f)].astype(np.longdouble)
    lfl = full[np.ix_(f, ld)].astype(np.longdouble)
    xl = problem.x0[ld].astype(np.longdouble)
    resid = (-(lfl @ xl) - lq @ problem.target.astype(np.longdouble)).astype(np.float64)
    return vec @ ((vec.T @ resid) / lam[:, None])


def _closed_form(problem, dense, lam, vec):
    dt, error = problem.dt, problem.error
    mu = 1.0 - dt * lam
    delta = refined_limit_offset(problem, lam, vec)
    e0 = (problem.x0[problem.followers] - problem.target) - delta
    c = vec.T @ e0                      # modal coefficients about the refined limit
    g = vec.T @ delta                   # the limit's rounding, in the same basis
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
    xscale = float(np.max(np.abs(problem.x0)))
    tau = _U * max(xscale, float(np.max(np.abs(problem.target)))) * max(
        TAU_FLOOR, TAU_FACTOR * np.sqrt(lam.size) / (dt * float(lam[0])) ** 2)
    smax = problem.max_steps

    def holds(s):
        return crit(model_norms(s)) <= error

    if holds(0):
        s = 0
    else:
        lo, hi = 0, 1
        while hi < smax and not holds(hi):
            lo, hi = hi, min(2 * hi, smax)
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
    info = {"closed_form_band": tau + gnorm}
    if s is None:
        # Certain only if even the most favourable rounding leaves the error above the bound.
        decided = float(crit(model_norms(smax))) - gnorm - tau > error
        return dict(decided=decided, steps=smax, converged=False,
                    final=problem.target + delta + vec @ (np.power(mu, smax)[:, None] * c),
                    max_speed=_max_speed(lam, vec, mu, c, smax), info=info)
    at = float(crit(loop_norms(s)))
    # The loop must not stop before s: at s - 1 by the modelled error itself, earlier by the
    # monotone part (the rounding offset g can shift the error by at most gnorm).
    before = float(crit(loop_norms(s - 1))) if s > 0 else np.inf
    earlier = float(crit(model_norms(s - 2))) - gnorm if s > 1 else np.inf
    decided = at <= error - tau and min(before, earlier) > error + tau
    final = problem.target + delta + vec @ (np.power(mu, s)[:, None] * c)
    return dict(decided=decided, steps=int(s), converged=True, final=final,
                max_speed=_max_speed(lam, vec, mu, c, s), info=info)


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
    s0, block = 0, 1
    while s0 < steps:
        s = np.arange(s0, min(s0 + block, steps))
        pw = np.power(mu[None, :], s[:, None])               # (b, nf)
        vel = np.matmul(vec, pw[:, :, None] * lc[None])       # (b, nf, d)
        best = max(best, float(np.sqrt(np.max(np.sum(vel * vel, axis=2)))))
        s0 = int(s[-1]) + 1
        if s0 >= steps or np.sqrt(np.exp(s0 * log_mu2) @ lc2) <= best:
            break
        block = min(2 * block, 256)
    return best
