"""The scenario of a Webots project: what the controllers read and what leaderlab predicts.

``reachability`` decides, before anything else, whether robots with bodies can reach the limit
at all, with the ``physical`` model's own test (:func:`leaderlab.dynamics._physical.
limit_feasible`: no two limit positions, leaders' and followers', closer than two body radii);
``start_overlaps`` finds the bodies that would overlap where the world puts them.
``predictions`` runs leaderlab's models on the same scenario at the world's 1 ms step: the
point robots (``saturated``, ``epuck2`` with E-puck.proto's geometry, ``euler``) and, for
robots with bodies, ``physical`` with that geometry and the same headings.

The limit every check and prediction uses is computed here, once (:func:`scenario_limit`): the
network's (``limit_state``), or with a formation (offsets ``d``, ``leaderlab.dynamics._formation``)
its own, ``d_F - L_FF^{-1} L_FL (x_L - d_L)``; the followers' rows then carry ``bias``, the
constant ``(L d)_i`` their controllers subtract from the row sums (the protocol on ``x - d``).
"""

import math

import numpy as np

from .._version import __version__
from ._proto import (BODY_RADIUS, CALL_SECONDS, PROTO_AXLE, PROTO_WHEEL_MAX, PROTO_WHEEL_RADIUS,
                     WEBOTS_RELEASE)

__all__ = ["reachability", "start_overlaps", "predictions", "round_trips", "scenario_dict",
           "scenario_limit", "Reachability"]


def scenario_limit(net, leaders, positions, offsets=None):
    """The followers' limit ``(nf, 2)`` and every agent's limit position ``(n, 2)`` of the
    scenario: the network's, or that of the formation ``offsets`` ((n, 2) or None)."""
    from ..dynamics._formation import formation_limit
    from ..spectral._limit_state import limit_state

    if offsets is None:
        target = limit_state(net, leaders, positions)
    else:
        target = formation_limit(net, leaders, positions, offsets)
    limit_full = np.array(positions, dtype=np.float64)
    limit_full[np.setdiff1d(np.arange(net.n), leaders)] = target
    return target, limit_full


class Reachability:
    """Whether discs of the E-puck's radius fit at every limit position: ``feasible``,
    ``pairs`` (the number of limit pairs closer than two radii), ``closest`` (m) and the first
    such pair ``agents`` (ids, or None)."""

    def __init__(self, feasible, pairs, closest, agents):
        self.feasible, self.pairs, self.closest, self.agents = feasible, pairs, closest, agents

    def to_dict(self):
        return {"feasible": self.feasible, "close_pairs": self.pairs,
                "closest": None if not math.isfinite(self.closest) else self.closest,
                "closest_agents": self.agents, "radius": BODY_RADIUS}


def reachability(limit_full):
    """:class:`Reachability` of the limit positions ``limit_full`` ((n, 2), every agent)."""
    from ..dynamics._physical import limit_feasible

    feasible, pairs, closest = limit_feasible(limit_full, BODY_RADIUS)
    agents = [int(v) for v in pairs[0]] if len(pairs) else None
    return Reachability(bool(feasible), int(len(pairs)), float(closest), agents)


def start_overlaps(positions, headings, offset):
    """The pairs of bodies (discs of the E-puck's radius about each robot's origin, ``offset``
    behind its point) that overlap where the world puts them: ``(count, closest, (i, j))``."""
    from scipy.spatial import cKDTree

    centres = positions - offset * np.column_stack([np.cos(headings), np.sin(headings)])
    if len(centres) < 2:
        return 0, math.inf, None
    tree = cKDTree(centres)
    pairs = tree.query_pairs(2 * BODY_RADIUS, output_type="ndarray")
    if pairs.size:
        d = np.linalg.norm(centres[pairs[:, 0]] - centres[pairs[:, 1]], axis=1)
        keep = d < 2 * BODY_RADIUS
        pairs, d = pairs[keep], d[keep]
    if not pairs.size:
        return 0, math.inf, None
    k = int(np.argmin(d))
    i, j = sorted(int(v) for v in pairs[k])
    return int(len(pairs)), float(d[k]), (i, j)


def _finite(v):
    v = float(v)
    return v if math.isfinite(v) else None


