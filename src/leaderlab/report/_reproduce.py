"""``leaderlab reproduce``: run the paper's sweep through the experiment engine, then the report.

The sweep goes through :func:`leaderlab.run_sweep` into a SQLite results database, so a
run that is interrupted (Ctrl-C, a crash, SIGKILL) resumes where it stopped when started again
with the same ``--db``: finished tasks are never recomputed. The report is rebuilt from the
database alone (:func:`report_from_db`), so ``leaderlab report DB`` gives the same report later.

Which model plays each role of the report (:mod:`leaderlab._roles`) is, in this order: the
paper's bindings, the run's own config (``[report.roles]``, stored with the run), then the
``roles`` given here (``--role NAME=MODEL[:OBSERVABLE]``). A role named in the config or given
here must be playable by the data (its model has rows, its time is an observable of them); the
paper's bindings leave what the data lacks not evaluable.
"""

import time
from pathlib import Path

from .._errors import LeaderlabError

__all__ = ["reproduce", "report_from_db", "study_preset"]


def _rows_of_run(db):
    from ..experiments._results_db import read_results, read_run_info

    info = read_run_info(db)
    results = read_results(db)
    run_id = info.get("run_id")
    if run_id is not None and "run_id" in results and results["run_id"].nunique() > 1:
        results = results[results["run_id"] == run_id]
    return info, results


def _roles_of(info, db, roles):
    """The roles: the paper's, then the run config's ``[report.roles]``, then ``roles``; and the
    names set explicitly (checked against the data)."""
    from .._roles import check_role_table, resolve_roles

    where = f"results database {str(db)!r}: config report"
    cfg = info.get("config") or {}
    report = cfg.get("report", {}) if isinstance(cfg, dict) else {}
    if not isinstance(report, dict):
        raise LeaderlabError(f"{where}: must be a table, got {report!r:.60}")
    stored = check_role_table(report.get("roles", {}), where=where + ".roles")
    given = dict(roles or {})
    return resolve_roles(stored, given), [*stored, *given]


def report_from_db(db, out_dir, *, formats=("png", "svg"), network=True, extra_info=None, quiet=False,
                   bodies_db=None, roles=None, formations_db=None, motion_db=None):
    """Build the figures, ``report.md`` and ``report.html`` from results database ``db``.

    Works for any database whatever its config: figures are drawn for the methods, ks and models
    it holds. ``bodies_db``: a database of a run with the model that plays ``bodies``
    (``physical``; ``paper-bodies``) for the section "With bodies" (default: ``db`` itself when it
    holds that model). ``roles``: ``{name: Role or "MODEL[:OBSERVABLE]"}`` over the run config's
    and the paper's (module notes). ``formations_db``: a database of a formation-task run
    (``paper-formations``) for the section "With bodies, keeping the shape", read with its own
    config's roles. ``motion_db``: a database of a ``beyond-paper-motion`` run for
    the section "Leaders that move, robots with inertia". Returns :func:`leaderlab.report._report.write_report`'s dict, plus ``seconds``.
    """
    import pandas as pd

    from ..experiments._optimality import read_optimality
    from ._report import write_report
    from ._rows import check_role_data

    db = Path(db)
    if not db.exists():
        raise LeaderlabError(f"results database {str(db)!r} does not exist")
    t0 = time.perf_counter()
    info, results = _rows_of_run(db)
    run_id = info.get("run_id")
    if results.empty:
        raise LeaderlabError(f"results database {str(db)!r} holds no result rows yet")
    info = dict(info)
    info.update(extra_info or {})
    optimality = read_optimality(db)
    if optimality is not None and run_id is not None:
        optimality = optimality[optimality["run_id"] == run_id]
    bodies = None
    if bodies_db is not None:
        if not Path(bodies_db).exists():
            raise LeaderlabError(f"results database {str(bodies_db)!r} does not exist")
        bodies = _rows_of_run(bodies_db)[1]
        if bodies.empty:
            raise LeaderlabError(f"results database {str(bodies_db)!r} holds no result rows yet")
        info["bodies_database"] = str(bodies_db)
    formations, formation_roles = None, None
    if formations_db is not None:
        if not Path(formations_db).exists():
            raise LeaderlabError(f"results database {str(formations_db)!r} does not exist")
        finfo, formations = _rows_of_run(formations_db)
        if formations.empty:
            raise LeaderlabError(f"results database {str(formations_db)!r} holds no result rows yet")
        formation_roles = _roles_of(finfo, formations_db, None)[0]
        # What the task was (the run's config), for the section's text.
        formations.attrs["formation"] = (finfo.get("config") or {}).get("formation")
        info["formations_database"] = str(formations_db)
    motion = None
    if motion_db is not None:
        if not Path(motion_db).exists():
            raise LeaderlabError(f"results database {str(motion_db)!r} does not exist")
        motion = _rows_of_run(motion_db)[1]
        info["motion_database"] = str(motion_db)
    roles, named = _roles_of(info, db, roles)
    # pd.concat does not keep both frames' attrs: the declarations of both databases, when known.
    both = [] if bodies is None else [f.attrs.get("declarations") for f in (results, bodies)]
    declared = None if all(d is None for d in both) else [d for ds in both for d in ds or ()]
    check_role_data(roles, results if bodies is None else pd.concat([results, bodies], ignore_index=True),
                    names=named, where="roles", declarations=declared)
    from ..experiments._progress import Heartbeat

    with Heartbeat(f"building the report from {len(results)} rows in {str(out_dir)!r} (figures, claims, "
                   "tables)", quiet=quiet):
        out = write_report(results, out_dir, run_info=info, formats=formats, network=network,
                           optimality=optimality, bodies=bodies, roles=roles, formations=formations,
                           formation_roles=formation_roles, motion=motion)
    out["seconds"] = time.perf_counter() - t0
    return out


