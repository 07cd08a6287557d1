"""The compiled loop of ``physical``: the robots' control, their trackers and the engine's step,
with no Python per step (:func:`body_loop`); and the separation of overlapping bodies before
the first step (:func:`spread_crowds`, then :func:`separate`)."""

import math

from typing import NamedTuple

import numpy as np

from ..._jit import njit
from .._kernels._avoid import avoid
from .._kernels._common import arc_step, criterion_met2, planar_sums, wheel_command
from .._kernels._offsets import unbias
from ._pymunk import READ_FIELDS as RF
from ._pymunk import read_bodies, step_engine, write_velocities

__all__ = ["Params", "Tracks", "body_loop", "separate", "spread_crowds", "CROWD", "BUDGET", "MET", "SETTLED"]

# Status codes of the loop.
BUDGET, MET, SETTLED = 0, 1, 2
# Slots of the loop's float and integer trackers.
F_MIN_D2, F_MAX_V2, F_MAX_W, F_LEAD2, F_SQ0, F_SQ1 = range(6)
I_STEPS, I_SAMPLES, I_STREAK, I_TOUCH, I_CONTACTS, I_LAST_SAMPLE, I_FAIL = range(7)


class Params(NamedTuple):
    """What the loop reads and never changes: the robots (``is_leader`` (n,), ``hold`` (n,): the
    traction's factor per body, inf for an anchored leader), the followers' limit ``tgt`` and the
    points' start ``home`` (flat), the criterion, the e-puck2's wheels, the traction bounds
    ``amax`` (m/s^2) and ``alpha_max`` (rad/s^2), the contact distance, and the settle sampler
    (a sample every ``sample_every`` steps, ``window`` samples, ``tol2`` the squared tolerance)."""

    followers: np.ndarray
    is_leader: np.ndarray
    hold: np.ndarray
    tgt: np.ndarray
    home: np.ndarray
    dt: float
    error: float
    use_norm: bool
    offset: float
    wheel_radius: float
    axle: float
    wheel_max: float
    dw: float
    amax: float
    alpha_max: float
    contact: float
    feasible: bool
    sample_every: int
    window: int
    tol2: float


class Tracks(NamedTuple):
    """What the loop carries from one call to the next: the controlled points ``p`` and their
    previous values (flat), the followers' wheel speeds, the settle sampler's ring of samples, the
    bodies sorted by x, the pairs ever in contact (bits), and the trackers ``fs`` (float, slots
    ``F_*``) and ``it`` (int, ``I_*``)."""

    p: np.ndarray
    pprev: np.ndarray
    wheels: np.ndarray
    ring: np.ndarray
    order: np.ndarray
    bits: np.ndarray
    fs: np.ndarray
    it: np.ndarray


