"""What the compiled step loops share: the criterion, the followers' rows of the Laplacian
and their planar sums, the step skeleton every planar family runs, and the e-puck2's wheels.

Conventions of every loop. States are C-order (n, d) arrays, handled flat where the loop is
planar. ``indptr, indices, data`` is the CSR Laplacian with the leaders' rows emptied, so the
leaders never move; rows are summed in increasing column order, the order of scipy's CSR
product, and no fast-math flags are set (so LLVM does not fuse multiply-adds): a loop performs
exactly the floating-point operations of its plain numpy reference.

The planar families (the linear loops in ``_linear``, the unicycle robots in ``_unicycle``)
run one skeleton, :func:`planar_steps` (and :func:`planar_record` for chunks of it recorded):
sum the followers' rows (:func:`planar_sums`), let the family move every follower
(:func:`advance`), swap the state buffers, check the criterion. A family is a ``NamedTuple``
holding its step's parameters and running maxima; it implements :func:`advance` and
:func:`record` for its type (:func:`register_family`, by ``numba.extending.overload``: numba picks
the family's code when it compiles the skeleton for that type, so each family gets its own
compiled copy and no call is made through a function pointer, which would also defeat numba's
on-disk cache: a function passed as an argument is typed by its address).
"""

from typing import NamedTuple

import numba
import numpy as np
from numba import types
from numba.extending import overload

from ..._jit import njit

__all__ = ["criterion_met", "criterion_met2", "initial_met", "PlanarRows", "planar_workspace",
           "planar_sums", "store_point", "advance", "record", "register_family", "planar_steps", "planar_record",
           "wheel_command", "arc_step"]


# -- the criterion ------------------------------------------------------------------------------
@njit(nogil=True)
def criterion_met(sq, error, use_norm):
    """Whether the criterion holds on ``sq``, the per-axis sums of squared deviations."""
    if use_norm:
        t = 0.0
        for k in range(sq.size):
            t += sq[k]
        return np.sqrt(t) <= error
    for k in range(sq.size):
        if np.sqrt(sq[k]) > error:
            return False
    return True


@njit(nogil=True, inline="always")
def criterion_met2(sq0, sq1, error, use_norm):
    """:func:`criterion_met` on two axes held in registers: not above the threshold on either
    (the same outcome as on the array ``[sq0, sq1]``: 0.0 + sq0 is sq0)."""
    if use_norm:
        return np.sqrt(sq0 + sq1) <= error
    return not (np.sqrt(sq0) > error) and not (np.sqrt(sq1) > error)


@njit(nogil=True)
def initial_met(x, followers, target, error, use_norm):
    """The criterion on the state ``x`` (n, d) before any step, the deviations of the followers
    (``target`` is their limit, (nf, d)) summed in follower order."""
    d = x.shape[1]
    sq = np.zeros(d)
    for r in range(followers.size):
        i = followers[r]
        for k in range(d):
            e = x[i, k] - target[r, k]
            sq[k] += e * e
    return criterion_met(sq, error, use_norm)


# -- the followers' rows and their planar sums --------------------------------------------------
class PlanarRows(NamedTuple):
    """The followers' rows of the Laplacian as the planar loops read them, built once per run:
    row ``r`` is follower ``r``, with every index unsigned (no wraparound checks) and premultiplied
    by 2 (an offset into the flat C-order state)."""

    fo: np.ndarray      #: follower r's offset into the flat state
    cols: np.ndarray    #: the rows' column offsets, concatenated
    w: np.ndarray       #: the rows' weights, concatenated
    order: np.ndarray   #: the summation plan (:func:`_sum_plan`): slot q sums row order[q]
    lo: np.ndarray
    hi: np.ndarray
    common: np.ndarray
    sa: np.ndarray      #: (L x) of every follower row, first axis (written by planar_sums)
    sb: np.ndarray      #: second axis


