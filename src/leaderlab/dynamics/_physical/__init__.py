"""The ``physical`` model: e-puck2 robots with bodies. The ``epuck2`` differential-drive robot
(same constants, same look-ahead point, same per-wheel limit) plus a rigid disc body per robot,
contacts between bodies and a bounded traction force, in the pymunk (Chipmunk2D) engine.

What is modelled
----------------
- Each robot is a dynamic disc in the plane, centred on its wheel axle: ``radius = 0.037`` m
  (Webots' E-puck PROTO: the body's bounding cylinder, radius 0.037), ``mass = 0.13`` kg (the
  PROTO's ``mass`` for ``version "2"``), moment of inertia ``8.74869e-05`` kg m^2 about the
  vertical axis (the PROTO's ``inertiaMatrix``).
- The wheels command, every step, the motion ``(v, w)`` that ``epuck2`` would make: the same
  consensus velocity of the look-ahead point ``offset`` ahead of the axle, the same map to
  wheel speeds and the same per-wheel limit (imported from ``_epuck2`` and ``_kernels``). The
  body is driven towards the chord velocity of that step's exact arc (so that, unobstructed, it
  lands where ``epuck2`` puts it) by a **traction** impulse of at most ``mu m g dt``, ``mu = 1``
  (Webots' default ``coulombFriction``), ``g = 9.81`` m/s^2: a force of at most 1.28 N. The
  turning is driven the same way, by a torque of at most ``mu m g axle / 2`` (each wheel carries
  half the weight, half an axle from the centre). A robot pushed harder than that slides.
- Leaders are parked robots: their wheels command zero, held by the same bounded traction, so
  a crowd can push them; the followers' protocol then uses where they are (the leaders'
  displacement is reported). ``anchor_leaders=True`` makes them immovable instead (the paper's
  stubborn agents taken literally: their bodies' mass and moment multiplied by ``ANCHOR``, their
  velocity zeroed every step).
- Contacts between bodies are rigid, frictionless (``body_friction = 0``: smooth shells; give a
  value for Coulomb friction between robots) and inelastic; optional ``arena`` walls
  ``(xmin, ymin, xmax, ymax)`` in metres, none by default.

What is not: per-wheel slip (traction acts on the body as a whole, isotropically), sensors,
communication delay (every robot sees every neighbour's position exactly, as in the paper's
runs), motor dynamics (besides the optional ``wheel_accel`` of ``epuck2``).

Pushing
-------
Traction is one bound on the body as a whole: a force of at most ``mu m g`` in any direction and,
independently, a turning torque of at most ``mu m g axle / 2`` (two friction-limited wheels give
less than both at once). A parked leader holds with the same bound, so a follower driving into it
is a tie: no net force, and the pair keeps the speed the inelastic impact left, ``v / 2`` = 0.077
m/s from full speed, for as long as the follower drives; two or more in a row out-push the hold
and approach the top speed (0.131 m/s in a row of two or three). ``body_friction`` (Coulomb
friction between shells, default 0; Webots' default ``ContactProperties`` have ``coulombFriction
1`` between robots) changes neither: the push is along the line of centres. This is the
optimistic end. A 3-D e-puck built from Webots' PROTO in MuJoCo (centre of mass 15 mm up, the
skid 0.1 mm above the floor, velocity-servoed wheels; ``tests/dynamics/mujoco_models.py``) tips
onto its skid when stalled, and a lone follower pushes its parked leader at 0.017 m/s with
frictionless shells, 0.047 m/s with shell friction 1, and not at all when shells touch only at
mid-height with friction 1; two or three push 14-40% slower than here (docs/BODIES.md). How far a
crowd moves its leader here bounds what wheels would do from above.

The engine in SI units
----------------------
pymunk's defaults are set for pixels. Here: gravity 0 (the plane is the floor), no damping,
``collision_slop = 1e-4`` m (pymunk's default 0.1 would allow 10 cm of overlap),
``collision_bias`` such that 20% of an overlap is removed per step (the default, 10% per 1/60
s, would let the traction push bodies millimetres into each other at 1 ms), ``iterations = 10``
(pymunk's default; 20 changes the largest overlap in a packed cluster by 0.01 mm). Contacts are found after each step's motion (no
continuous collision detection), so two bodies closing at speed ``s`` can overlap by up to
``s dt`` plus the slop before the contact pushes them apart: at most 0.41 mm for two e-puck2s
at full speed; every run reports its ``min_distance``.

Initial overlaps: the network's positions are the controlled points, so two bodies may start
overlapping. Before the first step they are separated (each overlapping pair pushed apart along
the line of centres, followers first; leaders only when two leaders overlap), and the largest
shift is reported as ``info["initial_shift"]``. A crowd (more than 64 centres within a cell two
radii wide, as when many robots start on one point; or piles on a few nearby points, or a wide
region packed past 0.8 of the densest packing, ``_loop.CROWD_WINDOWS``) cannot be unpacked by
pushing pairs within its rounds: its
bodies are first placed on a sunflower spiral about its first leader or its centroid, at least
two radii apart (``_loop.spread_crowds``; their count is ``info["crowd_at_start"]``). Only an arena
smaller than the discs' densest packing, or bodies that still overlap after all that, are
``impossible``. When leaders had to move, the limit state is
that of the moved leaders (``info["leaders_moved_at_start"]``).

Formations
----------
With a formation (``simulate(..., formation=...)``, :mod:`.._formation`) the bodies stay where
they are and the followers' wheels follow the protocol on ``x - d``: each step's row sums less
the constant ``(L d)_F``; the limit is the formation's. A formation task (``shift``/``rotation``)
whose goal has two positions closer than ``2 radius + 2 offset + 1 cm`` (bodies could not hold
them whatever their headings) is not stepped: status ``infeasible``, measured at its start.

Convergence with bodies
-----------------------
- ``feasible``: no two limit positions (leaders' positions and the followers' limit, the
  controlled points) closer than two radii, decided before stepping (:func:`limit_feasible`).
  Because the body centre sits ``offset`` behind its point, a feasible limit can still be
  blocked by unlucky headings, and an infeasible one is reachable only through lucky headings
  (never closer than ``2 radius - 2 offset``): the run says what happened.
- ``converged`` and ``time``: Definition 1 as in ``epuck2`` (the first step at which the
  criterion holds).
- ``settle_time``: the first time ``t`` after which no robot (body centre or controlled point)
  moves more than ``settle_tol = 1e-3`` m from where it was at ``t`` during the next
  ``settle_window = 1`` s, sampled every 50 ms (so to within 50 ms); ``inf`` when the run ends
  before that. A run stops when it has settled and cannot reach the limit by itself: the limit
  is infeasible, or a robot is touching another, or a leader has been moved. A feasible run that
  settles without contact goes on to Definition 1.
- ``residual_error``: the criterion's value (the paper's per-axis 2-norms over the followers,
  the larger of the two; the 2-norm of both with ``criterion="norm"``) of the distance from the
  ideal limit at the end of the run, in m.
- ``contacts``: pairs of robots that were ever in contact (surfaces at most ``CONTACT_GAP`` =
  0.1 mm apart); ``min_distance``: the smallest distance between two body centres during the
  run, m (two radii when touching); ``leader_displacement``: the largest distance a leader's
  point was moved from its position, m.

Speed
-----
The step loop runs compiled (numba, ``_loop``), calling the engine's C functions directly:
pymunk's batch interface (``pymunk.batch``: the iterator functions that read and write every
body into one float buffer) and ``cpSpaceStep``, through their addresses, so that no Python runs
per step. A step of 100 bodies in open space costs the engine about 4 microseconds; a Python
round trip per step would cost more than the engine itself. ``_pymunk`` is the only module that
touches pymunk's private internals (and checks pymunk's version and layout before a run).
"""

