"""The linear step loops of ``euler`` and ``saturated``: explicit Euler steps
``x_i <- x_i + dt * cap(-(L x)_i)`` for the followers, for one run (:func:`linear_loop`) or in
recorded chunks (:func:`linear_record`).

The planar case (d == 2, the paper's) is a family of the planar skeleton (``_common``): the
followers' rows compacted and summed four at a time, every row still in its own column order and
the stepping in follower order, so the results are bit-for-bit those of the loop for any d
(:func:`_linear_steps`), which performs the floating-point operations of the plain loop
``x = x - dt * (L_g @ x)`` with the cap disabled.
"""

from typing import NamedTuple

import numpy as np

from ..._jit import njit
from ._common import (criterion_met, initial_met, planar_record, planar_steps, planar_workspace,
                      register_family, store_point)

__all__ = ["linear_loop", "linear_record", "CAP_NONE", "CAP_NORM", "CAP_PER_AXIS"]

CAP_NONE = 0
CAP_NORM = 1
CAP_PER_AXIS = 2


class LinearStep(NamedTuple):
    """The linear family's step: its parameters, and ``top = [largest squared speed]``."""

    dt: float
    cap_mode: int
    vmax: float
    vmax2: float
    top: np.ndarray


@njit(nogil=True)
def _cap2(a0, a1, cap_mode, vmax, vmax2):
    u0 = -a0
    u1 = -a1
    s2 = u0 * u0 + u1 * u1
    if cap_mode == CAP_NORM:
        if s2 > vmax2:
            f = vmax / np.sqrt(s2)
            u0 = u0 * f
            u1 = u1 * f
            s2 = u0 * u0 + u1 * u1
    elif cap_mode == CAP_PER_AXIS:
        u0 = min(max(u0, -vmax), vmax)
        u1 = min(max(u1, -vmax), vmax)
        s2 = u0 * u0 + u1 * u1
    return u0, u1, s2


def _advance(step, ws, cur, nxt, tgt):
    # Cap, step and accumulate the deviations, in follower order.
    fo, sa, sb, dt = ws.fo, ws.sa, ws.sb, step.dt
    one = np.uint64(1)
    max_speed2 = step.top[0]
    sq0 = 0.0
    sq1 = 0.0
    for r in range(fo.size):
        u0, u1, s2 = _cap2(sa[r], sb[r], step.cap_mode, step.vmax, step.vmax2)
        if s2 > max_speed2:
            max_speed2 = s2
        i = fo[r]
        sq0, sq1 = store_point(nxt, i, cur[i] + dt * u0, cur[i + one] + dt * u1, tgt, r, sq0, sq1)
    step.top[0] = max_speed2
    return sq0, sq1


def _record(step, recs, k, cur):
    recs[0][k] = cur


register_family(LinearStep, _advance, _record)


@njit(nogil=True)
def _linear_steps(indptr, indices, data, x, buf, followers, target, dt, n_steps, error, use_norm,
                  cap_mode, vmax):
    """The loop for any d, on the (n, d) states: the planar family's operations written per
    coordinate. Returns ``(steps, met, max_speed2, x_final)``."""
    nf = followers.size
    d = x.shape[1]
    sq = np.zeros(d)
    cur = x
    nxt = buf
    vmax2 = vmax * vmax
    max_speed2 = 0.0
    steps = 0
    met = False
    u = np.empty(d)
    while steps < n_steps:
        for k in range(d):
            sq[k] = 0.0
        for r in range(nf):
            i = followers[r]
            for k in range(d):
                u[k] = 0.0
            for p in range(indptr[i], indptr[i + 1]):
                j = indices[p]
                w = data[p]
                for k in range(d):
                    u[k] += w * cur[j, k]
            s2 = 0.0
            for k in range(d):
                u[k] = -u[k]
                s2 += u[k] * u[k]
            if cap_mode == CAP_NORM and s2 > vmax2:
                f = vmax / np.sqrt(s2)
                s2 = 0.0
                for k in range(d):
                    u[k] = u[k] * f
                    s2 += u[k] * u[k]
            elif cap_mode == CAP_PER_AXIS:
                s2 = 0.0
                for k in range(d):
                    u[k] = min(max(u[k], -vmax), vmax)
                    s2 += u[k] * u[k]
            if s2 > max_speed2:
                max_speed2 = s2
            for k in range(d):
                y = cur[i, k] + dt * u[k]
                nxt[i, k] = y
                e = y - target[r, k]
                sq[k] += e * e
        tmp = cur
        cur = nxt
        nxt = tmp
        steps += 1
        met = criterion_met(sq, error, use_norm)
        if met:
            break
    return steps, met, max_speed2, cur


