"""Leaders that move: the options every moving-leader model declares, the leaders' trajectory and
the followers' steady tracking target.

The paper's leaders never move. With leader motion the leaders follow a trajectory given as data
(the followers still run ``x_F' = -(L_FF x_F + L_FL x_L)``, or a model's version of it):

- ``leader_velocity=(vx, vy)``: every leader moves at this common constant velocity, m/s, from
  ``t = 0`` on (a convoy); ``x_L(t) = x_L(0) + v t``.
- ``waypoints={leader: [[x, y], ...], ...}`` with ``leader_speed`` (m/s): each listed leader
  drives from its initial position through its waypoints in order, in straight lines at
  ``leader_speed``, and stops at its last one; leaders not listed stay where they are.
- ``leader_path``: a callable ``f(t) -> (k, d)`` array, the k leaders' positions (in sorted
  leader order) at time ``t`` in seconds (Python only; configs cannot hold a callable).

In the speed-limited models the leaders' speed is bounded as the robots' is: a common velocity
or ``leader_speed`` above ``v_max`` is cut to ``v_max`` (kept in the result's ``params``), and a
``leader_path`` step longer than ``v_max dt`` is shortened to that length (the leader then trails
its path).

The tracking target. Write ``A = -L_FF^{-1} L_FL`` (so the static limit is ``x_F* = A x_L``,
and ``A 1 = 1``). When the leaders' velocities ``V`` are constant, the error ``e = x_F - A x_L``
obeys ``e' = -L_FF e - A V``; it converges at rate ``lambda_min(L_FF)`` to the steady lag
``e_ss = -L_FF^{-1} A V``. For a common velocity ``v``, ``A V = 1 v`` and ``e_ss = -h v`` with
``h = L_FF^{-1} 1``, the hitting times of the random walk absorbed at the leaders: follower ``i``
trails by ``h_i |v|``. The explicit Euler loop has exactly the same steady lag (its error obeys
``e <- (I - dt L_FF) e - dt A V``). The target the models' convergence time is measured against
(Definition 1 applied to a moving target) is the steady tracking trajectory of the leaders'
current velocities,

    target(t) = A x_L(t) - c L_FF^{-1} A V(t),

with ``c = 1`` for the first-order models and ``c = k_d / k_p`` for the double integrator. For a
common velocity that is ``x_F*(t) - c h v``. For waypoints the velocities are piecewise
constant, so the target jumps where a leader turns or stops; after the last leader has reached
its last waypoint ``V = 0`` and the target is the static limit of the leaders' final positions:
the convergence time is then the time after which the followers stay within ``error`` of that
limit. For a ``leader_path`` ``V(t)`` is the path's difference quotient over the last step (0 at t = 0).
"""

import math

import numpy as np

from .._declare import ArrayLike, CallableValue, Interval, Table, _is_int
from .._errors import LeaderlabError

__all__ = ["MOTION_OPTIONS", "MOTION_DEFAULTS", "MOTION_OBSERVABLES", "LeaderMotion", "leader_motion",
           "check_motion", "hitting_times"]

_MAX_WAYPOINTS = 10**6


class _Waypoints(Table):
    """``{leader id: [[x, y], ...]}``: a non-empty table, each key a node id (an int, or its
    decimal text as TOML and JSON keys are), each value a non-empty 2-D array of finite numbers."""

    def accepts(self, value):
        if not isinstance(value, dict) or not value:
            return False
        for key, pts in value.items():
            if not (_is_int(key) and key >= 0) and not (isinstance(key, str) and key.isdigit()):
                return False
            if isinstance(pts, (str, bytes, dict)) or pts is None:
                return False
            try:
                arr = np.asarray(pts, dtype=np.float64)
            except (TypeError, ValueError, OverflowError):
                return False
            if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1 or arr.size > _MAX_WAYPOINTS:
                return False
            if not np.all(np.isfinite(arr)):
                return False
        return True

    def normalise(self, value):
        return {int(k): np.asarray(v, dtype=np.float64).tolist() for k, v in sorted(
            value.items(), key=lambda kv: int(kv[0]))}

    def text(self):
        return ("a non-empty table {leader id: [[x, y], ...]} of waypoints (finite numbers, at "
                "least one point per leader)")


class _Velocity(ArrayLike):
    """A velocity: a list of finite numbers (one per coordinate), m/s."""

    def __init__(self):
        super().__init__(1)

    def accepts(self, value):
        if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
            return False
        try:
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            return False
        return arr.ndim == 1 and 1 <= arr.size <= 64 and bool(np.all(np.isfinite(arr)))

    def normalise(self, value):
        return tuple(float(v) for v in value)

    def text(self):
        return "a velocity (vx, vy) of finite numbers, m/s"