import math
import sys

import numpy as np

from ..._declare import CONVERGED, IMPOSSIBLE, INFEASIBLE, MAX_STEPS, Boolean, Interval, Numbers, Observable
from ..._declare import SETTLED as SETTLED_STATUS
from ..._errors import LeaderlabError
from ...network._validation import check_memory
from ...spectral._convergence_rate import convergence_rate
from ...spectral._limit_state import limit_state
from .._avoidance import AVOIDANCE_DEFAULTS as _AV
from .._avoidance import AVOIDANCE_OPTIONS, avoidance_info, barrier_of, check_avoidance, safety_distance
from .._epuck2 import AXLE, OFFSET, ROBOT_OPTIONS, WHEEL_MAX, WHEEL_RADIUS, check_headings, robot_options
from .._kernels._common import planar_workspace
from .._kernels._offsets import offset_bias
from .._stepping import not_converged_reason, progress_chunk
from ._loop import (BUDGET, F_LEAD2, F_MAX_V2, F_MAX_W, F_MIN_D2, F_SQ0, F_SQ1, I_CONTACTS,
                    I_LAST_SAMPLE, I_STEPS, I_STREAK, I_TOUCH, MET, SETTLED, Params, Tracks,
                    body_loop, separate, spread_crowds)
from ._pymunk import READ_FIELDS as RF
from ._pymunk import Engine, engine_read

