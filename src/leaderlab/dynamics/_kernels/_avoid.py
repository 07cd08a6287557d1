"""Collision avoidance for the robot loops (``epuck2`` and ``physical``): safety barrier
certificates on the robots' controlled points, one small quadratic program per robot per step,
solved exactly in closed form (:func:`barrier_commands`).

The rule (Wang, Ames & Egerstedt 2017, "Safety barrier certificates for collisions-free
multirobot systems", IEEE T-RO 33(3); the decentralised form, each robot taking its share of
every pair's constraint, as in Section IV there and the Robotarium's ``barrier_certificates``):
robot ``i``'s controlled point ``p_i`` moves with the velocity ``u_i`` its loop commands. For
every other robot ``j`` whose point is within ``reach`` of ``p_i``, with ``e = p_i - p_j``,
``d = |e|`` and ``h = d^2 - ds^2`` (``ds`` the safety distance between points), the pair stays
outside ``ds`` when ``h' >= -gain h``; robot ``i`` takes half of it when ``j`` is a follower
(which takes the other half) and all of it when ``j`` is a leader (parked):
``-2 e . u_i <= share gain h``, i.e. ``a . u_i <= b`` with ``a = -e / d`` (the unit vector
towards ``j``) and ``b = share gain h / (2 d)``: the speed towards ``j`` is bounded, and when
``h < 0`` (already inside ``ds``) it must be a speed away from ``j``. The safe velocity is the
one nearest the consensus velocity ``u`` that meets every constraint:
``min |u_i - u|^2 s.t. a_j . u_i <= b_j``.

Solved exactly: in the plane the optimum is ``u`` itself, its projection on one constraint's
line, or the intersection of two lines; every candidate is computed and the nearest that meets
all constraints (to a relative 1e-12) is taken. When no velocity meets them all (a robot already
inside ``ds`` of robots on opposite sides), the robot stops (``u_i = 0``) and the step is
counted. A robot whose consensus velocity meets every constraint keeps it exactly.
"""

from typing import NamedTuple

import numba
import numpy as np
from numba import types
from numba.extending import overload

from ..._jit import njit

__all__ = ["Barrier", "make_barrier", "barrier_commands", "avoid", "solve_qp2", "MAX_CONSTRAINTS"]

#: At most this many constraints per robot (the nearest are kept). Points kept ``ds`` apart fit
#: at most (2 reach / ds + 1)^2 in a robot's range; the defaults give 16.
MAX_CONSTRAINTS = 64
_TOL = 1e-12


class Barrier(NamedTuple):
    """The barrier's parameters and state: the safety distance ``ds`` and the sensing range
    ``reach`` between points (m), ``gain`` (1/s), ``is_leader`` (n,), the robots sorted by their
    point's x (``order``, kept nearly sorted from step to step), a scratch table of one robot's
    constraints (``cons``: a_x, a_y, b, d per row) and ``stats``: [robot-steps with no safe
    velocity (stopped), robot-steps whose velocity was changed, the most constraints one robot had]."""

    ds: float
    reach: float
    gain: float
    is_leader: np.ndarray
    order: np.ndarray
    cons: np.ndarray
    stats: np.ndarray


def make_barrier(ds, reach, gain, is_leader, points):
    """The :class:`Barrier` of a run: ``points`` (n, 2) the controlled points at the start."""
    order = np.argsort(np.asarray(points)[:, 0], kind="stable").astype(np.int64)
    return Barrier(float(ds), float(reach), float(gain), np.ascontiguousarray(is_leader, dtype=np.bool_),
                   order, np.zeros((MAX_CONSTRAINTS, 4)), np.zeros(3, dtype=np.int64))


@njit(nogil=True, inline="always")
def _meets(cons, m, ux, uy):
    for q in range(m):
        if cons[q, 0] * ux + cons[q, 1] * uy > cons[q, 2] + _TOL * (1.0 + abs(cons[q, 2])):
            return False
    return True


