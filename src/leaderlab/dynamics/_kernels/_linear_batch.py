"""Many planar runs of the linear loop on one network at once: :func:`linear_batch`, the
sweep's many leader sets, :data:`LANES` of them per pass over the Laplacian's rows, each run's
numbers bit for bit those of ``linear_loop`` (see its docstring).

The lanes' pass is generated as LLVM IR (:func:`_lane_pass`), because numba does not turn the
lanes into vector instructions (its superword vectoriser is off): one vector of :data:`LANES`
doubles per axis, each lane's operations those of the scalar loop in its order.
"""

import llvmlite.ir as llir
import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

from ..._jit import njit
from ._common import criterion_met, criterion_met2
from ._linear import CAP_NORM, CAP_PER_AXIS

__all__ = ["linear_batch", "LANES"]

#: Runs advanced together by :func:`linear_batch`: one 512-bit vector of doubles per axis.
LANES = 8


def _vec_consts(builder):
    i32, i64 = llir.IntType(32), llir.IntType(64)
    vec = llir.VectorType(llir.DoubleType(), LANES)
    return i32, i64, vec, vec.as_pointer()


def _splat(builder, value, vec):
    i32 = llir.IntType(32)
    v = builder.insert_element(llir.Constant(vec, llir.Undefined), value, llir.Constant(i32, 0))
    return builder.shuffle_vector(v, llir.Constant(vec, llir.Undefined),
                                  llir.Constant(llir.VectorType(i32, LANES), [0] * LANES))


def _vload(builder, data, offset, vptr):
    i64 = llir.IntType(64)
    return builder.load(builder.bitcast(builder.gep(data, [llir.Constant(i64, offset)]
                                                    if isinstance(offset, int) else [offset]), vptr),
                        align=8)


def _vstore(builder, value, data, offset, vptr):
    i64 = llir.IntType(64)
    builder.store(value, builder.bitcast(builder.gep(data, [llir.Constant(i64, offset)]
                                                     if isinstance(offset, int) else [offset]), vptr),
                  align=8)


def _emit_row_sums(builder, a, rows, q, G):
    """IR: the sums ``(L cur)_i`` of rows ``rows[q..q+G-1]`` for every lane, as G pairs of
    vectors (one per axis). Each lane's sum of a row starts from 0.0 and adds ``w[p] * x`` in
    increasing p (a vector multiply, then a vector add, no fused multiply-add: none is
    requested), exactly the scalar loop's operations in its order; the G rows' common length
    runs together (2 G independent chains hide the additions' latency, as :func:`~._common.planar_sums`
    does for one run), then each row's tail."""
    i32, i64, vec, vptr = _vec_consts(builder)
    one = llir.Constant(i64, 1)
    starts, stops = [], []
    for g in range(G):
        row = builder.load(builder.gep(rows, [builder.add(q, llir.Constant(i64, g))]))
        starts.append(builder.load(builder.gep(a["indptr"], [row])))
        stops.append(builder.load(builder.gep(a["indptr"], [builder.add(row, one)])))
    zero = llir.Constant(vec, [0.0] * LANES)
    accs = [[cgutils.alloca_once(builder, vec) for _ in range(2)] for _ in range(G)]
    for pair in accs:
        for acc in pair:
            builder.store(zero, acc)

    def term(g, p):
        o = builder.load(builder.gep(a["cols"], [p]))
        c = _splat(builder, builder.load(builder.gep(a["w"], [p])), vec)
        for ax, acc in enumerate(accs[g]):
            x = _vload(builder, a["cur"], builder.add(o, llir.Constant(i64, ax * LANES)), vptr)
            builder.store(builder.fadd(builder.load(acc), builder.fmul(c, x)), acc)

    common = builder.sub(stops[0], starts[0])
    for g in range(1, G):
        m = builder.sub(stops[g], starts[g])
        common = builder.select(builder.icmp_signed("<", m, common), m, common)
    with cgutils.for_range(builder, common, intp=i64) as loop:
        for g in range(G):
            term(g, builder.add(starts[g], loop.index))
    for g in range(G):
        with cgutils.for_range_slice(builder, builder.add(starts[g], common), stops[g], one,
                                     intp=i64, inc=True) as (p, _):
            term(g, p)
    return [[builder.load(acc) for acc in pair] for pair in accs]