__all__ = ["run", "limit_feasible", "check_options", "formation_positions", "settle_samples", "OPTIONS", "OBSERVABLES", "RADIUS",
           "MASS", "MOMENT", "MU", "GRAVITY", "CONTACT_GAP", "SETTLE_SAMPLE"]

#: What robots with bodies measure beyond every result's core (see "Convergence with bodies").
OBSERVABLES = (
    Observable("feasible", "", "higher", "no two limit positions closer than two body radii "
               "(decided before stepping)", kind="bool"),
    Observable("settle_time", "s", "lower", "first time after which no robot moves more than "
               "settle_tol over settle_window (inf: never)", time=True),
    Observable("residual_error", "m", "lower", "the criterion's value of the distance from the "
               "ideal limit at the end of the run"),
    Observable("contacts", "", "lower", "pairs of robots ever in contact", kind="int"),
    Observable("min_distance", "m", "none", "smallest distance between two body centres during "
               "the run (two radii when touching)"),
    Observable("leader_displacement", "m", "lower", "largest distance a leader was pushed from its "
               "position"),
)

RADIUS = 0.037
MASS = 0.13
MOMENT = 8.74869e-05
MU = 1.0
GRAVITY = 9.81
CONTACT_GAP = 1e-4
SETTLE_SAMPLE = 0.05
COLLISION_SLOP = 1e-4
BIAS_PER_STEP = 0.2
ITERATIONS = 10
#: Mass factor of anchored leaders: a crowd's push moves them by rounding errors only.
ANCHOR = 1e9
#: Above this many robots the pairwise contact record (n^2 bits) is refused.
MAX_ROBOTS = 20_000

_DBL_MAX = sys.float_info.max
#: The smallest mass (kg) and moment of inertia (kg m^2): the engine keeps 1 / mass and
#: 1 / moment and multiplies each step's force and torque (zero here) by them, and below
#: 1 / DBL_MAX these are inf and 0 * inf is NaN. Chipmunk aborts the whole process on a mass that
#: is not finite (``cpBodySetMass`` asserts ``mass < INFINITY``), so an anchored leader's
#: ``mass * ANCHOR`` must stay finite as well (:func:`check_options`).
MIN_INERTIA = 1.0 / _DBL_MAX
#: The largest body radius, m (2**22 m, 4,194 km): the initial separation leaves 1 nm between
#: touching bodies, which float64 resolves at their centres' distance only while 2 radius < 2**23
#: m (there one unit in the last place is 1.9e-9 m). Measured beyond it, on the paper's network
#: (100 robots, k = 5): at 1e12 m the bodies overlap by 3.4 mm (the engine's 0.1 mm slop is below
#: rounding), at 1e20 m by 30% of a diameter, and at 1e100 m the states are NaN after two steps.
RADIUS_MAX = 2**22
#: settle_tol is compared, squared, with squared displacements: its square must be finite.
SETTLE_TOL_MAX = math.sqrt(_DBL_MAX)
#: pymunk hands ``iterations`` to Chipmunk's ``cpSpaceSetIterations``, a C int (pymunk raises
#: OverflowError at 2**31), which must be at least 1 (Chipmunk asserts it).
ITERATIONS_MAX = 2**31 - 1

