"""Local search by swaps: start from another method's leaders, swap while the rate improves.

Another objective (``objective=``, a name from :mod:`leaderlab.selection._objectives`) is improved
by the same scan, every swap scored by the objective (the Rayleigh bounds and the Cholesky test
are the rate's alone); a swap is taken when its gain beats the current one by more than the
objective's tie tolerance.
"""

import time

import numpy as np

from .._declare import ArrayLike, CallableValue, Interval, Names, Table
from .._errors import LeaderlabError
from ..network._validation import check_leaders
from ._large_search import MAX_SECONDS_OPTION, SearchResult, check_budget, deadline_of, local_search_large
from ._objectives import OBJECTIVE_OPTION, oriented_scorer
from ._registry import METHODS, check_method_options, register_method, select_leaders
from ._scoring import (
    CHOLESKY_RTOL,
    RayleighBounds,
    check_dense_size,
    covers_components,
    dense_laplacian,
    exact_rate,
    is_above,
    matrix_scale,
    single_threaded,
    submatrix,
    tie_tol,
)

__all__ = ["local_search_leaders", "local_search", "MAX_N"]

MAX_N = 2000


@single_threaded
def _improve(net, leaders, max_passes, deadline=None, stats=None):
    tol = tie_tol(net)
    margin = CHOLESKY_RTOL * matrix_scale(net)
    dense = dense_laplacian(net)
    bounds = RayleighBounds(dense)
    n = net.n
    current = np.array(leaders, dtype=np.int64)
    k = current.size
    rate = exact_rate(net, current)
    stopped, scored, accepted = "max_passes", 0, 0
    for _ in range(max_passes):
        # Every swap in scan order: leader position by position, followers in increasing id.
        is_leader = np.zeros(n, dtype=bool)
        is_leader[current] = True
        followers = np.flatnonzero(~is_leader)
        trials = np.repeat(current[None, :], k * followers.size, axis=0)
        trials[np.arange(trials.shape[0]), np.repeat(np.arange(k), followers.size)] = np.tile(followers, k)
        # Accept only a gain beyond the tie tolerance (so the search ends). A Rayleigh-quotient
        # bound below the threshold, or a failed Cholesky factorisation, proves a swap cannot
        # give one; the order of the scan, and so the result, is as without these tests.
        threshold = rate + tol - margin
        candidates = np.flatnonzero(bounds(trials) >= threshold) if threshold > 0 else np.arange(len(trials))
        improved = False
        for t in candidates:
            if deadline is not None and time.perf_counter() > deadline:
                break
            scored += 1
            trial = trials[t]
            if not covers_components(net, trial):
                continue  # rate 0: never an improvement
            mask = np.ones(n, dtype=bool)
            mask[trial] = False
            if threshold > 0 and not is_above(submatrix(dense, np.flatnonzero(mask)), threshold):
                continue
            new_rate = exact_rate(net, trial)
            if new_rate > rate + tol:
                current, rate, improved = trial.copy(), new_rate, True
                accepted += 1
                break
        if deadline is not None and time.perf_counter() > deadline and not improved:
            stopped = "max_seconds"
            break
        if not improved:
            stopped = "complete"
            break
    if stats is not None:
        stats.update(stopped=stopped, scored=scored, accepted=accepted)
    return np.sort(current), rate


def _improve_objective(net, leaders, max_passes, objective, deadline=None, stats=None):
    """:func:`_improve`'s scan (the same swaps in the same order, first improvement) on any
    objective's gain, each swap scored by the objective; ``deadline`` and ``stats`` as there."""
    gain, tol = oriented_scorer(objective, net)
    current = np.array(leaders, dtype=np.int64)
    k = current.size
    value = gain(current)
    stopped, scored, accepted = "max_passes", 0, 0
    for _ in range(max_passes):
        is_leader = np.zeros(net.n, dtype=bool)
        is_leader[current] = True
        followers = np.flatnonzero(~is_leader)
        improved = late = False
        for pos in range(k):
            for f in followers:
                if deadline is not None and time.perf_counter() > deadline:
                    late = True
                    break
                trial = current.copy()
                trial[pos] = f
                new = gain(trial)
                scored += 1
                if new > value + tol:
                    current, value, improved = trial, new, True
                    accepted += 1
                    break
            if improved or late:
                break
        if late and not improved:
            stopped = "max_seconds"
            break
        if not improved:
            stopped = "complete"
            break
    if stats is not None:
        stats.update(stopped=stopped, scored=scored, accepted=accepted)
    return np.sort(current), value


def _check_start(options, *, n, ks):
    """start_options go with a method's name, and are that method's options; leader ids as start
    are checked against the network and every k."""
    start, start_options = options["start"], options["start_options"]
    if n > MAX_N and options["objective"] != "rate":
        raise LeaderlabError(f"method 'local_search' option objective == {options['objective']!r}: above "
                             f"{MAX_N} nodes (n == {n}) only objective 'rate' is improved (by sparse LOBPCG)")
    if isinstance(start, str):
        check_method_options(start, start_options or {}, n=n, ks=ks)
    elif start_options:
        raise LeaderlabError("method 'local_search': start_options needs start to be a method's name, "
                             "not a leader list or a callable")
    elif not callable(start):
        ids = check_leaders(start, n)
        for k in ks or ():
            if ids.size != k:
                raise LeaderlabError(f"method 'local_search': start has {ids.size} leaders, but k == {k}")