def predictions(net, leaders, headings, *, error, dt, max_steps, bodies, initial=None, offsets=None):
    """leaderlab's predicted runs of the scenario, by model (see the module docstring), from
    ``initial`` (default the network's positions) with the formation ``offsets`` if given."""
    from ..dynamics._simulate import simulate

    common = dict(error=error, dt=dt, max_steps=max_steps, criterion="per_axis", initial=initial)
    if offsets is not None:
        common["formation"] = offsets
    proto = dict(headings=headings, wheel_radius=PROTO_WHEEL_RADIUS, axle=PROTO_AXLE,
                 wheel_max=PROTO_WHEEL_MAX)
    runs = [("saturated", {}), ("epuck2", proto), ("euler", {})]
    if bodies:
        runs.append(("physical", proto))
    out = {}
    for model, opts in runs:
        r = simulate(net, leaders, model=model, **common, **opts)
        p = {"converged": bool(r.converged), "time": float(r.time) if r.converged else None,
             "steps": int(r.steps), "max_speed": _finite(r.max_speed)}
        if model == "physical":
            p.update(feasible=bool(r.feasible), settle_time=_finite(r.settle_time),
                     residual_error=_finite(r.residual_error), contacts=int(r.contacts),
                     min_distance=_finite(r.min_distance),
                     leader_displacement=_finite(r.leader_displacement), reason=r.reason)
        out[model] = p
    return out


def round_trips(n, rows, *, followers_run):
    """Supervisor requests per step: the inspector's one ``getPose`` per agent, plus, when the
    followers run controllers, one per robot in each follower's row (itself and each
    neighbour)."""
    own = sum(len(r["columns"]) for r in rows.values()) if followers_run else 0
    total = n + own
    return {"per_step": total, "inspector": n, "followers": own,
            "seconds_per_request": CALL_SECONDS, "wall_seconds_per_step": total * CALL_SECONDS}


def _edges(net):
    w = net.weights.tocoo()
    keep = w.row < w.col
    return [[int(i), int(j), float(v)] for i, j, v in zip(w.row[keep], w.col[keep], w.data[keep])]


def _rows(net, followers, offsets=None):
    # The rows of L exactly as the dynamics kernels sum them: CSR column order, the diagonal
    # (the weighted degree) in its place, the same float values; with a formation, the bias
    # (L d)_i the robot loops subtract (dynamics._kernels._offsets).
    lap = net.laplacian
    if not lap.has_sorted_indices:
        lap = lap.sorted_indices()
    bias = None
    if offsets is not None:
        from ..dynamics._kernels._offsets import offset_bias

        bias = offset_bias(net, followers, offsets)
    rows = {}
    for r, i in enumerate(followers):
        a, b = lap.indptr[i], lap.indptr[i + 1]
        rows[str(int(i))] = {"columns": lap.indices[a:b].tolist(),
                             "values": [float(v) for v in lap.data[a:b]]}
        if bias is not None:
            rows[str(int(i))]["bias"] = [float(bias[0][r]), float(bias[1][r])]
    return rows


def scenario_dict(net, leaders, *, positions, headings, target, mode, bodies, moved_by, kinematic,
                  seed_record, error, dt, max_time, max_steps, offset, v_max, reach, overlaps,
                  formation=None):
    """``scenario.json`` without the predictions (added by the caller); ``formation`` a
    :class:`~leaderlab.dynamics._formation.FormationTask` or None."""
    followers = np.setdiff1d(np.arange(net.n), leaders)
    rows = _rows(net, followers, None if formation is None else formation.offsets)
    count, closest, pair = overlaps
    return {
        "format": "leaderlab-webots-scenario",
        "format_version": 2,
        "leaderlab_version": __version__,
        "webots_release": WEBOTS_RELEASE,
        "mode": mode,
        "bodies": bool(bodies),
        "moved_by": moved_by,
        "kinematic": bool(kinematic or mode == "saturated"),
        "n": int(net.n),
        "seed": seed_record,
        "leaders": leaders.tolist(),
        "followers": followers.tolist(),
        "positions": positions.tolist(),
        "headings": headings.tolist(),
        "edges": _edges(net),
        "rows": rows,
        "limit_state": np.asarray(target).tolist(),
        "error": error,
        "criterion": "per_axis",
        "dt": dt,
        "max_time": max_time,
        "max_steps": max_steps,
        "robot": {"wheel_radius": PROTO_WHEEL_RADIUS, "axle": PROTO_AXLE,
                  "wheel_max": PROTO_WHEEL_MAX, "point_offset": offset, "v_max": v_max,
                  "cap": "norm", "body_radius": BODY_RADIUS if bodies else None},
        "reachable": reach.to_dict() if bodies else None,
        "start_overlaps": ({"pairs": count, "closest": _finite(closest),
                            "closest_agents": list(pair) if pair else None} if bodies else None),
        "round_trips": round_trips(net.n, rows, followers_run=moved_by == "followers"),
        "formation": None if formation is None else {**formation.to_dict(),
                                                     "offsets": formation.offsets.tolist()},
    }