def _emit_step(builder, a, sums, row, sq0, sq1, ms2):
    """IR: one row's step for the LANES lanes, as the planar linear step does it for one
    run: ``u = cap(-(L x)_i)`` from the row's sums, the new state ``cur + dt * u`` into ``nxt``
    where the row's follower flags ``fm`` are set and ``cur`` copied elsewhere, and the lanes'
    sums of squared deviations ``sq0, sq1`` and largest squared speed ``ms2`` (vector slots)
    updated (0.0 added, nothing updated, off the followers). Each lane's operations are those of
    ``_linear._cap2`` and the step loop (with the comparisons and selections of numba's ``min``,
    ``max`` and ``if``)."""
    i32, i64, vec, vptr = _vec_consts(builder)
    mvec = llir.VectorType(llir.IntType(8), LANES)
    sqrt = cgutils.get_or_insert_function(builder.module, llir.FunctionType(vec, [vec]),
                                          f"llvm.sqrt.v{LANES}f64")
    base = builder.mul(row, llir.Constant(i64, 2 * LANES))
    base1 = builder.add(base, llir.Constant(i64, LANES))
    u0 = builder.fneg(sums[0])
    u1 = builder.fneg(sums[1])
    s2 = builder.fadd(builder.fmul(u0, u0), builder.fmul(u1, u1))
    fptr = builder.gep(a["fm"], [builder.mul(row, llir.Constant(i64, LANES))])
    fmask = builder.load(builder.bitcast(fptr, mvec.as_pointer()), align=1)
    fmask = builder.icmp_unsigned("!=", fmask, llir.Constant(mvec, [0] * LANES))
    slot_u0 = cgutils.alloca_once(builder, vec)
    slot_u1 = cgutils.alloca_once(builder, vec)
    slot_s2 = cgutils.alloca_once(builder, vec)
    builder.store(u0, slot_u0)
    builder.store(u1, slot_u1)
    builder.store(s2, slot_s2)
    mode = a["mode"]
    is_norm = builder.icmp_signed("==", mode, llir.Constant(mode.type, CAP_NORM))
    is_axis = builder.icmp_signed("==", mode, llir.Constant(mode.type, CAP_PER_AXIS))
    big = builder.fcmp_ordered(">", s2, _splat(builder, a["vmax2"], vec))
    # The square root and division only when a follower's speed is over the cap (the other
    # lanes keep u either way).
    any_big = builder.icmp_unsigned("!=", builder.bitcast(builder.and_(big, fmask), llir.IntType(LANES)),
                                    llir.Constant(llir.IntType(LANES), 0))
    with builder.if_then(builder.and_(is_norm, any_big)):
        f = builder.fdiv(_splat(builder, a["vmax"], vec), builder.call(sqrt, [s2]))
        v0 = builder.fmul(u0, f)
        v1 = builder.fmul(u1, f)
        t2 = builder.fadd(builder.fmul(v0, v0), builder.fmul(v1, v1))
        builder.store(builder.select(big, v0, u0), slot_u0)
        builder.store(builder.select(big, v1, u1), slot_u1)
        builder.store(builder.select(big, t2, s2), slot_s2)
    with builder.if_then(is_axis):
        hi = _splat(builder, a["vmax"], vec)
        lo = builder.fneg(hi)
        # min(max(u, -vmax), vmax) as numba computes it: max(a, b) = b if b > a else a,
        # min(a, b) = b if b < a else a.
        w0 = builder.select(builder.fcmp_ordered(">", lo, u0), lo, u0)
        w0 = builder.select(builder.fcmp_ordered("<", hi, w0), hi, w0)
        w1 = builder.select(builder.fcmp_ordered(">", lo, u1), lo, u1)
        w1 = builder.select(builder.fcmp_ordered("<", hi, w1), hi, w1)
        builder.store(w0, slot_u0)
        builder.store(w1, slot_u1)
        builder.store(builder.fadd(builder.fmul(w0, w0), builder.fmul(w1, w1)), slot_s2)
    u0 = builder.load(slot_u0)
    u1 = builder.load(slot_u1)
    s2 = builder.load(slot_s2)
    dtv = _splat(builder, a["dt"], vec)
    c0 = _vload(builder, a["cur"], base, vptr)
    c1 = _vload(builder, a["cur"], base1, vptr)
    y0 = builder.fadd(c0, builder.fmul(dtv, u0))
    y1 = builder.fadd(c1, builder.fmul(dtv, u1))
    e0 = builder.fsub(y0, _vload(builder, a["tgt"], base, vptr))
    e1 = builder.fsub(y1, _vload(builder, a["tgt"], base1, vptr))
    _vstore(builder, builder.select(fmask, y0, c0), a["nxt"], base, vptr)
    _vstore(builder, builder.select(fmask, y1, c1), a["nxt"], base1, vptr)
    zero = llir.Constant(vec, [0.0] * LANES)
    for slot, e in ((sq0, e0), (sq1, e1)):
        builder.store(builder.fadd(builder.load(slot), builder.select(fmask, builder.fmul(e, e), zero)), slot)
    ms = builder.load(ms2)
    up = builder.and_(fmask, builder.fcmp_ordered(">", s2, ms))
    builder.store(builder.select(up, s2, ms), ms2)


