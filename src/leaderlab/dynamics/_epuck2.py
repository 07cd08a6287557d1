"""The ``epuck2`` model: every follower an e-puck2 differential-drive robot (beyond the paper,
closer to its Webots runs).

Robot parameters (defaults), with their sources:

- ``wheel_radius = 0.0205`` m: GCtronic's e-puck2 wheels (41 mm in diameter), which with
  ``wheel_max`` gives the paper's 15.4 cm/s. Webots' E-puck.proto has no radius field; it models
  the wheels as cylinders of 0.02 m (top speed 0.151 m/s there; README, "Webots").
- ``axle = 0.052`` m: Webots' E-puck.proto (the wheels' joints at +-0.026 m from the centre).
- ``wheel_max = 7.536`` rad/s: Webots' E-puck PROTO for ``version "2"`` (the e-puck2 stepper
  motors run at most 1200 steps/s at 1000 steps per wheel turn, 1.2 turns/s = 7.54 rad/s).
  Top linear speed ``wheel_radius * wheel_max = 0.1545`` m/s: the paper's 15.4 cm/s.
- ``offset = 0.026`` m: the controlled point's distance ahead of the wheel axle. Our choice, not
  the paper's: with ``offset = axle / 2`` a wheel saturates at the same point speed, 0.154 m/s,
  whether the point is pushed forwards or sideways (``|v| + |w| axle/2 <= wheel_radius *
  wheel_max`` and the sideways point speed is ``w * offset``), and the point stays inside the
  robot's 37 mm radius. Smaller offsets make turning in place dominate; larger ones move the
  point outside the body.
- ``wheel_accel = inf`` rad/s^2: no acceleration limit by default (Webots' motors can be given
  one through ``acceleration``); a finite value clips each wheel's change per step.
- ``headings``: initial headings, uniform in [0, 2 pi) from ``seed`` unless given.
- ``avoidance``: None (default) or ``"barrier"``, collision avoidance between the robots' bodies
  (discs of the e-puck2's radius, 0.037 m), with ``avoidance_margin``, ``avoidance_range`` and
  ``avoidance_gain`` (:mod:`leaderlab.dynamics._avoidance`).

The map from the consensus velocity ``u = -(L p)_i`` of the controlled point ``p`` to the
robot is the standard single-integrator-to-unicycle one: ``v = cos(th) u_x + sin(th) u_y``,
``w = (-sin(th) u_x + cos(th) u_y) / offset``, which makes ``p' = u`` exactly in continuous
time. Wheel commands ``(v -+ w axle / 2) / wheel_radius`` are scaled by one common factor so
that neither exceeds ``wheel_max`` (the direction of travel is kept), then held for the step;
the axle centre moves along the exact arc of the resulting ``(v, w)``.

The state of Definition 1 is the controlled points; leaders are parked robots whose controlled
points sit at their positions. The run stops at the first step where the criterion holds (as
the paper's inspector does); unlike the linear models, the turning of a robot can in principle
move the point out again afterwards, so this is the first entry into the error ball.
"""

import math

import numpy as np

from .._declare import ArrayLike, Interval
from .._errors import LeaderlabError
from ..network._validation import check_seed
from ..spectral._convergence_rate import convergence_rate
from ._avoidance import AVOIDANCE_DEFAULTS as _AV
from ._avoidance import AVOIDANCE_OPTIONS, BODY_RADIUS, avoidance_info, barrier_of, check_avoidance
from ._kernels._unicycle import unicycle_loop, unicycle_record
from ._kernels._offsets import offset_bias
from ._stepping import outcome, run_chunks, run_recorded

__all__ = ["run", "initial_headings", "robot_options", "check_options", "check_headings", "OPTIONS",
           "ROBOT_OPTIONS", "formation_positions", "WHEEL_RADIUS", "AXLE", "WHEEL_MAX", "OFFSET", "OBSERVABLES"]

#: What the model measures beyond every result's core: nothing (wheel speeds are in ``info``).
OBSERVABLES = ()

