"""Compiled step loops of the time-stepping models, on the CSR arrays of the Laplacian.

The loops work on the full state ``x`` of shape (n, d) with C order. ``indptr, indices, data``
is the CSR Laplacian with the leaders' rows emptied, so the leaders never move; rows are summed
in increasing column order, the order of scipy's CSR product, and no fast-math flags are set
(so LLVM does not fuse multiply-adds). With the cap disabled the linear loop therefore performs
exactly the floating-point operations of the plain loop ``x = x - dt * (L_g @ x)``.

Every loop runs at most ``n_steps`` steps from a given state and returns where it stopped, so
the caller can run long simulations in chunks (to record a decimated trajectory without
preallocating it for ``max_steps``).
"""

import numba
import numpy as np

__all__ = ["linear_loop", "unicycle_loop", "CAP_NONE", "CAP_NORM", "CAP_PER_AXIS"]

CAP_NONE = 0
CAP_NORM = 1
CAP_PER_AXIS = 2


@numba.njit(cache=True, nogil=True)
def _criterion(sq, error, use_norm):
    # sq holds the per-axis sums of squared deviations.
    if use_norm:
        t = 0.0
        for k in range(sq.size):
            t += sq[k]
        return np.sqrt(t) <= error
    for k in range(sq.size):
        if np.sqrt(sq[k]) > error:
            return False
    return True


@numba.njit(cache=True, nogil=True)
def linear_loop(indptr, indices, data, x, buf, followers, target, dt, error, use_norm,
                n_steps, cap_mode, vmax, stop_on_criterion):
    """Explicit Euler steps ``x_i <- x_i + dt * cap(-(L x)_i)`` for the followers.

    Returns ``(steps_done, met, max_speed, x_final)``: ``met`` is True when the criterion
    held on the returned state (checked before the first step and after every step), and
    ``x_final`` is whichever of ``x`` and ``buf`` holds the last state. ``max_speed`` is the
    largest follower speed (2-norm of the applied velocity) over the steps taken.
    """
    nf = followers.size
    d = x.shape[1]
    sq = np.zeros(d)
    for r in range(nf):
        i = followers[r]
        for k in range(d):
            e = x[i, k] - target[r, k]
            sq[k] += e * e
    met = _criterion(sq, error, use_norm)
    if met and stop_on_criterion:
        return 0, True, 0.0, x
    # Leaders' rows are constant: copy them once into the second buffer.
    buf[:, :] = x
    cur = x
    nxt = buf
    vmax2 = vmax * vmax
    max_speed2 = 0.0
    steps = 0
    u = np.empty(d)
    while steps < n_steps:
        for k in range(d):
            sq[k] = 0.0
        if d == 2:
            # The paper's planar case, with the two axes in registers.
            for r in range(nf):
                i = followers[r]
                a0 = 0.0
                a1 = 0.0
                for p in range(indptr[i], indptr[i + 1]):
                    j = indices[p]
                    w = data[p]
                    a0 += w * cur[j, 0]
                    a1 += w * cur[j, 1]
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
                if s2 > max_speed2:
                    max_speed2 = s2
                y0 = cur[i, 0] + dt * u0
                y1 = cur[i, 1] + dt * u1
                nxt[i, 0] = y0
                nxt[i, 1] = y1
                e0 = y0 - target[r, 0]
                e1 = y1 - target[r, 1]
                sq[0] += e0 * e0
                sq[1] += e1 * e1
        else:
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
        met = _criterion(sq, error, use_norm)
        if met and stop_on_criterion:
            break
    return steps, met, np.sqrt(max_speed2), cur


@numba.njit(cache=True, nogil=True)
def unicycle_loop(indptr, indices, data, p, buf, theta, wheels, followers, target, dt, error,
                  use_norm, n_steps, offset, radius, axle, wheel_max, accel_max):
    """Differential-drive robots driving their look-ahead points by the consensus velocity.

    ``p`` (n, 2) holds the controlled points, ``theta`` (n,) the headings and ``wheels``
    (nf, 2) the (left, right) wheel speeds of the followers, all updated in place except ``p``
    (double-buffered with ``buf``). Returns ``(steps_done, met, max_point_speed,
    max_wheel_speed, p_final)``.

    Each step: u = -(L p)_i; body-frame command v = c u_x + s u_y, w = (-s u_x + c u_y) / offset;
    wheel speeds (v -+ w axle/2) / radius, both scaled by one factor so that neither exceeds
    ``wheel_max``; then, if ``accel_max`` is finite, each wheel's change is clipped to
    ``accel_max * dt``. The wheel speeds are held for the step (zero-order hold) and the axle
    centre moves along the exact arc of the resulting (v, w).
    """
    nf = followers.size
    sq = np.zeros(2)
    for r in range(nf):
        i = followers[r]
        for k in range(2):
            e = p[i, k] - target[r, k]
            sq[k] += e * e
    met = _criterion(sq, error, use_norm)
    if met:
        return 0, True, 0.0, 0.0, p
    buf[:, :] = p
    cur = p
    nxt = buf
    half = 0.5 * axle
    dw = accel_max * dt
    max_v = 0.0
    max_w = 0.0
    steps = 0
    while steps < n_steps:
        sq[0] = 0.0
        sq[1] = 0.0
        for r in range(nf):
            i = followers[r]
            a0 = 0.0
            a1 = 0.0
            for q in range(indptr[i], indptr[i + 1]):
                j = indices[q]
                w = data[q]
                a0 += w * cur[j, 0]
                a1 += w * cur[j, 1]
            th = theta[i]
            c = np.cos(th)
            s = np.sin(th)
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
                pl = wheels[r, 0]
                pr = wheels[r, 1]
                wl = min(max(wl, pl - dw), pl + dw)
                wr = min(max(wr, pr - dw), pr + dw)
            wheels[r, 0] = wl
            wheels[r, 1] = wr
            aw = max(abs(wl), abs(wr))
            if aw > max_w:
                max_w = aw
            v = radius * 0.5 * (wr + wl)
            om = radius * (wr - wl) / axle
            # Axle centre from the controlled point, then the exact arc for constant (v, w).
            cx = cur[i, 0] - offset * c
            cy = cur[i, 1] - offset * s
            dth = om * dt
            th2 = th + dth
            c2 = np.cos(th2)
            s2 = np.sin(th2)
            if abs(dth) > 1e-9:
                rr = v / om
                cx += rr * (s2 - s)
                cy -= rr * (c2 - c)
            else:
                # Second-order expansion of the arc: the chord of a nearly straight move.
                cx += v * dt * np.cos(th + 0.5 * dth)
                cy += v * dt * np.sin(th + 0.5 * dth)
            theta[i] = th2
            y0 = cx + offset * c2
            y1 = cy + offset * s2
            sp = np.sqrt((y0 - cur[i, 0]) ** 2 + (y1 - cur[i, 1]) ** 2) / dt
            if sp > max_v:
                max_v = sp
            nxt[i, 0] = y0
            nxt[i, 1] = y1
            e0 = y0 - target[r, 0]
            e1 = y1 - target[r, 1]
            sq[0] += e0 * e0
            sq[1] += e1 * e1
        tmp = cur
        cur = nxt
        nxt = tmp
        steps += 1
        met = _criterion(sq, error, use_norm)
        if met:
            break
    return steps, met, max_v, max_w, cur
