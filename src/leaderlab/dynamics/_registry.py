"""The registry of dynamics models, by import path, and what each model declares.

A model is a module with a function ``run(problem, *, seed=None, validate_only=False,
**options)``: with ``validate_only`` it checks its options and returns them as a dict; otherwise
it runs the :class:`~leaderlab.dynamics._problem.Problem` and returns the fields of a
:class:`~leaderlab.dynamics._result.SimulationResult` (``converged, time, steps, rate,
final_state, max_speed, status, reason, params`` and optionally ``observables, trajectory,
trajectory_steps, info``). ``status`` is a code of :data:`leaderlab._declare.STATUSES`.

A model declares what it measures beyond that core in a module-level ``OBSERVABLES``, a tuple
of :class:`leaderlab._declare.Observable` (empty or absent: nothing more); every run's
``observables`` must hold exactly those names (``simulate`` checks). The results database,
``leaderlab simulate``, exports and the report's tables read the declaration from here
(:func:`model_observables`), so a new model with a new observable touches its own module only.

Models are listed here by name and module, and imported only when run or asked for their
declarations, so the names are available (to the command line, to config checks) without
loading any numerical code. Other packages add models through the entry point group
``leaderlab.models`` (``name = "package.module"``, see :mod:`leaderlab._plugins`), read when the
registry is first read.

A model that steps the linear loop may also define ``plan(problem, *, seed=None, **options)``:
``run``'s work with the stepping left out, returning either the result's fields or a
:class:`~leaderlab.dynamics._stepping.LinearSteps` request, so that ``simulate_many`` can step
many runs of one network at once (with results identical to ``run``'s).

Each model module declares its options once, next to ``run``: ``OPTIONS = {name: [constraints]}``
in the vocabulary of :mod:`leaderlab._declare`, naming every keyword option of ``run``, and, if
some checks need several options at once or the run's size, ``check_options(options, *, n, dt,
max_steps)`` (given the validated options over ``run``'s defaults, the number of agents, the
time step and the step budget, the last two None when not known; raises LeaderlabError).
:func:`check_model_options` applies both, for ``simulate``, sweep configs and the command line
alike, before any work; ``run`` then gets the normalised values and checks only what depends on
the problem itself (its states' dimension).
"""

import collections.abc
import functools
import importlib
import importlib.util
import inspect

from .._declare import Observable, Unchecked, validate_options
from .._errors import LeaderlabError
from .._plugins import GROUPS, EntryPointLoader, PluginRegistry

__all__ = ["MODELS", "MODEL_MODULES", "BUILTIN_MODELS", "CORE_FIELDS", "RESERVED_NAMES", "model_module",
           "model_runner", "model_planner", "model_observables", "check_observables", "model_options",
           "check_model_options"]

_BUILTIN = {
    "continuous": "._continuous",
    "euler": "._euler",
    "saturated": "._saturated",
    "epuck2": "._epuck2",
    "physical": "._physical",
    "double_integrator": "._double_integrator",
}

#: leaderlab's own models, in the order ``leaderlab simulate --help`` lists them.
BUILTIN_MODELS = tuple(_BUILTIN)

#: The fields every result has; an observable may not take one of these names.
CORE_FIELDS = frozenset({
    "converged", "time", "steps", "rate", "limit_state", "final_state", "max_speed", "status",
    "reason", "model", "params", "leaders", "trajectory", "trajectory_steps", "info",
    "observables", "trajectory_times",
})

#: Names an observable (or a selection objective stored with sweep rows) may not take: the
#: fields of every result and the columns of every results row.
RESERVED_NAMES = CORE_FIELDS | {"run_id", "repetition", "k", "method", "network_seed", "attempt",
                                "selection_seconds", "simulation_seconds"}


