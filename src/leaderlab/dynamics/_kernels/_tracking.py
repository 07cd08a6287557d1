"""The step loop of runs whose target moves or whose followers have inertia: leaders moved along
given positions every step, followers of first order (``euler``, ``saturated``, with an optional
acceleration bound) or second order (``double_integrator``), the deviation measured against a
target given per step.

One chunk of steps per call (:func:`tracking_steps`); the driver (``dynamics/_tracking.py``)
makes the leaders' positions and the target for each chunk. Rows are summed in column order and
no fast-math flags are set, so with no cap and no bound a first-order step performs exactly the
floating-point operations of the plain loop ``x = x - dt * (L_g @ x); x[leaders] = x_L(t)``.
"""

import numpy as np

from ..._jit import njit
from ._common import criterion_met

__all__ = ["tracking_steps", "FIRST_ORDER", "SECOND_ORDER"]

FIRST_ORDER = 1
SECOND_ORDER = 2


@njit(nogil=True)
def tracking_steps(indptr, indices, data, cur, nxt, vel, followers, leaders, lpos, tgt, s0, stop_from,
                   dt, error, use_norm, order, cap_mode, vmax, amax, k_p, k_d, top, last_fail):
    """At most ``lpos.shape[0]`` steps from the state ``cur`` (n, d) (``nxt`` a buffer of the
    same shape, ``vel`` the followers' velocities (nf, d), updated in place), the step after
    ``cur`` being number ``s0 + 1``; stops after a step ``s >= stop_from`` where the criterion
    holds against ``tgt[q]`` (nf, d) (``q`` the step's index in the chunk).

    First order: ``u = cap(-(L x)_i)`` (``cap_mode`` 0 none, 1 norm, 2 per axis, at ``vmax``),
    then, if ``amax`` is finite, ``u`` moved towards from ``vel`` by at most ``amax dt`` (norm);
    ``x_i += dt u``. Second order: ``a = -k_p (L x)_i - k_d vel_i``, its norm cut to ``amax``;
    ``vel_i += dt a``; ``x_i += dt vel_i`` (semi-implicit Euler). Then the leaders' rows are set
    to ``lpos[q]``.

    ``top`` = [largest squared speed, steps with a bound active (speed cap or acceleration)].
    Returns ``(steps, met, last_fail, odd)``: ``last_fail`` the last step number whose criterion
    failed (the argument's value if none did), ``odd`` whether the last state is in ``nxt``."""
    nf = followers.size
    d = cur.shape[1]
    nl = leaders.size
    sq = np.zeros(d)
    u = np.empty(d)
    vmax2 = vmax * vmax
    dv = amax * dt
    max_speed2 = top[0]
    m = lpos.shape[0]
    steps = 0
    met = False
    odd = False
    while steps < m:
        q = steps
        s = s0 + q + 1
        for k in range(d):
            sq[k] = 0.0
        bound = False
        for r in range(nf):
            i = followers[r]
            for k in range(d):
                u[k] = 0.0
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                w = data[p]
                for k in range(d):
                    u[k] += w * cur[j, k]
            if order == 1:
                s2 = 0.0
                for k in range(d):
                    u[k] = -u[k]
                    s2 += u[k] * u[k]
                if cap_mode == 1 and s2 > vmax2:
                    f = vmax / np.sqrt(s2)
                    s2 = 0.0
                    for k in range(d):
                        u[k] = u[k] * f
                        s2 += u[k] * u[k]
                    bound = True
                elif cap_mode == 2:
                    s2 = 0.0
                    for k in range(d):
                        c = min(max(u[k], -vmax), vmax)
                        if c != u[k]:
                            bound = True
                        u[k] = c
                        s2 += u[k] * u[k]
                if dv < np.inf:
                    g2 = 0.0
                    for k in range(d):
                        g = u[k] - vel[r, k]
                        g2 += g * g
                    if g2 > dv * dv:
                        f = dv / np.sqrt(g2)
                        s2 = 0.0
                        for k in range(d):
                            u[k] = vel[r, k] + (u[k] - vel[r, k]) * f
                            s2 += u[k] * u[k]
                        bound = True
                    for k in range(d):
                        vel[r, k] = u[k]
            else:
                a2 = 0.0
                for k in range(d):
                    u[k] = -k_p * u[k] - k_d * vel[r, k]
                    a2 += u[k] * u[k]
                if a2 > amax * amax:
                    f = amax / np.sqrt(a2)
                    for k in range(d):
                        u[k] = u[k] * f
                    bound = True
                s2 = 0.0
                for k in range(d):
                    vel[r, k] = vel[r, k] + dt * u[k]
                    u[k] = vel[r, k]
                    s2 += u[k] * u[k]
            if s2 > max_speed2:
                max_speed2 = s2
            for k in range(d):
                y = cur[i, k] + dt * u[k]
                nxt[i, k] = y
                e = y - tgt[q, r, k]
                sq[k] += e * e
        for r in range(nl):
            i = leaders[r]
            for k in range(d):
                nxt[i, k] = lpos[q, r, k]
        if bound:
            top[1] += 1.0
        tmp = cur
        cur = nxt
        nxt = tmp
        odd = not odd
        steps += 1
        met = criterion_met(sq, error, use_norm)
        if not met:
            last_fail = s
        elif s >= stop_from:
            break
    top[0] = max_speed2
    return steps, met, last_fail, odd