WHEEL_RADIUS = 0.0205
AXLE = 0.052
WHEEL_MAX = 7.536
OFFSET = AXLE / 2

_LENGTH = [Interval(float, 0, None, closed="neither")]
# A top wheel speed or acceleration of inf is no limit at all.
_UNBOUNDED = [Interval(float, 0, math.inf, closed="right", inf=True)]

#: The e-puck2 robot's options, shared with ``physical`` (see the module docstring): lengths in
#: m, wheel speeds in rad/s and rad/s^2, headings in rad (their number is checked against the
#: agents by :func:`check_options`).
ROBOT_OPTIONS = {
    "wheel_radius": _LENGTH,
    "axle": _LENGTH,
    "wheel_max": _UNBOUNDED,
    "offset": _LENGTH,
    "wheel_accel": _UNBOUNDED,
    "headings": [None, ArrayLike(1, what="one finite angle (rad) per agent")],
}
#: The model's options: the robot's and collision avoidance's (:mod:`._avoidance`).
OPTIONS = {**ROBOT_OPTIONS, **AVOIDANCE_OPTIONS}


def initial_headings(n, seed=None):
    """The ``n`` initial headings (rad, uniform in [0, 2 pi)) that ``run`` draws from ``seed``
    when none are given; the Webots export places its robots with the same draw."""
    return check_seed(seed).uniform(0.0, 2 * np.pi, n)


def check_headings(headings, n, model="epuck2"):
    """Given headings are one per agent (their values are checked by the declaration)."""
    if headings is not None and len(headings) != n:
        raise LeaderlabError(f"model {model!r} option headings has {len(headings)} angles: must be "
                             f"one per agent, {n}")


def check_options(options, *, n, dt=None, max_steps=None):
    """The checks of :data:`OPTIONS` that need the number of agents ``n``."""
    check_headings(options["headings"], n)
    check_avoidance("epuck2", {k: options[k] for k in AVOIDANCE_OPTIONS}, radius=BODY_RADIUS,
                    offset=options["offset"])


def formation_positions(options):
    """With collision avoidance the robots avoid each other where they are: formations then run
    on the true positions (``problem.offsets``), without it on ``x - d`` (:mod:`._formation`)."""
    return options["avoidance"] is not None


def robot_options(problem, seed, *, wheel_radius, axle, wheel_max, offset, wheel_accel, headings,
                  model="epuck2"):
    """The e-puck2's options (validated by :data:`ROBOT_OPTIONS` and :func:`check_options`) as
    the run's ``params``, and its initial headings: ``(params, theta)``.

    Shared by ``epuck2`` and ``physical`` (same robot, same defaults, same random headings for a
    seed)."""
    if problem.d != 2:
        raise LeaderlabError(f"the {model} model needs planar states (n, 2), got d == {problem.d}")
    if headings is None:
        theta = initial_headings(problem.n, seed)
    else:
        theta = np.array(headings, dtype=np.float64)
    params = {"wheel_radius": wheel_radius, "axle": axle, "wheel_max": wheel_max,
              "offset": offset, "wheel_accel": wheel_accel,
              "headings": "given" if headings is not None else "random"}
    return params, theta


