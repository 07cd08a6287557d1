"""The step loops of ``epuck2``: differential-drive robots driving their look-ahead points by the
consensus velocity, for one run (:func:`unicycle_loop`) or in recorded chunks
(:func:`unicycle_record`), as a family of the planar skeleton (``_common``); with collision
avoidance (``_avoid``), a second family that filters the consensus velocities first."""

from typing import NamedTuple

import numba
import numpy as np
from numba import types
from numba.extending import overload

from ..._jit import njit
from ._avoid import barrier_commands
from ._common import (advance, arc_step, initial_met, planar_record, planar_steps, planar_workspace,
                      record, register_family, store_point, wheel_command)
from ._offsets import with_offsets

__all__ = ["unicycle_loop", "unicycle_record"]


class UnicycleStep(NamedTuple):
    """The unicycle family's step: the robots' parameters, their state (headings ``theta`` of
    every robot, and per follower the cosine and sine of its heading and its (left, right) wheel
    speeds), and ``top = [largest squared displacement of a point, largest wheel speed]``."""

    followers: np.ndarray
    theta: np.ndarray
    cth: np.ndarray
    sth: np.ndarray
    wheels: np.ndarray
    dt: float
    offset: float
    radius: float
    axle: float
    half: float
    wheel_max: float
    dw: float
    top: np.ndarray


def _advance(step, ws, cur, nxt, tgt):
    # The same floating-point operations as the loop written per follower, except two that give
    # identical values: every heading's cosine and sine are computed once, when the heading is
    # set, and carried to the next step (they are the same calls on the same value); and the
    # largest point speed is tracked as the largest squared displacement, its square root divided
    # by dt only at the end (both correctly rounded operations are monotone, so the maximum is the
    # same number).
    fo, sa, sb = ws.fo, ws.sa, ws.sb
    followers, theta, cth, sth, wheels = step.followers, step.theta, step.cth, step.sth, step.wheels
    dt, offset, radius, axle = step.dt, step.offset, step.radius, step.axle
    one = np.uint64(1)
    max_v2 = step.top[0]
    max_w = step.top[1]
    sq0 = 0.0
    sq1 = 0.0
    for r in range(fo.size):
        i = followers[r]
        o = fo[r]
        th = theta[i]
        c = cth[r]
        s = sth[r]
        wl, wr = wheel_command(sa[r], sb[r], c, s, offset, radius, step.half, step.wheel_max,
                               step.dw, wheels[r, 0], wheels[r, 1])
        wheels[r, 0] = wl
        wheels[r, 1] = wr
        aw = max(abs(wl), abs(wr))
        if aw > max_w:
            max_w = aw
        v = radius * 0.5 * (wr + wl)
        om = radius * (wr - wl) / axle
        # Axle centre from the controlled point, then the exact arc for constant (v, w).
        x0 = cur[o]
        x1 = cur[o + one]
        cx = x0 - offset * c
        cy = x1 - offset * s
        dx, dy, th2, c2, s2 = arc_step(v, om, th, c, s, dt)
        # c + (-x) is c - x exactly: the same values as the update written out.
        cx += dx
        cy += dy
        theta[i] = th2
        cth[r] = c2
        sth[r] = s2
        y0 = cx + offset * c2
        y1 = cy + offset * s2
        d2 = (y0 - x0) ** 2 + (y1 - x1) ** 2
        if d2 > max_v2:
            max_v2 = d2
        sq0, sq1 = store_point(nxt, o, y0, y1, tgt, r, sq0, sq1)
    step.top[0] = max_v2
    step.top[1] = max_w
    return sq0, sq1


def _record(step, recs, k, cur):
    recs[0][k] = cur
    recs[1][k] = step.theta
    recs[2][k] = step.wheels


register_family(UnicycleStep, _advance, _record)


class AvoidingStep(NamedTuple):
    """The unicycle step with collision avoidance: ``base`` (a :class:`UnicycleStep`) and
    ``bar`` (a :class:`~._avoid.Barrier`)."""

    base: UnicycleStep
    bar: tuple


def _advance_avoiding(step, ws, cur, nxt, tgt):
    barrier_commands(step.bar, cur, step.base.followers, ws.sa, ws.sb)
    return advance(step.base, ws, cur, nxt, tgt)


def _record_avoiding(step, recs, k, cur):
    record(step.base, recs, k, cur)