def _check_role_models(roles, configs):
    """Refuse, before any sweep, a role played by a model none of ``configs`` runs."""
    from .._roles import resolve_roles

    resolved = resolve_roles(roles)
    models = list(dict.fromkeys(m for cfg in configs for m in cfg["models"]))
    for name in roles:
        role = resolved[name]
        if role is not None and role.model not in models:
            raise LeaderlabError(f"roles: {name}={role.spec}: model {role.model!r} is not run by "
                                 f"{' or '.join(repr(c['name']) for c in configs)} (models: {', '.join(models)})")


def study_preset(preset_name=None, *, quick=False):
    """The preset :func:`reproduce` runs: ``preset_name`` (default ``paper``), with ``quick`` its
    reduced version ``NAME-quick`` (``paper-quick``, ``links-quick``).

    Examples
    --------
    >>> study_preset(), study_preset(quick=True), study_preset("links", quick=True)
    ('paper', 'paper-quick', 'links-quick')
    """
    from ..experiments._presets import preset_names

    name = preset_name or "paper"
    if quick and not name.endswith("-quick"):
        if f"{name}-quick" not in preset_names():
            raise LeaderlabError(f"preset {name!r} has no quick version ({name}-quick); leave out --quick")
        name = f"{name}-quick"
    return name