@njit(nogil=True)
def solve_qp2(cons, m, ux, uy):
    """The point nearest ``(ux, uy)`` meeting ``cons[q, 0] x + cons[q, 1] y <= cons[q, 2]`` for
    ``q < m`` (unit normals): ``(x, y, feasible)``; ``(0, 0, False)`` when none meets them all."""
    if _meets(cons, m, ux, uy):
        return ux, uy, True
    best = np.inf
    bx = 0.0
    by = 0.0
    for q in range(m):
        ax = cons[q, 0]
        ay = cons[q, 1]
        viol = ax * ux + ay * uy - cons[q, 2]
        if viol <= 0.0:
            continue  # the nearest point of this line's half-plane is u itself, tried above
        x = ux - viol * ax
        y = uy - viol * ay
        c = viol * viol
        if c < best and _meets(cons, m, x, y):
            best, bx, by = c, x, y
    for q in range(m):
        for s in range(q + 1, m):
            det = cons[q, 0] * cons[s, 1] - cons[q, 1] * cons[s, 0]
            if abs(det) < 1e-12:
                continue
            x = (cons[q, 2] * cons[s, 1] - cons[q, 1] * cons[s, 2]) / det
            y = (cons[q, 0] * cons[s, 2] - cons[q, 2] * cons[s, 0]) / det
            c = (x - ux) ** 2 + (y - uy) ** 2
            if c < best and _meets(cons, m, x, y):
                best, bx, by = c, x, y
    if best == np.inf:
        return 0.0, 0.0, False
    return bx, by, True


@njit(nogil=True)
def barrier_commands(bar, p, followers, sa, sb):
    """Replace every follower ``r``'s consensus velocity ``u = -(sa[r], sb[r])`` by the safe one
    (module docstring), from the flat points ``p`` (2 n) of every robot."""
    order = bar.order
    n = order.size
    # Insertion sort by x: nearly sorted from the last step.
    for a in range(1, n):
        j = order[a]
        xj = p[2 * j]
        b = a - 1
        while b >= 0 and p[2 * order[b]] > xj:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = j
    where = np.empty(n, np.int64)
    for a in range(n):
        where[order[a]] = a
    cons = bar.cons
    ds2 = bar.ds * bar.ds
    reach = bar.reach
    reach2 = reach * reach
    stats = bar.stats
    for r in range(followers.size):
        i = followers[r]
        xi = p[2 * i]
        yi = p[2 * i + 1]
        m = 0
        a0 = where[i]
        for side in range(2):
            step = 1 if side == 0 else -1
            a = a0 + step
            while 0 <= a < n:
                j = order[a]
                ex = xi - p[2 * j]
                if abs(ex) > reach:
                    break
                a += step
                ey = yi - p[2 * j + 1]
                d2 = ex * ex + ey * ey
                if d2 > reach2 or d2 == 0.0:
                    continue  # out of range, or on the same point (no direction to keep)
                d = np.sqrt(d2)
                share = 1.0 if bar.is_leader[j] else 0.5
                slot = m
                if m == MAX_CONSTRAINTS:
                    # Full: the farthest gives way to a nearer one.
                    far = 0
                    for q in range(1, m):
                        if cons[q, 3] > cons[far, 3]:
                            far = q
                    if cons[far, 3] <= d:
                        continue
                    slot = far
                else:
                    m += 1
                cons[slot, 0] = -ex / d
                cons[slot, 1] = -ey / d
                cons[slot, 2] = share * bar.gain * (d2 - ds2) / (2.0 * d)
                cons[slot, 3] = d
        if m == 0:
            continue
        if m > stats[2]:
            stats[2] = m
        ux = -sa[r]
        uy = -sb[r]
        if _meets(cons, m, ux, uy):
            continue
        x, y, ok = solve_qp2(cons, m, ux, uy)
        stats[1] += 1
        if not ok:
            stats[0] += 1
        sa[r] = -x
        sb[r] = -y


def avoid(bar, p, followers, sa, sb):
    """:func:`barrier_commands` when ``bar`` is a :class:`Barrier`; nothing when it is None
    (compiled away: the loops without avoidance run exactly as before)."""


@overload(avoid, inline="always")
def _avoid(bar, p, followers, sa, sb):
    if isinstance(bar, (types.NoneType, types.Omitted)):
        return lambda bar, p, followers, sa, sb: None
    return lambda bar, p, followers, sa, sb: barrier_commands(bar, p, followers, sa, sb)
