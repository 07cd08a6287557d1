"""Changing links: a network that follows the agents' positions (beyond the paper, which draws its
network once from the initial positions).

Options (declared once here, part of ``euler``'s and ``saturated``'s ``OPTIONS``; refused by
:func:`check_links`, in one line naming both, together with moving leaders (``leader_velocity``,
``waypoints``, ``leader_path``), an acceleration bound (``accel_max``) or a formation: the
relinking loop does none of these yet, and no option is silently ignored):

- ``link_radius`` (m, > 0, default None): the range of a link (not ``radius``: ``physical``'s
  ``radius`` is its body's, and one name must not mean two things). None keeps the network fixed (the
  paper's setting, today's code paths exactly). Given, the links are recomputed from the agents'
  current positions before every ``relink_every``-th step: ``i`` and ``j`` are linked when
  ``sqrt(dx**2 + dy**2) <= link_radius`` (the paper's 3 m reproduces its initial network at t = 0).
- ``hysteresis`` (m, >= 0, default 0): a link forms within ``link_radius`` and breaks only
  beyond ``link_radius + hysteresis``.
- ``relink_every`` (steps, >= 1, default 1): how often the links are recomputed.
- ``link_seed`` (int >= 0, default None): the key of the weights of pairs the initial network
  does not link (None: a digest of the initial network). Each pair keeps one weight for the
  whole run, the initial network's where it links the pair, else drawn once from the paper's
  uniform (0, 50] by a counter-based generator of the pair and the key
  (:mod:`leaderlab.spectral._moving`), so a link that returns has its old weight.

The loop (``_kernels/_relink.py``) finds the neighbours by a cell list compiled into the step
loop, tests only the pairs near a threshold (a near list) between two full distance tests, and
rebuilds the Laplacian's rows only when the links change; between changes it is the linear
models' step, operation for operation. It returns to Python only where it needs the limit of the
current links (below), to sample the rate, to record, or at the end: not at every change.

Convergence time: the criterion of Definition 1 is checked against the limit of the current
network, ``x_F* = -L_FF(t)^{-1} L_FL(t) x_L`` (on a component without a leader: the mean of its
states when the links last changed, which euler's symmetric dynamics keep; with capped speeds,
which move that mean until the component's speeds fall below the cap, the mean of its current
states, solved again at least every :data:`CAPPED_REFRESH` steps while followers are cut off, so
that a run that loses followers ends "disconnected" where they have gathered), on every state, as if
that limit were solved for at every change. It is solved only where the criterion may hold:
after a change the loop steps on while the followers' residual ``r = (L x)_F``, which every step
sums anyway, proves it fails (``|x_F - x_F*| >= |r| / lambda_max(L_FF)`` on each axis, with
Gershgorin's bound ``lambda_max(L_FF) <= 2 max_F d_i`` and a margin of 100, far beyond the
rounding of the limit's solve), and stops for the limit otherwise; while the links change every
few steps the followers are far from any limit, so a run of thousands of changes solves a handful
of limits. The run stops at the first step at which the criterion holds and relinking at that
limit leaves the links unchanged: from then on the links do not change (no pair is within
``error`` of a threshold; not checked), so this is Definition 1's time against the limit of the
final network, the limit the run actually approaches. ``euler``'s step is checked for stability
(``dt lambda_max(L_FF) < 2``) on the final network.

The rate ``lambda_min(L_FF(t))`` is sampled, not computed at every change: at t = 0, on the first
network of the changes, on the final network, and on a log-spaced time grid between
(:data:`RATE_T0`, :data:`RATE_PER_DECADE`: at the first step at or after each grid time at which
the links differ from the last sample, the links the previous step used). ``rate_min`` is the
minimum over these samples: an upper bound on the minimum over every network the run passed
through, which can be lower between two samples.

Observables (None for a run with fixed links): ``link_changes``, ``rate_min``, ``rate_final``,
``cutoff_time``, ``cutoff_count``, ``lost_followers``, ``last_change_time``,
``prediction_right`` (see :data:`LINK_OBSERVABLES`). A run that ends with followers cut off from
every leader, at a limit whose links do not change, has status ``"disconnected"`` and
``converged`` False. A run that ends on a network where its step is unstable (``dt
lambda_max(L_FF) >= 2``: followers that bunch up link to many more neighbours; ``saturated``'s
capped speeds then chatter about the limit until the budget runs out) has status ``"diverged"``
and a reason that gives the measured ``dt lambda_max(L_FF)``. ``info["links"]`` holds the rate's
samples (``times``, ``rates``: a sample's time is the step at which it was taken) and the final
network's edges.

A run whose links never change returns the fixed-link model's own result (its closed forms
included), with the observables added: with an unchanged link set the loop above performs the
fixed-link loop's operations, so the two agree step for step (tested), and the rows are today's
bit for bit.
"""