def reproduce(out_dir="reproduction", *, quick=False, db=None, preset_name=None, executor="processes",
              workers=None, scheduler=None, quiet=False, bodies=True, bodies_db=None, roles=None,
              formations=True, formations_db=None, motion=True, motion_db=None):
    """Run the ``paper`` (or, with ``quick``, ``paper-quick``) preset, each method's distance from
    the optimum (:func:`leaderlab.experiments._optimality.compute_optimality`), then the
    robots-with-bodies study ``paper-bodies`` (``paper-bodies-quick``), then write the report.

    Parameters
    ----------
    out_dir : str or Path
        Where the figures and the report go (created if missing).
    db : str or Path, optional
        The results database; default ``out_dir/results.sqlite``. An existing database of the
        same preset is resumed: only missing tasks are computed.
    preset_name : str, optional
        Another preset than ``paper``/``paper-quick`` (e.g. ``paper-extended``, ``tiny``, or
        ``links``: the changing-links study, whose report has the section "Changing links"); with
        ``quick``, its reduced version ``preset_name + "-quick"`` (``links-quick``).
    executor, workers, scheduler, quiet
        Passed to :func:`leaderlab.run_sweep`.
    bodies : bool
        Also run ``paper-bodies`` (``paper-bodies-quick`` with ``quick``) into ``bodies_db``
        (default ``out_dir/bodies.sqlite``, resumed like ``db``) for the report's section "With
        bodies". Not with ``preset_name``.
    roles : dict, optional
        Which model plays each role of the report, as in :func:`report_from_db`.
    formations : bool
        Also run the formation task ``paper-formations`` (``paper-formations-quick`` with
        ``quick``) into ``formations_db`` (default ``out_dir/formations.sqlite``, resumed like
        ``db``) for the section "With bodies, keeping the shape". Not with ``preset_name``.
    motion : bool
        Also run ``beyond-paper-motion`` (``beyond-paper-motion-quick`` with ``quick``) into
        ``motion_db`` (default ``out_dir/motion.sqlite``, resumed like ``db``) for the section
        "Leaders that move, robots with inertia". Not with ``preset_name``.

    Returns
    -------
    dict
        The report paths and records (see :func:`report_from_db`) plus ``sweep`` (the sweep's
        summary dict), ``db`` and ``seconds`` (total wall time).
    """
    from ..experiments._optimality import compute_optimality
    from ..experiments._presets import preset
    from ..experiments._sweep import run_sweep

    t0 = time.perf_counter()
    name = study_preset(preset_name, quick=quick)
    config = preset(name)
    bname = ("paper-bodies-quick" if quick else "paper-bodies") if bodies and preset_name is None else None
    if roles:
        _check_role_models(roles, [config] + ([preset(bname)] if bname else []))
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    db = Path(db) if db is not None else out_dir / "results.sqlite"
    if not db.parent.is_dir():
        raise LeaderlabError(f"cannot write {str(db)!r}: directory {str(db.parent)!r} does not exist")
    from ..experiments._progress import say

    say(f"reproduce, step 1: the sweep {name!r} into {str(db)!r}", quiet=quiet)
    sweep = run_sweep(config, db, executor=executor, workers=workers, scheduler=scheduler, quiet=quiet)
    say("reproduce, step 2: each method's distance from the optimum", quiet=quiet)
    # Each method's distance from the optimum (the stated default subset on a large grid), stored
    # in the database beside the rows, so that a report never recomputes it.
    opt = compute_optimality(db, executor=executor, workers=workers, scheduler=scheduler, quiet=quiet)
    from ..experiments._executors import default_workers

    n_workers = 1 if executor == "serial" else (workers or default_workers())
    extra = {"preset": name, "executor": executor,
             "workers": f"{n_workers}" if not scheduler else f"those of {scheduler}",
             # run_sweep's own timing, the same clock as the summed wall_seconds
             "sweep_seconds_this_invocation": round(sweep["seconds"], 3),
             "optimality_seconds_this_invocation": round(opt["seconds"], 3)}
    def side_study(key, name, path, default):
        """Run the side study ``name`` into ``path`` (default ``out_dir/default``); its path."""
        if name is None:
            return None
        path = Path(path) if path is not None else out_dir / default
        say(f"reproduce: the side study {name!r} into {str(path)!r}", quiet=quiet)
        done = run_sweep(preset(name), path, executor=executor, workers=workers, scheduler=scheduler, quiet=quiet)
        extra.update({f"{key}_preset": name, f"{key}_sweep_seconds_this_invocation": round(done["seconds"], 3)})
        return path

    bodies_db = side_study("bodies", bname, bodies_db, "bodies.sqlite")
    fname = ("paper-formations-quick" if quick else "paper-formations") if formations and preset_name is None else None
    formations_db = side_study("formations", fname, formations_db, "formations.sqlite")
    mname = ("beyond-paper-motion-quick" if quick else "beyond-paper-motion") if motion and preset_name is None else None
    motion_db = side_study("motion", mname, motion_db, "motion.sqlite")
    say("reproduce, last step: the report", quiet=quiet)
    out = report_from_db(db, out_dir, extra_info=extra, quiet=quiet, bodies_db=bodies_db, roles=roles,
                         formations_db=formations_db, motion_db=motion_db)
    out["sweep"] = sweep
    out["db"] = db
    out["bodies_db"] = bodies_db
    out["formations_db"] = formations_db
    out["motion_db"] = motion_db
    out["seconds"] = time.perf_counter() - t0
    return out