@register_method(
    "local_search",
    description="start from another method (kmeans) and swap leader/follower while the rate improves; "
    "above 2000 nodes each leader swapped for fast_greedy's best follower, within max_seconds",
    source="beyond the paper", complexity="O(k n^4 / 3) per improving pass (Cholesky per swap); "
    "sparse: k fast_greedy steps per pass", max_n=None,
    options={
        "start": [Names(METHODS, what="a selection method other than local_search (it would recurse)",
                        exclude={"local_search"}),
                  CallableValue("a callable f(net, k, *, rng, **options)"),
                  ArrayLike(1, what="a list of k node ids")],
        "start_options": [None, Table("a table of the start method's options")],
        # Each accepted swap raises the rate by more than the tie tolerance, so the search ends
        # by itself; max_passes needs no limit beyond being a count.
        "max_passes": [Interval(int, 1, None)],
        "objective": OBJECTIVE_OPTION,
        "max_seconds": MAX_SECONDS_OPTION,
    },
    check=_check_start)
def local_search_leaders(net, k, *, rng, start="kmeans", start_options=None, max_passes=1000,
                         objective="rate", max_seconds=None):
    """Swap a leader with a follower while the convergence rate improves (first improvement).

    Parameters
    ----------
    start : str, callable or sequence of int
        The starting leaders: a method of :data:`leaderlab.METHODS` other than ``local_search``
        (run with the same generator), a callable of the same signature, or k node ids.
    start_options : dict, optional
        Options of the starting method (only with a method's name as ``start``).
    max_passes : int
        At most this many accepted swaps, at least 1.
    objective : str
        The registered objective to improve (default ``"rate"``; any other on networks of at
        most 2000 nodes).
    max_seconds : float or None
        Wall-time budget: the search stops with the best set so far (:func:`local_search` says
        whether it did). None (default): no budget.

    Notes
    -----
    Swaps are tried leader by leader (in the order of the current list), follower by follower
    (increasing id); the first swap that raises the rate by more than the tie tolerance is taken
    and the scan restarts. Most swaps are proved worse by a Rayleigh-quotient upper bound
    (O(k^2) each, see RayleighBounds in :mod:`leaderlab.selection._scoring`), the rest by a Cholesky factorisation of
    ``L_FF - rate I`` (O(n^3 / 3)); only improving swaps get an eigenvalue. The result
    is a swap-local optimum and its rate is never below the start's. Above ``MAX_N`` nodes
    each leader is swapped only for the follower a ``fast_greedy`` step finds best without it
    (:mod:`leaderlab.selection._large_search`).

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import path_network
    >>> from leaderlab import convergence_rate
    >>> net = path_network(9)
    >>> leaders = local_search_leaders(net, 3, rng=np.random.default_rng(0), start=[0, 1, 2])
    >>> bool(convergence_rate(net, leaders) >= convergence_rate(net, [0, 1, 2]))
    True
    """
    return _local_search(net, k, rng, start, start_options, max_passes, max_seconds, objective)[0]


def local_search(net, k, *, start="kmeans", start_options=None, max_passes=1000, max_seconds=None,
                 seed=None):
    """``local_search`` with what it did: a :class:`~leaderlab.selection._large_search.SearchResult`
    (the leaders, their certified rate, whether it ended at a local optimum, after ``max_passes``
    swaps or when ``max_seconds`` ran out, how many swaps it tried and took). The options are
    ``local_search_leaders``' (``seed`` normalised with ``numpy.random.default_rng``).

    Examples
    --------
    >>> from leaderlab import path_network
    >>> res = local_search(path_network(9), 3, start=[0, 1, 2])
    >>> res.stopped, res.accepted, res.path, bool(res.rate.rate > 0.38)
    ('complete', 4, 'dense', True)
    """
    from ..network._validation import check_k, check_network, check_seed
    from ..spectral._certified_rate import certified_rate

    net = check_network(net)
    k = check_k(k, net.n)
    options = check_method_options("local_search", {"start": start, "start_options": start_options,
                                                    "max_passes": max_passes, "max_seconds": max_seconds},
                                   n=net.n, ks=[k])
    rng = check_seed(seed)
    t0 = time.perf_counter()
    leaders, result, stats = _local_search(net, k, rng, options["start"], start_options,
                                           options["max_passes"], options["max_seconds"], "rate")
    if result is not None:
        return result
    return SearchResult(leaders, certified_rate(net, leaders), "local_search", "dense", stats["stopped"],
                        stats["scored"], stats["accepted"], time.perf_counter() - t0, max_seconds)


def _local_search(net, k, rng, start, start_options, max_passes, max_seconds, objective):
    """``(leaders, SearchResult or None, stats)``, as ``_huge_random`` in ``_subset_search``."""
    max_seconds = check_budget(max_seconds, owner="method 'local_search'")
    if objective != "rate":
        check_dense_size(net, "local_search", MAX_N)
    t0 = time.perf_counter()
    if isinstance(start, str) or callable(start):
        leaders = select_leaders(net, k, start, seed=rng, **(start_options or {}))
    else:
        leaders = check_leaders(start, net.n)
    if net.n > MAX_N:
        left = None if max_seconds is None else max_seconds - (time.perf_counter() - t0)
        if left is not None and left <= 0:
            raise LeaderlabError(f"local_search: max_seconds == {max_seconds:g} ran out before the "
                                 "start's leaders were chosen; raise max_seconds")
        res = local_search_large(net, leaders, max_passes=max_passes, max_seconds=left)
        return res.leaders, res, None
    stats = {}
    deadline = deadline_of(max_seconds, t0)
    if objective != "rate":
        out = _improve_objective(net, leaders, max_passes, objective, deadline, stats)[0]
    else:
        out = _improve(net, leaders, max_passes, deadline, stats)[0]
    return out, None, stats