@njit(nogil=True, inline="always")
def _row_sums(p, e, cols, w, cur, s0, s1):
    """Add the terms ``p..e-1`` of one row to ``(s0, s1)``, in order."""
    one = np.uint64(1)
    while p < e:
        o = cols[p]
        c = w[p]
        s0 += c * cur[o]
        s1 += c * cur[o + one]
        p += one
    return s0, s1


@njit(nogil=True)
def _follower_rows(indptr, indices, data, followers, d):
    """The followers' rows of the CSR Laplacian, compacted (row ``r`` is follower ``r``), with
    the column indices premultiplied by ``d`` (offsets into the flat C-order state) and every
    index unsigned, so the step loops index without wraparound checks."""
    nf = followers.size
    rp = np.empty(nf + 1, np.uint64)
    fo = np.empty(nf, np.uint64)
    nnz = 0
    for r in range(nf):
        i = followers[r]
        nnz += indptr[i + 1] - indptr[i]
    cols = np.empty(nnz, np.uint64)
    w = np.empty(nnz)
    q = 0
    rp[0] = 0
    for r in range(nf):
        i = followers[r]
        fo[r] = np.uint64(d * i)
        for p in range(indptr[i], indptr[i + 1]):
            cols[q] = np.uint64(d * indices[p])
            w[q] = data[p]
            q += 1
        rp[r + 1] = np.uint64(q)
    return rp, cols, w, fo


@njit(nogil=True)
def _sum_plan(rp):
    """How :func:`planar_sums` visits the rows: ``(order, lo, hi, common)``.

    The sums may be computed in any order of the rows (each row's own terms stay in order, and
    the stepping runs in follower order): rows of similar lengths are grouped by four, so that
    the groups' common part is long and the tails short. Per slot: its row, the row's range
    and the length of its group's common part."""
    nf = rp.size - 1
    G = 4
    ngroup = nf - nf % G
    order = np.argsort(rp[1:] - rp[:-1], kind="mergesort")
    lo = np.empty(nf, np.uint64)
    hi = np.empty(nf, np.uint64)
    common = np.empty(nf, np.uint64)
    for q in range(nf):
        lo[q] = rp[order[q]]
        hi[q] = rp[order[q] + 1]
    for q in range(0, ngroup, G):
        m = hi[q] - lo[q]
        for t in range(q + 1, q + G):
            m = min(m, hi[t] - lo[t])
        for t in range(q, q + G):
            common[t] = m
    return order, lo, hi, common


@njit(nogil=True)
def planar_workspace(indptr, indices, data, followers):
    """The :class:`PlanarRows` of a run's followers."""
    rp, cols, w, fo = _follower_rows(indptr, indices, data, followers, 2)
    order, lo, hi, common = _sum_plan(rp)
    nf = followers.size
    return PlanarRows(fo, cols, w, order, lo, hi, common, np.empty(nf), np.empty(nf))


@njit(nogil=True)
def planar_sums(ws, cur):
    """``(ws.sa, ws.sb)[r] = (L cur)_r`` for every follower row ``r`` of the flat planar state
    ``cur``, each row summed in its column order, four rows at a time (eight independent chains
    the CPU overlaps, instead of one latency-bound chain)."""
    order, lo, hi, common = ws.order, ws.lo, ws.hi, ws.common
    cols, w, sa, sb = ws.cols, ws.w, ws.sa, ws.sb
    one = np.uint64(1)
    nf = order.size
    G = 4
    ngroup = nf - nf % G
    for r in range(0, ngroup, G):
        pa = lo[r]
        pb = lo[r + 1]
        pc = lo[r + 2]
        pd = lo[r + 3]
        a0 = a1 = b0 = b1 = c0 = c1 = d0 = d1 = 0.0
        ea = pa + common[r]
        while pa < ea:
            oa = cols[pa]
            ob = cols[pb]
            oc = cols[pc]
            od = cols[pd]
            wa = w[pa]
            wb = w[pb]
            wc = w[pc]
            wd = w[pd]
            a0 += wa * cur[oa]
            a1 += wa * cur[oa + one]
            b0 += wb * cur[ob]
            b1 += wb * cur[ob + one]
            c0 += wc * cur[oc]
            c1 += wc * cur[oc + one]
            d0 += wd * cur[od]
            d1 += wd * cur[od + one]
            pa += one
            pb += one
            pc += one
            pd += one
        # The rows' tails, each in order.
        a0, a1 = _row_sums(pa, hi[r], cols, w, cur, a0, a1)
        b0, b1 = _row_sums(pb, hi[r + 1], cols, w, cur, b0, b1)
        c0, c1 = _row_sums(pc, hi[r + 2], cols, w, cur, c0, c1)
        d0, d1 = _row_sums(pd, hi[r + 3], cols, w, cur, d0, d1)
        q = order[r]
        sa[q] = a0
        sb[q] = a1
        q = order[r + 1]
        sa[q] = b0
        sb[q] = b1
        q = order[r + 2]
        sa[q] = c0
        sb[q] = c1
        q = order[r + 3]
        sa[q] = d0
        sb[q] = d1
    for r in range(ngroup, nf):
        a0, a1 = _row_sums(lo[r], hi[r], cols, w, cur, 0.0, 0.0)
        q = order[r]
        sa[q] = a0
        sb[q] = a1