#: The leader-motion options every moving-leader model declares (part of its ``OPTIONS``).
MOTION_OPTIONS = {
    "leader_velocity": [None, _Velocity()],
    "waypoints": [None, _Waypoints("waypoints")],
    "leader_speed": [None, Interval(float, 0, None, closed="neither")],
    "leader_path": [None, CallableValue("a callable t -> (k, d) array of the leaders' positions, m")],
}
MOTION_DEFAULTS = {name: None for name in MOTION_OPTIONS}


def _observables():
    from .._declare import Observable

    return (
        Observable("lag_max", "m", "lower", "largest follower distance from its instantaneous limit "
                   "x_F*(t) when the leaders move (at the run's end; for waypoints when the leaders stop)"),
        Observable("lag_mean", "m", "lower", "mean follower distance from its instantaneous limit "
                   "x_F*(t) when the leaders move (same moment as lag_max)"),
        Observable("tracking_time", "s", "lower", "Definition 1 against the moving target "
                   "x_F*(t) - c h v (leaders moving; the static limit after waypoints end)", time=True),
        Observable("tracking_error", "m", "lower", "the criterion's value against the moving "
                   "target at the end of the run"),
    )


#: What a model with moving leaders measures (None for runs whose leaders do not move).
MOTION_OBSERVABLES = _observables()


def check_motion(options):
    """The combination rules of the motion options (their values are checked by the
    declaration): at most one trajectory, and ``leader_speed`` with ``waypoints`` only."""
    given = [k for k in ("leader_velocity", "waypoints", "leader_path") if options.get(k) is not None]
    if len(given) > 1:
        raise LeaderlabError(f"leader motion: give one of leader_velocity, waypoints, leader_path, "
                             f"not {' and '.join(given)}")
    if options.get("waypoints") is not None and options.get("leader_speed") is None:
        raise LeaderlabError("leader motion: waypoints need leader_speed, the leaders' speed in m/s (> 0)")
    if options.get("leader_speed") is not None and options.get("waypoints") is None:
        raise LeaderlabError("leader motion: leader_speed is the speed along waypoints; give waypoints too")


def moving(options):
    """Whether the options ask for moving leaders."""
    return any(options.get(k) is not None for k in ("leader_velocity", "waypoints", "leader_path"))


def motion_params(options):
    """The motion options as the result's ``params`` keep them (JSON-able)."""
    out = {}
    for k in MOTION_OPTIONS:
        v = options.get(k)
        if v is None:
            continue
        out[k] = repr(v) if k == "leader_path" else v
    return out


def hitting_times(problem):
    """``h = L_FF^{-1} 1``, the expected time for the continuous-time random walk with rates
    ``w_ij`` from each follower to hit a leader (in follower order)."""
    from ..spectral._limit_state import spd_solve

    return np.asarray(spd_solve(problem.l_ff, np.ones(problem.followers.size)), dtype=np.float64)


