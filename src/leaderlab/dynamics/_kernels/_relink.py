"""The compiled loop of a network that follows the agents: neighbour search by a cell list,
each pair's one weight, the Laplacian rows rebuilt when the links change, and the linear step
(``euler``'s and ``saturated``'s, capped or not) between relinks.

Bit for bit. Between relinks the step is the linear family's (``_linear``): every follower row
summed in increasing column order from 0.0, the same cap (:func:`._linear._cap2`), ``y = x +
dt u``, the criterion's sums in follower order, so with a link set that never changes a run
performs exactly the static loop's floating-point operations. The Laplacian rows of a new link
set are built as ``Network.laplacian`` builds them (degrees summed in column order, ``-w`` off
the diagonal, no stored zeros), so the initial network's links give its rows exactly (tested).
"""

import numpy as np

from ..._jit import njit
from ._common import criterion_met2
from ._linear import _cap2

__all__ = ["link_rows", "laplacian_rows", "moving_steps", "pair_weight", "pair_candidates",
           "lost_followers", "initial_candidates", "gershgorin_max", "MARGIN", "BUDGET", "MET", "BLOWN",
           "TARGET", "SAMPLE"]

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@njit(nogil=True)
def pair_weight(key, n, i, j, high):
    """:func:`leaderlab.spectral._moving.pair_weights` for one pair (``i < j``)."""
    z = np.uint64(key) + (np.uint64(i) * np.uint64(n) + np.uint64(j) + np.uint64(1)) * _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    z = z ^ (z >> np.uint64(31))
    u = np.float64(z >> np.uint64(11)) * 2.0**-53
    return high * (1.0 - u)


@njit(nogil=True, inline="always")
def _find(indptr, indices, i, j):
    """Position of column ``j`` in the sorted row ``i``, or -1."""
    lo = indptr[i]
    hi = indptr[i + 1]
    while lo < hi:
        mid = (lo + hi) // 2
        c = indices[mid]
        if c < j:
            lo = mid + 1
        elif c > j:
            hi = mid
        else:
            return mid
    return -1


@njit(nogil=True)
def pair_candidates(x, reach):
    """The pairs ``(i, j)``, ``i < j``, at distance ``sqrt(dx*dx + dy*dy) <= reach`` at the
    positions ``x`` ((n, 2)), sorted by ``(i, j)``, found by a cell list: cells at least
    ``reach`` wide (and no more than about 4 n of them, for a sparse crowd in a wide arena:
    wider cells only add candidates, which the distance test removes), the 3 x 3 cells around
    each agent searched."""
    n = x.shape[0]
    xmin = np.inf
    ymin = np.inf
    xmax = -np.inf
    ymax = -np.inf
    for i in range(n):
        xmin = min(xmin, x[i, 0])
        xmax = max(xmax, x[i, 0])
        ymin = min(ymin, x[i, 1])
        ymax = max(ymax, x[i, 1])
    cs = reach
    span = max(xmax - xmin, ymax - ymin)
    if span / cs > 2.0 * np.sqrt(n) + 2.0:
        cs = span / (2.0 * np.sqrt(n) + 2.0)
    ncx = int((xmax - xmin) / cs) + 1
    ncy = int((ymax - ymin) / cs) + 1
    cell = np.empty(n, np.int64)
    start = np.zeros(ncx * ncy + 1, np.int64)
    for i in range(n):
        cx = min(int((x[i, 0] - xmin) / cs), ncx - 1)
        cy = min(int((x[i, 1] - ymin) / cs), ncy - 1)
        cell[i] = cx * ncy + cy
        start[cell[i] + 1] += 1
    for c in range(ncx * ncy):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(n, np.int64)
    for i in range(n):
        members[fill[cell[i]]] = i
        fill[cell[i]] += 1
    cap = max(16, 8 * n)
    ci = np.empty(cap, np.int64)
    cj = np.empty(cap, np.int64)
    row = np.empty(n, np.int64)
    q = 0
    for i in range(n):
        cx = cell[i] // ncy
        cy = cell[i] % ncy
        m = 0
        for ox in range(max(cx - 1, 0), min(cx + 2, ncx)):
            for oy in range(max(cy - 1, 0), min(cy + 2, ncy)):
                c = ox * ncy + oy
                for t in range(start[c], start[c + 1]):
                    j = members[t]
                    if j <= i:
                        continue
                    dx = x[i, 0] - x[j, 0]
                    dy = x[i, 1] - x[j, 1]
                    if np.sqrt(dx * dx + dy * dy) <= reach:
                        row[m] = j
                        m += 1
        row[:m].sort()
        if q + m > cap:
            cap = max(2 * cap, q + m)
            g1 = np.empty(cap, np.int64)
            g1[:q] = ci[:q]
            ci = g1
            g2 = np.empty(cap, np.int64)
            g2[:q] = cj[:q]
            cj = g2
        for a in range(m):
            ci[q] = i
            cj[q] = row[a]
            q += 1
    return ci[:q].copy(), cj[:q].copy()


