"""The method registry and ``select_leaders``, the one interface to every selection method.

Methods register themselves: each family module decorates its functions with
:func:`register_method`, and the package ``__init__`` imports the families, so this module never
imports its entries (they import it). Other packages add methods the same way, through the entry
point group ``leaderlab.methods`` (``name = "package.module:function"``, the function decorated
with ``@register_method(name, ...)`` in its module; see :mod:`leaderlab._plugins`): the
registries below import them when first read.

Each method declares its options once, next to the function (``options=`` of
:func:`register_method`, in the vocabulary of :mod:`leaderlab._declare`): the declaration must
name exactly the function's keyword options, and :func:`check_method_options` checks values
against it for ``select_leaders``, sweep configs and the command line alike, before any work.
A method of another package that declares nothing has only its options' names checked here.
"""

import inspect
import time

import numpy as np

from .._declare import Unchecked, validate_options
from .._errors import LeaderlabError
from .._plugins import GROUPS, EntryPointLoader, PluginRegistry
from .._threads import blas_threads_for
from ..network._validation import check_k, check_network, check_seed

__all__ = ["select_leaders", "register_method", "register_order", "method_options", "check_method_options",
           "pick_clock", "METHODS", "METHOD_INFO", "METHOD_OPTIONS", "ORDERS", "PAPER", "WORK_DAY"]

#: Name -> function ``f(net, k, *, rng, **options)`` returning k sorted unique int64 node ids.
METHODS = PluginRegistry()

#: Name -> {"description", "source", "complexity", "max_n"}; ``max_n`` is the largest network the
#: method accepts (None: no limit), for methods that need dense O(n^3) linear algebra or O(n^2)
#: memory.
METHOD_INFO = PluginRegistry()

#: Name -> {option: [constraints]}, the declaration of each method's keyword options (None for
#: a method of another package that declares none); read it through :func:`method_options`,
#: which loads other packages' methods first.
METHOD_OPTIONS = {}

# Name -> ``check(options, *, n, ks)``: a method's checks of option values that depend on each
# other or on the network's size and the numbers of leaders (given the validated options over
# the function's defaults).
_CHECKS = {}
_DEFAULTS = {}

#: The work budget of options that only repeat work (restarts, sets searched, samples drawn): the
#: count whose work takes about a day (86,400 s) on the paper's network (n = 100, k = 10) at the
#: speed measured on this project's 2-core machine. Such options have no limit in the code itself;
#: a larger count would run for days with nothing to stop it but a kill, so it is refused.
WORK_DAY = 86_400

#: Name -> ``order(net, K, *, seconds_out=None, **options)`` for prefix-consistent methods
#: (their leaders for k are their leaders for k - 1 plus one): the method's first K picks in the
#: order it makes them, so that ``np.sort(order(net, K)[:k])`` is the method's leaders for every
#: k <= K. Sweeps compute it once per network for the largest k they need. An ``order`` may take
#: ``start`` (its own first picks from an earlier call) to continue instead of starting again.
#: Every ``order`` takes ``seconds_out``, a list or None: after each pick it makes (not those of
#: ``start``) it appends the seconds since it was called (:func:`pick_clock`), so that each k
#: gets its own selection time, the cost of its first k picks, whatever K the order ran to.
ORDERS = PluginRegistry()


def _add_entry_point(ep):
    fn = ep.load()  # its module's @register_method registers it
    if dict.get(METHODS, ep.name) is not fn:
        raise LeaderlabError(f"{ep.value} is not registered as the method {ep.name!r}: decorate it "
                             f"with @leaderlab.selection.register_method({ep.name!r}, ...)")


def _builtin():
    # leaderlab's own: a package's module may have registered its methods before the first read.
    return [name for name, fn in dict.items(METHODS)
            if getattr(fn, "__module__", "").startswith("leaderlab.")]


_LOADER = EntryPointLoader(GROUPS["methods"], "method", builtin=_builtin, add=_add_entry_point)
for _registry in (METHODS, METHOD_INFO, ORDERS):
    _registry.bind(_LOADER)

# The clock of pick_clock (a test counts work with a clock of its own).
_clock = time.perf_counter