class LeaderMotion:
    """The leaders' trajectory of one run and the followers' tracking target (module docstring).

    Built by :func:`leader_motion`. ``segments`` (constant velocity and waypoints): tuples
    ``(t0, t1, X0, V)``, the leaders' positions ``X0`` (k, d) at ``t0`` and their velocities
    ``V`` on ``[t0, t1)``; the last segment ends at ``inf``. ``settle_time``: the time from which
    the target is steady (0 for a common velocity, the last arrival for waypoints, 0 for a path).
    """

    def __init__(self, problem, kind, *, segments=None, path=None, v_max=math.inf, params=None):
        self.problem, self.kind, self.segments, self.path = problem, kind, segments, path
        self.v_max = float(v_max)
        self.params = params or {}
        self.settle_time = 0.0 if kind != "waypoints" else segments[-1][0]
        self._seg_cache = {}
        self._a = None
        self._xl_last = None
        self._v_last = None

    # -- the leaders ----------------------------------------------------------------------------
    def _segment_index(self, t):
        starts = np.array([s[0] for s in self.segments])
        return np.searchsorted(starts, t, side="right") - 1

    def positions(self, steps):
        """The leaders' positions at ``steps * dt`` (constant velocity and waypoints): an array
        (m, k, d). A path's positions are made in order, by :meth:`chunk`."""
        t = np.asarray(steps, dtype=np.int64) * self.problem.dt
        if len(self.segments) == 1:
            _, _, x0, v = self.segments[0]
            return x0[None] + v[None] * t[:, None, None]
        idx = self._segment_index(t)
        out = np.empty((t.size,) + self.segments[0][2].shape)
        for j in np.unique(idx):
            t0, _, x0, v = self.segments[j]
            sel = idx == j
            out[sel] = x0[None] + v[None] * (t[sel] - t0)[:, None, None]
        return out

    def _path_value(self, t):
        p = self.problem
        try:
            val = np.asarray(self.path(float(t)), dtype=np.float64)
        except LeaderlabError:
            raise
        except Exception as exc:  # noqa: BLE001 - the user's callable
            raise LeaderlabError(f"leader_path({float(t)!r}) raised {type(exc).__name__}: {exc}") from None
        if val.shape != (p.leaders.size, p.d) or not np.all(np.isfinite(val)):
            raise LeaderlabError(f"leader_path({float(t)!r}) must return a ({p.leaders.size}, {p.d}) array "
                                 f"of finite numbers, got shape {val.shape}")
        return val

    def chunk(self, s_from, m, c=1.0):
        """The leaders' positions (m, k, d) and the target (m, nf, d) after the steps
        ``s_from + 1 .. s_from + m``. A path is read in order: each chunk continues the last."""
        steps = np.arange(s_from + 1, s_from + m + 1, dtype=np.int64)
        if self.kind != "path":
            return self.positions(steps), self.target(steps, c)
        dt = self.problem.dt
        prev = self._xl_last if self._xl_last is not None else self.problem.x0[self.problem.leaders]
        first = prev
        out = np.empty((m, self.problem.leaders.size, self.problem.d))
        for q, s in enumerate(steps):
            want = self._path_value(s * dt)
            if math.isfinite(self.v_max):
                # A step longer than v_max dt is shortened: the leader trails its path.
                step = want - prev
                norm = np.sqrt(np.sum(step * step, axis=1))
                lim = self.v_max * dt
                over = norm > lim
                if np.any(over):
                    want = want.copy()
                    want[over] = prev[over] + step[over] * (lim / norm[over])[:, None]
            out[q] = want
            prev = want
        self._xl_last = prev
        before = np.concatenate([first[None], out[:-1]])
        return out, self._path_target(out, (out - before) / dt, c)

    # -- the target -----------------------------------------------------------------------------
    def segment_terms(self, j, c):
        """Segment ``j``'s target terms ``(t0, A X0, A V, c L_FF^{-1} A V)``: the target is
        ``A X0 - c L_FF^{-1} A V + A V (t - t0)`` on it."""
        key = (j, c)
        if key not in self._seg_cache:
            t0, _, x0, v = self.segments[j]
            ax0 = self.limit_of(x0)
            av = self.limit_of(v)
            self._seg_cache[key] = (t0, ax0, av, c * self._solve(av) if c and np.any(v) else np.zeros_like(av))
        return self._seg_cache[key]

    def _solve(self, b):
        from ..spectral._limit_state import spd_solve

        return np.asarray(spd_solve(self.problem.l_ff, b), dtype=np.float64).reshape(b.shape)

    def limit_of(self, xl):
        """``A xl`` for leader rows ``xl`` (k, d): the static limit of those leader states
        (the map is linear, so it takes velocities too)."""
        from ..spectral._limit_state import limit_state

        p = self.problem
        full = np.zeros((p.n, p.d))
        full[p.leaders] = xl
        return np.asarray(limit_state(p.net, p.leaders, full), dtype=np.float64)

    def target(self, steps, c=1.0):
        """The tracking target at ``steps * dt`` (constant velocity and waypoints): an array
        (m, nf, d); ``c = 0`` gives the instantaneous static limit ``A x_L(t)``."""
        p = self.problem
        t = np.asarray(steps, dtype=np.int64) * p.dt
        idx = self._segment_index(t) if len(self.segments) > 1 else np.zeros(t.size, dtype=np.int64)
        out = np.empty((t.size, p.followers.size, p.d))
        for j in np.unique(idx):
            t0, ax0, av, lag = self.segment_terms(int(j), c)
            sel = idx == j
            out[sel] = (ax0 - lag)[None] + av[None] * (t[sel] - t0)[:, None, None]
        return out

    def initial_target(self, c=1.0):
        """The target at ``t = 0`` (nf, d) (a path's velocity is taken as 0 there)."""
        if self.kind == "path":
            return self.limit_of(self.problem.x0[self.problem.leaders])
        return self.target(np.zeros(1, dtype=np.int64), c)[0]

    def target_velocity(self, step):
        """The target's velocity ``A V`` at ``step * dt`` (nf, d): the followers' steady velocity
        (constant velocity and waypoints; a path's from its last step)."""
        if self.kind == "path":
            return np.zeros((self.problem.followers.size, self.problem.d)) if self._v_last is None else self._v_last
        j = int(self._segment_index(step * self.problem.dt)) if len(self.segments) > 1 else 0
        return self.segment_terms(j, 0.0)[2]

    def _a_matrix(self):
        if self._a is None:
            from ..network._validation import check_memory

            p = self.problem
            check_memory(8 * p.followers.size * max(p.leaders.size, p.d), "the leaders' influence matrix A")
            l_fl = p.net.laplacian[p.followers][:, p.leaders].toarray()
            self._a = -self._solve(l_fl)
        return self._a

    def _path_target(self, xl, vl, c):
        a = self._a_matrix()
        ax = np.einsum("fl,mld->mfd", a, xl)
        av = np.einsum("fl,mld->mfd", a, vl)
        self._v_last = av[-1]
        if not c:
            return ax
        m, nf, d = av.shape
        lag = self._solve(av.transpose(1, 0, 2).reshape(nf, m * d))
        return ax - c * lag.reshape(nf, m, d).transpose(1, 0, 2)