# -- the step skeleton --------------------------------------------------------------------------

@njit(nogil=True, inline="always")
def store_point(nxt, o, y0, y1, tgt, r, sq0, sq1):
    """Write follower ``r``'s new point ``(y0, y1)`` at offset ``o`` of the flat state ``nxt``;
    return ``(sq0, sq1)`` plus its squared deviations from its limit (``tgt``, flat)."""
    one = np.uint64(1)
    nxt[o] = y0
    nxt[o + one] = y1
    e0 = y0 - tgt[2 * r]
    e1 = y1 - tgt[2 * r + 1]
    return sq0 + e0 * e0, sq1 + e1 * e1


def advance(step, ws, cur, nxt, tgt):
    """One step of every follower of a planar family (implemented per family type,
    :func:`register_family`): from the row sums ``ws.sa, ws.sb`` of the flat state ``cur``, write the new
    followers' states into ``nxt`` and return ``(sq0, sq1)``, the per-axis sums of squared
    deviations from ``tgt`` (the followers' limit, flat, in follower order), summed in follower
    order. Updates the family's running maxima."""
    raise NotImplementedError(f"no planar family for {type(step).__name__}")


def record(step, recs, k, cur):
    """Store what a family records after a chunk (implemented per family type,
    :func:`register_family`): the flat state ``cur`` and the family's own state into record ``k`` of the arrays
    ``recs``."""
    raise NotImplementedError(f"no planar family for {type(step).__name__}")


def register_family(cls, advance_impl, record_impl):
    """Make :func:`advance` and :func:`record` run ``advance_impl`` and ``record_impl`` (plain
    Python functions of the same arguments, compiled inline into the skeleton) for steps of the
    ``NamedTuple`` class ``cls``."""

    def of_family(step):
        return isinstance(step, types.BaseNamedTuple) and step.instance_class is cls

    @overload(advance, inline="always")
    def _advance(step, ws, cur, nxt, tgt):
        if of_family(step):
            return advance_impl

    @overload(record, inline="always")
    def _record(step, recs, k, cur):
        if of_family(step):
            return record_impl


# The two skeletons are not cached themselves: they are compiled into each family's cached
# entry points, whose cache is invalidated with the family's file (a cache of their own would be
# keyed by this file only, and would go stale when a family's step changes).
@numba.njit(nogil=True)
def planar_steps(step, ws, cur, nxt, tgt, error, use_norm, n_steps):
    """At most ``n_steps`` steps of the family ``step`` from the flat state ``cur`` (``nxt``
    already holds the leaders' rows), until the criterion holds.

    Returns ``(steps, met, odd)``; ``odd`` means the last state is in ``nxt``."""
    steps = 0
    met = False
    odd = False
    while steps < n_steps:
        planar_sums(ws, cur)
        sq0, sq1 = advance(step, ws, cur, nxt, tgt)
        tmp = cur
        cur = nxt
        nxt = tmp
        odd = not odd
        steps += 1
        met = criterion_met2(sq0, sq1, error, use_norm)
        if met:
            break
    return steps, met, odd


