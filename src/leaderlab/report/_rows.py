"""What the report reads from a results table, role by role.

A role (:class:`leaderlab._roles.Role`) names a model and the observable that is its runs'
convergence time. :func:`role_rows` gives that model's rows with the time as the claims and the
figures read it; :func:`rate_model` the model whose rows give the convergence rate;
:func:`check_role_data` refuses a role the data cannot play.

A role's time
-------------
``time`` is Definition 1's time (``inf`` when the run did not converge). Another observable
(``settle_time`` for robots with bodies) is read as it is where it is finite; a run that has no
finite value of it but met Definition 1 (converged) reads its Definition 1 time: the run stopped
at its limit before the observable was measured (bodies that reach their limit stop there before
a settle window can pass). Any other run did not converge (``inf``).
"""

import numpy as np

from .._errors import LeaderlabError

__all__ = ["role_rows", "role_models", "rate_model", "check_role_data"]


def role_rows(results, role):
    """The rows of ``role.model``, with column ``role.time`` holding the role's time (module
    notes); the other columns, ``time`` included, as they are."""
    rows = results[results["model"] == role.model]
    if role.time == "time":
        return rows
    value = rows[role.time].astype(float).to_numpy()
    met = rows["converged"].astype(bool).to_numpy()
    time = np.where(np.isfinite(value), value, np.where(met, rows["time"].astype(float), np.inf))
    return rows.assign(**{role.time: time})


def role_models(roles):
    """The models that play a role, in the roles' order, each once."""
    return list(dict.fromkeys(r.model for r in roles.values() if r is not None))


def rate_model(models, roles):
    """The model whose rows give the convergence rate: the first model playing a role that is in
    ``models``, else the first of ``models`` in sorted order, else None. The rate depends on the
    leaders only, not on the dynamics, so any model's rows give the same rates."""
    models = set(models)
    for m in role_models(roles):
        if m in models:
            return m
    return sorted(models)[0] if models else None


def _declared_times(results, declarations):
    """``{(model, name): time flag}`` of the observables ``results`` declares (its database's
    declarations, else the registered models')."""
    if declarations is None:
        declarations = results.attrs.get("declarations")
    if declarations is None:
        from ..dynamics._registry import MODEL_MODULES, model_observables

        declarations = [dict(o.to_dict(), model=m) for m in (sorted(set(results["model"])) if len(results) else [])
                        if m in MODEL_MODULES for o in model_observables(m)]
    return {(d["model"], d["name"]): bool(d["time"]) for d in declarations}


def check_role_data(roles, results, *, names=None, where="--role", declarations=None):
    """Refuse, with one line, a role in ``names`` (default all played) whose model has no rows
    in ``results``, whose time is not a column holding values for that model, or whose time is
    not a time: ``time`` (Definition 1's) or an observable the model declares with ``time=True``
    (seconds, ``inf`` for never; a rate or a count read as seconds would decide claims on the
    wrong quantity). ``declarations``: the observables' declarations (default: those
    :func:`leaderlab.read_results` put in ``results.attrs``, else the registered models')."""
    models = sorted(set(results["model"])) if len(results) else []
    times = None
    for name in names if names is not None else list(roles):
        role = roles.get(name)
        if role is None:
            continue
        if role.model not in models:
            raise LeaderlabError(f"{where}: {name}={role.spec}: model {role.model!r} is not in the results "
                                 f"(models: {', '.join(models) or 'none'})")
        if role.time not in results.columns:
            raise LeaderlabError(f"{where}: {name}={role.spec}: the results have no observable "
                                 f"{role.time!r}")
        rows = results[results["model"] == role.model]
        if rows[role.time].isna().all():
            raise LeaderlabError(f"{where}: {name}={role.spec}: model {role.model!r} does not measure "
                                 f"{role.time!r} (no value in its {len(rows)} rows)")
        if role.time != "time":
            times = _declared_times(results, declarations) if times is None else times
            if not times.get((role.model, role.time), False):
                raise LeaderlabError(f"{where}: {name}={role.spec}: {role.time!r} is not a time of model "
                                     f"{role.model!r} (a role's time is 'time' or an observable declared "
                                     "as a time, in s)")