def leader_motion(problem, options, *, v_max=math.inf):
    """The :class:`LeaderMotion` of the motion ``options`` (already checked by the declaration
    and :func:`check_motion`) on ``problem``, or None when the leaders do not move. Checks what
    depends on the problem: the velocity's dimension, waypoints of leaders only."""
    p = problem
    xl0 = p.x0[p.leaders]
    params = motion_params(options)
    vel = options.get("leader_velocity")
    if vel is not None:
        v = np.asarray(vel, dtype=np.float64)
        if v.size != p.d:
            raise LeaderlabError(f"leader_velocity has {v.size} components for {p.d}-D states")
        speed = float(np.sqrt(v @ v))
        if speed > v_max:
            v = v * (v_max / speed)
            params["leader_velocity_applied"] = tuple(float(x) for x in v)
        vv = np.broadcast_to(v, xl0.shape).copy()
        return LeaderMotion(p, "velocity", segments=[(0.0, math.inf, xl0, vv)], v_max=v_max, params=params)
    wps = options.get("waypoints")
    if wps is not None:
        speed = float(options["leader_speed"])
        if speed > v_max:
            speed = v_max
            params["leader_speed_applied"] = speed
        pos = {int(l): r for r, l in enumerate(p.leaders)}
        unknown = sorted(int(k) for k in wps if int(k) not in pos)
        if unknown:
            raise LeaderlabError(f"waypoints for {', '.join(map(str, unknown[:5]))}"
                                 f"{' ...' if len(unknown) > 5 else ''}: not leaders of this run "
                                 f"(leaders: {', '.join(map(str, p.leaders[:10]))}{' ...' if p.leaders.size > 10 else ''})")
        legs = {}
        for key, pts in wps.items():
            arr = np.asarray(pts, dtype=np.float64)
            if arr.shape[1] != p.d:
                raise LeaderlabError(f"waypoints of leader {key} have {arr.shape[1]} coordinates for "
                                     f"{p.d}-D states")
            r = pos[int(key)]
            pts_all = np.vstack([xl0[r][None], arr])
            lengths = np.sqrt(np.sum(np.diff(pts_all, axis=0) ** 2, axis=1))
            times = np.concatenate([[0.0], np.cumsum(lengths / speed)])
            legs[r] = (pts_all, times)
        breaks = sorted({float(t) for _, ts in legs.values() for t in ts})
        segments = []
        for t0, t1 in zip(breaks, breaks[1:] + [math.inf]):
            x0 = xl0.copy()
            v = np.zeros_like(xl0)
            for r, (pts_all, times) in legs.items():
                j = np.searchsorted(times, t0, side="right") - 1
                if j >= times.size - 1:
                    x0[r] = pts_all[-1]
                    continue
                dur = times[j + 1] - times[j]
                d = pts_all[j + 1] - pts_all[j]
                v[r] = d / dur if dur > 0 else 0.0
                x0[r] = pts_all[j] + v[r] * (t0 - times[j])
            segments.append((t0, t1, x0, v))
        return LeaderMotion(p, "waypoints", segments=segments, v_max=v_max, params=params)
    path = options.get("leader_path")
    if path is not None:
        return LeaderMotion(p, "path", path=path, v_max=v_max, params=params)
    return None