@njit(nogil=True)
def body_loop(eng, ws, prm, trk, n_steps, bar=None, bias=None):
    """Run the robots for at most ``n_steps`` steps from the engine's current state (``eng``
    the engine's :class:`~._pymunk.EngineRefs`, ``ws`` the followers' rows, ``bar`` the
    avoidance's :class:`~.._kernels._avoid.Barrier` or None, ``bias`` the formation's ``(L d)_F``
    (:mod:`.._kernels._offsets`) or None).

    Each pass: read every body (``eng.state`` = angle, x, y, vx, vy, w, cos and sin of the angle
    per body: the engine computes the cosine and sine when it turns a body, so the loop never
    does); the controlled points ``p``; the trackers (criterion, leader displacement, point speed,
    contacts and the closest pair by a sweep over the bodies sorted by x, the settle sampler);
    stop if the criterion holds or the run has settled and cannot reach the limit by itself; else
    the wheel commands, the traction-bounded velocities ``eng.out``, written to every body, and
    one engine step. With avoidance, the consensus velocities pass through the barrier before
    the wheel commands. Returns the status (BUDGET, MET, SETTLED)."""
    st = eng.state
    vo = eng.out
    n = prm.is_leader.size
    followers, is_leader, hold = prm.followers, prm.is_leader, prm.hold
    tgt, home = prm.tgt, prm.home
    dt, offset, wheel_radius, axle = prm.dt, prm.offset, prm.wheel_radius, prm.axle
    sample_every, window, tol2 = prm.sample_every, prm.window, prm.tol2
    p, pprev, wheels = trk.p, trk.pprev, trk.wheels
    ring, order, bits, fs, it = trk.ring, trk.order, trk.bits, trk.fs, trk.it
    sa = ws.sa
    sb = ws.sb
    nf = followers.size
    half = 0.5 * axle
    contact2 = prm.contact * prm.contact
    m = ring.shape[0]
    steps = 0
    while True:
        read_bodies(eng)
        for i in range(n):
            p[2 * i] = st[RF * i + 1] + offset * st[RF * i + 6]
            p[2 * i + 1] = st[RF * i + 2] + offset * st[RF * i + 7]
        # Criterion against the ideal limit, point speed, leaders' displacement.
        sq0 = 0.0
        sq1 = 0.0
        for r in range(nf):
            i = followers[r]
            e0 = p[2 * i] - tgt[2 * r]
            e1 = p[2 * i + 1] - tgt[2 * r + 1]
            sq0 += e0 * e0
            sq1 += e1 * e1
            d0 = p[2 * i] - pprev[2 * i]
            d1 = p[2 * i + 1] - pprev[2 * i + 1]
            if d0 * d0 + d1 * d1 > fs[F_MAX_V2]:
                fs[F_MAX_V2] = d0 * d0 + d1 * d1
        fs[F_SQ0] = sq0
        fs[F_SQ1] = sq1
        for i in range(n):
            pprev[2 * i] = p[2 * i]
            pprev[2 * i + 1] = p[2 * i + 1]
            if is_leader[i]:
                d0 = p[2 * i] - home[2 * i]
                d1 = p[2 * i + 1] - home[2 * i + 1]
                if d0 * d0 + d1 * d1 > fs[F_LEAD2]:
                    fs[F_LEAD2] = d0 * d0 + d1 * d1
        # Contacts and the closest pair: bodies sorted by x (insertion sort: nearly sorted from
        # the last step), pairs within the current window of x.
        for a in range(1, n):
            j = order[a]
            xj = st[RF * j + 1]
            b = a - 1
            while b >= 0 and st[RF * order[b] + 1] > xj:
                order[b + 1] = order[b]
                b -= 1
            order[b + 1] = j
        reach = max(np.sqrt(fs[F_MIN_D2]), prm.contact)
        touching = 0
        for a in range(n):
            i = order[a]
            xi = st[RF * i + 1]
            yi = st[RF * i + 2]
            for b in range(a + 1, n):
                j = order[b]
                dx = st[RF * j + 1] - xi
                if dx >= reach:
                    break
                dy = st[RF * j + 2] - yi
                d2 = dx * dx + dy * dy
                if d2 < fs[F_MIN_D2]:
                    fs[F_MIN_D2] = d2
                    reach = max(np.sqrt(d2), prm.contact)
                if d2 <= contact2:
                    touching += 1
                    lo_, hi_ = (i, j) if i < j else (j, i)
                    word = hi_ >> 6
                    bit = np.uint64(1) << np.uint64(hi_ & 63)
                    if not (bits[lo_, word] & bit):
                        bits[lo_, word] |= bit
                        it[I_CONTACTS] += 1
        it[I_TOUCH] = touching
        if criterion_met2(sq0, sq1, prm.error, prm.use_norm):
            return MET
        # The settle sampler: ring[q % m] holds sample q (centres and points).
        total = it[I_STEPS]
        if total % sample_every == 0 and total != it[I_LAST_SAMPLE]:
            it[I_LAST_SAMPLE] = total
            q = it[I_SAMPLES]
            slot = q % m
            for i in range(n):
                ring[slot, i, 0] = st[RF * i + 1]
                ring[slot, i, 1] = st[RF * i + 2]
                ring[slot, i, 2] = p[2 * i]
                ring[slot, i, 3] = p[2 * i + 1]
            it[I_SAMPLES] = q + 1
            if q >= window:
                # Does every robot stay within tol of sample s = q - window up to sample q?
                s0 = (q - window) % m
                ok = True
                i0 = it[I_FAIL]
                for ii in range(n):
                    i = (i0 + ii) % n
                    for k in range(1, window + 1):
                        slot2 = (q - window + k) % m
                        for cc in range(0, 4, 2):
                            e0 = ring[slot2, i, cc] - ring[s0, i, cc]
                            e1 = ring[slot2, i, cc + 1] - ring[s0, i, cc + 1]
                            if e0 * e0 + e1 * e1 > tol2:
                                ok = False
                                break
                        if not ok:
                            break
                    if not ok:
                        it[I_FAIL] = i  # start there next time: it is likely still moving
                        break
                if ok:
                    if it[I_STREAK] < 0:
                        it[I_STREAK] = q - window
                    blocked = (not prm.feasible) or touching > 0 or fs[F_LEAD2] > 0.0
                    if blocked:
                        return SETTLED
                else:
                    it[I_STREAK] = -1
        if steps >= n_steps:
            return BUDGET
        # Commands: followers by the e-puck2's wheels, leaders parked; bounded traction.
        planar_sums(ws, p)
        unbias(bias, sa, sb)
        avoid(bar, p, followers, sa, sb)
        for i in range(n):
            if is_leader[i]:
                vo[3 * i] = 0.0
                vo[3 * i + 1] = 0.0
                vo[3 * i + 2] = 0.0
        for r in range(nf):
            i = followers[r]
            th = st[RF * i]
            c = st[RF * i + 6]
            s = st[RF * i + 7]
            wl, wr = wheel_command(sa[r], sb[r], c, s, offset, wheel_radius, half, prm.wheel_max,
                                   prm.dw, wheels[r, 0], wheels[r, 1])
            wheels[r, 0] = wl
            wheels[r, 1] = wr
            aw = max(abs(wl), abs(wr))
            if aw > fs[F_MAX_W]:
                fs[F_MAX_W] = aw
            v = wheel_radius * 0.5 * (wr + wl)
            om = wheel_radius * (wr - wl) / axle
            dx, dy, _, _, _ = arc_step(v, om, th, c, s, dt)
            vo[3 * i] = dx / dt
            vo[3 * i + 1] = dy / dt
            vo[3 * i + 2] = om
        for i in range(n):
            lim = prm.amax * dt * hold[i]
            alim = prm.alpha_max * dt * hold[i]
            v0 = st[RF * i + 3]
            v1 = st[RF * i + 4]
            e0 = vo[3 * i] - v0
            e1 = vo[3 * i + 1] - v1
            e2 = e0 * e0 + e1 * e1
            if e2 > lim * lim:
                f = lim / np.sqrt(e2)
                vo[3 * i] = v0 + e0 * f
                vo[3 * i + 1] = v1 + e1 * f
            wcur = st[RF * i + 5]
            ew = vo[3 * i + 2] - wcur
            if abs(ew) > alim:
                vo[3 * i + 2] = wcur + (alim if ew > 0 else -alim)
        steps += 1
        write_velocities(eng)
        step_engine(eng, dt)
        it[I_STEPS] = total + 1