import math

import numpy as np
import scipy.sparse as sp

from .._declare import (CONVERGED, DISCONNECTED, DIVERGED, MAX_STEPS, Interval, Observable)
from .._errors import LeaderlabError
from .._paper import WEIGHTS
from ..network._network import Network
from ..spectral._grounded_laplacian import dense_laplacian, leaderless_mask
from ..spectral._limit_state import limit_state
from ..spectral._moving import link_key, predict_final_network
from ._kernels._common import initial_met
from ._kernels._relink import (BLOWN, MET, SAMPLE, TARGET, initial_candidates, laplacian_rows, link_rows,
                               moving_steps)

__all__ = ["LINK_OPTIONS", "LINK_DEFAULTS", "LINK_OBSERVABLES", "links_on", "link_params",
           "unmeasured", "with_unmeasured", "run_moving", "check_links", "formation_refused", "rate_grid_step"]

#: The changing links' options (see the module docstring), part of the linear models' OPTIONS.
LINK_OPTIONS = {
    "link_radius": [None, Interval(float, 0, None, closed="neither")],
    "hysteresis": [Interval(float, 0, None, closed="left")],
    # The step counter's range (2**53, as max_steps).
    "relink_every": [Interval(int, 1, 2**53)],
    "link_seed": [None, Interval(int, 0, 2**64 - 1)],
}
LINK_DEFAULTS = {"link_radius": None, "hysteresis": 0.0, "relink_every": 1, "link_seed": None}

#: What a run with changing links measures (None with fixed links).
LINK_OBSERVABLES = (
    Observable("link_changes", "", "lower", "links added plus links removed over the run", kind="int"),
    Observable("rate_min", "1/s", "higher",
               "the smallest lambda_min(L_FF(t)) sampled along the run (t = 0, the first and final networks, "
               "a log-spaced time grid)"),
    Observable("rate_final", "1/s", "higher", "lambda_min(L_FF) of the final network (0: followers cut off)"),
    Observable("cutoff_time", "s", "higher",
               "first time a follower had no path to any leader (inf: never)"),
    Observable("cutoff_count", "", "lower", "followers without a path to a leader at cutoff_time",
               kind="int"),
    Observable("lost_followers", "", "lower",
               "followers without a path to a leader in the final network", kind="int"),
    Observable("last_change_time", "s", "lower", "time of the last change of the links (0: none)"),
    Observable("prediction_right", "", "higher",
               "the final network is the one predicted by iterating the static limit and relinking",
               kind="bool"),
)

_NAMES = tuple(o.name for o in LINK_OBSERVABLES)
# Up to this many followers each new network's spectrum is one dense eigvalsh (about 1 ms at
# 100 followers); above, the sparse rate and a bound on lambda_max.
DENSE_RATE_MAX = 2000
_HIGH = float(WEIGHTS[1])


#: The options of other families that the relinking loop does not combine with changing links
#: (it neither moves leaders nor bounds accelerations): refused together with ``link_radius``.
_NOT_WITH_LINKS = ("leader_velocity", "waypoints", "leader_path", "accel_max")


def check_links(options):
    """Refuse changing links together with an option the relinking loop does not follow (moving
    leaders, an acceleration bound), in one line naming both; never ignore either."""
    if options.get("link_radius") is None:
        return
    for name in _NOT_WITH_LINKS:
        v = options.get(name)
        if v is not None and not (name == "accel_max" and v == math.inf):
            raise LeaderlabError(f"link_radius == {options['link_radius']!r} (changing links) and {name} cannot be "
                                 f"combined: the relinking loop does not {'bound accelerations' if name == 'accel_max' else 'move leaders'}; "
                                 f"give one of them")


def formation_refused(options):
    """The models' ``formation_refused`` hook: changing links with a formation are refused (the
    point models run formations on ``x - d``, and the links follow the true positions ``x``; the
    relinking loop does not take offsets yet)."""
    if options.get("link_radius") is None:
        return None
    return (f"link_radius == {options['link_radius']!r} (changing links) and formation cannot be combined: the "
            "relinking loop does not take formation offsets; give one of them")


def links_on(options):
    """Whether the options ask for changing links."""
    return options.get("link_radius") is not None