#: The model's options: the e-puck2's (``_epuck2.ROBOT_OPTIONS``) and the bodies' (see
#: :func:`run`); the bounds are the engine's and float64's limits above.
OPTIONS = {
    **ROBOT_OPTIONS,
    "radius": [Interval(float, 0, RADIUS_MAX, closed="neither")],
    "mass": [Interval(float, MIN_INERTIA, _DBL_MAX)],
    "moment": [Interval(float, MIN_INERTIA, _DBL_MAX)],
    # inf: traction without bound, the robots never slide.
    "mu": [Interval(float, 0, math.inf, closed="right", inf=True)],
    # Finite: the engine bounds each friction impulse by friction times a normal impulse that may
    # be 0, and inf * 0 is NaN.
    "body_friction": [Interval(float, 0, None)],
    "arena": [None, Numbers(4, what="(xmin, ymin, xmax, ymax), four finite numbers in m")],
    "anchor_leaders": [Boolean()],
    "settle_tol": [Interval(float, 0, SETTLE_TOL_MAX, closed="right")],
    "settle_window": [Interval(float, 0, None, closed="neither")],
    "iterations": [Interval(int, 1, ITERATIONS_MAX)],
    **AVOIDANCE_OPTIONS,
}


def settle_samples(settle_window, dt, max_steps):
    """``(sample_every, window, slots)`` of the settle test: a sample every ``sample_every``
    steps, a window of ``window`` samples, and the running window (a ring) of ``slots`` samples
    that holds them.

    A window longer than the run can sample (``max_steps // sample_every`` samples after the
    first) can never be completed: it is then counted as that many plus one (the same verdict:
    never settled) and the ring has one slot, so that a huge ``settle_window`` allocates nothing.
    """
    sample_every = max(1, int(round(SETTLE_SAMPLE / dt)))
    last = max_steps // sample_every
    samples = settle_window / (sample_every * dt)
    if not math.isfinite(samples) or samples > last:
        return sample_every, last + 1, 1
    window = max(1, int(math.ceil(samples)))
    return sample_every, window, window + 1


def check_options(options, *, n, dt=None, max_steps=None):
    """The checks of :data:`OPTIONS` between options and against the run's size: headings one
    per agent, at most ``MAX_ROBOTS`` robots, an arena at least one robot wide, anchored
    leaders' masses finite for the engine, and the settle window's ring (``slots * n * 32``
    bytes, :func:`settle_samples`) within memory."""
    check_headings(options["headings"], n, "physical")
    if n > MAX_ROBOTS:
        raise LeaderlabError(f"the physical model takes at most {MAX_ROBOTS} robots, got n == {n}")
    radius, arena = options["radius"], options["arena"]
    if arena is not None and (arena[2] - arena[0] < 2 * radius or arena[3] - arena[1] < 2 * radius):
        raise LeaderlabError(f"model 'physical' option arena == {tuple(arena)!r}: narrower than one robot "
                             f"(2 radius == {2 * radius:g} m)")
    check_avoidance("physical", {k: options[k] for k in AVOIDANCE_OPTIONS}, radius=radius,
                    offset=options["offset"])
    if options["anchor_leaders"] and not math.isfinite(options["mass"] * ANCHOR):
        raise LeaderlabError(f"model 'physical' option mass == {options['mass']!r} with anchor_leaders: must "
                             f"be at most {_DBL_MAX / ANCHOR:.6g} (anchored leaders weigh {ANCHOR:g} times "
                             "the mass, and the engine takes finite masses only)")
    if dt is not None and max_steps is not None:
        _, window, slots = settle_samples(options["settle_window"], dt, max_steps)
        check_memory(32 * slots * n, f"the physical model's settle window ({window} samples of {n} robots)")