def _add_entry_point(ep):
    if ep.attr is not None:
        raise LeaderlabError(f"a model's entry point names a module (e.g. 'package.model'), not "
                             f"an object ({ep.value!r})")
    # A missing package fails here, at the first read, not at the first run (nothing is imported).
    if importlib.util.find_spec(ep.module.partition(".")[0]) is None:
        raise ModuleNotFoundError(f"no module named {ep.module.partition('.')[0]!r}")
    dict.__setitem__(MODEL_MODULES, ep.name, ep.module)


#: Model name -> module (relative to this package for leaderlab's own) whose ``run`` implements
#: it; the ``leaderlab.models`` entry points are added when it is first read.
MODEL_MODULES = PluginRegistry()
dict.update(MODEL_MODULES, _BUILTIN)
MODEL_MODULES.bind(EntryPointLoader(GROUPS["models"], "model", builtin=lambda: _BUILTIN, add=_add_entry_point))


class _Names(collections.abc.Sequence):
    """The model names, read from :data:`MODEL_MODULES` when used (a tuple that follows the
    registry: built-ins first, then the installed packages' models)."""

    def __getitem__(self, i):
        return tuple(MODEL_MODULES)[i]

    def __len__(self):
        return len(MODEL_MODULES)

    def __contains__(self, name):
        return name in MODEL_MODULES

    def __iter__(self):
        return iter(tuple(MODEL_MODULES))

    def __eq__(self, other):
        return tuple(self) == (tuple(other) if isinstance(other, (tuple, list, _Names)) else other)

    __hash__ = None

    def __repr__(self):
        return repr(tuple(self))


#: The model names, in the order ``leaderlab simulate --help`` lists them.
MODELS = _Names()


def model_module(name):
    """The module of model ``name`` (a key of :data:`MODEL_MODULES`), imported."""
    path = MODEL_MODULES[name]
    try:
        return importlib.import_module(path, __package__)
    except Exception as exc:
        if path.startswith("."):
            raise
        text = " ".join(str(exc).split())
        raise LeaderlabError(f"cannot load the model {name!r} (module {path!r}): {type(exc).__name__}: "
                             f"{text}") from None


def model_runner(name):
    """The ``run`` function of model ``name``."""
    run = getattr(model_module(name), "run", None)
    if not callable(run):
        raise LeaderlabError(f"model {name!r} (module {MODEL_MODULES[name]!r}) has no run() function")
    return run


@functools.lru_cache(maxsize=None)
def _option_declaration(name, path):
    """(declaration or None, run's defaults, check_options or None) of model ``name``. A built-in
    model's declaration must name exactly ``run``'s keyword options (a mismatch is a programming
    error); a model from another package without ``OPTIONS`` has None: only its options' names
    are checked here, their values by the model itself."""
    mod = model_module(name)
    params = inspect.signature(model_runner(name)).parameters
    defaults = {p: v.default for p, v in params.items()
                if v.kind is inspect.Parameter.KEYWORD_ONLY and p not in ("seed", "validate_only")}
    declared = getattr(mod, "OPTIONS", None)
    if declared is None and not path.startswith("."):
        return None, defaults, getattr(mod, "check_options", None)
    if declared is None or set(declared) != set(defaults):
        raise TypeError(f"model {name!r}: OPTIONS must declare exactly run's keyword options "
                        f"{sorted(defaults)}, got {None if declared is None else sorted(declared)}")
    return declared, defaults, getattr(mod, "check_options", None)


def model_options(name):
    """The declaration of model ``name``'s options, ``{option: [constraints]}`` (None for a model
    of another package that declares none)."""
    if name not in MODEL_MODULES:
        raise LeaderlabError(f"model == {name!r}, must be one of {', '.join(MODELS)}")
    return _option_declaration(name, MODEL_MODULES[name])[0]


