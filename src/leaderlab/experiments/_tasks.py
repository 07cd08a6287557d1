"""The tasks of a sweep: their list, their seeds, and computing one.

Tasks and seeds
---------------
One task is ``(repetition, k, method)``: it draws the repetition's network, selects the leaders
once and runs every model of the config on them, giving one row per model. The paper preset has
100 x 90 x 6 = 54,000 tasks, enough to keep a hundred workers busy.

Every random number comes from the root ``seed`` and the task's own key, never from the worker
or the order of execution (``numpy.random.SeedSequence(seed, spawn_key=...)``):

- network of repetition r, attempt a: ``spawn_key=(0, r, a)``; the 63-bit integer drawn from it is
  stored as ``network_seed`` and is the ``seed`` given to the generator, so the network can be
  drawn again from the database alone. Attempt 0 is shared by every k, method and model of the
  repetition (a paired comparison, as in the paper).
- leader selection: ``spawn_key=(1, r, k, method_key, a)``, the same for every model.
- simulation (e.g. ``epuck2`` headings): ``spawn_key=(2, r, k, method_key, model_key, a)``.

``method_key`` and ``model_key`` are the first four bytes of the SHA-256 of the label (Python's
``hash()`` is salted per process and never used).

Groups
------
Tasks are computed in groups of one repetition (:func:`task_groups`, :func:`run_tasks`; for a
config with robots with bodies, of one method's ks of a repetition, :func:`group_size`): the
network is drawn once, each prefix-consistent method (greedy and the two readings of choose
k-leader, ``selection._registry.ORDERS``: its leaders for k are its leaders for k - 1 plus
one) runs once to the group's largest k and serves every smaller k from its pick order, and
each model's runs are simulated together (``simulate_many``: the linear models' runs step side
by side with results identical to one run at a time). The rows do not depend on the grouping.
A task's ``selection_seconds`` is its own selection's time: for a prefix-consistent method, the
time its pick order took to make its first k picks, whichever task computed the order (the
estimate's ``task_seconds`` are each task's work: there the task that computed it carries its
cost); ``simulation_seconds`` is its run's own work plus its share, by
follower-steps, of the batch it was stepped in.

Rows
----
One row per (task, model): the task's ``repetition, k, method, network_seed, attempt, leaders,
selection_seconds``; the run's ``model, rate, time, steps, converged, status`` (a code of
:data:`leaderlab._declare.STATUSES`), ``reason, simulation_seconds, max_speed``;
``observables``, the model's declared observables (``OBSERVABLES`` in its module) as a dict; and
``objectives``, the config's ``objectives`` scored once on the task's leaders
(:func:`leaderlab.selection._objectives.objective_score`), the same dict in every row of the
task. :func:`declarations_of` lists what those dicts hold, for the results database.

Timeouts
--------
With ``on_timeout = "record"`` (default) a run that does not converge is stored as such
(``converged = False``, ``time = inf``, the simulator's ``reason``). With ``"resample"`` the task
draws the network again (attempt 1, 2, ... up to ``max_resamples``) and repeats the selection and
every model, as the paper did; the stored ``attempt`` and ``network_seed`` say which network was
used.
"""

import functools
import hashlib
import inspect
import json
import os
import time
from collections.abc import Sequence

import numpy as np

from .._declare import SELECTION_FAILED
from .._errors import LeaderlabError

__all__ = ["tasks_of", "TaskList", "run_task", "run_tasks", "task_groups", "network_seed",
           "task_network", "label_key", "declarations_of"]


def label_key(label):
    return int.from_bytes(hashlib.sha256(label.encode("utf-8")).digest()[:4], "little")


def network_seed(root_seed, repetition, attempt=0):
    """The integer seed of the network of a repetition (and resampling attempt)."""
    ss = np.random.SeedSequence(root_seed, spawn_key=(0, int(repetition), int(attempt)))
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