def impossible_start(centres, radius, arena):
    """Why the bodies cannot start as separated bodies (a reason), or None.

    An arena smaller than the discs' area over the densest packing's density (pi / sqrt 12), and
    bodies still overlapping by more than 1% of a diameter after the initial separation (an
    arena that cannot hold them, or bodies far larger than their spacing), are physically
    impossible set-ups: a run of them is status ``impossible``, not stepped.
    """
    n = len(centres)
    if arena is not None:
        area = (arena[2] - arena[0]) * (arena[3] - arena[1])
        need = n * math.pi * radius**2 / (math.pi / math.sqrt(12.0))
        if need > area:
            return (f"the arena {tuple(arena)!r} ({area:.3g} m^2) cannot hold {n} bodies of radius {radius:g} m "
                    f"(at least {need:.3g} m^2 at the densest packing)")
    if n < 2:
        return None
    from scipy.spatial import cKDTree

    d = cKDTree(centres).query(centres, k=2)[0][:, 1]
    overlap = 2 * radius - float(d.min())
    if not math.isfinite(overlap) or overlap > 0.02 * radius:
        return (f"the bodies still overlap by {overlap:.3g} m after the initial separation "
                f"(radius {radius:g} m, closest centres {float(d.min()):.3g} m apart)")
    return None


def formation_positions(options):
    """Bodies collide where they are: formations run on the true positions (``problem.offsets``,
    :mod:`.._formation`)."""
    return True