def link_params(link_radius, hysteresis, relink_every, link_seed):
    return {"link_radius": None if link_radius is None else float(link_radius), "hysteresis": float(hysteresis),
            "relink_every": int(relink_every), "link_seed": link_seed}


def unmeasured():
    """The observables of a run with fixed links: every one None."""
    return dict.fromkeys(_NAMES)


def with_unmeasured(out):
    """A fixed-link model's output (a dict, or a ``LinearSteps`` whose ``finish`` makes one)
    with the links' observables added, None."""
    from ._stepping import LinearSteps

    if isinstance(out, LinearSteps):
        finish = out.finish
        return LinearSteps(out.mode, out.v_max, lambda *a: with_unmeasured(finish(*a)))
    out.setdefault("observables", {}).update(unmeasured())
    return out


def _csr(a):
    return (np.ascontiguousarray(a.indptr, dtype=np.int64), np.ascontiguousarray(a.indices, dtype=np.int64),
            np.ascontiguousarray(a.data, dtype=np.float64))


class _State:
    """One network of the run: its Network, limit, lost followers, rate and largest eigenvalue."""

    def __init__(self, problem, net, x, *, need_max):
        f, leaders = problem.followers, problem.leaders
        self.net = net
        self.lost = leaderless_mask(net, leaders, f)
        self.target = np.ascontiguousarray(limit_state(net, leaders, x))
        self.rate, self.lam_max = _spectrum(problem, net, self.lost.any(), need_max=need_max)


def _spectrum(problem, net, lost, *, need_max):
    """``lambda_min(L_FF)`` (0.0 with followers cut off) and ``lambda_max(L_FF)`` of a network
    (above :data:`DENSE_RATE_MAX` followers the sparse rate and Gershgorin's bound on the
    largest, tightened by ``eigsh`` when ``need_max`` and the bound reaches ``dt lambda_max >= 2``)."""
    f, leaders = problem.followers, problem.leaders
    if f.size <= DENSE_RATE_MAX:
        lam = np.linalg.eigvalsh(dense_laplacian(net)[np.ix_(f, f)])
        return (0.0 if lost else float(lam[0])), float(lam[-1])
    from ..spectral._convergence_rate import convergence_rate

    rate = float(convergence_rate(net, leaders))
    lff = net.laplacian[f][:, f]
    lam_max = float(np.max(np.abs(lff).sum(axis=1)))
    if need_max and problem.dt * lam_max >= 2.0:
        import scipy.sparse.linalg as spla

        v0 = np.random.default_rng(0).standard_normal(lff.shape[0])
        lam_max = float(spla.eigsh(sp.csr_array(lff), k=1, which="LA", v0=v0, return_eigenvectors=False)[0])
    return rate, lam_max


#: The rate's time grid while the links change: ``lambda_min(L_FF(t))`` is sampled at the first
#: step at or after each ``t_m = RATE_T0 * 10**(m / RATE_PER_DECADE)`` (m = 0, 1, ...) at which
#: the links differ from the last sample, on the links the previous step used; and on the first
#: network of the changes and on the final one. Log-spaced, because the changes crowd into the
#: first tens of milliseconds (euler) or spread over tens of seconds (saturated): 20 samples a
#: decade cost a few dozen eigenvalue solves a run, however many changes it has.
RATE_T0 = 1e-3
RATE_PER_DECADE = 20
#: The candidates' margin beyond ``radius + hysteresis``, as a fraction of it: the cell list is
#: searched again only when an agent has moved half of it.
SKIN = 0.1
#: The near list's band, as a fraction of ``radius + hysteresis``: between two full distance
#: tests only the candidates within it of a threshold are tested (until an agent has moved half
#: of it).
BAND = 0.01


#: With capped speeds and followers cut off from every leader, the limit is solved again from the
#: current states at least every this many steps (see the module docstring).
CAPPED_REFRESH = 10000


def rate_grid_step(g, dt):
    """The first step after ``g`` on the rate's time grid (:data:`RATE_T0`, :data:`RATE_PER_DECADE`):
    the smallest ``ceil(t_m / dt)`` above ``g``."""
    m = 0 if g * dt < RATE_T0 else max(0, math.floor(RATE_PER_DECADE * math.log10(g * dt / RATE_T0)))
    while True:
        s = math.ceil(RATE_T0 * 10.0 ** (m / RATE_PER_DECADE) / dt)
        if s > g:
            return s
        m += 1