@njit(nogil=True)
def _candidate_weights(n, ci, cj, b_indptr, b_indices, b_data, key, high):
    """Each candidate pair's one weight: the initial network's, else :func:`pair_weight`."""
    w = np.empty(ci.size)
    for q in range(ci.size):
        p = _find(b_indptr, b_indices, ci[q], cj[q])
        w[q] = b_data[p] if p >= 0 else pair_weight(key, n, ci[q], cj[q], high)
    return w


@njit(nogil=True)
def _was_linked(ci, cj, indptr, indices):
    out = np.zeros(ci.size, np.bool_)
    for q in range(ci.size):
        out[q] = _find(indptr, indices, ci[q], cj[q]) >= 0
    return out


@njit(nogil=True, inline="always")
def _linked(x, i, j, radius, reach, was):
    """Whether ``i`` and ``j`` are linked at ``x``: within ``radius``, or within ``reach`` if
    linked before (``was``)."""
    dx = x[i, 0] - x[j, 0]
    dy = x[i, 1] - x[j, 1]
    d = np.sqrt(dx * dx + dy * dy)
    return d <= radius or (was and d <= reach)


@njit(nogil=True)
def _link_flags(x, ci, cj, radius, reach, was, out):
    """Which candidates are linked at ``x``: within ``radius``, or within ``reach`` if linked
    before (``was``). Returns how many differ from ``was``."""
    diff = 0
    for q in range(ci.size):
        f = _linked(x, ci[q], cj[q], radius, reach, was[q])
        out[q] = f
        if f != was[q]:
            diff += 1
    return diff


@njit(nogil=True)
def _symmetric_csr(n, ci, cj, cw, flags):
    """The CSR arrays (sorted columns) of the symmetric weights of the flagged pairs."""
    lower = np.zeros(n, np.int64)
    indptr = np.zeros(n + 1, np.int64)
    for q in range(ci.size):
        if flags[q]:
            indptr[ci[q] + 1] += 1
            indptr[cj[q] + 1] += 1
            lower[cj[q]] += 1
    for i in range(n):
        indptr[i + 1] += indptr[i]
    m = indptr[n]
    indices = np.empty(m, np.int64)
    weights = np.empty(m)
    lo_fill = indptr[:-1].copy()
    hi_fill = indptr[:-1] + lower
    # Pairs come sorted by (i, j): row j's columns i < j arrive in increasing i, row i's
    # columns j > i in increasing j.
    for q in range(ci.size):
        if flags[q]:
            i = ci[q]
            j = cj[q]
            indices[hi_fill[i]] = j
            weights[hi_fill[i]] = cw[q]
            hi_fill[i] += 1
            indices[lo_fill[j]] = i
            weights[lo_fill[j]] = cw[q]
            lo_fill[j] += 1
    return indptr, indices, weights


