"""Formations: the followers run the protocol on ``x - d`` for offsets ``d``, so that they keep a
shape instead of gathering at one point (displacement-based formation control; Oh, Park and Ahn,
"A survey of multi-agent formation control", Automatica 53, 2015).

With offsets ``d`` (one row per agent), follower ``i`` moves by ``-(L (x - d))_i`` instead of
``-(L x)_i``. In ``z = x - d`` this is the paper's protocol itself, with the same grounded
Laplacian ``L_FF``: the rate is unchanged, and the followers' limit is

    x_F* = d_F - L_FF^{-1} L_FL (x_L - d_L)

(:func:`formation_limit`). Leaders standing at ``d_L + s`` put every follower at ``d_F + s``:
the formation, translated by ``s`` (``-L_FF^{-1} L_FL 1 = 1``).

The formation task (:func:`formation_task`; ``simulate(..., formation=..., shift=(dx, dy),
rotation=a)``, the paper's "move to a control point while maintaining the shape"): the
formation, rotated by ``a`` about its centroid and translated by ``shift``, is the goal; the
leaders stand at their goal positions, the followers start at the initial layout, and the
convergence time is Definition 1 on ``x - x*`` with ``x*`` the goal. Before that the initial
layout is spread (:func:`spread_layout`: every pair closer than ``clearance`` pushed apart along
the line between them until none is; the largest shift is reported), so that bodies can start
where the points are and, with ``formation="initial"``, the goal can hold them. The task is
feasible for bodies when no two goal positions are closer than ``clearance``:
``2 radius + 2 offset + margin`` of the e-puck2 (:data:`CLEARANCE`, 0.136 m: a body's centre
sits ``offset`` behind its controlled point, so points ``2 radius + 2 offset`` apart keep bodies
apart whatever their headings; ``margin`` is the collision avoidance's 1 cm, so that avoidance
does not hold robots off their goal either).

Offsets are given as an (n, d) array, or by name, from the initial positions ``x0``:

- ``"initial"``: ``d = x0``, the initial shape kept;
- ``"grid"``: a square lattice of ``spacing`` (default 0.25 m), ``ceil(sqrt(n))`` columns, centred
  on the centroid of ``x0``, each agent assigned to a slot by a minimum-cost assignment (the sum
  of squared distances from ``x0``; :func:`scipy.optimize.linear_sum_assignment`);
- ``"circle"``: ``n`` slots evenly on a circle about the centroid of ``x0``, neighbouring slots
  ``spacing`` apart (radius ``spacing / (2 sin(pi / n))``), assigned the same way;

or as a mapping ``{"shape": name, "spacing": m}``.

How the models use the offsets: for the point models (``continuous``, ``euler``, ``saturated``,
``epuck2`` without avoidance) they are an exact change of coordinates: ``simulate`` runs the model
on ``z = x - d`` and adds ``d`` back to the states it returns (the e-puck2's arc motion commutes
with translating a robot). Models whose robots interact where they are (``physical``, whose
bodies collide, and ``epuck2`` with collision avoidance) declare ``formation_positions(options)``
true and are given the true positions with ``problem.offsets``; they run the protocol on
``x - d`` themselves (the bias ``(L d)_F``, constant, subtracted from each step's ``(L x)_F``).
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .._errors import LeaderlabError
from ..spectral._limit_state import limit_state
from ._avoidance import AVOIDANCE_DEFAULTS, BODY_RADIUS, safety_distance
from ._epuck2 import OFFSET

__all__ = ["SHAPES", "CLEARANCE", "GRID_SPACING", "FormationTask", "formation_offsets", "formation_task",
           "formation_limit", "spread_layout", "check_formation", "check_shift", "check_rotation", "needs_positions",
           "check_formation_model"]

SHAPES = ("initial", "grid", "circle")
#: Default distance between neighbouring slots of ``grid`` and ``circle``, m.
GRID_SPACING = 0.25
#: Closest distance between goal positions that e-puck2 bodies can hold whatever their headings:
#: 2 radius + 2 offset + the avoidance's margin, m (``_avoidance.safety_distance``).
CLEARANCE = safety_distance(BODY_RADIUS, OFFSET, AVOIDANCE_DEFAULTS["avoidance_margin"])


@dataclass(frozen=True)
class FormationTask:
    """One formation run set up: ``initial`` the (n, d) start (the leaders at their goal),
    ``offsets`` the (n, d) offsets the followers' protocol uses (the formation in its goal
    orientation), ``goal`` the (n, d) formation at the goal (the limit of every agent), and what
    the task reports: the shape, ``shift`` and ``rotation``, ``spread`` (the largest distance an
    agent's start was moved to clear overlaps, m), ``clearance``, ``closest`` (the smallest
    distance between two goal positions, m) and ``feasible`` (``closest >= clearance``)."""

    initial: np.ndarray
    offsets: np.ndarray
    goal: np.ndarray | None
    shape: str
    shift: tuple | None
    rotation: float
    spread: float
    clearance: float
    closest: float
    feasible: bool

    def to_dict(self):
        """What a run reports of its formation (``info["formation"]``): no arrays."""
        return {"shape": self.shape, "shift": None if self.shift is None else list(self.shift),
                "rotation": self.rotation, "spread": self.spread, "clearance": self.clearance,
                "closest": self.closest, "feasible": self.feasible}


def check_shift(shift, name="shift"):
    """``shift`` as a tuple of two finite floats (None stays None); one-line error otherwise."""
    if shift is None:
        return None
    try:
        vals = np.asarray(shift, dtype=np.float64)
    except (TypeError, ValueError):
        vals = None
    if vals is None or vals.shape != (2,) or not np.all(np.isfinite(vals)):
        raise LeaderlabError(f"{name} == {shift!r}: must be two finite numbers (dx, dy) in m")
    return (float(vals[0]), float(vals[1]))


def check_formation(formation):
    """``formation`` normalised: None, ``(shape, spacing)`` for a named shape, or a float64 array
    (its size checked against the states later, :func:`formation_offsets`)."""
    if formation is None:
        return None
    if isinstance(formation, str):
        formation = {"shape": formation}
    if isinstance(formation, Mapping):
        unknown = sorted(set(formation) - {"shape", "spacing"})
        if unknown:
            raise LeaderlabError(f"formation has unknown key{'s' if len(unknown) > 1 else ''} "
                                 f"{', '.join(map(repr, unknown))}: allowed 'shape', 'spacing'")
        shape = formation.get("shape")
        if shape not in SHAPES:
            raise LeaderlabError(f"formation == {shape!r}: must be an (n, 2) array of offsets or one of "
                                 f"{', '.join(SHAPES)}")
        spacing = formation.get("spacing", GRID_SPACING)
        if (isinstance(spacing, bool) or not isinstance(spacing, (int, float, np.integer, np.floating))
                or not math.isfinite(spacing) or spacing <= 0):
            raise LeaderlabError(f"formation spacing == {spacing!r}: must be a finite number > 0 (m)")
        if shape == "initial" and "spacing" in formation:
            raise LeaderlabError("formation 'initial' takes no spacing (it keeps the initial shape)")
        return (shape, float(spacing))
    try:
        arr = np.array(formation, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise LeaderlabError(f"formation must be an (n, 2) array of offsets or one of {', '.join(SHAPES)}: "
                             f"{exc}") from None
    if arr.ndim != 2 or arr.shape[1] < 1:
        raise LeaderlabError(f"formation must be an (n, 2) array of offsets, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise LeaderlabError("formation contains NaN or infinite offsets")
    return arr


def formation_offsets(x0, formation):
    """The (n, d) offsets of ``formation`` for agents starting at ``x0`` ((n, d), m).

    Parameters
    ----------
    x0 : (n, d) array_like
        Initial positions; named shapes need d == 2.
    formation : (n, d) array_like, str or mapping
        The offsets themselves, a name of :data:`SHAPES`, or ``{"shape": name, "spacing": m}``.

    Returns
    -------
    (n, d) ndarray

    Examples
    --------
    >>> import numpy as np
    >>> x0 = np.array([[0.0, 0.0], [3.0, 0.1], [0.1, 2.9], [2.9, 3.0]])
    >>> formation_offsets(x0, {"shape": "grid", "spacing": 1.0}).tolist()
    [[1.0, 1.0], [2.0, 1.0], [1.0, 2.0], [2.0, 2.0]]
    """
    x0 = np.asarray(x0, dtype=np.float64)
    spec = check_formation(formation)
    if spec is None:
        raise LeaderlabError("formation is None: give an (n, 2) array or one of " + ", ".join(SHAPES))
    if isinstance(spec, np.ndarray):
        if spec.shape != x0.shape:
            raise LeaderlabError(f"formation must have the states' shape {x0.shape}, got {spec.shape}")
        return np.ascontiguousarray(spec)
    shape, spacing = spec
    if x0.ndim != 2 or x0.shape[1] != 2:
        raise LeaderlabError(f"formation {shape!r} needs planar states (n, 2), got {x0.shape}")
    if shape == "initial":
        return x0.copy()
    n = x0.shape[0]
    centre = x0.mean(axis=0)
    if shape == "grid":
        cols = int(math.ceil(math.sqrt(n)))
        rows = int(math.ceil(n / cols))
        k = np.arange(n)
        slots = np.stack([k % cols - (cols - 1) / 2, k // cols - (rows - 1) / 2], axis=1) * spacing
    else:
        angle = 2 * math.pi * np.arange(n) / n
        radius = spacing / (2 * math.sin(math.pi / n)) if n > 1 else 0.0
        slots = radius * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    slots = slots + centre
    return np.ascontiguousarray(slots[_assignment(x0, slots)])


def _assignment(x0, slots):
    """The slot of each agent minimising the sum of squared distances (ties broken by scipy)."""
    from scipy.optimize import linear_sum_assignment

    cost = ((x0[:, None, :] - slots[None, :, :]) ** 2).sum(axis=2)
    rows, cols = linear_sum_assignment(cost)
    out = np.empty(x0.shape[0], dtype=np.int64)
    out[rows] = cols
    return out


def spread_layout(x, clearance=CLEARANCE):
    """``x`` ((n, 2), m) with every pair closer than ``clearance`` pushed apart: each such pair
    moves apart along the line of centres by the overlap, half each (coincident points along x),
    in rounds over all pairs until none is closer (to 1 nm). Returns ``(spread, shift)``, the
    largest distance a point moved."""
    from ._physical._loop import separate

    c = np.array(x, dtype=np.float64, order="C")
    start = c.copy()
    rounds = separate(c, np.ones(c.shape[0], dtype=np.bool_), 0.5 * clearance, np.zeros(4), False, 10_000)
    if rounds > 10_000:
        raise LeaderlabError(f"the initial layout cannot be spread to {clearance:g} m in 10000 rounds")
    return c, float(np.linalg.norm(c - start, axis=1).max()) if c.shape[0] else 0.0


def formation_task(x0, leaders, formation, *, shift=None, rotation=0.0, clearance=CLEARANCE):
    """Set up a run with a formation: the start, the offsets and what the run reports.

    Without ``shift`` and ``rotation`` the agents start at ``x0`` and the followers take the
    offsets (their limit is :func:`formation_limit`). With them (the formation task), ``x0`` is
    first spread to ``clearance`` (:func:`spread_layout`; only planar states), the formation
    taken from the spread layout, rotated by ``rotation`` (rad) about its centroid and translated
    by ``shift`` ((dx, dy), m) is the goal, and the leaders start at their goal positions.

    Parameters
    ----------
    x0 : (n, d) ndarray
        Initial positions, m.
    leaders : (k,) int64 ndarray
        Sorted leader ids.
    formation : (n, d) array_like, str or mapping
        See :func:`formation_offsets`.
    shift : (dx, dy), optional
        The goal's translation, m.
    rotation : float
        The goal's rotation about the formation's centroid, rad (default 0).
    clearance : float
        The distance the layout is spread to and the goal is checked against, m (default
        :data:`CLEARANCE`).

    Returns
    -------
    FormationTask

    Examples
    --------
    >>> import numpy as np
    >>> x0 = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    >>> task = formation_task(x0, np.array([0]), "initial", shift=(5.0, 0.0))
    >>> task.initial.tolist(), task.goal.tolist()
    ([[5.0, 0.0], [1.0, 0.0], [2.0, 0.0]], [[5.0, 0.0], [6.0, 0.0], [7.0, 0.0]])
    """
    shift = check_shift(shift)
    rotation = check_rotation(rotation)
    spec = check_formation(formation)
    shape = "offsets" if isinstance(spec, np.ndarray) else spec[0]
    x0 = np.asarray(x0, dtype=np.float64)
    task = shift is not None or rotation != 0.0
    spread = 0.0
    if task:
        if x0.shape[1] != 2:
            raise LeaderlabError(f"the formation task (shift, rotation) needs planar states (n, 2), got {x0.shape}")
        x0, spread = spread_layout(x0, clearance)
    d = formation_offsets(x0, formation)
    goal = None
    start = np.array(x0, dtype=np.float64, order="C")
    if task:
        if rotation != 0.0:
            c, s = math.cos(rotation), math.sin(rotation)
            centre = d.mean(axis=0)
            d = (d - centre) @ np.array([[c, s], [-s, c]]) + centre
        goal = d + np.asarray(shift if shift is not None else (0.0, 0.0))
        start[leaders] = goal[leaders]
    closest = _closest(goal if goal is not None else d)
    return FormationTask(initial=start, offsets=np.ascontiguousarray(d), goal=goal, shape=shape, shift=shift,
                         rotation=rotation, spread=spread, clearance=float(clearance), closest=closest,
                         feasible=bool(closest >= clearance))


def check_rotation(rotation):
    if (isinstance(rotation, bool) or not isinstance(rotation, (int, float, np.integer, np.floating))
            or not math.isfinite(rotation)):
        raise LeaderlabError(f"rotation == {rotation!r}: must be a finite number (rad)")
    return float(rotation)


def _closest(x):
    if x.shape[0] < 2:
        return math.inf
    from scipy.spatial import cKDTree

    dist, _ = cKDTree(x).query(x, k=2)
    return float(dist[:, 1].min())


def formation_limit(net, leaders, x, offsets):
    """The followers' limit with offsets: ``d_F - L_FF^{-1} L_FL (x_L - d_L)`` ((nf, d)), by
    :func:`~leaderlab.spectral.limit_state` on ``x - d`` (a follower component without a leader:
    the mean of its ``x - d``, plus its ``d``)."""
    from ..spectral._grounded_laplacian import followers_of

    followers = followers_of(net.n, leaders)
    return limit_state(net, leaders, x - offsets) + offsets[followers]


def check_formation_model(model, options):
    """Refuse a formation for model ``model`` when its validated ``options`` ask for something its
    loops do not combine with offsets (the module's ``formation_refused(options)``: a one-line
    message, or None; e.g. changing links)."""
    from ._registry import model_module

    hook = getattr(model_module(model), "formation_refused", None)
    why = None if hook is None else hook(options)
    if why:
        raise LeaderlabError(why)


def needs_positions(model, options):
    """Whether model ``model`` with its validated ``options`` runs formations on the true
    positions (its module's ``formation_positions(options)``, given the options over ``run``'s
    defaults) rather than on ``x - d``."""
    from ._registry import MODEL_MODULES, _option_declaration, model_module

    hook = getattr(model_module(model), "formation_positions", None)
    if hook is None:
        return False
    defaults = _option_declaration(model, MODEL_MODULES[model])[1]
    return bool(hook({**defaults, **options}))