@intrinsic
def _lane_pass(typingctx, indptr, cols, w, cur, nxt, tgt, fm, rows, n_rows, acc, dt, cap_mode,
               vmax, vmax2):
    """One step of every lane: for the rows ``rows[:n_rows]`` (ascending), four at a time, their
    sums (:func:`_emit_row_sums`) and their step (:func:`_emit_step`); ``acc = [sq0 | sq1 |
    max_speed2]`` holds the lanes' sums of squared deviations (from 0.0) and largest squared
    speeds, kept in registers during the pass. Written in LLVM IR because numba does not turn
    the lanes into vector instructions (its superword vectoriser is off)."""
    sig = types.void(indptr, cols, w, cur, nxt, tgt, fm, rows, n_rows, acc, dt, cap_mode, vmax, vmax2)

    def codegen(context, builder, signature, args):
        names = ("indptr", "cols", "w", "cur", "nxt", "tgt", "fm", "rows")
        a = {nm: context.make_array(signature.args[j])(context, builder, args[j]).data
             for j, nm in enumerate(names)}
        n_rows, acc_d = args[8], context.make_array(signature.args[9])(context, builder, args[9]).data
        a.update(dt=args[10], mode=args[11], vmax=args[12], vmax2=args[13])
        i32, i64, vec, vptr = _vec_consts(builder)
        slots = [cgutils.alloca_once(builder, vec) for _ in range(3)]
        for j, slot in enumerate(slots):
            builder.store(_vload(builder, acc_d, j * LANES, vptr), slot)
        four = llir.Constant(i64, 4)
        n4 = builder.sdiv(n_rows, four)
        with cgutils.for_range(builder, n4, intp=i64) as loop:
            q = builder.mul(loop.index, four)
            sums = _emit_row_sums(builder, a, a["rows"], q, 4)
            for g in range(4):
                row = builder.load(builder.gep(a["rows"], [builder.add(q, llir.Constant(i64, g))]))
                _emit_step(builder, a, sums[g], row, *slots)
        with cgutils.for_range_slice(builder, builder.mul(n4, four), n_rows, llir.Constant(i64, 1),
                                     intp=i64, inc=True) as (q, _):
            sums = _emit_row_sums(builder, a, a["rows"], q, 1)
            row = builder.load(builder.gep(a["rows"], [q]))
            _emit_step(builder, a, sums[0], row, *slots)
        for j, slot in enumerate(slots):
            _vstore(builder, builder.load(slot), acc_d, j * LANES, vptr)
        return context.get_dummy_value()

    return sig, codegen


@njit(nogil=True)
def _initial_check(x, target, follower, error, use_norm):
    """``linear_loop``'s check of the initial state (followers in id order), on full-length
    ``target``."""
    n, d = x.shape
    sq = np.zeros(d)
    for i in range(n):
        if follower[i]:
            for k in range(d):
                e = x[i, k] - target[i, k]
                sq[k] += e * e
    return criterion_met(sq, error, use_norm)