def run(problem, *, seed=None, validate_only=False, wheel_radius=WHEEL_RADIUS, axle=AXLE,
        wheel_max=WHEEL_MAX, offset=OFFSET, wheel_accel=np.inf, headings=None,
        avoidance=_AV["avoidance"], avoidance_margin=_AV["avoidance_margin"],
        avoidance_range=_AV["avoidance_range"], avoidance_gain=_AV["avoidance_gain"]):
    """Run the ``epuck2`` model.

    Parameters
    ----------
    wheel_radius, axle, offset : float
        Lengths in m, finite and > 0 (defaults in the module docstring).
    wheel_max, wheel_accel : float
        The largest wheel speed (rad/s) and wheel acceleration (rad/s^2), > 0; ``inf`` for no
        limit (``wheel_accel``'s default).
    headings : array_like, optional
        One initial heading per agent, rad (default: uniform from ``seed``).
    avoidance : {None, "barrier"}
        Collision avoidance (default None: off); ``"barrier"``: safety barrier certificates
        (:mod:`leaderlab.dynamics._avoidance`).
    avoidance_margin, avoidance_range, avoidance_gain : float
        The barrier's margin (m, >= 0), sensing range (m, above the safety distance) and gain
        (1/s, > 0).
    """
    params, theta = robot_options(problem, seed, wheel_radius=wheel_radius, axle=axle,
                                  wheel_max=wheel_max, offset=offset, wheel_accel=wheel_accel,
                                  headings=headings)
    params.update(check_avoidance("epuck2", {
        "avoidance": avoidance, "avoidance_margin": avoidance_margin,
        "avoidance_range": avoidance_range, "avoidance_gain": avoidance_gain},
        radius=BODY_RADIUS, offset=params["offset"]))
    if validate_only:
        return params
    wheel_radius, axle, wheel_max, offset, wheel_accel = (
        params[k] for k in ("wheel_radius", "axle", "wheel_max", "offset", "wheel_accel"))
    rate = convergence_rate(problem.net, problem.leaders)
    p = problem.x0.copy()
    buf = np.empty_like(p)
    theta0 = theta.copy()
    wheels = np.zeros((problem.followers.size, 2))
    is_leader = np.zeros(problem.n, dtype=np.bool_)
    is_leader[problem.leaders] = True
    bar = barrier_of(params, radius=BODY_RADIUS, is_leader=is_leader, points=p)
    bias = offset_bias(problem.net, problem.followers, problem.offsets)
    more = () if bar is None and bias is None else (bar, bias)
    r = problem.record_every
    if r is None:
        top_w = [0.0]

        def call(state, n_steps):
            # The loop resumes exactly where it returned (headings and wheels are updated in place,
            # the barrier keeps its state): chunks (with progress) step what one call would.
            other = buf if state is not buf else p
            steps, met_, v_, w_, out = unicycle_loop(
                problem.indptr, problem.indices, problem.data, state, other, theta, wheels,
                problem.followers, problem.target, problem.dt, problem.error, problem.use_norm,
                n_steps, offset, wheel_radius, axle, wheel_max, wheel_accel, *more)
            top_w[0] = max(top_w[0], w_)
            return steps, met_, v_, out

        total, met, max_v, state, _, _ = run_chunks(problem, call, p)
        max_w = top_w[0]
    else:
        # The recording kernel runs the chunks of record_every steps itself.
        cur = [p, buf]

        def block(budget, bufs, rec_steps):
            a, b = cur
            steps, met, v_, w_, out, nrec = unicycle_record(
                problem.indptr, problem.indices, problem.data, a, b, theta, wheels,
                problem.followers, problem.target, problem.dt, problem.error, problem.use_norm,
                r, budget, offset, wheel_radius, axle, wheel_max, wheel_accel, bufs[0], bufs[1],
                bufs[2], rec_steps, *more)
            if out is not a:
                cur.reverse()
            return steps, met, nrec, (v_, w_)

        total, met, (traj, traj_th, traj_w), tsteps, stats = run_recorded(
            problem, [p, theta, wheels], block)
        state = cur[0]
        max_v = max(v for v, _ in stats)
        max_w = max(w for _, w in stats)
    info = {"initial_headings": theta0, "final_headings": theta.copy(),
            "max_wheel_speed": float(max_w)}
    if bar is not None:
        info["avoidance"] = avoidance_info(bar)
    out = dict(
        converged=bool(met), time=total * problem.dt if met else float("inf"), steps=int(total),
        rate=rate, final_state=state.copy(), max_speed=float(max_v), **outcome(problem, met),
        params=params, info=info,
    )
    if r is not None:
        out["trajectory"] = traj
        out["trajectory_steps"] = tsteps
        info["trajectory_headings"] = traj_th
        info["trajectory_wheel_speeds"] = traj_w
    return out