#: The ``source`` prefix of the methods of the paper's Algorithms section.
PAPER = "paper (Algorithms)"


def register_method(name, *, description, source, complexity, max_n=None, options=None, check=None):
    """Decorator: add ``f(net, k, *, rng, **options)`` to :data:`METHODS` under ``name``.

    ``description``, ``source`` (where the method comes from) and ``complexity`` are shown by
    ``leaderlab methods``; ``max_n`` is the largest network the method accepts (None: any).
    ``options`` declares the function's keyword options, ``{name: [constraints]}`` (see
    :mod:`leaderlab._declare`), and must name every one of them; ``check(options, *, n, ks)``
    may add checks between options or against the network size ``n`` and the numbers of leaders
    ``ks`` (raising LeaderlabError). Registering a name twice is an error.
    """
    if dict.__contains__(METHODS, name):  # without loading other packages' methods
        raise LeaderlabError(f"selection method {name!r} is registered already")
    declared = dict(options or {})

    def decorate(fn):
        names, var_kw = _options_of(fn)
        if options is not None and (var_kw or set(names) != set(declared)):
            # A programming error in the method's module, not bad input.
            raise TypeError(f"method {name!r}: options declared {sorted(declared)} but the function "
                            f"takes {sorted(names)}{' and **kwargs' if var_kw else ''}")
        dict.__setitem__(METHODS, name, fn)
        dict.__setitem__(METHOD_INFO, name, {"description": description, "source": source,
                                             "complexity": complexity, "max_n": max_n})
        # None: undeclared (another package's method with options it checks itself).
        METHOD_OPTIONS[name] = declared if options is not None or not names else None
        params = inspect.signature(fn).parameters
        _DEFAULTS[name] = {p: params[p].default for p in names}
        if check is not None:
            _CHECKS[name] = check
        return fn

    return decorate


def method_options(method):
    """The declaration of the registered method ``method``'s options (None when it declares
    none), or a one-line LeaderlabError for an unknown method."""
    if method not in METHODS:
        raise LeaderlabError(f"method == {method!r}, must be one of {', '.join(METHODS)}")
    return METHOD_OPTIONS[method]


def check_method_options(method, options, *, n=None, ks=None):
    """The options of the registered method ``method`` checked against its declaration (and its
    ``check`` with the network size ``n`` and the numbers of leaders ``ks``, when given):
    returns them normalised, or raises a one-line LeaderlabError naming the option, the value
    and what is allowed.

    Examples
    --------
    >>> check_method_options("greedy", {"tie": "lookahead"})
    {'tie': 'lookahead'}
    >>> check_method_options("greedy", {"tie": "bogus"})
    Traceback (most recent call last):
    ...
    leaderlab._errors.LeaderlabError: method 'greedy' option tie == 'bogus': must be one of 'lookahead', 'lowest'
    """
    declared = method_options(method)
    for opt in ("seed", "rng"):
        if opt in options:
            raise LeaderlabError(f"method {method!r}: {opt} is not an option (the seed is select_leaders' own)")
    if declared is None:
        declared = {p: [Unchecked()] for p in _DEFAULTS[method]}
    out = validate_options(declared, options, owner=f"method {method!r}")
    if method in _CHECKS and n is not None:
        _CHECKS[method]({**_DEFAULTS[method], **out}, n=n, ks=list(ks) if ks is not None else None)
    return out


def register_order(name):
    """Decorator: register ``order(net, K, **options)`` as the pick order of the method ``name``
    (see :data:`ORDERS`); only for methods that are prefix-consistent with every option the
    order accepts, which their tests must check against the method for every k. An order
    without a ``seconds_out`` parameter is refused."""

    def decorate(fn):
        if "seconds_out" not in inspect.signature(fn).parameters:
            raise TypeError(f"the pick order of {name!r} must take seconds_out (see ORDERS)")
        ORDERS[name] = fn
        return fn

    return decorate