@njit(nogil=True)
def linear_batch(indptr, indices, data, x0, target, follower, order, dt, error, use_norm,
                 max_steps, cap_mode, vmax, steps_out, met_out, speed_out, final_out):
    """Many planar runs of ``linear_loop`` (``d == 2``, ``max_steps``
    steps at most) on one network, :data:`LANES` at a time.

    ``indptr, indices, data``: the full CSR Laplacian (columns sorted). Run ``r`` starts from
    ``x0[r]`` (n, 2), its followers are where ``follower[r]`` (n,) is true and their limit is
    ``target[r]`` (n, 2; the leaders' rows are not read). Runs are started in the order
    ``order``, each in the first free lane; results go to ``steps_out[r], met_out[r],
    speed_out[r]`` (the largest speed) and ``final_out[r]`` (the last state, n x 2).

    Every lane performs the operations of ``linear_loop`` on its run, in the same order: a
    follower's row of the Laplacian with the leaders' rows emptied is its full row, summed in
    column order from 0.0 (:func:`_emit_row_sums`); the deviations are summed in follower order
    (rows in increasing id, a leader's row adding exactly 0.0, which changes no sum of squares);
    a leader's state is copied, never stepped. So each run's step count, criterion, largest
    speed and final state are bit for bit those of ``linear_loop``, whatever the other runs
    in the batch (tests/dynamics/test_batch.py checks this on recorded cases).
    """
    n = x0.shape[1]
    R = order.size
    W = 2 * LANES
    cols = np.empty(indices.size, np.int64)
    for p in range(indices.size):
        cols[p] = indices[p] * W
    cur = np.zeros(n * W)
    nxt = np.zeros(n * W)
    tgt = np.zeros(n * W)
    fm = np.zeros(n * LANES, np.bool_)
    active = np.zeros(n, np.bool_)
    rows = np.empty(n, np.int64)  # the active rows (a follower in some lane), ascending
    n_rows = 0
    lane_run = np.full(LANES, -1, np.int64)
    lane_steps = np.zeros(LANES, np.int64)
    # Per lane: the sums of squared deviations on both axes and the largest squared speed.
    acc = np.zeros(3 * LANES)
    vmax2 = vmax * vmax
    nxt_run = 0
    busy = 0
    changed = True
    while True:
        # Fill the free lanes with the next runs (those done at step 0 are recorded at once).
        for b in range(LANES):
            while lane_run[b] < 0 and nxt_run < R:
                r = order[nxt_run]
                nxt_run += 1
                met = _initial_check(x0[r], target[r], follower[r], error, use_norm)
                if met or max_steps <= 0:
                    steps_out[r] = 0
                    met_out[r] = met
                    speed_out[r] = 0.0
                    final_out[r] = x0[r]
                    continue
                for i in range(n):
                    base = i * W
                    fm[i * LANES + b] = follower[r, i]
                    for a in range(2):
                        # Both buffers: rows no lane steps are never written again.
                        cur[base + a * LANES + b] = x0[r, i, a]
                        nxt[base + a * LANES + b] = x0[r, i, a]
                        tgt[base + a * LANES + b] = target[r, i, a] if follower[r, i] else 0.0
                lane_run[b] = r
                lane_steps[b] = 0
                acc[2 * LANES + b] = 0.0
                busy += 1
                changed = True
        if busy == 0:
            break
        if changed:
            n_rows = 0
            for i in range(n):
                act = False
                for b in range(LANES):
                    act |= fm[i * LANES + b]
                if act:
                    rows[n_rows] = i
                    n_rows += 1
                elif active[i]:
                    # No lane steps this row any more: both buffers keep its states.
                    for t in range(W):
                        nxt[i * W + t] = cur[i * W + t]
                active[i] = act
            changed = False
        for t in range(2 * LANES):
            acc[t] = 0.0
        # The rows in increasing id (the deviations are summed in follower order).
        _lane_pass(indptr, cols, data, cur, nxt, tgt, fm, rows, n_rows, acc, dt, cap_mode, vmax, vmax2)
        tmp = cur
        cur = nxt
        nxt = tmp
        for b in range(LANES):
            r = lane_run[b]
            if r < 0:
                continue
            lane_steps[b] += 1
            met = criterion_met2(acc[b], acc[LANES + b], error, use_norm)
            if met or lane_steps[b] >= max_steps:
                steps_out[r] = lane_steps[b]
                met_out[r] = met
                speed_out[r] = np.sqrt(acc[2 * LANES + b])
                for i in range(n):
                    for a in range(2):
                        final_out[r, i, a] = cur[i * W + a * LANES + b]
                    fm[i * LANES + b] = False
                lane_run[b] = -1
                busy -= 1
                changed = True
    return R