class TaskList(Sequence):
    """The tasks ``(repetition, k, method_label)`` of a config in a fixed order (repetition, then
    k, then method), computed on demand: a sweep of 10^9 repetitions needs no memory for them."""

    def __init__(self, config):
        self.repetitions = int(config["repetitions"])
        self.ks = list(config["ks"])
        self.methods = list(config["methods"])
        self._per_rep = len(self.ks) * len(self.methods)

    def __len__(self):
        return self.repetitions * self._per_rep

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        r, rest = divmod(i, self._per_rep)
        k, m = divmod(rest, len(self.methods))
        return (r, self.ks[k], self.methods[m])

    def __iter__(self):
        for r in range(self.repetitions):
            for k in self.ks:
                for m in self.methods:
                    yield (r, k, m)

    def __contains__(self, task):
        try:
            r, k, m = task
        except (TypeError, ValueError):
            return False
        return isinstance(r, int) and 0 <= r < self.repetitions and k in self.ks and m in self.methods


def tasks_of(config):
    """Every task ``(repetition, k, method_label)`` of a resolved config, in a fixed order (a
    lazy :class:`TaskList`)."""
    return TaskList(config)


_NET_CACHE = {}
_ORDER_CACHE = {}

#: At most this many tasks per group (a repetition of the paper preset, 540 tasks, is cut into
#: its six methods): groups are the unit of work handed to a worker.
GROUP_TASKS = 90
#: Models whose runs step one at a time and cost seconds each (robots with bodies: a run of the
#: paper-bodies preset takes 1-20 s, against milliseconds for a batched ``saturated`` one). A
#: config with one of them is cut into groups of one method's ks of a repetition, so that the
#: workers share each network's runs instead of one worker taking a whole repetition.
UNBATCHED_MODELS = frozenset({"physical"})
# The per-process cache of networks keeps at most this many, and at most this many bytes
# (network_bytes estimates) besides the newest: a sweep of large networks keeps one.
_NET_CACHE_SIZE = 8
_NET_CACHE_BYTES = 256 * 2**20


def _network_key(config, seed):
    return (json.dumps(config["network"], sort_keys=True), seed)


def task_network(config, repetition, attempt=0):
    """``(network, network_seed)`` of a repetition; cached per process (tasks share networks)."""
    from ._config import make_network

    seed = network_seed(config["seed"], repetition, attempt)
    key = _network_key(config, seed)
    net = _NET_CACHE.get(key)
    if net is None:
        from ..network._network import network_bytes

        net = make_network(config["network"], seed=seed)
        size = network_bytes(net.n, net.weights.nnz)
        while _NET_CACHE and (len(_NET_CACHE) >= _NET_CACHE_SIZE or
                              sum(b for _, b in _NET_CACHE.values()) + size > _NET_CACHE_BYTES):
            _NET_CACHE.pop(next(iter(_NET_CACHE)))
        _NET_CACHE[key] = (net, size)
        return net, seed
    return net[0], seed


def group_size(config):
    """The most tasks in a group: :data:`GROUP_TASKS`, or one method's ks when a model of the
    config is in :data:`UNBATCHED_MODELS`."""
    models = {entry["model"] for entry in config["models"].values()}
    if models & UNBATCHED_MODELS:
        return max(1, min(GROUP_TASKS, len(config["ks"])))
    return GROUP_TASKS


