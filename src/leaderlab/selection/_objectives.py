"""The registry of selection objectives: scores of a leader set that methods optimise by name.

An objective is a :class:`leaderlab._declare.Objective`: a name, a unit, which direction is
better, a one-line description and ``score(net, leaders) -> float``, the exact value for a sorted
int64 leader array. Methods that search over leader sets take ``objective="name"`` and compare
sets through :func:`objective_score`, so that every method shares one definition of each score;
sweeps can store any declared objective of every task's leaders beside the runs.

Today's objectives: the convergence rate, ``lambda_min(L_FF)`` (higher is better), scored by
:func:`leaderlab.selection._scoring.exact_rate` below 400 nodes' dense work and by
:func:`leaderlab.spectral.convergence_rate` above; the ``spacing``, the closest pair of the
rendezvous limit's positions with the leaders' (m, higher is better; what bodies need,
:func:`leaderlab.selection._spacing.limit_spacing`).
"""

import numpy as np

from .._declare import Names, Objective
from .._errors import LeaderlabError
from .._plugins import GROUPS, EntryPointLoader, PluginRegistry
from ..network._validation import check_leaders, check_network

__all__ = ["OBJECTIVES", "OBJECTIVE_OPTION", "Objective", "register_objective", "get_objective", "objective_score",
           "better_than", "tie_tolerance", "oriented_scorer"]

#: Name -> :class:`~leaderlab._declare.Objective`, in registration order; other packages add
#: theirs through the entry point group ``leaderlab.objectives`` (``name =
#: "package.module:OBJECT"``, an Objective called ``name``), read when it is first read.
OBJECTIVES = PluginRegistry()

#: The declaration of a search method's ``objective`` option: a registered objective's name
#: (looked up when checked, so objectives registered later are valid too).
OBJECTIVE_OPTION = [Names(OBJECTIVES, what="a registered objective")]


def register_objective(objective):
    """Add an :class:`~leaderlab._declare.Objective` to :data:`OBJECTIVES` (a name once only);
    returns it, so it can be used as ``RATE = register_objective(Objective(...))``."""
    if not isinstance(objective, Objective):
        raise TypeError(f"expected an Objective, got {type(objective).__name__}")
    if dict.__contains__(OBJECTIVES, objective.name):  # without loading other packages' objectives
        raise LeaderlabError(f"selection objective {objective.name!r} is registered already")
    dict.__setitem__(OBJECTIVES, objective.name, objective)
    return objective


def _add_entry_point(ep):
    obj = ep.load()
    if not isinstance(obj, Objective) or obj.name != ep.name:
        raise LeaderlabError(f"{ep.value} must be an Objective called {ep.name!r}, got {obj!r}")
    if dict.get(OBJECTIVES, ep.name) is not obj:  # its module may have registered it already
        register_objective(obj)


def _builtin():
    # leaderlab's own: a package's module may have registered its objectives before the first read.
    return [name for name, obj in dict.items(OBJECTIVES)
            if getattr(obj.score, "__module__", "").startswith("leaderlab.")]


OBJECTIVES.bind(EntryPointLoader(GROUPS["objectives"], "objective", builtin=_builtin, add=_add_entry_point))


def get_objective(name):
    """The registered objective called ``name``, or a one-line LeaderlabError listing them."""
    if isinstance(name, Objective):
        return name
    try:
        return OBJECTIVES[name]
    except (KeyError, TypeError):
        raise LeaderlabError(f"objective == {name!r}, must be one of {', '.join(OBJECTIVES)}") from None


def objective_score(net, leaders, objective="rate"):
    """The value of ``objective`` (a name or an Objective) for ``leaders`` on ``net``.

    Examples
    --------
    >>> import math
    >>> from leaderlab import path_network
    >>> rate = objective_score(path_network(10), [0], "rate")
    >>> bool(abs(rate - (2 - 2 * math.cos(math.pi / 19))) < 1e-12)
    True
    """
    obj = get_objective(objective)
    net = check_network(net)
    return float(obj.score(net, check_leaders(leaders, net.n)))


def better_than(objective, a, b):
    """Whether score ``a`` is strictly better than ``b`` for ``objective`` (no tie tolerance:
    methods apply their own tie rule first)."""
    obj = get_objective(objective)
    return a > b if obj.better == "higher" else a < b


def tie_tolerance(objective, net):
    """How close two scores of ``objective`` on ``net`` must be to tie: the objective's
    ``tie_tol(net)``, or 0.0 (equal scores only) when it declares none."""
    obj = get_objective(objective)
    return 0.0 if obj.tie_tol is None else float(obj.tie_tol(net))


def oriented_scorer(objective, net):
    """``(gain, tol)``: ``gain(leaders)`` is the objective's score with the sign that makes
    higher better (the score itself, or minus it), ``tol`` its tie tolerance on ``net``.

    The search methods compare leader sets through this for every objective but ``rate``, whose
    fast paths keep their own exact comparisons; with it they share one tie rule: gains within
    ``tol`` of the best tie, and a tie goes to the lowest node id (for whole sets: the
    lexicographically smallest sorted set).
    """
    obj = get_objective(objective)
    sign = 1.0 if obj.better == "higher" else -1.0

    def gain(leaders):
        return sign * float(obj.score(net, np.sort(np.asarray(leaders, dtype=np.int64))))

    return gain, tie_tolerance(obj, net)


def _rate(net, leaders):
    from ..spectral._convergence_rate import convergence_rate
    from ._scoring import exact_rate

    # The dense path is the one every rate-comparing method has used: same numbers as before.
    if net.n <= 400:
        return exact_rate(net, leaders)
    return float(convergence_rate(net, np.asarray(leaders)))


def _rate_tie_tol(net):
    from ._scoring import tie_tol

    return tie_tol(net)


RATE = register_objective(Objective(
    "rate", "1/s", "higher",
    "convergence rate lambda_min(L_FF) of the grounded Laplacian (0 when a follower component has no leader)",
    score=_rate, tie_tol=_rate_tie_tol,
))


def _spacing(net, leaders):
    from ._spacing import limit_spacing

    return limit_spacing(net, leaders)


def _spacing_tie_tol(net):
    from ._spacing import spacing_tie_tol

    return spacing_tie_tol(net)


SPACING = register_objective(Objective(
    "spacing", "m", "higher",
    "closest pair of the rendezvous limit's positions, leaders included (bodies of radius r fit "
    "when it is at least 2 r); needs positions",
    score=_spacing, tie_tol=_spacing_tie_tol,
))