@njit(nogil=True)
def link_rows(x, radius, reach, old_indptr, old_indices, b_indptr, b_indices, b_data, key, high):
    """The links at the positions ``x`` ((n, 2)), as the CSR arrays of the symmetric weights
    ``(indptr, indices, weights)``, columns sorted, no diagonal.

    A pair is linked when its distance ``sqrt(dx*dx + dy*dy)`` is at most ``radius``, or at most
    ``reach`` (``radius + hysteresis``) if it is a link of ``old`` (CSR structure of the previous
    links). Weights: ``base``'s (``b_*``, the initial network) where it links the pair, else
    :func:`pair_weight`."""
    n = x.shape[0]
    ci, cj = pair_candidates(x, reach)
    was = _was_linked(ci, cj, old_indptr, old_indices)
    flags = np.empty(ci.size, np.bool_)
    _link_flags(x, ci, cj, radius, reach, was, flags)
    cw = _candidate_weights(n, ci, cj, b_indptr, b_indices, b_data, key, high)
    return _symmetric_csr(n, ci, cj, cw, flags)


@njit(nogil=True)
def lost_followers(indptr, indices, leader_mask):
    """Followers with no path to a leader in the links (breadth-first from every leader)."""
    n = indptr.size - 1
    seen = leader_mask.copy()
    queue = np.empty(n, np.int64)
    h = 0
    t = 0
    for i in range(n):
        if leader_mask[i]:
            queue[t] = i
            t += 1
    while h < t:
        i = queue[h]
        h += 1
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if not seen[j]:
                seen[j] = True
                queue[t] = j
                t += 1
    return n - t