def task_groups(config, tasks, *, most=None):
    """The tasks cut into groups of one repetition each (and of at most ``most`` tasks, default
    :func:`group_size`), within a group by method then k. Lazy: ``tasks`` in task order (by repetition, as
    :func:`tasks_of` and the sweep's missing tasks are) is read a few repetitions at a time.

    When a repetition makes several groups (the paper preset: one per method), the first few
    repetitions' groups are handed out diagonally (repetition r's group r first, and so on), so
    that the first groups finished time every method on different networks (the estimate's
    sample; the rows do not depend on the order)."""
    order = {label: i for i, label in enumerate(config["methods"])}
    most = group_size(config) if most is None else int(most)

    def cut(rep_tasks):
        rep_tasks.sort(key=lambda t: (order.get(t[2], len(order)), t[2], t[1]))
        n_cut = -(-len(rep_tasks) // most)
        size = -(-len(rep_tasks) // n_cut)
        return [rep_tasks[i:i + size] for i in range(0, len(rep_tasks), size)]

    def by_repetition():
        current = []
        for t in tasks:
            if current and t[0] != current[-1][0]:
                yield cut(current)
                current = []
            current.append(tuple(t))
        if current:
            yield cut(current)

    reps = by_repetition()
    window = []
    for rep_groups in reps:
        window.append(rep_groups)
        if len(window) >= max(len(g) for g in window):
            break
    width = max((len(g) for g in window), default=0)
    for j in range(width):
        for r, rep_groups in enumerate(window):
            if (j + r) % width < len(rep_groups):
                yield rep_groups[(j + r) % width]
    for rep_groups in reps:
        yield from rep_groups


def _float(x):
    return float(x) if x is not None else float("nan")


def declarations_of(config):
    """What the rows of ``config`` measure beyond the core columns: one dict per observable of
    each model label (``role = "observable"``) and per objective (``role = "objective"``,
    ``model = ""``: one value per task), with ``name, model, unit, better, kind, time,
    description``. Model names the registry does not know are skipped."""
    from ..dynamics._registry import MODEL_MODULES, model_observables
    from ..selection._objectives import get_objective

    out = []
    for label, entry in (config.get("models") or {}).items():
        name = entry.get("model", label) if isinstance(entry, dict) else label
        if name not in MODEL_MODULES:
            continue
        for obs in model_observables(name):
            out.append(dict(obs.to_dict(), model=label, role="observable"))
    for name in config.get("objectives") or ():
        obj = get_objective(name)
        out.append(dict(obj.to_dict(), model="", kind="float", time=False, role="objective"))
    return out


def _objective_scores(config, net, leaders):
    from ..selection._objectives import objective_score

    names = config.get("objectives") or ()
    if leaders is None:
        return dict.fromkeys(names)
    return {name: objective_score(net, leaders, name) for name in names}


@functools.lru_cache(maxsize=None)
def _parameters(fn):
    return frozenset(inspect.signature(fn).parameters)


def _select(config, net, nkey, k, label, seed, k_most):
    """``(leaders, seconds)``: ``select_leaders`` for the task's method, and its own selection
    time where the caller cannot measure it, else None.

    A prefix-consistent method (greedy and the two readings, ``selection._registry.ORDERS``)
    comes from its cached pick order on this network (the same leaders), computed to ``k_most``,
    the largest k the group asks of it here; its seconds are the time the order took to make its
    first k picks (recorded by the order after each pick; continued from an earlier prefix, the
    prefix's time plus the continuation's)."""
    from ..network._validation import check_k
    from ..selection import METHOD_INFO, select_leaders
    from ..selection._registry import ORDERS

    method = dict(config["methods"][label])
    name = method.pop("method")
    order_fn = ORDERS.get(name)
    max_n = METHOD_INFO.get(name, {}).get("max_n")
    if order_fn is not None and (max_n is None or net.n <= max_n):
        params = _parameters(order_fn)
        if set(method) <= params - {"net", "k", "start", "with_stats", "seconds_out"}:
            k = check_k(k, net.n)  # what select_leaders checks first, with its message
            key = (nkey, name, json.dumps(method, sort_keys=True))
            order, seconds = _ORDER_CACHE.get(key, (None, []))
            if order is None or order.size < k:
                if len(_ORDER_CACHE) >= 8 and key not in _ORDER_CACHE:
                    _ORDER_CACHE.pop(next(iter(_ORDER_CACHE)))
                k_most = max(k, min(int(k_most), net.n - 1))
                more = {"start": order} if "start" in params and order is not None else {}
                picked = []
                order = order_fn(net, k_most, **method, **more, seconds_out=picked)
                before = seconds if more else []
                base = before[-1] if before else 0.0
                seconds = before + [base + s for s in picked]
                _ORDER_CACHE[key] = (order, seconds)
            return np.sort(order[:k]), seconds[k - 1]
    return select_leaders(net, k, method=name, seed=seed, **method), None


_WARMED = set()


def _warm_up(config):
    """Load the compiled kernels the config's methods and models use, once per process, on a
    tiny network, so that no task's time includes it (loading them costs seconds in a fresh
    process, against milliseconds for a task)."""
    key = (json.dumps(config["methods"], sort_keys=True), json.dumps(config["models"], sort_keys=True))
    if key in _WARMED:
        return
    _WARMED.add(key)
    from ..dynamics._registry import MODELS, model_planner
    from ..dynamics._simulate import simulate_many
    from ..network import random_geometric_network

    net = random_geometric_network(12, side=3.0, radius=1.5, seed=0)
    # Also a network with more k-sets than huge_random's 10,000 draws, which it samples instead
    # of enumerating, at a small k (where it orders sets by their Rayleigh bounds) and a large
    # one (where it does not): each path has its own compiled loops.
    larger = random_geometric_network(24, side=4.0, radius=1.5, seed=0)
    # A failure here is not the task's: the tasks themselves report theirs.
    for label in config["methods"]:
        for i, (warm_net, k) in enumerate(((net, 2), (larger, 3), (larger, 12))):
            try:
                _select(config, warm_net, ("warm-up", i), k, label, 0, k)
            except Exception:  # noqa: BLE001
                pass
    for key in [key for key in _ORDER_CACHE if key[0][0] == "warm-up"]:
        del _ORDER_CACHE[key]
    names = set()
    for entry in config["models"].values():
        opts = dict(entry)
        name = opts.pop("model")
        names.add(name)
        try:
            simulate_many(net, [[0], [1, 5], [2, 3]], model=name, error=1e-3, max_steps=1000,
                          seeds=[0, 1, 2], **opts)
        except Exception:  # noqa: BLE001
            pass
    if any(name in MODELS and model_planner(name) for name in names):
        # Models with a plan() share the linear step loop: a lone run takes the single-run
        # kernel, several the batched one. A closed form (euler's) may decide the tiny runs
        # above, so the loop it defers to in a real group would otherwise compile, 7 s, inside
        # a timed task; saturated always steps, so it compiles both.
        for sets in ([[0]], [[0], [1, 5]]):
            simulate_many(net, sets, model="saturated", error=1e-3, max_steps=1000)


def run_task(config, item):
    """Compute one task; return ``{"rows": [one dict per model], "seconds": wall time}``."""
    out = run_tasks(config, [item])
    return {"rows": out["rows"], "seconds": out["seconds"]}


def run_tasks(config, items):
    """Compute a group of tasks of one repetition (:func:`task_groups`).

    Returns ``{"rows": [...], "seconds": wall time, "tasks": len(items), "task_seconds":
    [compute seconds of each task], "pid": the process, "started": its clock (epoch s)}``. Runs in a worker; pure: the rows depend only on
    ``config`` and the items, not on how they are grouped.
    """
    from ..dynamics._simulate import simulate_many
    from ._config import formation_arguments
    from ._executors import limit_threads

    limit_threads()  # no-op after the first call; needed on dask workers started by others
    _warm_up(config)
    started = time.time()
    t_start = time.perf_counter()
    items = [tuple(t) for t in items]
    reps = {t[0] for t in items}
    if len(reps) != 1:
        raise LeaderlabError(f"a task group must hold one repetition, got {sorted(reps)}")
    (rep,) = reps
    root = config["seed"]
    max_attempt = config["max_resamples"] if config["on_timeout"] == "resample" else 0
    rows_of = {}
    seconds_of = {t: 0.0 for t in items}
    pending = list(dict.fromkeys(items))
    attempt = 0
    while pending:
        net, nseed = task_network(config, rep, attempt)
        nkey = _network_key(config, nseed)
        chosen = {}
        scores = {}
        k_most = {}
        for t in pending:
            k_most[t[2]] = max(k_most.get(t[2], 0), t[1])
        for t in pending:
            _, k, label = t
            sel_seed = np.random.SeedSequence(root, spawn_key=(1, rep, k, label_key(label), attempt))
            t0 = time.perf_counter()
            own = None
            try:
                leaders, own = _select(config, net, nkey, k, label, sel_seed, k_most[label])
                chosen[t] = (leaders, None)
            except LeaderlabError as exc:
                chosen[t] = (None, f"selection failed: {exc}")
            spent = time.perf_counter() - t0
            # The row gets the selection's own time (for a pick order, its first k picks'); the
            # task's work is what it spent here (the task that computed an order carries it).
            chosen[t] += (spent if own is None else own,)
            seconds_of[t] += spent
            # Scored once per task, for every model's row; counted in its compute time only.
            t0 = time.perf_counter()
            scores[t] = _objective_scores(config, net, chosen[t][0])
            seconds_of[t] += time.perf_counter() - t0
        rows = {t: [] for t in pending}
        converged = {t: True for t in pending}
        for model_label, entry in config["models"].items():
            opts = dict(entry)
            model_name = opts.pop("model")
            runs = [t for t in pending if chosen[t][0] is not None]
            seeds = [np.random.SeedSequence(root, spawn_key=(2, rep, t[1], label_key(t[2]),
                                                             label_key(model_label), attempt))
                     for t in runs]
            secs = []
            results = simulate_many(net, [chosen[t][0] for t in runs], seeds=seeds, model=model_name,
                                    error=config["error"], dt=config["dt"],
                                    max_steps=config["max_steps"], criterion=config["criterion"],
                                    seconds_out=secs, **formation_arguments(config), **opts)
            res_of = dict(zip(runs, zip(results, secs)))
            for t in pending:
                leaders, error, sel_seconds = chosen[t]
                base = {"repetition": rep, "k": t[1], "method": t[2], "model": model_label,
                        "network_seed": nseed, "attempt": attempt, "selection_seconds": sel_seconds}
                if leaders is None:
                    rows[t].append({**base, "leaders": "[]", "rate": float("nan"), "time": float("inf"),
                                    "steps": 0, "converged": False, "status": SELECTION_FAILED,
                                    "reason": error, "simulation_seconds": 0.0, "max_speed": float("nan"),
                                    "observables": {}, "objectives": scores[t]})
                    continue
                res, sim_seconds = res_of[t]
                seconds_of[t] += sim_seconds
                ok = bool(res.converged)
                converged[t] &= ok
                rows[t].append({**base, "leaders": json.dumps([int(v) for v in np.asarray(leaders).tolist()]),
                                "rate": _float(res.rate),
                                "time": float(res.time) if ok else float("inf"),
                                "steps": int(res.steps), "converged": ok, "status": res.status,
                                "reason": None if ok else (res.reason or "not converged"),
                                "simulation_seconds": sim_seconds,
                                "max_speed": _float(getattr(res, "max_speed", None)),
                                "observables": dict(res.observables), "objectives": scores[t]})
        again = []
        for t in pending:
            rows_of[t] = rows[t]
            if not (converged[t] or chosen[t][0] is None or attempt >= max_attempt):
                again.append(t)
        pending = again
        attempt += 1
    return {"rows": [r for t in dict.fromkeys(items) for r in rows_of[t]],
            "seconds": time.perf_counter() - t_start, "tasks": len(rows_of),
            "task_seconds": [seconds_of[t] for t in dict.fromkeys(items)],
            "pid": os.getpid(), "started": started}