def limit_feasible(limit, radius=RADIUS):
    """Whether discs of ``radius`` can sit at every position of ``limit`` ((n, 2), m): no two
    closer than ``2 radius``.

    Returns ``(feasible, pairs, closest)``: ``pairs`` the (m, 2) int64 array of the pairs closer
    than two radii (i < j, sorted), ``closest`` the smallest distance between two positions (inf
    for fewer than two).

    Examples
    --------
    >>> import numpy as np
    >>> ok, pairs, d = limit_feasible(np.array([[0.0, 0.0], [0.05, 0.0], [1.0, 0.0]]))
    >>> bool(ok), pairs.tolist(), float(d)
    (False, [[0, 1]], 0.05)
    """
    from scipy.spatial import cKDTree

    x = np.asarray(limit, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 2:
        raise LeaderlabError(f"limit must have shape (n, 2), got {x.shape}")
    if x.shape[0] < 2:
        return True, np.zeros((0, 2), dtype=np.int64), math.inf
    tree = cKDTree(x)
    cand = tree.query_pairs(2.0 * radius, output_type="ndarray").astype(np.int64)
    if cand.size:
        d = np.linalg.norm(x[cand[:, 0]] - x[cand[:, 1]], axis=1)
        cand = cand[d < 2.0 * radius]
        cand = cand[np.lexsort((cand[:, 1], cand[:, 0]))]
    dist, _ = tree.query(x, k=2)
    return cand.shape[0] == 0, cand, float(dist[:, 1].min())


# -- calling the engine's C functions from compiled code ------------------------------------------

class _Simulation:
    """One ``physical`` run set up, its state packed once: the engine, the compiled loop's
    arguments (``ws`` the followers' rows, ``prm`` what it reads, ``trk`` what it carries from
    call to call) and what the run reports of its start; ``loop(budget)`` runs the loop."""

    def __init__(self, problem, params, theta):
        arena, radius, offset = params["arena"], params["radius"], params["offset"]
        n, dt, leaders, followers = problem.n, problem.dt, problem.leaders, problem.followers
        is_leader = np.zeros(n, dtype=np.bool_)
        is_leader[leaders] = True

        # Bodies start where their points are, overlaps separated (followers first).
        h0 = np.stack([np.cos(theta), np.sin(theta)], axis=1)
        centres = np.ascontiguousarray(problem.x0 - offset * h0)
        start = centres.copy()
        arena_arr = np.asarray(arena if arena is not None else (0.0, 0.0, 0.0, 0.0), dtype=np.float64)
        # Crowds (bodies piled on a spot) first onto a spiral: pushing pairs apart cannot unpack them.
        self.spread = spread_crowds(centres, ~is_leader, radius)
        self.rounds = separate(centres, ~is_leader, radius, arena_arr, arena is not None, 10_000)
        self.impossible = impossible_start(centres, radius, arena)
        self.shift = np.linalg.norm(centres - start, axis=1)
        points0 = centres + offset * h0
        target = problem.target
        self.limit_full = problem.limit_full
        self.moved_leaders = bool(np.any(self.shift[leaders] > 0))
        d = problem.offsets
        if self.moved_leaders:
            # The leaders start elsewhere: the limit is theirs.
            if d is None:
                target = np.ascontiguousarray(limit_state(problem.net, leaders, points0))
            else:
                target = np.ascontiguousarray(limit_state(problem.net, leaders, points0 - d) + d[followers])
            self.limit_full = points0.copy()
            self.limit_full[followers] = target
        self.feasible, self.close_pairs, self.closest = limit_feasible(self.limit_full, radius)
        # A formation task is run only when its bodies can hold the goal whatever their headings.
        self.clearance = safety_distance(radius, offset, _AV["avoidance_margin"])
        self.blocked = problem.task and not limit_feasible(self.limit_full, 0.5 * self.clearance)[0]
        self.bias = offset_bias(problem.net, followers, d)

        anchored = is_leader & params["anchor_leaders"]
        factor = np.where(anchored, ANCHOR, 1.0)
        self.engine = Engine(centres, theta, radius=radius, masses=params["mass"] * factor,
                             moments=params["moment"] * factor, friction=params["body_friction"],
                             arena=arena, iterations=params["iterations"], slop=COLLISION_SLOP,
                             # Chipmunk removes 1 - bias^dt of an overlap per step.
                             collision_bias=(1.0 - BIAS_PER_STEP) ** (1.0 / dt))
        engine_read(self.engine.refs)  # the state buffer holds the start from now on
        self.rate = convergence_rate(problem.net, leaders)
        self.ws = planar_workspace(problem.indptr, problem.indices, problem.data, followers)
        self.sample_every, window, slots = settle_samples(params["settle_window"], dt, problem.max_steps)
        mu, mass, moment = params["mu"], params["mass"], params["moment"]
        self.amax = mu * GRAVITY
        self.alpha_max = mu * mass * GRAVITY * 0.5 * params["axle"] / moment
        p = np.ascontiguousarray(points0.reshape(-1))
        self.prm = Params(
            followers=followers, is_leader=is_leader,
            # Anchored leaders' velocities are set to zero outright (an unbounded hold).
            hold=np.where(anchored, np.inf, 1.0),
            tgt=np.ascontiguousarray(target.reshape(-1)), home=p.copy(), dt=dt,
            error=problem.error, use_norm=problem.use_norm, offset=offset,
            wheel_radius=params["wheel_radius"], axle=params["axle"],
            wheel_max=params["wheel_max"], dw=params["wheel_accel"] * dt, amax=self.amax,
            alpha_max=self.alpha_max, contact=2.0 * radius + CONTACT_GAP, feasible=self.feasible,
            sample_every=self.sample_every, window=window, tol2=params["settle_tol"] ** 2)
        fs = np.zeros(8)
        fs[F_MIN_D2] = np.inf
        it = np.zeros(8, dtype=np.int64)
        it[I_STREAK] = -1
        it[I_LAST_SAMPLE] = -1
        self.trk = Tracks(
            p=p, pprev=p.copy(), wheels=np.zeros((followers.size, 2)), ring=np.zeros((slots, n, 4)),
            order=np.argsort(centres[:, 0], kind="stable").astype(np.int64),
            bits=np.zeros((n, (n + 63) // 64), dtype=np.uint64), fs=fs, it=it)
        self.bar = barrier_of(params, radius=radius, is_leader=is_leader, points=points0)

    def loop(self, budget):
        """Run the loop for at most ``budget`` more steps; returns its status."""
        if self.bar is None and self.bias is None:
            return body_loop(self.engine.refs, self.ws, self.prm, self.trk, budget)
        return body_loop(self.engine.refs, self.ws, self.prm, self.trk, budget, self.bar, self.bias)

    def snapshot(self):
        """The controlled points (n, 2) and the bodies' headings (n,), copied."""
        n = self.prm.is_leader.size
        return self.trk.p.reshape(n, 2).copy(), self.engine.refs.state[0:RF * n:RF].copy()


def run(problem, *, seed=None, validate_only=False, wheel_radius=WHEEL_RADIUS, axle=AXLE,
        wheel_max=WHEEL_MAX, offset=OFFSET, wheel_accel=np.inf, headings=None, radius=RADIUS,
        mass=MASS, moment=MOMENT, mu=MU, body_friction=0.0, arena=None, anchor_leaders=False,
        settle_tol=1e-3, settle_window=1.0, iterations=ITERATIONS, avoidance=_AV["avoidance"],
        avoidance_margin=_AV["avoidance_margin"], avoidance_range=_AV["avoidance_range"],
        avoidance_gain=_AV["avoidance_gain"]):
    """Run the ``physical`` model (SI units; values checked by :data:`OPTIONS` and
    :func:`check_options`).

    Parameters
    ----------
    wheel_radius, axle, wheel_max, offset, wheel_accel, headings : float or array_like
        The e-puck2 robot's, as for ``epuck2`` (:func:`leaderlab.dynamics._epuck2.run`).
    radius : float
        Body radius, m, in (0, 2**22) (default 0.037, the E-puck PROTO's).
    mass : float
        Body mass, kg (default 0.13); with ``anchor_leaders`` at most DBL_MAX / ANCHOR.
    moment : float
        Moment of inertia about the vertical axis, kg m^2 (default 8.74869e-05).
    mu : float
        Traction coefficient, > 0 (default 1, Webots' ``coulombFriction``); ``inf`` for traction
        without bound.
    body_friction : float
        Coulomb friction between bodies and with the walls, finite and >= 0 (default 0).
    arena : (xmin, ymin, xmax, ymax), optional
        Walls, m; at least one robot wide and tall. Default: none.
    anchor_leaders : bool
        Make the leaders immovable (default False: parked robots that can be pushed).
    settle_tol : float
        Settling tolerance, m, in (0, 1.34e154] (default 1e-3).
    settle_window : float
        Settling window, s, finite and > 0 (default 1); a window longer than the run is never
        completed (the run does not settle) and costs no memory.
    iterations : int
        The engine's solver iterations per step, 1 to 2**31 - 1 (a C int; default 10).
    avoidance, avoidance_margin, avoidance_range, avoidance_gain : str or float
        Collision avoidance (default None: off) and its parameters, as for ``epuck2``
        (:mod:`leaderlab.dynamics._avoidance`).
    """
    params, theta = robot_options(problem, seed, wheel_radius=wheel_radius, axle=axle,
                                  wheel_max=wheel_max, offset=offset, wheel_accel=wheel_accel,
                                  headings=headings, model="physical")
    params.update(radius=radius, mass=mass, moment=moment, mu=mu, body_friction=body_friction,
                  arena=None if arena is None else list(arena),
                  anchor_leaders=bool(anchor_leaders), settle_tol=settle_tol,
                  settle_window=settle_window, iterations=iterations)
    params.update(check_avoidance("physical", {
        "avoidance": avoidance, "avoidance_margin": avoidance_margin,
        "avoidance_range": avoidance_range, "avoidance_gain": avoidance_gain},
        radius=radius, offset=params["offset"]))
    if validate_only:
        return params
    sim = _Simulation(problem, params, theta)
    it, fs, n, dt = sim.trk.it, sim.trk.fs, problem.n, problem.dt
    r = problem.record_every
    traj, traj_th, tsteps = None, None, None
    # an impossible set-up, or a formation blocked for good, is not stepped
    max_steps = 0 if (sim.blocked or sim.impossible) else problem.max_steps
    if r is None and problem.progress is not None:
        # body_loop resumes exactly where it returned: the chunks step what one call would.
        chunk = progress_chunk(problem)
        while True:
            before = int(it[I_STEPS])
            status = sim.loop(min(chunk, max_steps - before))
            problem.progress(int(it[I_STEPS]), max_steps)
            if status != BUDGET or int(it[I_STEPS]) >= max_steps or int(it[I_STEPS]) == before:
                break
    elif r is None:
        status = sim.loop(max_steps)
    else:
        first = sim.snapshot()
        traj, traj_th, tsteps = [first[0]], [first[1]], [0]
        while True:
            before = int(it[I_STEPS])
            status = sim.loop(min(r, max_steps - before))
            total = int(it[I_STEPS])
            if total != tsteps[-1]:
                pts, th = sim.snapshot()
                traj.append(pts)
                traj_th.append(th)
                tsteps.append(total)
            if problem.progress is not None:
                problem.progress(total, max_steps)
            if status != BUDGET or total >= max_steps or total == before:
                break
        traj = np.stack(traj)
        traj_th = np.stack(traj_th)
        tsteps = np.asarray(tsteps, dtype=np.int64)
    steps = int(it[I_STEPS])
    met = status == MET
    radius, state = params["radius"], sim.engine.refs.state
    per_axis = np.sqrt(fs[[F_SQ0, F_SQ1]])
    residual = float(np.sqrt(fs[F_SQ0] + fs[F_SQ1])) if problem.use_norm else float(per_axis.max())
    streak = int(it[I_STREAK])
    settle_time = streak * sim.sample_every * dt if streak >= 0 else math.inf
    min_distance = float(np.sqrt(fs[F_MIN_D2])) if n > 1 else math.inf
    if sim.impossible:
        met, end, reason = False, IMPOSSIBLE, f"physically impossible set-up: {sim.impossible}"
    elif met:
        end, reason = CONVERGED, None
    elif sim.blocked:
        end = INFEASIBLE
        reason = (f"formation infeasible with bodies, not run: two goal positions {sim.closest:.3g} m apart, "
                  f"below 2 radius + 2 offset + margin == {sim.clearance:g} m")
    elif not sim.feasible:
        i, j = sim.close_pairs[0]
        end = INFEASIBLE
        reason = (f"limit infeasible with bodies: {len(sim.close_pairs)} pair"
                  f"{'s' if len(sim.close_pairs) != 1 else ''} of limit positions closer than two "
                  f"radii ({2 * radius:g} m; closest {sim.closest:.3g} m, agents {i} and {j})")
    elif status == SETTLED:
        why = "a leader was pushed" if fs[F_LEAD2] > 0 else "robots in contact"
        end, reason = SETTLED_STATUS, f"settled before reaching the limit ({why})"
    else:
        end, reason = MAX_STEPS, not_converged_reason(problem)
    if (not met and status == BUDGET and not sim.blocked and not sim.impossible
            and not math.isfinite(settle_time)):
        reason += "; not settled either"
    info = {
        "initial_headings": theta, "final_headings": state[0:RF * n:RF].copy(),
        "max_wheel_speed": float(fs[F_MAX_W]), "residual_per_axis": per_axis.tolist(),
        "initial_shift": float(sim.shift.max()) if n else 0.0, "separation_rounds": int(sim.rounds),
        "leaders_moved_at_start": sim.moved_leaders, "infeasible_pairs": int(len(sim.close_pairs)),
        "closest_limit_distance": sim.closest, "touching_at_end": int(it[I_TOUCH]),
        "max_overlap": max(0.0, 2 * radius - min_distance),
        "final_centres": state[:RF * n].reshape(n, RF)[:, 1:3].copy(),
        "engine": {"collision_slop": COLLISION_SLOP, "bias_per_step": BIAS_PER_STEP,
                   "iterations": params["iterations"], "traction_accel": sim.amax,
                   "traction_angular_accel": sim.alpha_max},
    }
    if sim.spread:
        info["crowd_at_start"] = sim.spread  # bodies of crowds put on a spiral
    if sim.bar is not None:
        info["avoidance"] = avoidance_info(sim.bar)
    out = dict(
        converged=bool(met), time=steps * dt if met else math.inf, steps=steps, rate=sim.rate,
        final_state=sim.trk.p.reshape(n, 2).copy(), max_speed=float(np.sqrt(fs[F_MAX_V2]) / dt),
        status=end, reason=reason, params=params, info=info,
        observables=dict(feasible=bool(sim.feasible), settle_time=float(settle_time), residual_error=residual,
                         contacts=int(it[I_CONTACTS]), min_distance=min_distance,
                         leader_displacement=float(np.sqrt(fs[F_LEAD2]))),
    )
    if sim.moved_leaders:
        out["limit_state"] = sim.limit_full
    if r is not None:
        out["trajectory"] = traj
        out["trajectory_steps"] = tsteps
        info["trajectory_headings"] = traj_th
    return out