@njit(nogil=True)
def _pairwise(a, lo, n):
    """numpy's pairwise sum of ``a[lo:lo + n]`` (``pairwise_sum`` in its loops), operation for
    operation: eight accumulators up to 128 terms, halves above."""
    if n < 8:
        res = 0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    if n <= 128:
        r0 = a[lo]
        r1 = a[lo + 1]
        r2 = a[lo + 2]
        r3 = a[lo + 3]
        r4 = a[lo + 4]
        r5 = a[lo + 5]
        r6 = a[lo + 6]
        r7 = a[lo + 7]
        i = 8
        while i < n - (n % 8):
            r0 += a[lo + i]
            r1 += a[lo + i + 1]
            r2 += a[lo + i + 2]
            r3 += a[lo + i + 3]
            r4 += a[lo + i + 4]
            r5 += a[lo + i + 5]
            r6 += a[lo + i + 6]
            r7 += a[lo + i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise(a, lo, n2) + _pairwise(a, lo + n2, n - n2)


@njit(nogil=True)
def laplacian_rows(indptr, indices, weights):
    """The CSR Laplacian ``D - W`` of the weights' CSR arrays (sorted columns), as
    ``Network.laplacian`` stores it: each degree as scipy's row sum computes it (numpy's
    ``add.reduceat``: the first weight plus the pairwise sum of the rest), ``-w`` off the
    diagonal, the diagonal at its sorted place and absent on rows without links."""
    n = indptr.size - 1
    nnz = indptr[n]
    l_indptr = np.zeros(n + 1, np.int64)
    l_indices = np.empty(nnz + n, np.int64)
    l_data = np.empty(nnz + n)
    q = 0
    for i in range(n):
        a = indptr[i]
        m = indptr[i + 1] - a
        deg = weights[a] + _pairwise(weights, a + 1, m - 1) if m > 0 else 0.0
        placed = m == 0
        for p in range(indptr[i], indptr[i + 1]):
            j = indices[p]
            if not placed and j > i:
                l_indices[q] = i
                l_data[q] = deg
                q += 1
                placed = True
            l_indices[q] = j
            l_data[q] = -weights[p]
            q += 1
        if not placed:
            l_indices[q] = i
            l_data[q] = deg
            q += 1
        l_indptr[i + 1] = q
    return l_indptr, l_indices[:q].copy(), l_data[:q].copy()


@njit(nogil=True)
def _near_pairs(x, ci, cj, radius, reach, band):
    """The candidates whose distance at ``x`` is within ``band`` of ``radius`` or of ``reach``:
    the only ones whose link can change before an agent has moved ``band / 2`` from ``x``."""
    out = np.empty(ci.size, np.int64)
    m = 0
    for q in range(ci.size):
        dx = x[ci[q], 0] - x[cj[q], 0]
        dy = x[ci[q], 1] - x[cj[q], 1]
        d = np.sqrt(dx * dx + dy * dy)
        if abs(d - radius) < band or abs(d - reach) < band:
            out[m] = q
            m += 1
    return out[:m].copy()


@njit(nogil=True)
def initial_candidates(x, radius, reach, skin, b_indptr, b_indices, b_data, key, high):
    """The loop's ``cand`` at the initial positions (links within ``radius``) and the links'
    weight arrays."""
    n = x.shape[0]
    ci, cj = pair_candidates(x, reach + skin)
    cw = _candidate_weights(n, ci, cj, b_indptr, b_indices, b_data, key, high)
    was = np.zeros(ci.size, np.bool_)
    flags = np.empty(ci.size, np.bool_)
    _link_flags(x, ci, cj, radius, radius, was, flags)
    w_ip, w_ix, w_d = _symmetric_csr(n, ci, cj, cw, flags)
    # How far any agent may have moved since the candidates and since the near list were made
    # (inf: no near list yet, the first relink tests every candidate).
    moved = np.array([0.0, np.inf])
    return (ci, cj, cw, flags, np.zeros(0, np.int64), moved), (w_ip, w_ix, w_d)


@njit(nogil=True)
def gershgorin_max(w_ip, w_d, followers):
    """``2 max_i d_i`` over the followers (weighted degrees): Gershgorin's bound on
    ``lambda_max(L_FF)``."""
    g = 0.0
    for r in range(followers.size):
        i = followers[r]
        d = 0.0
        for p in range(w_ip[i], w_ip[i + 1]):
            d += w_d[p]
        g = max(g, 2.0 * d)
    return g


#: The factor by which the criterion must fail on the residual's bound before the loop steps on
#: without the current network's limit (see :func:`moving_steps`): a margin far beyond the
#: rounding of the residual and of the limit's solve.
MARGIN = 100.0

# Why the loop stopped (``moving_steps``' ``reason``).
BUDGET = 0
MET = 1
BLOWN = 2
TARGET = 3
SAMPLE = 4


@njit(nogil=True)
def _cannot_hold(rs0, rs1, gmax, error, use_norm):
    """Whether the criterion surely fails against the limit of the links whose residual ``r = L x``
    (followers' rows) has the squared norms ``rs0``, ``rs1`` per axis: ``|x_F - x_F*| >= |r| /
    lambda_max(L_FF) >= |r| / gmax`` on each axis, tested with :data:`MARGIN`."""
    if not gmax > 0.0:
        return False
    s = 1.0 / (gmax * MARGIN) ** 2
    return not criterion_met2(rs0 * s, rs1 * s, error, use_norm)


@njit(nogil=True)
def _residual2(l_ip, l_ix, l_d, followers, x):
    """The squared norms per axis of the followers' rows of ``L x``, summed as the step sums them."""
    rs0 = 0.0
    rs1 = 0.0
    for r in range(followers.size):
        i = followers[r]
        a0 = 0.0
        a1 = 0.0
        for p in range(l_ip[i], l_ip[i + 1]):
            j = l_ix[p]
            a0 += l_d[p] * x[j, 0]
            a1 += l_d[p] * x[j, 1]
        rs0 += a0 * a0
        rs1 += a1 * a1
    return rs0, rs1


@njit(nogil=True)
def moving_steps(x, buf, xc, followers, leader_mask, target, fresh, dt, error, use_norm, n_steps,
                 start_step, relink_every, cap_mode, vmax, top, radius, reach, skin, band, links, cand,
                 base, key, high, check, dirty, sample_at):
    """At most ``n_steps`` linear steps (``x <- x + dt cap(-(L x))`` for the followers) from the
    state ``x`` (``buf`` holds the leaders' rows too), relinking before every step whose global
    number ``g`` (``start_step`` + steps done) is a positive multiple of ``relink_every``.
    Relinking twice at the same positions changes nothing, so a call may start at a step whose
    relink an earlier call did.

    ``links`` = ``(w_indptr, w_indices, w_data, l_indptr, l_indices, l_data)``: the current
    links' weights and Laplacian; ``cand`` = ``(ci, cj, cw, flags, near, moved)``: the
    candidate pairs (within ``reach + skin`` where they were found), their weights, which are
    linked, the near list (the candidates within ``band`` of a threshold where it was made) and
    ``moved`` (updated in place), how far any agent may have moved since the candidates and
    since the near list were made (the sum of ``dt`` times each step's largest speed, leaders
    standing still; inf: no near list). The candidates are found again when ``moved[0] > skin /
    2``, so every pair within ``reach`` is a candidate; while ``moved[1] < band / 2`` only the
    near list's distances are tested (a pair further from both thresholds cannot have crossed
    one: its distance changed by less than ``band``), else every candidate's, and the near
    list is made again: every link is decided by the distance test of every relink, as if
    every pair were tested. ``base`` = the initial network's weights (CSR).
    A change of the links is applied at once (its Laplacian rebuilt, the followers cut off from
    every leader counted, the positions copied to ``xc``).

    The criterion (Definition 1 against the limit of the current links). While ``fresh``,
    ``target`` is that limit and the criterion is checked after every step. After a change the
    limit is not known (``fresh`` False) and the loop steps on only while the criterion surely
    fails: the residual ``r = L x`` of the followers' rows, which every step sums anyway, bounds
    the distance to the limit from below, ``|x_F - x_F*| >= |r| / lambda_max(L_FF)``, with
    Gershgorin's ``lambda_max(L_FF) <= 2 max_F d_i`` (:func:`_cannot_hold`). Where the bound
    does not exclude the criterion the loop stops (``TARGET``) before the step, or, for the old
    links' limit at a change, before applying it, for the caller to compute the limit and test
    the criterion exactly. So the criterion is tested on every state, as a loop that solves for
    the limit at every change would. ``check`` False: the current links' limit is known to meet
    the criterion at links that differ from them (not a stop); no test until the links change.

    ``dirty``: the links changed since the caller last sampled the rate; with it the loop stops
    (``SAMPLE``) before the relink of the first step ``g >= sample_at``.

    Returns ``(steps, reason, changes, last_change, cut_step, cut_count, lost, cur, other, links,
    cand, fresh, check, dirty)``: why it stopped (``BUDGET``, ``MET``, ``BLOWN``: the squared
    errors passed 1e200, a diverging step, ``TARGET``, ``SAMPLE``), pairs added plus removed, the
    step of the last change (-1: none), the first step with followers cut off (-1: none) and
    their number, the followers cut off at the last change (-1: no change), the array holding
    the last state."""
    w_ip, w_ix, w_d, l_ip, l_ix, l_d = links
    ci, cj, cw, flags, near, moved = cand
    b_ip, b_ix, b_d = base
    n = x.shape[0]
    nf = followers.size
    vmax2 = vmax * vmax
    max_speed2 = top[0]
    half = 0.5 * skin
    # Half the band, less a margin for the rounding of the displacements.
    reuse = 0.5 * band * (1.0 - 1e-6)
    nflag = np.count_nonzero(flags)
    gmax = gershgorin_max(w_ip, w_d, followers)
    cur = x
    nxt = buf
    steps = 0
    reason = BUDGET
    changes = 0
    last_change = -1
    cut_step = -1
    cut_count = 0
    lost = -1
    new_flags = np.empty(ci.size, np.bool_)
    while steps < n_steps:
        g = start_step + steps
        if dirty and g >= sample_at:
            reason = SAMPLE
            break
        if g > 0 and g % relink_every == 0:
            if moved[0] > half:
                ci, cj = pair_candidates(cur, reach + skin)
                cw = _candidate_weights(n, ci, cj, b_ip, b_ix, b_d, key, high)
                flags = _was_linked(ci, cj, w_ip, w_ix)
                nflag = np.count_nonzero(flags)
                new_flags = np.empty(ci.size, np.bool_)
                moved[0] = 0.0
                moved[1] = np.inf
            # Links that are no candidates any more (moved apart beyond reach + skin since
            # the last relink) are removed too.
            dropped = w_ip[n] // 2 - nflag
            if moved[1] < reuse:
                # Only the near list can have crossed a threshold: count its flips, and write
                # the new flags only when there are some.
                diff = 0
                for t in range(near.size):
                    q = near[t]
                    if _linked(cur, ci[q], cj[q], radius, reach, flags[q]) != flags[q]:
                        diff += 1
                if diff:
                    new_flags[:] = flags
                    for t in range(near.size):
                        q = near[t]
                        new_flags[q] = _linked(cur, ci[q], cj[q], radius, reach, flags[q])
            else:
                diff = _link_flags(cur, ci, cj, radius, reach, flags, new_flags)
                near = _near_pairs(cur, ci, cj, radius, reach, band)
                moved[1] = 0.0
            diff += dropped
            if diff:
                if check and not fresh:
                    rs0, rs1 = _residual2(l_ip, l_ix, l_d, followers, cur)
                    if not _cannot_hold(rs0, rs1, gmax, error, use_norm):
                        # The old links' limit is needed: stop before the change (its flags
                        # are not kept: the next call tests every candidate again).
                        reason = TARGET
                        moved[1] = np.inf
                        break
                tmpf = flags
                flags = new_flags
                new_flags = tmpf
                w_ip, w_ix, w_d = _symmetric_csr(n, ci, cj, cw, flags)
                l_ip, l_ix, l_d = laplacian_rows(w_ip, w_ix, w_d)
                nflag = w_ip[n] // 2
                gmax = gershgorin_max(w_ip, w_d, followers)
                changes += diff
                last_change = g
                lost = lost_followers(w_ip, w_ix, leader_mask)
                if lost > 0 and cut_step < 0:
                    cut_step = g
                    cut_count = lost
                xc[:] = cur
                fresh = False
                check = True
                dirty = True
        bound = check and not fresh
        step2 = 0.0
        sq0 = 0.0
        sq1 = 0.0
        rs0 = 0.0
        rs1 = 0.0
        for r in range(nf):
            i = followers[r]
            a0 = 0.0
            a1 = 0.0
            for p in range(l_ip[i], l_ip[i + 1]):
                j = l_ix[p]
                c = l_d[p]
                a0 += c * cur[j, 0]
                a1 += c * cur[j, 1]
            rs0 += a0 * a0
            rs1 += a1 * a1
            u0, u1, s2 = _cap2(a0, a1, cap_mode, vmax, vmax2)
            if s2 > step2:
                step2 = s2
            y0 = cur[i, 0] + dt * u0
            y1 = cur[i, 1] + dt * u1
            nxt[i, 0] = y0
            nxt[i, 1] = y1
            e0 = y0 - target[r, 0]
            e1 = y1 - target[r, 1]
            sq0 += e0 * e0
            sq1 += e1 * e1
        if bound and not _cannot_hold(rs0, rs1, gmax, error, use_norm):
            # The state before this step may meet the criterion of the current links: stop
            # before taking it (nothing of it is kept), for the caller to compute their limit.
            reason = TARGET
            break
        if step2 > max_speed2:
            max_speed2 = step2
        # No agent moved further than dt times the step's largest speed (leaders stand still),
        # with a margin for rounding.
        ds = dt * np.sqrt(step2) * (1.0 + 1e-9) + 1e-12
        moved[0] += ds
        moved[1] += ds
        tmp = cur
        cur = nxt
        nxt = tmp
        steps += 1
        if not sq0 + sq1 < 1e200:
            # Diverging (an unstable step on the current links): stopped before the states
            # overflow, reported as not met with ``blown``.
            reason = BLOWN
            break
        if check and fresh and criterion_met2(sq0, sq1, error, use_norm):
            reason = MET
            break
    top[0] = max_speed2
    return (steps, reason, changes, last_change, cut_step, cut_count, lost, cur, nxt,
            (w_ip, w_ix, w_d, l_ip, l_ix, l_d), (ci, cj, cw, flags, near, moved), fresh, check, dirty)