_CELL_LIM = float(2**62)


@njit(nogil=True, inline="always")
def _cell(x, size):
    q = np.floor(x / size)
    if q > _CELL_LIM:
        return np.int64(2**62)
    if q < -_CELL_LIM or q != q:
        return np.int64(-(2**62))
    return np.int64(q)


@njit(nogil=True, inline="always")
def _bucket(cx, cy, mask):
    return ((cx * np.int64(73856093)) ^ (cy * np.int64(19349663))) & mask


@njit(nogil=True, inline="always")
def _unlink(i, b, head, nxt, prv):
    if prv[i] >= 0:
        nxt[prv[i]] = nxt[i]
    else:
        head[b] = nxt[i]
    if nxt[i] >= 0:
        prv[nxt[i]] = prv[i]


@njit(nogil=True, inline="always")
def _link(i, b, head, nxt, prv):
    prv[i] = -1
    nxt[i] = head[b]
    if head[b] >= 0:
        prv[head[b]] = i
    head[b] = i


@njit(nogil=True)
def separate(c, movable, radius, arena, has_arena, max_rounds):
    """Push overlapping discs apart (in place): each overlapping pair moves apart along the
    line of centres by the overlap (split between the movable ones), and discs inside walls are
    pushed in, until no two are closer than ``2 radius`` (to 1e-9 m) or ``max_rounds``.
    Returns the rounds used (``max_rounds + 1`` if overlaps remain).

    Each round treats the pairs ``i < j`` in the order of the plain double loop, on the
    positions as they are when the pair is reached, and so moves every disc exactly as that loop
    does; but it finds, for each ``i``, the next ``j`` closer than ``2 radius`` in a hash grid of
    cells ``2 radius`` wide kept up to date as discs move: a round costs about ``n`` times the
    discs in a neighbourhood, not ``n^2 / 2`` (2,000 discs on one point took 90 s before)."""
    n = c.shape[0]
    lim = 2.0 * radius + 1e-9
    size = lim
    nb = 1
    while nb < 2 * n:
        nb *= 2
    mask = np.int64(nb - 1)
    head = np.empty(nb, dtype=np.int64)
    nxt = np.empty(n, dtype=np.int64)
    prv = np.empty(n, dtype=np.int64)
    cell = np.empty((n, 2), dtype=np.int64)
    cand = np.empty(n, dtype=np.int64)
    bks = np.empty(9, dtype=np.int64)
    for rnd in range(max_rounds):
        head[:] = -1
        for i in range(n - 1, -1, -1):
            cell[i, 0] = _cell(c[i, 0], size)
            cell[i, 1] = _cell(c[i, 1], size)
            _link(i, _bucket(cell[i, 0], cell[i, 1], mask), head, nxt, prv)
        moved = False
        for i in range(n):
            last = i
            fresh = True
            m = 0
            at = 0
            while True:
                if fresh:
                    # the discs after ``last`` in the 3 x 3 cells around i, ascending: only i
                    # and its partner move, so the list holds while i stays in its cell
                    m = 0
                    nbk = 0
                    for ox in range(-1, 2):
                        for oy in range(-1, 2):
                            b = _bucket(cell[i, 0] + ox, cell[i, 1] + oy, mask)
                            seen = False
                            for t in range(nbk):
                                if bks[t] == b:
                                    seen = True
                            if seen:
                                continue
                            bks[nbk] = b
                            nbk += 1
                            j = head[b]
                            while j >= 0:
                                if j > last:
                                    cand[m] = j
                                    m += 1
                                j = nxt[j]
                    cand[:m] = np.sort(cand[:m])
                    at = 0
                    fresh = False
                if at >= m:
                    break
                j = cand[at]
                at += 1
                dx = c[j, 0] - c[i, 0]
                dy = c[j, 1] - c[i, 1]
                d = np.sqrt(dx * dx + dy * dy)
                if not d < lim:
                    continue
                last = j
                if d == 0.0:
                    dx, dy, d = 1.0, 0.0, 1.0
                    d0 = 0.0
                else:
                    d0 = d
                gap = lim - d0 + 1e-9
                wi = 1.0 if movable[i] else 0.0
                wj = 1.0 if movable[j] else 0.0
                if wi + wj == 0.0:
                    wi = wj = 1.0
                ux = dx / d
                uy = dy / d
                c[i, 0] -= ux * gap * wi / (wi + wj)
                c[i, 1] -= uy * gap * wi / (wi + wj)
                c[j, 0] += ux * gap * wj / (wi + wj)
                c[j, 1] += uy * gap * wj / (wi + wj)
                moved = True
                for q in (j, i):
                    qx = _cell(c[q, 0], size)
                    qy = _cell(c[q, 1], size)
                    if qx != cell[q, 0] or qy != cell[q, 1]:
                        _unlink(q, _bucket(cell[q, 0], cell[q, 1], mask), head, nxt, prv)
                        cell[q, 0] = qx
                        cell[q, 1] = qy
                        _link(q, _bucket(qx, qy, mask), head, nxt, prv)
                        if q == i:
                            fresh = True
        if has_arena:
            for i in range(n):
                for k in range(2):
                    lo = arena[k] + radius
                    hi = arena[k + 2] - radius
                    if c[i, k] < lo:
                        c[i, k] = lo
                        moved = True
                    elif c[i, k] > hi:
                        c[i, k] = hi
                        moved = True
        if not moved:
            return rnd
    return max_rounds + 1