@numba.njit(nogil=True)
def planar_record(step, ws, x, buf, tgt, error, use_norm, every, budget, recs, rec_steps):
    """:func:`planar_steps` in chunks of ``every`` steps (at most ``budget`` in all) from the flat
    state ``x`` (``buf`` its copy), recording after each chunk (:func:`record`, and the step
    number from 0 at ``x`` into ``rec_steps``) until the criterion holds, the budget is spent or
    ``rec_steps`` is full: the chunks a caller would make one call each, without the round trips
    (a chunk's check of its initial state would repeat the previous chunk's last check).

    Returns ``(steps, met, odd, n_recorded)``; ``odd`` means the last state is in ``buf``."""
    total = 0
    nrec = 0
    met = False
    cur = x
    nxt = buf
    in_buf = False
    while nrec < rec_steps.size and total < budget:
        steps, met, odd = planar_steps(step, ws, cur, nxt, tgt, error, use_norm,
                                       min(every, budget - total))
        total += steps
        if odd:
            tmp = cur
            cur = nxt
            nxt = tmp
            in_buf = not in_buf
        record(step, recs, nrec, cur)
        rec_steps[nrec] = total
        nrec += 1
        if met:
            break
    return total, met, in_buf, nrec


# -- the e-puck2's wheels (epuck2 and physical) -------------------------------------------------
@njit(nogil=True, inline="always")
def wheel_command(a0, a1, c, s, offset, radius, half, wheel_max, dw, prev_l, prev_r):
    """The e-puck2's (left, right) wheel speeds (rad/s) for the consensus velocity
    ``u = -(a0, a1)`` of its look-ahead point, at heading ``(c, s) = (cos, sin)``.

    The single-integrator-to-unicycle map ``v = c u_x + s u_y``, ``w = (-s u_x + c u_y) /
    offset``; wheel speeds ``(v -+ w half) / radius`` (``half`` = half the axle), both scaled by
    one factor so that neither exceeds ``wheel_max`` (the direction of travel is kept); then, if
    ``dw`` (the largest change per step) is finite, each clipped to within ``dw`` of its
    previous value ``prev_l``, ``prev_r``. Shared by ``epuck2`` and ``physical``."""
    v = -(c * a0 + s * a1)
    om = (s * a0 - c * a1) / offset
    wl = (v - om * half) / radius
    wr = (v + om * half) / radius
    m = max(abs(wl), abs(wr))
    if m > wheel_max:
        f = wheel_max / m
        wl *= f
        wr *= f
    if dw < np.inf:
        wl = min(max(wl, prev_l - dw), prev_l + dw)
        wr = min(max(wr, prev_r - dw), prev_r + dw)
    return wl, wr


@njit(nogil=True, inline="always")
def arc_step(v, om, th, c, s, dt):
    """One step of the axle centre along the exact arc of constant ``(v, om)`` from heading
    ``th`` (``c, s`` its cosine and sine): ``(dx, dy, th2, cos th2, sin th2)``, the centre's
    displacement and the new heading. Shared by ``epuck2`` and ``physical``."""
    dth = om * dt
    if dth == 0.0:
        # A straight move: th + 0.0 is th, whose cosine and sine are c and s (no new calls).
        return v * dt * c, v * dt * s, th, c, s
    th2 = th + dth
    c2 = np.cos(th2)
    s2 = np.sin(th2)
    if abs(dth) > 1e-9:
        rr = v / om
        dx = rr * (s2 - s)
        dy = -(rr * (c2 - c))
    else:
        # Second-order expansion of the arc: the chord of a nearly straight move.
        dx = v * dt * np.cos(th + 0.5 * dth)
        dy = v * dt * np.sin(th + 0.5 * dth)
    return dx, dy, th2, c2, s2