def run_moving(problem, *, static, mode, v_max, check_stability, link_radius, hysteresis, relink_every,
               link_seed):
    """Run a linear model (``mode``, ``v_max`` as for ``step_linear``) on a network that follows
    the positions; ``static()`` is the fixed-link model's output, returned (with the observables)
    when the links never change. Returns the model's result fields."""
    radius = link_radius
    if problem.d != 2:
        raise LeaderlabError(f"changing links (link_radius == {radius!r}) need planar positions, d == 2; "
                             f"the states have d == {problem.d}")
    net, n, dt = problem.net, problem.n, problem.dt
    leaders, followers = problem.leaders, problem.followers
    reach = radius + hysteresis
    skin = SKIN * reach
    band = BAND * reach
    key = np.uint64(link_key(net, link_seed))
    base = _csr(net.weights)
    leader_mask = np.zeros(n, dtype=np.bool_)
    leader_mask[leaders] = True
    x = problem.x0.copy()
    cand, (w_ip, w_ix, w_d) = initial_candidates(x, radius, reach, skin, *base, key, _HIGH)
    same_as_net = np.array_equal(w_ip, base[0]) and np.array_equal(w_ix, base[1])
    if same_as_net:
        cur_net = net
        l_ip, l_ix, l_d = _csr(net.laplacian)
    else:
        cur_net = Network(sp.csr_array((w_d, w_ix, w_ip), shape=(n, n)))
        l_ip, l_ix, l_d = laplacian_rows(w_ip, w_ix, w_d)
    links = (w_ip, w_ix, w_d, l_ip, l_ix, l_d)
    state = _State(problem, cur_net, x, need_max=check_stability)
    rate0 = state.rate
    target = state.target
    lost_now = int(state.lost.sum())
    times, rates = [0.0], [state.rate]
    cutoff_step, cutoff_count = (0, lost_now) if lost_now else (-1, 0)
    changes = 0
    last_change = 0
    buf = x.copy()
    xc = x.copy()
    top = np.zeros(1)
    total = 0
    met = False
    unstable = False
    fresh = True
    dirty = False
    # 0: the first network of the changes is sampled at once.
    sample_at = 0
    every = problem.record_every
    records, rec_steps, rec_links = [x.copy()], [0], [_pairs(w_ip, w_ix)]
    check = True
    if initial_met(x, followers, target, problem.error, problem.use_norm):
        met = _consistent(problem, x, target, radius, reach, links, base, key)
        check = met
    # Capped speeds move the mean of a component without a leader (the caps are not antisymmetric)
    # until its speeds fall below the cap: its limit is the mean of its current states.
    capped = math.isfinite(v_max)
    while not met and total < problem.max_steps:
        budget = problem.max_steps - total
        if every is not None:
            budget = min(budget, every - total % every)
        if capped and lost_now:
            budget = min(budget, CAPPED_REFRESH)
        out = moving_steps(x, buf, xc, followers, leader_mask, target, fresh, dt, problem.error,
                           problem.use_norm, budget, total, relink_every, mode, v_max, top, radius,
                           reach, skin, band, links, cand, base, key, _HIGH, check, dirty, sample_at)
        steps, why, nch, last, cut_step, cut_count, lost, x, buf, links, cand, fresh, check, dirty = out
        total += steps
        if cut_step >= 0 and cutoff_step < 0:
            cutoff_step, cutoff_count = cut_step, cut_count
        if nch:
            changes += nch
            last_change = last
            lost_now = lost
        if every is not None and steps and (total % every == 0 or why == MET):
            records.append(x.copy())
            rec_steps.append(total)
            rec_links.append(_pairs(links[0], links[1]))
        if why == BLOWN:
            unstable = True
            break
        if why == SAMPLE:
            times.append(total * dt)
            rates.append(_spectrum(problem, _network(links, n), lost_now > 0, need_max=False)[0])
            dirty = False
            sample_at = rate_grid_step(total, dt)
        elif why == TARGET or (capped and lost_now and fresh and check and not met):
            target = _limit(links, n, leaders, x if capped else xc)
            fresh = True
            if initial_met(x, followers, target, problem.error, problem.use_norm):
                met = _consistent(problem, x, target, radius, reach, links, base, key)
                check = met
        elif why == MET:
            met = _consistent(problem, x, target, radius, reach, links, base, key)
            # Within error of a limit whose links differ: step on until the links change.
            check = met
    if not met and not unstable and not fresh and check:
        # The last step's state, which the loop tests at the next step's sums, against its
        # links' limit.
        target = _limit(links, n, leaders, x if capped else xc)
        if initial_met(x, followers, target, problem.error, problem.use_norm):
            met = _consistent(problem, x, target, radius, reach, links, base, key)
    if every is not None and rec_steps[-1] != total:
        records.append(x.copy())
        rec_steps.append(total)
        rec_links.append(_pairs(links[0], links[1]))
    if changes:
        cur_net = _network(links, n)
        state = _State(problem, cur_net, x if capped else xc, need_max=check_stability)
        times.append(total * dt)
        rates.append(state.rate)
    pred = predict_final_network(net, leaders, radius=radius, hysteresis=hysteresis,
                                 link_seed=link_seed, initial=problem.x0)
    pu, pv, _ = pred.network.edges()
    fu, fv, fw = cur_net.edges()
    right = pu.size == fu.size and np.array_equal(pu, fu) and np.array_equal(pv, fv)
    lost = int(state.lost.sum())
    observables = {
        "link_changes": changes, "rate_min": float(min(rates)), "rate_final": state.rate,
        "cutoff_time": cutoff_step * dt if cutoff_step >= 0 else math.inf,
        "cutoff_count": cutoff_count, "lost_followers": lost, "last_change_time": last_change * dt,
        "prediction_right": right,
    }
    info = {"links": {"times": np.array(times), "rates": np.array(rates), "final_edges": [fu, fv, fw],
                      "initial_is_network": bool(same_as_net)}}
    traj = {}
    if every is not None:
        traj = {"trajectory": np.stack(records), "trajectory_steps": np.asarray(rec_steps, dtype=np.int64)}
        info["links"]["frames"] = rec_links
    if changes == 0 and same_as_net:
        # The links never changed: the fixed-link model's result (its closed forms), exactly.
        res = static()
        res.setdefault("observables", {}).update(observables)
        res["info"] = {**res.get("info", {}), **info, "links_loop_steps": total}
        return res
    limit = problem.x0.copy()
    limit[followers] = state.target
    if unstable:
        status, reason = DIVERGED, (f"the step diverges on the network at t = {total * dt:.6g} s "
                                    f"(dt * lambda_max(L_FF) = {dt * state.lam_max:.6g}; lower dt)")
    elif met and lost:
        status, reason = DISCONNECTED, (f"{lost} follower{'s' if lost != 1 else ''} cut off from every "
                                        f"leader for good (the links at the limit do not change)")
    elif met:
        status, reason = CONVERGED, None
    else:
        status = MAX_STEPS
        reason = f"criterion not met within max_steps == {problem.max_steps} steps"
        if lost:
            reason += f" ({lost} follower{'s' if lost != 1 else ''} cut off from every leader at the end)"
        if followers.size <= DENSE_RATE_MAX and dt * state.lam_max >= 2.0:
            # Followers that bunch up link to many more neighbours: on the final network the step
            # is unstable, and capped speeds chatter about the limit instead of converging. The
            # status says so (DIVERGED: the step is too large for the dynamics), not only the reason.
            status = DIVERGED
            reason += (f"; the step is unstable on the final network (dt * lambda_max(L_FF) = "
                       f"{dt * state.lam_max:.6g} >= 2; lower dt)")
    converged = status == CONVERGED
    return dict(converged=converged, time=total * dt if converged else math.inf, steps=int(total),
                rate=rate0, final_state=x.copy(), max_speed=float(np.sqrt(top[0])), status=status,
                reason=reason, limit_state=limit, observables=observables, info=info, **traj)


def _pairs(indptr, indices):
    """The links ``(u, v)``, ``u < v``, of a symmetric CSR structure, as a (m, 2) array."""
    rows = np.repeat(np.arange(indptr.size - 1), np.diff(indptr))
    keep = rows < indices
    return np.column_stack([rows[keep], indices[keep]])


def _limit(links, n, leaders, x):
    """The followers' limit on the loop's links, components without a leader at their means in ``x``."""
    return np.ascontiguousarray(limit_state(_network(links, n), leaders, x))


def _network(links, n):
    """The Network of the loop's links."""
    w_ip, w_ix, w_d = links[:3]
    return Network(sp.csr_array((w_d, w_ix, w_ip), shape=(n, n)))


def _consistent(problem, x, target, radius, reach, links, base, key):
    """Whether relinking at the current network's limit (``target``) leaves the links unchanged."""
    lim = x.copy()
    lim[problem.followers] = target
    w_ip, w_ix = links[0], links[1]
    ni, nj, _ = link_rows(lim, radius, reach, w_ip, w_ix, *base, key, _HIGH)
    return bool(np.array_equal(ni, w_ip) and np.array_equal(nj, w_ix))