#: Vogel's sunflower, point k at ``c sqrt(k + 1/2)`` and angle ``k`` golden angles, has no two
#: points closer than 1.546 c (1.675 c for three points, 1.810 c for two; measured up to 20,000
#: points): a scale of 0.65 times the spacing keeps every pair at least the spacing apart, in a
#: disc 24% wider than the densest (hexagonal) packing of the same bodies.
SPIRAL_SCALE = 0.65
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))


#: More centres than this in one cell of side ``2 radius`` make a crowd: :func:`separate` takes
#: about 1.8 g^2 rounds for g bodies on one point (64: 7,404 rounds; 75 or more use up its 10,000).
CROWD = 64

#: Windows of cells (``w x w`` cells, w = 2, 4, 8, ..., at offsets 0 and w/2 on each axis) that
#: make a crowd too, each ``(more centres than, at more than this many times the densest
#: packing's)``: piles on a few nearby points (3 points of 42: the rounds run out) and wide
#: regions packed past 0.8 of the densest packing (pushing them apart spreads like diffusion:
#: 1,200 bodies at 2 per cell, rounds grow with the region's area, 10,000 rounds at about 3,000
#: bodies), each below :data:`CROWD` per cell. Set-ups below both (80 bodies in a 0.5 m square,
#: 1.5 times the densest packing) still separate by pushing alone.
CROWD_WINDOWS = ((CROWD, 2.0), (2 * CROWD, 0.8))


