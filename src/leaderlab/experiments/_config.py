"""Sweep configuration: load a TOML file (or a dict), validate it, resolve it to one plain dict.

A configuration names the network generator and its parameters, the numbers of leaders ``ks``,
the number of ``repetitions``, the leader-selection ``methods`` (each with its options), the
dynamics ``models`` (each with its options), the simulation parameters (``error``, ``dt``,
``max_steps``, ``criterion``), the root ``seed`` and what to do when a run does not converge
(``on_timeout``). Example (the ``tiny`` preset)::

    name = "tiny"
    seed = 1
    repetitions = 2
    ks = "1:3"                 # a list [1, 2, 3] or an inclusive range "first:last[:step]"
    models = ["euler", "saturated"]
    error = 1e-6               # metres
    dt = 1e-3                  # seconds
    max_steps = 200000
    criterion = "per_axis"
    on_timeout = "record"      # or "resample"

    [network]
    generator = "random_geometric"
    n = 12
    side = 3.0

    [methods.random]
    [methods.max_degree]
    [methods.kmeans]
    n_init = 4

A method (or model) table may carry ``method = "..."`` (``model = "..."``) to run one registered
method under another label with other options, e.g. ``[methods.kmeans_spectral]`` with
``method = "kmeans"`` and ``features = "spectral"``.

An optional ``[report.roles]`` table tells the report which model plays each part of the study
and which observable is its time (``leaderlab._roles``; default the paper's ``euler``,
``saturated`` and ``physical:settle_time``)::

    [report.roles]
    limits = "epuck2"              # NAME = "MODEL[:OBSERVABLE]", MODEL one of [models]

:func:`load_config` returns the *resolved* configuration: every key present (``report`` only when
given), ``ks`` as a sorted
list, methods and models as ``{label: {"method"|"model": name, **options}}`` and the network
generator's defaults filled in. Its :func:`config_hash` identifies a run in a results database.
"""

import copy
import hashlib
import inspect
import json
import math
import numbers
import re
import tomllib
from pathlib import Path

from .._errors import LeaderlabError

#: A config file is read whole: at most this many bytes (the presets are about 2 kB).
CONFIG_MAX_BYTES = 1 << 20
from .._paper import DT, ERROR, MAX_STEPS

__all__ = ["load_config", "config_hash", "config_diff", "decode_config", "make_network", "formation_arguments",
           "GENERATORS",
           "CRITERIA", "ON_TIMEOUT"]

CRITERIA = ("per_axis", "norm")
ON_TIMEOUT = ("record", "resample")

# Config name -> generator function name in leaderlab.network._generators.
GENERATORS = {
    "random_geometric": "random_geometric_network",
    "erdos_renyi": "erdos_renyi_network",
    "path": "path_network",
    "ring": "ring_network",
    "star": "star_network",
    "complete": "complete_network",
    "grid": "grid_network",
}

_TOP_KEYS = {
    "name": "a short name for the run (text)",
    "description": "free text (not part of the config hash)",
    "seed": "root seed, an integer >= 0",
    "repetitions": "number of random networks, an integer >= 1",
    "ks": "numbers of leaders: a list of integers or a range 'first:last[:step]'",
    "network": "table: generator and its parameters",
    "methods": "table of leader-selection methods, each a table of options",
    "models": "list or table of dynamics models",
    "error": "convergence error, metres (> 0)",
    "dt": "time step, seconds (> 0)",
    "max_steps": "step limit per simulation, an integer in 0..2**53",
    "criterion": "'per_axis' or 'norm'",
    "on_timeout": "'record' or 'resample'",
    "max_resamples": "with on_timeout = 'resample', redraws allowed per task (integer >= 1)",
    "objectives": "selection objectives scored on every task's leaders and stored with its rows: a list of names",
    "formation": "offsets for every model: 'initial', 'grid', 'circle', an (n, 2) array of offsets, or a table "
                 "(shape or offsets, spacing, shift = [dx, dy], rotation)",
    "report": "table: how the report reads the results ([report.roles] NAME = 'MODEL[:OBSERVABLE]'; "
              "not part of the config hash)",
}