def check_model_options(name, options, *, n=None, dt=None, max_steps=None):
    """The options of model ``name`` checked against its declaration (and its
    ``check_options`` for ``n`` agents, a step ``dt`` and a budget of ``max_steps``, when ``n``
    is given): returns them normalised, or raises a one-line LeaderlabError naming the option,
    the value and what is allowed.

    Examples
    --------
    >>> check_model_options("saturated", {"v_max": 1})
    {'v_max': 1.0}
    >>> check_model_options("saturated", {"cap": "bogus"})
    Traceback (most recent call last):
    ...
    leaderlab._errors.LeaderlabError: model 'saturated' option cap == 'bogus': must be one of 'norm', 'per_axis'
    """
    if name not in MODEL_MODULES:
        raise LeaderlabError(f"model == {name!r}, must be one of {', '.join(MODELS)}")
    declared, defaults, check = _option_declaration(name, MODEL_MODULES[name])
    if declared is None:
        declared = {p: [Unchecked()] for p in defaults}
    _refuse_links(name, declared, options)
    out = validate_options(declared, options, owner=f"model {name!r}")
    if check is not None and n is not None:
        check({**defaults, **out}, n=n, dt=dt, max_steps=max_steps)
    return out


def _refuse_links(name, declared, options):
    """A model without changing links given their options: one line saying which models have them
    (rather than only "unknown option")."""
    from ._links import LINK_OPTIONS

    asked = [k for k in LINK_OPTIONS if k in options and k not in declared]
    if asked:
        have = [m for m in MODELS if "link_radius" in (_option_declaration(m, MODEL_MODULES[m])[0] or {})]
        raise LeaderlabError(f"model {name!r} option {asked[0]}: model {name!r} has no changing links (its loop "
                             f"does not relink); changing links exist for {', '.join(have) or 'no model'}")


def model_planner(name):
    """The ``plan`` function of model ``name``, or None if it has none."""
    return getattr(model_module(name), "plan", None)


@functools.lru_cache(maxsize=None)
def _declared(name, path):
    mod = model_module(name)
    declared = tuple(getattr(mod, "OBSERVABLES", ()))
    seen = set()
    for obs in declared:
        if not isinstance(obs, Observable):
            raise LeaderlabError(f"model {name!r}: OBSERVABLES must hold Observable declarations, "
                                 f"got {obs!r}")
        if obs.name in RESERVED_NAMES:
            raise LeaderlabError(f"model {name!r}: observable {obs.name!r} has the name of a field "
                                 "of every result or a column of every results row")
        if obs.name in seen:
            raise LeaderlabError(f"model {name!r}: observable {obs.name!r} is declared twice")
        seen.add(obs.name)
    return declared


def model_observables(name):
    """The :class:`~leaderlab._declare.Observable` declarations of model ``name``, in order,
    without running it (its module is imported).

    Examples
    --------
    >>> [o.name for o in model_observables("physical")][:2]
    ['feasible', 'settle_time']
    >>> model_observables("epuck2")
    ()
    >>> [o.name for o in model_observables("euler")][:5]  # the lag behind moving leaders, links
    ['lag_max', 'lag_mean', 'tracking_time', 'tracking_error', 'link_changes']
    """
    if name not in MODEL_MODULES:
        raise LeaderlabError(f"model == {name!r}, must be one of {', '.join(MODELS)}")
    return _declared(name, MODEL_MODULES[name])


def check_observables(name, values):
    """``values`` (a mapping of observable name -> value from one run of model ``name``) as a
    dict, checked against the model's declaration: every declared name present, no other, and
    each value of its declared kind (bool, int or float; None for a missing value)."""
    declared = model_observables(name)
    values = dict(values or {})
    names = [o.name for o in declared]
    missing = [n for n in names if n not in values]
    extra = sorted(set(values) - set(names))
    if missing or extra:
        raise LeaderlabError(f"model {name!r} returned observables that differ from its declaration "
                             f"(missing: {', '.join(missing) or 'none'}; undeclared: {', '.join(extra) or 'none'})")
    out = {}
    for obs in declared:
        v = values[obs.name]
        if v is not None:
            v = bool(v) if obs.kind == "bool" else int(v) if obs.kind == "int" else float(v)
        out[obs.name] = v
    return out