@njit(nogil=True)
def _planar_start(indptr, indices, data, followers, dt, cap_mode, vmax):
    return planar_workspace(indptr, indices, data, followers), LinearStep(
        dt, cap_mode, vmax, vmax * vmax, np.zeros(1))


@njit(nogil=True)
def linear_loop(indptr, indices, data, x, buf, followers, target, dt, error, use_norm, n_steps,
                cap_mode, vmax):
    """Explicit Euler steps ``x_i <- x_i + dt * cap(-(L x)_i)`` for the followers, at most
    ``n_steps``, until the criterion holds (checked before the first step and after every step).

    Returns ``(steps_done, met, max_speed, x_final)``: ``x_final`` is whichever of ``x`` and
    ``buf`` holds the last state, ``max_speed`` the largest follower speed (2-norm of the applied
    velocity) over the steps taken.
    """
    if initial_met(x, followers, target, error, use_norm):
        return 0, True, 0.0, x
    # Leaders' rows are constant: copy them once into the second buffer.
    buf[:, :] = x
    if x.shape[1] != 2:
        steps, met, max_speed2, cur = _linear_steps(indptr, indices, data, x, buf, followers,
                                                    target, dt, n_steps, error, use_norm,
                                                    cap_mode, vmax)
        return steps, met, np.sqrt(max_speed2), cur
    ws, step = _planar_start(indptr, indices, data, followers, dt, cap_mode, vmax)
    steps, met, odd = planar_steps(step, ws, x.reshape(x.size), buf.reshape(buf.size),
                                   target.reshape(target.size), error, use_norm, n_steps)
    return steps, met, np.sqrt(step.top[0]), buf if odd else x


@njit(nogil=True)
def linear_record(indptr, indices, data, x, buf, followers, target, dt, error, use_norm, every,
                  budget, cap_mode, vmax, rec, rec_steps):
    """:func:`linear_loop` in chunks of ``every`` steps (at most ``budget`` steps in all),
    recording the state after each chunk into ``rec[k]`` and its step number (from 0 at
    ``x``) into ``rec_steps[k]``, until the criterion holds, the budget is spent or ``rec`` is
    full: the chunks a caller would make one call each, without the round trips.

    Returns ``(steps_done, met, max_speed, x_final, n_recorded)``; the results are exactly
    those of one :func:`linear_loop` call per chunk."""
    if x.shape[1] != 2:
        # The loop for any d, one chunk per call.
        total = 0
        nrec = 0
        max_speed = 0.0
        met = False
        cur = x
        nxt = buf
        while nrec < rec.shape[0]:
            steps, met, sp, out = linear_loop(indptr, indices, data, cur, nxt, followers, target,
                                              dt, error, use_norm, min(every, budget - total),
                                              cap_mode, vmax)
            total += steps
            max_speed = max(max_speed, sp)
            if steps % 2 == 1:
                # The loop swaps its buffers every step.
                tmp = cur
                cur = nxt
                nxt = tmp
            if steps == 0:
                break
            rec[nrec] = cur
            rec_steps[nrec] = total
            nrec += 1
            if met or total >= budget:
                break
        return total, met, max_speed, cur, nrec
    if initial_met(x, followers, target, error, use_norm):
        return 0, True, 0.0, x, 0
    buf[:, :] = x
    ws, step = _planar_start(indptr, indices, data, followers, dt, cap_mode, vmax)
    recs = (rec.reshape((rec.shape[0], rec.shape[1] * rec.shape[2])),)
    total, met, odd, nrec = planar_record(step, ws, x.reshape(x.size), buf.reshape(buf.size),
                                          target.reshape(target.size), error, use_norm, every,
                                          budget, recs, rec_steps)
    return total, met, np.sqrt(step.top[0]), buf if odd else x, nrec
