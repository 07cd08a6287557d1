"""``leaderlab webots``: one scenario as a Webots project (``export``, the default action) and
``run``, which runs an exported project in Webots when Webots is installed."""

import argparse

from .._paper import ERROR
from ._common import (add_formation_arguments, chosen_leaders, formation_arguments, leader_list, load,
                      positive_float, positive_int)

ORDER = 35


class _AnyWord(dict):
    """What argparse checks a first word against: any word passes, so that an unknown one (a
    network file) reaches :class:`_ExportByDefault` instead of being refused."""

    def __contains__(self, word):
        return True


class _ExportByDefault(argparse._SubParsersAction):
    """Actions where ``leaderlab webots NET ...`` means ``leaderlab webots export NET ...``
    (the form this command had before it had actions)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.choices = _AnyWord()  # the parsers themselves stay in _name_parser_map

    def __call__(self, parser, namespace, values, option_string=None):
        if values[0] not in self._name_parser_map:
            values = ["export", *values]
        super().__call__(parser, namespace, values, option_string)


def register(sub):
    p = sub.add_parser(
        "webots",
        help="write a Webots project for a scenario (export), or run one in Webots (run)",
        description="export (the default: `leaderlab webots NET ...` is `leaderlab webots export "
        "NET ...`) writes a self-contained Webots R2025a project; run runs an exported project "
        "in Webots, headless, and prints Webots' result against leaderlab's predictions.",
    )
    p.register("action", "parsers", _ExportByDefault)
    actions = p.add_subparsers(dest="webots_action", metavar="{export,run}")
    actions.required = True

    e = actions.add_parser(
        "export",
        help="write a Webots project that runs this scenario",
        description="Write a self-contained Webots R2025a project into DIR: a world with one "
        "robot per agent and the paper's inspector, the controllers, scenario.json (weights, "
        "leaders, seed, limit state, reachability, leaderlab's predicted times) and a README. "
        "A scenario whose limit robots with bodies cannot reach is refused unless "
        "--allow-unreachable. Open DIR/worlds/consensus.wbt in Webots, or run "
        "`leaderlab webots run DIR`; the inspector writes DIR/result.json.",
    )
    e.add_argument("network", help="network file (with positions, metres)")
    who = e.add_mutually_exclusive_group(required=True)
    who.add_argument("--leaders", type=leader_list, help="comma-separated leader ids, e.g. 3,17")
    who.add_argument("--method", help="choose the leaders with this selection method (with -k)")
    e.add_argument("-k", type=positive_int, help="number of leaders for --method")
    e.add_argument("--seed", type=int, default=None,
                   help="seed for --method and the robots' headings (default: a fresh one, recorded)")
    e.add_argument("--mode", choices=["wheels", "saturated"], default="wheels",
                   help="wheels: wheel motors, as the epuck2 model (default); saturated: the "
                   "paper's capped velocity, applied kinematically")
    e.add_argument("--point-robots", action="store_true",
                   help="body-less agents that collide with nothing (saturated mode only), as "
                   "the paper's speed-limited experiment assumes")
    e.add_argument("--moved-by", choices=["inspector", "followers"], default=None,
                   help="saturated mode: the inspector moves every follower (default, the "
                   "paper's design) or each follower moves itself")
    e.add_argument("--kinematic", action="store_true",
                   help="wheels mode: Webots' 2-D kinematics instead of its physics")
    e.add_argument("--error", type=positive_float, default=ERROR,
                   help="convergence error the inspector stops at, m (default 5e-10)")
    e.add_argument("--max-time", type=positive_float, default=2000.0,
                   help="simulated seconds before the inspector gives up (default 2000)")
    e.add_argument("--allow-unreachable", action="store_true",
                   help="write a scenario with bodies that cannot reach its limit (it cannot converge)")
    add_formation_arguments(e, "the followers' controllers")
    e.add_argument("-o", "--output", required=True, metavar="DIR", help="project directory")
    e.add_argument("--force", action="store_true", help="replace DIR if it exists and is not empty")
    e.set_defaults(func=_export)

    r = actions.add_parser(
        "run",
        help="run an exported project in Webots, headless",
        description="Run DIR/worlds/consensus.wbt in Webots (webots --batch --mode=fast "
        "--no-rendering --stdout --stderr), wait for the inspector's result.json and print the "
        "measured steps, time and error against leaderlab's predictions. Exit status 0 if the "
        "run converged, 1 if not, 2 if it could not run (no Webots, not a project).",
    )
    r.add_argument("directory", metavar="DIR", help="a project written by leaderlab webots export")
    r.add_argument("--webots", metavar="PATH", default=None,
                   help="the Webots executable (default: webots on PATH)")
    r.add_argument("--timeout", type=positive_float, default=None,
                   help="wall seconds after which Webots is stopped (default: none)")
    r.set_defaults(func=_run)


def _export(args):
    import sys
    import warnings
    from pathlib import Path

    from ..webots import WebotsWarning, check_project_dir, export_webots

    # Refuse a bad DIR (and formation) before loading the network or choosing leaders.
    shape = formation_arguments(args)
    check_project_dir(Path(args.output), force=args.force)
    net = load(args.network)
    leaders = chosen_leaders(net, args)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", WebotsWarning)
        project = export_webots(net, leaders, args.output, mode=args.mode,
                                bodies=not args.point_robots, moved_by=args.moved_by,
                                seed=args.seed, error=args.error, max_time=args.max_time,
                                kinematic=args.kinematic, allow_unreachable=args.allow_unreachable,
                                force=args.force, **shape)
    agents = "e-puck2 robots" if project.bodies else "point robots"
    print(f"wrote {project.path}/ ({net.n} {agents}, mode {project.mode}, moved by the "
          f"{project.moved_by}, leaders {','.join(map(str, project.leaders.tolist()))}, seed "
          f"{project.scenario['seed']})")
    for model, r in project.predicted.items():
        when = f"{r['time']:.3f} s ({r['steps']} steps)" if r["converged"] else "not converged"
        if model == "physical":
            settle = "never" if r["settle_time"] is None else f"{r['settle_time']:.2f} s"
            when += f"; settles: {settle}, {r['contacts']} pairs in contact"
        print(f"  leaderlab {model:<9} {when}")
    rt = project.scenario["round_trips"]
    print(f"  {rt['per_step']} Supervisor requests per step (about "
          f"{rt['wall_seconds_per_step'] * 1e3:.2g} ms of wall time per simulated ms)")
    for w in caught:
        if issubclass(w.category, WebotsWarning):
            print(f"leaderlab: warning: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    print(f"open {project.world} in Webots {project.scenario['webots_release']}, or run "
          f"`leaderlab webots run {project.path}`; the inspector writes {project.path / 'result.json'}")
    return 0


def _run(args):
    from ..webots import run_webots

    run = run_webots(args.directory, webots=args.webots, timeout=args.timeout)
    r = run.result
    print(f"Webots ran {run.path} in {run.wall_seconds:.1f} s of wall time: "
          + (f"converged in {r['time']:.3f} s ({r['steps']} steps)" if r["converged"]
             else f"not converged ({r['reason']})"))
    print(f"  {'':<20} {'steps':>10} {'time':>12} {'error':>10}")
    for what, steps, time, error in run.comparison():
        t = "-" if time is None else f"{time:.3f} s"
        e = "" if error is None else f"{error:.3g} m"
        print(f"  {what:<20} {steps:>10} {t:>12} {e:>10}")
    if r.get("leader_drift"):
        print(f"  leaders drifted up to {r['leader_drift']:.3g} m")
    return 0 if run.converged else 1
