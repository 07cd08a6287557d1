"""Declarations every stage shares: what an option accepts, what a model measures, what a
selection objective scores, and how a run ended.

A method, model or objective says these things once, next to its code, and every surface reads
them from there: configs, the command line and the Python API check option values before any
work starts; the results database, ``leaderlab simulate --json``, exports and the report's
generic tables list the observables a model declares; searches optimise an objective by name.
This module is below every stage (like ``_errors``): it holds vocabulary, no numerics.

Options (after scikit-learn's ``_parameter_constraints``)
---------------------------------------------------------
A declaration maps each option name to a list of constraints; a value is valid when it
satisfies at least one of them. ``None`` in the list admits None::

    OPTIONS = {
        "tie": [Options({"lowest", "lookahead"})],
        "samples": [Interval(int, 1, 10**7)],
        "v_max": [Interval(float, 0, math.inf, closed="right", inf=True)],
        "arena": [None, Numbers(4)],
    }

:func:`validate_options` checks a mapping of values against it and returns them normalised
(Python ints and floats, tuples for number sequences). Infinity is accepted only where a
constraint says ``inf=True``: there it means "no limit" (an unbounded speed, no acceleration
limit) and is stored and exported as the string ``"inf"`` wherever JSON cannot hold it. NaN is
never a valid number.

The rule for infinities, once: JSON has no infinity, so everything leaderlab writes as JSON
(configs in a results database and their hash, ``--json`` output, reports) goes through
:func:`json_safe`, which writes ``inf`` and ``-inf`` as the strings ``"inf"`` and ``"-inf"``;
whatever reads options back from JSON or from the command line (configs, ``--option``) goes
through :func:`decode_json_options`, which turns those strings into floats again exactly where
the option's declaration admits infinity. The Python API takes real floats only. Every finite bound is a real limit of the code behind it (an engine's
integer width, a memory or time budget), stated in the declaration, not a guess.
"""

import math
import numbers
from dataclasses import dataclass, field

from ._errors import LeaderlabError

__all__ = [
    "Constraint", "Interval", "Options", "Boolean", "Numbers", "ArrayLike", "CallableValue",
    "Table", "Names", "Unchecked", "validate_options", "validate_option", "describe", "json_safe",
    "decode_json_options", "Observable", "Objective",
    "STATUSES", "CONVERGED", "MAX_STEPS", "LEADERLESS", "DIVERGED", "OVERFLOW", "INFEASIBLE",
    "SETTLED", "DISCONNECTED", "NONFINITE", "IMPOSSIBLE", "SELECTION_FAILED", "check_status",
    "BETTER", "KINDS",
]