def _unique_rows(a):
    """``np.unique(a, axis=0, return_inverse=True, return_counts=True)`` of int64 rows (m, 2), by
    one int64 key per row when the rows' span allows (a 1-d sort, several times faster), in the
    same (lexicographic) order."""
    lo = a.min(axis=0)
    span = a.max(axis=0) - lo  # no overflow: |a| < 2**62
    if a.shape[0] and int(span[0]) < 2**31 and int(span[1]) < 2**31:
        key = (a[:, 0] - lo[0]) * (int(span[1]) + 1) + (a[:, 1] - lo[1])
        keys, first, inv, counts = np.unique(key, return_index=True, return_inverse=True, return_counts=True)
        return a[first], inv.reshape(-1), counts
    rows, inv, counts = np.unique(a, axis=0, return_inverse=True, return_counts=True)
    return rows, inv.reshape(-1), counts


def _crowd_groups(cells, counts, radius, size):
    """The crowd of each of the occupied cells ``cells`` (m, 2), holding ``counts`` centres, as an
    (m,) array (-1 for none). A crowd is a set of cells joined by adjacency (diagonals included)
    or by a crowded window (:data:`CROWD_WINDOWS`), each holding more than :data:`CROWD` centres
    or lying in such a window, and the occupied cells around them."""
    from scipy.sparse import coo_array
    from scipy.sparse.csgraph import connected_components

    m = cells.shape[0]
    flagged = counts > CROWD
    src, dst = [], []
    per_cell = size * size / (2.0 * math.sqrt(3.0) * radius * radius)  # the densest packing's
    total = float(counts.sum())
    least = min(factor for _, factor in CROWD_WINDOWS)
    w = 2
    while least * w * w * per_cell < total:
        densest = 0.0
        for sx in (0, w // 2):
            for sy in (0, w // 2):
                _, inv, _ = _unique_rows(np.floor_divide(cells + np.array([sx, sy], dtype=np.int64), w))
                held = np.bincount(inv, weights=counts)
                capacity = w * w * per_cell
                if sx == sy == 0:
                    densest = float(held.max()) / capacity
                crowded = np.zeros(held.size, dtype=np.bool_)
                for more, factor in CROWD_WINDOWS:
                    crowded |= (held > more) & (held > factor * capacity)
                idx = np.flatnonzero(crowded[inv])
                if idx.size:
                    first = np.full(held.size, m, dtype=np.int64)
                    np.minimum.at(first, inv, np.arange(m, dtype=np.int64))
                    flagged[idx] = True
                    src.append(idx)
                    dst.append(first[inv[idx]])
        # A window of 2w cells (at offset 0 or w) is four aligned windows of w: none is denser.
        if densest <= least:
            break
        w *= 2
    group = np.full(m, -1, dtype=np.int64)
    dense = np.flatnonzero(flagged)
    if dense.size == 0:
        return group
    index = {tuple(cell): j for j, cell in enumerate(cells.tolist())}
    for d in dense:
        cx, cy = cells[d]
        for ox in (-1, 0, 1):
            for oy in (-1, 0, 1):
                u = index.get((cx + ox, cy + oy))
                if u is not None and flagged[u]:
                    src.append(np.array([d], dtype=np.int64))
                    dst.append(np.array([u], dtype=np.int64))
    a, b = np.concatenate(src), np.concatenate(dst)
    _, label = connected_components(coo_array((np.ones(a.size), (a, b)), shape=(m, m)), directed=False)
    group[dense] = label[dense]
    # the cells around a crowd join it (their bodies overlap its edge)
    for d in dense:
        cx, cy = cells[d]
        for ox in (-1, 0, 1):
            for oy in (-1, 0, 1):
                j = index.get((cx + ox, cy + oy))
                if j is not None and group[j] < 0:
                    group[j] = group[d]
    return group


def spread_crowds(c, movable, radius):
    """Place crowds of bodies (in place) on a sunflower spiral, at least ``2 radius`` (to 1e-9
    m) apart, and return how many bodies were placed.

    A crowd is a group of grid cells of side ``2 radius`` (adjacent, diagonals included) each
    holding more than :data:`CROWD` centres or lying in a crowded window of cells
    (:data:`CROWD_WINDOWS`: piles on nearby points, wide regions packed past 0.8 of the
    densest packing), and the cells around them: pushing pairs apart (:func:`separate`) cannot
    unpack it within its rounds, and 2,000 bodies on one point were reported impossible. Its
    bodies go on one spiral: immovable ones (leaders) first, in index order, then the others by
    their distance from the centre, so that the spiral keeps them roughly where they were. The
    centre is the first immovable body's position (it stays) or the crowd's centroid. Bodies
    farther than one cell from a crowd do not move: set-ups without a crowd separate exactly as
    before. Sorting finds the cells and the windows (of 2, 4, 8, ... cells): O(n log^2 n).
    """
    n = c.shape[0]
    if n <= CROWD:
        return 0
    size = 2.0 * radius + 1e-9
    with np.errstate(invalid="ignore", over="ignore"):
        q = np.floor(c / size)
    ok = np.all(np.isfinite(q) & (np.abs(q) < 2.0**62), axis=1)
    if not ok.any():
        return 0
    cells, inverse, counts = _unique_rows(q[ok].astype(np.int64))
    group_of_cell = _crowd_groups(cells, counts, radius, size)
    group = np.full(n, -1, dtype=np.int64)
    group[np.flatnonzero(ok)] = group_of_cell[inverse]
    step = SPIRAL_SCALE * size
    placed = 0
    for g in np.unique(group[group >= 0]):
        who = np.flatnonzero(group == g)
        fixed = who[~movable[who]]
        centre = c[fixed[0]].copy() if fixed.size else c[who].mean(axis=0)
        dist = np.hypot(c[who, 0] - centre[0], c[who, 1] - centre[1])
        # immovable first (by index), then by distance from the centre, then by index
        who = who[np.lexsort((who, dist, movable[who]))]
        k = np.arange(who.size, dtype=np.float64)
        r = np.sqrt(k + 0.5)
        # the spiral shifted so that its point 0 is the centre
        c[who, 0] = centre[0] + step * (r * np.cos(k * GOLDEN_ANGLE) - math.sqrt(0.5))
        c[who, 1] = centre[1] + step * (r * np.sin(k * GOLDEN_ANGLE))
        placed += who.size
    return placed