register_family(AvoidingStep, _advance_avoiding, _record_avoiding)


def with_barrier(step, bar):
    """``step``, or the :class:`AvoidingStep` of it with ``bar`` (a Barrier) unless None."""


@overload(with_barrier, inline="always")
def _with_barrier(step, bar):
    if isinstance(bar, (types.NoneType, types.Omitted)):
        return lambda step, bar: step
    return lambda step, bar: AvoidingStep(step, bar)


@njit(nogil=True)
def _start(indptr, indices, data, followers, theta, wheels, dt, offset, radius, axle, wheel_max,
           accel_max):
    nf = followers.size
    cth = np.empty(nf)
    sth = np.empty(nf)
    for r in range(nf):
        th = theta[followers[r]]
        cth[r] = np.cos(th)
        sth[r] = np.sin(th)
    step = UnicycleStep(followers, theta, cth, sth, wheels, dt, offset, radius, axle, 0.5 * axle,
                        wheel_max, accel_max * dt, np.zeros(2))
    return planar_workspace(indptr, indices, data, followers), step


@njit(nogil=True)
def unicycle_loop(indptr, indices, data, p, buf, theta, wheels, followers, target, dt, error,
                  use_norm, n_steps, offset, radius, axle, wheel_max, accel_max, bar=None, bias=None):
    """Differential-drive robots driving their look-ahead points by the consensus velocity.

    ``p`` (n, 2) holds the controlled points, ``theta`` (n,) the headings and ``wheels``
    (nf, 2) the (left, right) wheel speeds of the followers, all updated in place except ``p``
    (double-buffered with ``buf``). Returns ``(steps_done, met, max_point_speed,
    max_wheel_speed, p_final)``.

    Each step: u = -(L p)_i; body-frame command v = c u_x + s u_y, w = (-s u_x + c u_y) / offset;
    wheel speeds (v -+ w axle/2) / radius, both scaled by one factor so that neither exceeds
    ``wheel_max``; then, if ``accel_max`` is finite, each wheel's change is clipped to
    ``accel_max * dt``. The wheel speeds are held for the step (zero-order hold) and the axle
    centre moves along the exact arc of the resulting (v, w). With ``bar`` (a
    :class:`~._avoid.Barrier`), u passes through the collision-avoidance barrier first; with
    ``bias`` (``(L d)_F``, :mod:`._offsets`), u is the protocol on ``p - d``.
    """
    if initial_met(p, followers, target, error, use_norm):
        return 0, True, 0.0, 0.0, p
    buf[:, :] = p
    ws, step = _start(indptr, indices, data, followers, theta, wheels, dt, offset, radius, axle,
                      wheel_max, accel_max)
    steps, met, odd = planar_steps(with_offsets(with_barrier(step, bar), bias), ws, p.reshape(p.size),
                                   buf.reshape(buf.size), target.reshape(target.size), error,
                                   use_norm, n_steps)
    return steps, met, np.sqrt(step.top[0]) / dt, step.top[1], buf if odd else p


@njit(nogil=True)
def unicycle_record(indptr, indices, data, p, buf, theta, wheels, followers, target, dt, error,
                    use_norm, every, budget, offset, radius, axle, wheel_max, accel_max, rec_p,
                    rec_theta, rec_wheels, rec_steps, bar=None, bias=None):
    """:func:`unicycle_loop` in chunks of ``every`` steps, recording points, headings and
    wheel speeds after each chunk, as ``linear_record`` does. Returns ``(steps_done, met,
    max_point_speed, max_wheel_speed, p_final, n_recorded)``."""
    if initial_met(p, followers, target, error, use_norm):
        return 0, True, 0.0, 0.0, p, 0
    buf[:, :] = p
    ws, step = _start(indptr, indices, data, followers, theta, wheels, dt, offset, radius, axle,
                      wheel_max, accel_max)
    m = rec_p.shape[0]
    recs = (rec_p.reshape((m, rec_p.shape[1] * 2)), rec_theta, rec_wheels)
    total, met, odd, nrec = planar_record(with_offsets(with_barrier(step, bar), bias), ws, p.reshape(p.size),
                                          buf.reshape(buf.size), target.reshape(target.size),
                                          error, use_norm, every, budget, recs, rec_steps)
    return total, met, np.sqrt(step.top[0]) / dt, step.top[1], buf if odd else p, nrec