# Keys that say how to describe or read a run, not what it computes: they are not part of its
# identity (config_hash), so that changing them resumes the same run.
_NOT_HASHED = ("description", "report")

_DEFAULTS = {
    "name": "sweep",
    "description": "",
    "seed": 0,
    "repetitions": 1,
    "error": ERROR,
    "dt": DT,
    "max_steps": MAX_STEPS,
    "criterion": "per_axis",
    "on_timeout": "record",
    "max_resamples": 10,
    "models": ["euler"],
    "objectives": [],
}

_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_.\-]*$")
_RANGE = re.compile(r"^\s*(-?\d+)\s*:\s*(-?\d+)\s*(?::\s*(-?\d+)\s*)?$")


def _err(key, message):
    return LeaderlabError(f"config: {key}: {message}")


def _int(value, key, minimum):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise _err(key, f"must be an integer, got {value!r}")
    if value < minimum:
        raise _err(key, f"== {value}, must be >= {minimum}")
    return int(value)


def _positive(value, key):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise _err(key, f"must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise _err(key, f"== {value!r}, must be a finite number > 0")
    return value


def _choice(value, key, allowed):
    if value not in allowed:
        raise _err(key, f"== {value!r}, must be one of {', '.join(map(repr, allowed))}")
    return value


def _parse_ks(value, n):
    """A list of ints and/or 'a:b[:step]' strings (inclusive), or one of them -> sorted list.

    Every k must be < n (the network's size); a range is checked against n before it is
    expanded, so '1:1000000000000' fails at once instead of filling memory.
    """
    from ..network._validation import check_memory

    def bounded(k):
        if k >= n:
            raise _err("ks", f"k == {k}, must be < n == {n} (network size; at least one follower must remain)")
        return k

    items = value if isinstance(value, list) else [value]
    if not items:
        raise _err("ks", "is empty; give a list such as [1, 2, 3] or a range such as '1:90'")
    ks = set()
    for item in items:
        if isinstance(item, str):
            m = _RANGE.match(item)
            if not m:
                raise _err("ks", f"bad range {item!r}: expected 'first:last' or 'first:last:step' "
                                 "with integers, e.g. '1:90'")
            first, last = int(m.group(1)), int(m.group(2))
            step = int(m.group(3)) if m.group(3) is not None else 1
            if step < 1:
                raise _err("ks", f"bad range {item!r}: step == {step}, must be >= 1")
            if last < first:
                raise _err("ks", f"bad range {item!r}: last == {last} is below first == {first}")
            bounded(first + (last - first) // step * step)
            count = (last - first) // step + 1
            try:
                check_memory(120 * (len(ks) + count), f"ks == {item!r} ({count} values)")
            except LeaderlabError as exc:
                raise _err("ks", str(exc)) from None
            ks.update(range(first, last + 1, step))
        elif isinstance(item, numbers.Integral) and not isinstance(item, bool):
            ks.add(bounded(int(item)))
        else:
            raise _err("ks", f"entries must be integers or ranges like '1:90', got {item!r}")
    ks = sorted(ks)
    if ks[0] < 1:
        raise _err("ks", f"k == {ks[0]}, must be >= 1")
    return ks


def _jsonable(value, key):
    """TOML values are already JSON-like; tuples (from dicts given in Python) become lists."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v, f"{key}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, key) for v in value]
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        return float(value)
    raise _err(key, f"unsupported value {value!r} (use numbers, strings, booleans, lists)")


def _generator(name):
    from ..network import _generators

    return getattr(_generators, GENERATORS[name])


def _resolve_network(raw):
    if not isinstance(raw, dict):
        raise _err("network", f"must be a table with a 'generator' key, got {raw!r}")
    params = _jsonable(dict(raw), "network")
    name = params.pop("generator", "random_geometric")
    if name not in GENERATORS:
        full = {v: k for k, v in GENERATORS.items()}
        if name in full:
            name = full[name]
        else:
            raise _err("network.generator", f"unknown generator {name!r}; valid: {', '.join(GENERATORS)}")
    fn = _generator(name)
    sig = inspect.signature(fn)
    allowed = [p for p in sig.parameters if p != "seed"]
    for key in params:
        if key not in allowed:
            extra = " (the seed comes from the run's root seed and the repetition)" if key == "seed" else ""
            raise _err(f"network.{key}", f"unknown parameter for generator {name!r}{extra}; "
                                         f"valid: {', '.join(allowed)}")
    resolved = {"generator": name}
    for pname, p in sig.parameters.items():
        if pname == "seed":
            continue
        if pname in params:
            resolved[pname] = params[pname]
        elif p.default is inspect.Parameter.empty:
            raise _err(f"network.{pname}", f"is required for generator {name!r}")
        else:
            resolved[pname] = _jsonable(p.default, f"network.{pname}")
    return resolved


def make_network(network, seed=None):
    """Draw the network described by a resolved ``network`` table (``seed`` for random ones)."""
    params = dict(network)
    fn = _generator(params.pop("generator"))
    for key in ("weights",):
        if isinstance(params.get(key), list):
            params[key] = tuple(params[key])
    if "seed" in inspect.signature(fn).parameters:
        params["seed"] = seed
    return fn(**params)


def _resolve_entries(raw, kind, registry, info=None):
    """methods / models: a list of names or a table {label: {options}} -> {label: {kind: name, ...}}."""
    key = "methods" if kind == "method" else "models"
    if isinstance(raw, str):
        raw = [raw]
    if isinstance(raw, list):
        entries = {}
        for item in raw:
            if not isinstance(item, str):
                raise _err(key, f"entries must be names, got {item!r}")
            if item in entries:
                raise _err(key, f"{item!r} is listed twice")
            entries[item] = {}
        raw = entries
    if not isinstance(raw, dict) or not raw:
        raise _err(key, f"must be a non-empty list of names or a table of {key}, got {raw!r}")
    resolved = {}
    for label, options in raw.items():
        if not _LABEL.match(str(label)):
            raise _err(f"{key}.{label}", "labels must start with a letter and use letters, digits, _ . -")
        if not isinstance(options, dict):
            raise _err(f"{key}.{label}", f"must be a table of options, got {options!r}")
        options = _jsonable(dict(options), f"{key}.{label}")
        name = options.pop(kind, label)
        if name not in registry:
            raise _err(f"{key}.{label}", f"unknown {kind} {name!r}; valid: {', '.join(registry)}")
        resolved[str(label)] = {kind: name, **options}
    return resolved


def _check_each(opts, declared, key, owner):
    """Each option known and valid by itself, an error naming its dotted key."""
    from .._declare import validate_option

    for opt, value in opts.items():
        if opt not in declared:
            raise _err(f"{key}.{opt}", f"unknown option for {owner}; valid: {', '.join(declared) or 'none'}")
        try:
            validate_option(opt, value, declared[opt], owner=owner)
        except LeaderlabError as exc:
            raise _err(f"{key}.{opt}", str(exc)) from None


def _check_method_options(methods, n, ks):
    """Every method's options checked against its declaration (``method_options``) for this
    network's size and these ks; ``"inf"`` read back as infinity where it is admitted."""
    from .._declare import decode_json_options
    from ..selection import METHOD_INFO
    from ..selection._registry import check_method_options, method_options

    for label, entry in methods.items():
        name = entry["method"]
        opts = {k: v for k, v in entry.items() if k != "method"}
        for opt in ("seed", "rng"):
            if opt in opts:
                raise _err(f"methods.{label}.{opt}", "is set by the sweep from the task's key")
        declared = method_options(name)
        opts = decode_json_options(declared or {}, opts)
        if declared is not None:
            _check_each(opts, declared, f"methods.{label}", f"method {name!r}")
        try:
            check_method_options(name, opts, n=n, ks=ks)
        except LeaderlabError as exc:
            raise _err(f"methods.{label}", str(exc)) from None
        entry.update(opts)
        max_n = (METHOD_INFO.get(name) or {}).get("max_n")
        if max_n is not None and n > max_n:
            raise _err(f"methods.{label}", f"method {name!r} is limited to n <= {max_n}, "
                                           f"the network has n == {n}")


def _check_models(models, n, dt, max_steps):
    """Every model's options checked against its declaration (``OPTIONS`` in its module) for
    ``n`` agents, the step ``dt`` and the budget ``max_steps``; ``"inf"`` read back as infinity
    where it is admitted."""
    from .._declare import decode_json_options
    from ..dynamics._registry import check_model_options, model_options

    for label, entry in models.items():
        opts = {k: v for k, v in entry.items() if k != "model"}
        for opt in ("seed", "initial", "record_every", "error", "dt", "max_steps", "criterion"):
            if opt in opts:
                raise _err(f"models.{label}.{opt}", "cannot be set per model (it is set by the sweep"
                                                    " or at the top level of the config)")
        declared = model_options(entry["model"])
        opts = decode_json_options(declared or {}, opts)
        if declared is not None:
            _check_each(opts, declared, f"models.{label}", f"model {entry['model']!r}")
        try:
            check_model_options(entry["model"], opts, n=n, dt=dt, max_steps=max_steps)
        except LeaderlabError as exc:
            raise _err(f"models.{label}", str(exc)) from None
        entry.update(opts)


def _model_names():
    from ..dynamics._registry import MODELS

    return tuple(MODELS)


def _method_names():
    from ..selection import METHODS

    return tuple(METHODS)


def load_config(source):
    """Load and validate a sweep configuration; return the resolved dict.

    Parameters
    ----------
    source : str, Path or dict
        A TOML file, or a dict with the same keys (e.g. an already resolved config).

    Raises
    ------
    LeaderlabError
        A missing or malformed file, or any invalid key: the message names the key and the
        allowed values.
    """
    if isinstance(source, dict):
        raw = copy.deepcopy(source)
    else:
        from .._files import read_limited

        path = Path(source)
        try:
            text = read_limited(path, what="config file", limit=CONFIG_MAX_BYTES).decode("utf-8")
        except FileNotFoundError:
            raise LeaderlabError(f"config file {str(path)!r} does not exist") from None
        except (OSError, UnicodeDecodeError) as exc:
            raise LeaderlabError(f"cannot read config file {str(path)!r}: {exc}") from None
        try:
            raw = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise LeaderlabError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
    for key in raw:
        if key not in _TOP_KEYS:
            raise _err(key, f"unknown key; valid keys: {', '.join(_TOP_KEYS)}")
    for key in ("ks", "methods", "network"):
        if key not in raw:
            raise _err(key, f"is required ({_TOP_KEYS[key]})")

    cfg = {}
    name = raw.get("name", _DEFAULTS["name"])
    if not isinstance(name, str) or not name:
        raise _err("name", f"must be non-empty text, got {name!r}")
    cfg["name"] = name
    description = raw.get("description", "")
    if not isinstance(description, str):
        raise _err("description", f"must be text, got {description!r}")
    cfg["description"] = description
    cfg["seed"] = _int(raw.get("seed", _DEFAULTS["seed"]), "seed", 0)
    cfg["repetitions"] = _int(raw.get("repetitions", _DEFAULTS["repetitions"]), "repetitions", 1)
    cfg["network"] = _resolve_network(raw["network"])
    try:
        n = make_network(cfg["network"], seed=0).n
    except LeaderlabError as exc:
        raise _err("network", str(exc)) from None
    except TypeError as exc:
        raise _err("network", f"bad parameters: {exc}") from None
    cfg["ks"] = _parse_ks(raw["ks"], n)
    cfg["methods"] = _resolve_entries(raw["methods"], "method", _method_names())
    _check_method_options(cfg["methods"], n, cfg["ks"])
    cfg["models"] = _resolve_entries(raw.get("models", _DEFAULTS["models"]), "model", _model_names())
    cfg["error"] = _positive(raw.get("error", _DEFAULTS["error"]), "error")
    cfg["dt"] = _positive(raw.get("dt", _DEFAULTS["dt"]), "dt")
    cfg["max_steps"] = _int(raw.get("max_steps", _DEFAULTS["max_steps"]), "max_steps", 0)
    from ..dynamics._simulate import MAX_STEPS as RANGE

    if cfg["max_steps"] > RANGE:  # simulate's range, 0..2**53
        raise _err("max_steps", f"== {cfg['max_steps']}, must be <= {RANGE}")
    _check_models(cfg["models"], n, cfg["dt"], cfg["max_steps"])
    cfg["criterion"] = _choice(raw.get("criterion", _DEFAULTS["criterion"]), "criterion", CRITERIA)
    cfg["on_timeout"] = _choice(raw.get("on_timeout", _DEFAULTS["on_timeout"]), "on_timeout", ON_TIMEOUT)
    cfg["max_resamples"] = _int(raw.get("max_resamples", _DEFAULTS["max_resamples"]), "max_resamples", 1)
    cfg["objectives"] = _resolve_objectives(raw.get("objectives", _DEFAULTS["objectives"]), cfg["models"])
    if "formation" in raw:
        # Absent from configs without it, so that their hash is what it was.
        cfg["formation"] = _resolve_formation(raw["formation"], n)
        from ..dynamics._formation import check_formation_model

        for label, entry in cfg["models"].items():
            try:
                check_formation_model(entry["model"], {k: v for k, v in entry.items() if k != "model"})
            except LeaderlabError as exc:
                raise _err(f"models.{label}", str(exc)) from None
    if "report" in raw:
        cfg["report"] = _resolve_report(raw["report"], cfg["models"])
    return cfg


_FORMATION_KEYS = ("shape", "offsets", "spacing", "shift", "rotation")


def _resolve_formation(raw, n):
    """``formation``: a shape's name, an (n, 2) array, or a table of ``shape`` or ``offsets``,
    ``spacing``, ``shift`` and ``rotation``; resolved to that table with every key present (the
    keyword arguments of ``simulate``: :func:`formation_arguments`)."""
    from ..dynamics._formation import check_formation, check_rotation, check_shift

    if isinstance(raw, str):
        raw = {"shape": raw}
    elif isinstance(raw, list):
        raw = {"offsets": raw}
    if not isinstance(raw, dict):
        raise _err("formation", f"must be a shape's name, an (n, 2) array or a table, got {raw!r}")
    # A resolved table (every key, None where unused) loads as itself.
    raw = {k: v for k, v in raw.items() if v is not None}
    unknown = sorted(set(raw) - set(_FORMATION_KEYS))
    if unknown:
        raise _err("formation", f"unknown key {unknown[0]!r}; valid keys: {', '.join(_FORMATION_KEYS)}")
    if ("shape" in raw) == ("offsets" in raw):
        raise _err("formation", "give exactly one of 'shape' (a name) and 'offsets' (an (n, 2) array)")
    try:
        if "offsets" in raw:
            if "spacing" in raw:
                raise LeaderlabError("spacing is for named shapes, not offsets")
            arr = check_formation(raw["offsets"])
            if arr.shape != (n, 2):
                raise LeaderlabError(f"offsets must have shape ({n}, 2), got {arr.shape}")
            out = {"shape": None, "offsets": arr.tolist(), "spacing": None}
        else:
            spec = {"shape": raw["shape"], **({"spacing": raw["spacing"]} if "spacing" in raw else {})}
            shape, spacing = check_formation(spec)
            out = {"shape": shape, "offsets": None, "spacing": None if shape == "initial" else spacing}
        shift = check_shift(raw.get("shift"))
        out["shift"] = None if shift is None else list(shift)
        out["rotation"] = check_rotation(raw.get("rotation", 0.0))
    except LeaderlabError as exc:
        raise _err("formation", str(exc)) from None
    return out


def formation_arguments(config):
    """``simulate``'s keyword arguments for a resolved config's ``formation`` (none without it)."""
    f = config.get("formation")
    if f is None:
        return {}
    if f["offsets"] is not None:
        formation = f["offsets"]
    elif f["spacing"] is None:
        formation = f["shape"]
    else:
        formation = {"shape": f["shape"], "spacing": f["spacing"]}
    return {"formation": formation, "shift": None if f["shift"] is None else tuple(f["shift"]),
            "rotation": f["rotation"]}


def _resolve_report(raw, models):
    """``[report]``: ``roles``, the models that play the report's roles (``leaderlab._roles``)."""
    from .._roles import check_role_table

    if not isinstance(raw, dict):
        raise _err("report", f"must be a table, got {raw!r}")
    for key in raw:
        if key != "roles":
            raise _err(f"report.{key}", "unknown key; valid keys: roles")
    return {"roles": check_role_table(raw.get("roles", {}), models=list(models))} if "roles" in raw else {}


def _resolve_objectives(raw, models):
    """``objectives``: a list of registered objective names (each once), whose names are not
    columns of every row already nor observables of the config's models (one column each)."""
    from ..dynamics._registry import RESERVED_NAMES, model_observables
    from ..selection._objectives import OBJECTIVES

    if isinstance(raw, str):
        raw = [raw]
    if not isinstance(raw, list):
        raise _err("objectives", f"must be a list of objective names, got {raw!r}")
    observed = {o.name: label for label, entry in models.items() for o in model_observables(entry["model"])}
    out = []
    for name in raw:
        if not isinstance(name, str) or name not in OBJECTIVES:
            raise _err("objectives", f"unknown objective {name!r}; valid: {', '.join(OBJECTIVES)}")
        if name in out:
            raise _err("objectives", f"{name!r} is listed twice")
        if name in RESERVED_NAMES:
            raise _err("objectives", f"{name!r} is a column of every row already (rows store the "
                                     "simulation's convergence rate as 'rate'); list other objectives")
        if name in observed:
            raise _err("objectives", f"{name!r} is also an observable of model {observed[name]!r}; "
                                     "they would share one column")
        out.append(name)
    return out


def _hashed(key, value):
    # An empty objectives list is left out too, so that configs (and their runs) from before the
    # key existed keep their hash.
    return key not in _NOT_HASHED and not (key == "objectives" and not value)


def config_hash(config):
    """SHA-256 (hex) of the resolved config without its ``description`` and ``report`` (nor an
    empty ``objectives``): identifies a run.

    Infinite option values are hashed as ``"inf"`` (:func:`leaderlab._declare.json_safe`, the
    form a database stores), so a config and its stored copy hash alike."""
    from .._declare import json_safe

    body = {k: v for k, v in config.items() if _hashed(k, v)}
    text = json.dumps(json_safe(body), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def decode_config(config):
    """A config read back from JSON (a database stores it with infinities as ``"inf"``, see
    :func:`leaderlab._declare.json_safe`), its method and model options decoded by their
    declarations: ``"inf"`` is infinity again where an option admits it. Anything it does not
    recognise is left as it is."""
    from .._declare import decode_json_options
    from ..dynamics._registry import MODEL_MODULES, model_options
    from ..selection._registry import METHOD_OPTIONS, METHODS

    out = dict(config)
    for key, kind, declared in (("methods", "method", lambda name: METHOD_OPTIONS.get(name)
                                 if name in METHODS else None),
                                ("models", "model", lambda name: model_options(name)
                                 if name in MODEL_MODULES else None)):
        entries = config.get(key)
        if not isinstance(entries, dict):
            continue
        decoded = {}
        for label, entry in entries.items():
            table = declared(entry.get(kind)) if isinstance(entry, dict) and isinstance(entry.get(kind), str) else None
            decoded[label] = decode_json_options(table, entry) if table is not None else entry
        out[key] = decoded
    return out


def config_diff(a, b, prefix=""):
    """Dotted keys whose values differ between two resolved configs (for error messages)."""
    out = []
    for key in sorted(set(a) | set(b)):
        if not prefix and not (_hashed(key, a.get(key)) or _hashed(key, b.get(key))):
            continue
        va, vb = a.get(key, "<missing>"), b.get(key, "<missing>")
        if isinstance(va, dict) and isinstance(vb, dict):
            out += config_diff(va, vb, f"{prefix}{key}.")
        elif va != vb:
            out.append(f"{prefix}{key}")
    return out