def _show(value, limit=60):
    """A value for a one-line message: its repr, cut to ``limit`` characters."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - a hostile __repr__
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


class Constraint:
    """One kind of value an option accepts. Subclasses define :meth:`accepts`,
    :meth:`normalise` (called only on accepted values) and :meth:`text`."""

    def accepts(self, value):  # pragma: no cover - abstract
        raise NotImplementedError

    def normalise(self, value):
        return value

    def text(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def __repr__(self):
        return f"<{type(self).__name__}: {self.text()}>"


def _is_int(value):
    return isinstance(value, numbers.Integral) and not isinstance(value, bool) and not _is_bool(value)


def _is_bool(value):
    t = type(value)
    return isinstance(value, bool) or (t.__module__ == "numpy" and t.__name__ in ("bool", "bool_"))


def _is_real(value):
    return isinstance(value, numbers.Real) and not _is_bool(value)


class Interval(Constraint):
    """A number in an interval.

    Parameters
    ----------
    kind : {int, float}
        ``int``: an integer (not a bool, not a float such as ``1e9``). ``float``: any real
        number that is not NaN (integers are accepted and returned as floats).
    low, high : number or None
        The bounds; None for no bound on that side.
    closed : {"both", "left", "right", "neither"}
        Which bounds belong to the interval.
    inf : bool
        Whether ``+inf`` (or ``-inf``, below) is accepted where the interval reaches it; it
        means "no limit" and is then declared, never implied.
    """

    def __init__(self, kind, low, high, *, closed="both", inf=False):
        if kind not in (int, float):
            raise TypeError("Interval kind must be int or float")
        if closed not in ("both", "left", "right", "neither"):
            raise TypeError(f"closed == {closed!r}")
        self.kind, self.low, self.high, self.closed, self.inf = kind, low, high, closed, bool(inf)

    def accepts(self, value):
        if self.kind is int:
            if not _is_int(value):
                return False
            value = int(value)
        else:
            if not _is_real(value):
                return False
            value = float(value)
            if math.isnan(value):
                return False
            if math.isinf(value):
                bound = self.high if value > 0 else self.low
                return self.inf and (bound is None or math.isinf(bound))
        lo_ok = (self.low is None or value > self.low
                 or (value == self.low and self.closed in ("both", "left")))
        hi_ok = (self.high is None or value < self.high
                 or (value == self.high and self.closed in ("both", "right")))
        return lo_ok and hi_ok

    def normalise(self, value):
        return int(value) if self.kind is int else float(value)

    def text(self):
        noun = "an integer" if self.kind is int else "a number"
        lo, hi = self.low, self.high
        if lo is None and hi is None:
            return noun
        if hi is None or (self.kind is float and math.isinf(hi) and not self.inf):
            op = ">=" if self.closed in ("both", "left") else ">"
            return f"{noun} {op} {_num(lo)}" + ("" if hi is None else " (finite)")
        if lo is None:
            op = "<=" if self.closed in ("both", "right") else "<"
            return f"{noun} {op} {_num(hi)}"
        left = "[" if self.closed in ("both", "left") else "("
        right = "]" if self.closed in ("both", "right") else ")"
        return f"{noun} in {left}{_num(lo)}, {_num(hi)}{right}"


def _num(x):
    if isinstance(x, float) and math.isinf(x):
        return "inf" if x > 0 else "-inf"
    if _is_int(x) and abs(int(x)) >= 10**6:
        x = int(x)
        e = math.floor(math.log10(abs(x)))
        if x == 10**e:
            return f"10**{e}"
        if x & (x - 1) == 0:
            return f"2**{x.bit_length() - 1}"
    return f"{x:g}" if isinstance(x, float) else str(x)


class Options(Constraint):
    """One of a fixed set of values (strings, usually); compared by equality and type, so
    ``True`` is not ``1``."""

    def __init__(self, values):
        self.values = tuple(sorted(values, key=str))

    def accepts(self, value):
        try:
            return any(type(value) is type(v) and value == v for v in self.values)
        except Exception:  # noqa: BLE001 - a hostile __eq__
            return False

    def text(self):
        return "one of " + ", ".join(_show(v) for v in self.values)


class Boolean(Constraint):
    """True or False (Python or numpy bools; not 0, 1 or "yes")."""

    def accepts(self, value):
        return _is_bool(value)

    def normalise(self, value):
        return bool(value)

    def text(self):
        return "True or False"


class Numbers(Constraint):
    """A sequence of ``length`` finite numbers (a list or tuple; not a string), returned as a
    tuple of floats; ``check`` is an optional further test ``check(tuple) -> message or None``."""

    def __init__(self, length, *, what=None, check=None):
        self.length, self.what, self.check = int(length), what, check

    def accepts(self, value):
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            return False
        try:
            if len(value) != self.length:
                return False
            items = list(value)
        except Exception:  # noqa: BLE001
            return False
        return all(_is_real(v) and math.isfinite(float(v)) for v in items)

    def normalise(self, value):
        return tuple(float(v) for v in value)

    def text(self):
        return self.what or f"{self.length} finite numbers"


class ArrayLike(Constraint):
    """An array of finite numbers with ``ndim`` dimensions (its shape against the problem is
    the model's to check, where the problem is known); given as a list or a numpy array."""

    def __init__(self, ndim, *, what=None, max_size=10**8):
        self.ndim, self.what, self.max_size = int(ndim), what, int(max_size)

    def accepts(self, value):
        import numpy as np

        if isinstance(value, (str, bytes, dict)) or _is_real(value) or _is_bool(value) or value is None:
            return False
        try:
            size = getattr(value, "size", None)
            if size is not None and size > self.max_size:
                return False
            arr = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            return False
        return arr.ndim == self.ndim and arr.size <= self.max_size and bool(np.all(np.isfinite(arr)))

    def text(self):
        return self.what or f"a {self.ndim}-D array of finite numbers"


class CallableValue(Constraint):
    """A callable (Python API only: configs cannot hold one)."""

    def __init__(self, what="a callable"):
        self.what = what

    def accepts(self, value):
        return callable(value)

    def text(self):
        return self.what


class Unchecked(Constraint):
    """Any value: the constraint of each option of a method or model (another package's) that
    declares none, whose function checks its values itself."""

    def accepts(self, value):
        return True

    def text(self):
        return "any value"


class Table(Constraint):
    """A table of options (a dict with string keys), for options that carry another function's
    options; its contents are checked by whoever receives them."""

    def __init__(self, what="a table of options (a dict)"):
        self.what = what

    def accepts(self, value):
        return isinstance(value, dict) and all(isinstance(k, str) for k in value)

    def normalise(self, value):
        return dict(value)

    def text(self):
        return self.what


class Names(Constraint):
    """A name from a registry that can grow (methods, objectives), looked up when a value is
    checked, not when the declaration is written; ``exclude`` names are refused."""

    def __init__(self, registry, *, what, exclude=()):
        self.registry, self.what, self.exclude = registry, what, frozenset(exclude)

    def names(self):
        return [n for n in self.registry if n not in self.exclude]

    def accepts(self, value):
        return isinstance(value, str) and value in self.registry and value not in self.exclude

    def text(self):
        return f"{self.what}: " + ", ".join(self.names())


def describe(constraints):
    """What a constraint list admits, in words: ``"None or a number in (0, inf]"``."""
    parts = ["None" if c is None else c.text() for c in constraints]
    return " or ".join(parts)


def validate_option(name, value, constraints, *, owner):
    """``value`` normalised if some constraint accepts it, else a one-line LeaderlabError naming
    the option, its owner (``"method 'greedy'"``), the value and what is allowed."""
    for c in constraints:
        if c is None:
            if value is None:
                return None
        elif c.accepts(value):
            return c.normalise(value)
    raise LeaderlabError(f"{owner} option {name} == {_show(value)}: must be {describe(constraints)}")


def validate_options(declared, options, *, owner):
    """Check every entry of ``options`` against the declaration ``declared`` ({name: [constraints]});
    return a new dict of normalised values. Unknown names are refused with the valid ones listed.
    """
    unknown = sorted(set(options) - set(declared))
    if unknown:
        valid = ", ".join(declared) or "none"
        plural = "s" if len(unknown) > 1 else ""
        raise LeaderlabError(f"unknown option{plural} {', '.join(map(repr, unknown))} for {owner}; "
                             f"its options are: {valid}")
    return {name: validate_option(name, value, declared[name], owner=owner)
            for name, value in options.items()}


def json_safe(obj):
    """``obj`` with every infinite float written as ``"inf"`` or ``"-inf"`` (NaN as ``"nan"``),
    tuples as lists and numpy scalars as Python ones, so that strict JSON can hold it; values
    without infinities come back unchanged (and hash as before)."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if _is_bool(obj):
        return bool(obj)
    if _is_int(obj):
        return int(obj)
    if _is_real(obj):
        v = float(obj)
        if math.isfinite(v):
            return v
        return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
    return obj


_INF_TEXT = {"inf": math.inf, "+inf": math.inf, "-inf": -math.inf, "infinity": math.inf,
             "-infinity": -math.inf}


def decode_json_options(declared, options):
    """``options`` with ``"inf"`` and ``"-inf"`` (any case, also ``"Infinity"``) read as floats
    where the option's declaration admits infinity (an ``Interval(float, ..., inf=True)``); every
    other value as it is. For options read from JSON or the command line (:func:`json_safe`)."""
    out = dict(options)
    for name, value in options.items():
        if not isinstance(value, str) or value.strip().lower() not in _INF_TEXT:
            continue
        v = _INF_TEXT[value.strip().lower()]
        if any(isinstance(c, Interval) and c.kind is float and c.accepts(v)
               for c in declared.get(name, ()) if c is not None):
            out[name] = v
    return out


#: Directions an observable or objective can be better in.
BETTER = ("lower", "higher", "none")
#: Value kinds a measurement can have (stored as REAL; read back as this kind).
KINDS = ("float", "int", "bool")


@dataclass(frozen=True)
class Observable:
    """One quantity a dynamics model measures in every run.

    Attributes
    ----------
    name : str
        A Python identifier, unique among the model's observables and distinct from the core
        fields of a result (``converged``, ``time``, ``steps``, ``rate``, ``max_speed``,
        ``status``, ``reason``, ...).
    unit : str
        SI unit (``"s"``, ``"m"``, ``"1/s"``) or ``""`` for counts and flags.
    better : {"lower", "higher", "none"}
        Which direction is better, for reports and comparisons.
    description : str
        One line, for tables and ``--help``.
    kind : {"float", "int", "bool"}
    time : bool
        Whether the claim rules may use it as a convergence time (seconds, ``inf`` = never).
    """

    name: str
    unit: str
    better: str
    description: str
    kind: str = "float"
    time: bool = False

    def __post_init__(self):
        if not self.name.isidentifier():
            raise TypeError(f"observable name {self.name!r} is not an identifier")
        if self.better not in BETTER:
            raise TypeError(f"observable {self.name!r}: better == {self.better!r}, must be one of {BETTER}")
        if self.kind not in KINDS:
            raise TypeError(f"observable {self.name!r}: kind == {self.kind!r}, must be one of {KINDS}")
        if self.time and (self.unit != "s" or self.better != "lower"):
            raise TypeError(f"observable {self.name!r}: a time is in s and lower is better")

    def to_dict(self):
        return {"name": self.name, "unit": self.unit, "better": self.better,
                "description": self.description, "kind": self.kind, "time": self.time}


@dataclass(frozen=True)
class Objective:
    """A score of a leader set on a network, which selection methods can optimise by name.

    ``score(net, leaders) -> float`` is the objective's exact value (``leaders`` a sorted int64
    array); ``better`` says whether a higher or lower score is better. ``options`` declares the
    score function's keyword options like a method's. ``tie_tol(net) -> float`` (optional) is
    how close two scores on ``net`` must be to tie; without it, scores tie only when equal.
    """

    name: str
    unit: str
    better: str
    description: str
    score: object = field(repr=False, compare=False)
    options: dict = field(default_factory=dict, repr=False, compare=False)
    tie_tol: object = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        if not self.name.isidentifier():
            raise TypeError(f"objective name {self.name!r} is not an identifier")
        if self.tie_tol is not None and not callable(self.tie_tol):
            raise TypeError(f"objective {self.name!r}: tie_tol must be callable or None")
        if self.better not in ("lower", "higher"):
            raise TypeError(f"objective {self.name!r}: better must be 'lower' or 'higher'")
        if not callable(self.score):
            raise TypeError(f"objective {self.name!r}: score must be callable")

    def to_dict(self):
        return {"name": self.name, "unit": self.unit, "better": self.better,
                "description": self.description}


# How a run ended: a fixed set, so that reports, animations and scripts can branch on a code
# instead of parsing the free-text ``reason`` that stands beside it for people.
CONVERGED = "converged"
MAX_STEPS = "max_steps"
LEADERLESS = "leaderless"
DIVERGED = "diverged"
OVERFLOW = "overflow"
INFEASIBLE = "infeasible"
SETTLED = "settled"
DISCONNECTED = "disconnected"
NONFINITE = "nonfinite"
IMPOSSIBLE = "impossible"
SELECTION_FAILED = "selection_failed"

#: Status code -> what it means.
STATUSES = {
    CONVERGED: "the convergence criterion was met within the step budget",
    MAX_STEPS: "the step budget ran out before the criterion was met",
    LEADERLESS: "some followers are in a component without a leader (rate 0); nothing was stepped",
    DIVERGED: "the time step is too large for the dynamics (dt lambda_max >= 2); nothing was stepped",
    OVERFLOW: "the states are too large for float64 arithmetic; nothing was stepped",
    INFEASIBLE: "robots with bodies cannot reach the limit (limit positions closer than two radii)",
    SETTLED: "robots with bodies came to rest before reaching the limit (contact, pushed leaders)",
    DISCONNECTED: "links that follow the robots cut some followers off from every leader for good",
    NONFINITE: "the run produced non-finite states",
    IMPOSSIBLE: "a physically impossible set-up (e.g. an arena that cannot hold the robots)",
    SELECTION_FAILED: "the selection method failed, so nothing was simulated",
}


def check_status(status):
    """``status`` if it is a known code, else a TypeError (a programming error, not bad input)."""
    if status not in STATUSES:
        raise TypeError(f"unknown status {status!r}; known: {', '.join(STATUSES)}")
    return status