def pick_clock(seconds_out):
    """The ``tick()`` a pick order calls after each pick: it appends to ``seconds_out`` the
    seconds since ``pick_clock`` was called (``time.perf_counter``), or does nothing when
    ``seconds_out`` is None. An order calls it first, so that its first pick's time holds the
    order's set-up (an eigendecomposition, the dense Laplacian), which the first pick needs."""
    if seconds_out is None:
        return lambda: None
    t0 = _clock()
    return lambda: seconds_out.append(_clock() - t0)



def _options_of(fn):
    """(names of keyword options, accepts **kwargs) of a selection function."""
    params = inspect.signature(fn).parameters.values()
    names = [p.name for p in params if p.kind is inspect.Parameter.KEYWORD_ONLY and p.name != "rng"]
    return names, any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params)


def select_leaders(net, k, method="kmeans", *, seed=None, **options):
    """Choose k leaders of a network.

    Parameters
    ----------
    net : Network
    k : int
        Number of leaders, ``1 <= k < net.n``.
    method : str or callable
        A name in :data:`leaderlab.METHODS` (``leaderlab methods`` lists them with their source,
        complexity and size limit) or a callable ``f(net, k, *, rng, **options)``.
    seed : None, int, SeedSequence or Generator
        Normalised once with ``numpy.random.default_rng``; scikit-learn gets an int drawn from it.
        The same seed gives the same leaders.
    **options
        Options of the method (e.g. ``weighted=False`` for ``max_degree``, ``samples`` for
        ``huge_random``, ``start`` for ``local_search``).

    Returns
    -------
    ndarray of int64
        k distinct node ids in increasing order.

    Raises
    ------
    LeaderlabError
        For an unknown method or option, an option value its declaration does not admit
        (:data:`METHOD_OPTIONS`; checked before any work), a bad k, or a network above the
        method's size limit.

    Notes
    -----
    Methods that compare leader sets by their convergence rate ``lambda_min(L_FF)`` break ties
    (rates within ``1e-10 * 2 max degree``) towards the lowest node id, and for whole sets
    towards the lexicographically smallest.

    Examples
    --------
    >>> from leaderlab import path_network, random_geometric_network
    >>> select_leaders(path_network(9), 3, "exhaustive").tolist()
    [1, 4, 7]
    >>> net = random_geometric_network(100, seed=1)
    >>> leaders = select_leaders(net, 5, "kmeans", seed=0)
    >>> leaders.size, bool((leaders == select_leaders(net, 5, "kmeans", seed=0)).all())
    (5, True)
    """
    net = check_network(net)
    if isinstance(method, str):
        if method not in METHODS:
            raise LeaderlabError(f"method == {method!r}, must be one of {', '.join(METHODS)}")
        fn, name = METHODS[method], method
    elif callable(method):
        fn, name = method, getattr(method, "__name__", repr(method))
    else:
        raise LeaderlabError(f"method must be a name or a callable, got {type(method).__name__}")
    k = check_k(k, net.n)
    if isinstance(method, str):
        options = check_method_options(method, options, n=net.n, ks=[k])
    else:
        valid, var_kw = _options_of(fn)
        unknown = sorted(set(options) - set(valid))
        if unknown and not var_kw:
            listed = ", ".join(valid) if valid else "none"
            raise LeaderlabError(f"unknown option {unknown[0]!r} for method {name!r}; valid options: {listed}")
    if isinstance(method, str):
        max_n = METHOD_INFO[method]["max_n"]
        if max_n is not None and net.n > max_n:
            raise LeaderlabError(
                f"method {method!r} accepts networks of at most {max_n} nodes, got n == {net.n}"
            )
    rng = check_seed(seed)
    with blas_threads_for(net.n):
        leaders = np.asarray(fn(net, k, rng=rng, **options))
    return _check_result(leaders, net.n, k, name)


def _check_result(leaders, n, k, name):
    if leaders.ndim != 1 or leaders.size != k or not np.issubdtype(leaders.dtype, np.integer):
        raise LeaderlabError(f"method {name!r} returned {leaders!r}, not {k} integer node ids")
    out = np.sort(leaders.astype(np.int64))
    if out[0] < 0 or out[-1] >= n or np.any(out[1:] == out[:-1]):
        raise LeaderlabError(f"method {name!r} returned invalid leaders {out.tolist()}")
    return out
