"""``leaderlab simulate``: one consensus run and its convergence time, its status and the
observables its model declares (``OBSERVABLES`` in the model's module), in text or JSON."""

from .._paper import DT, ERROR, MAX_STEPS, SPEED_LIMIT
from ._common import (add_formation_arguments, check_output_path, chosen_leaders, formation_arguments, fresh_seed,
                      integer, leader_list, load, parse_options, positive_float, positive_int, print_json)

ORDER = 30


class _ModelChoices:
    """The model names for argparse, read from the registry only when ``--model`` is parsed or
    the help is shown (building the parser looks for no installed package), and never raising
    there: a package that fails to load is reported by the command itself, in one line."""

    def __contains__(self, name):
        from .._errors import LeaderlabError
        from ..dynamics._registry import MODELS

        try:
            return name in MODELS
        except LeaderlabError:
            return True  # simulate says what is wrong with the installed packages

    def __iter__(self):
        from .._errors import LeaderlabError
        from ..dynamics._registry import BUILTIN_MODELS, MODELS

        try:
            return iter(tuple(MODELS))
        except LeaderlabError:
            return iter(BUILTIN_MODELS)


def register(sub):
    p = sub.add_parser(
        "simulate",
        help="run the consensus dynamics and report the convergence time",
        description="Leaders stay put, followers start at their positions and move by the "
        "consensus protocol until their deviation from the limit state is within --error "
        "(Definition 1 of the paper).",
    )
    p.add_argument("network", help="network file (with positions)")
    who = p.add_mutually_exclusive_group(required=True)
    who.add_argument("--leaders", type=leader_list, help="comma-separated leader ids, e.g. 3,17")
    who.add_argument("--method", help="choose the leaders with this selection method (with -k)")
    p.add_argument("-k", type=positive_int, help="number of leaders for --method")
    p.add_argument("--model", choices=_ModelChoices(), default="euler",
                   help="dynamics model (default euler; installed packages may add models)")
    p.add_argument("--error", type=positive_float, default=ERROR, help=f"convergence error, m (default {ERROR:g})")
    p.add_argument("--dt", type=positive_float, default=DT, help=f"time step, s (default {DT:g})")
    p.add_argument("--max-steps", type=integer, default=MAX_STEPS,
                   help=f"step budget, 0..2**53 as in Python's simulate (default {MAX_STEPS:g})")
    p.add_argument("--criterion", choices=["per_axis", "norm"], default="per_axis",
                   help="per_axis (the paper's): along each axis the 2-norm over followers of the "
                   "deviation is at most --error; norm: all coordinates together (default per_axis)")
    p.add_argument("--v-max", type=float, default=None,
                   help=f"saturated: speed cap, m/s, or inf for none (default {SPEED_LIMIT:g})")
    p.add_argument("--cap", choices=["norm", "per_axis"], default=None, help="saturated: how the cap applies")
    links = p.add_argument_group("changing links (euler, saturated): the network follows the positions")
    links.add_argument("--link-radius", type=float, default=None,
                       help="link range, m: links recomputed from the positions (default: the network stays fixed)")
    links.add_argument("--hysteresis", type=float, default=None,
                       help="a link breaks only beyond link radius + hysteresis, m (default 0)")
    links.add_argument("--relink-every", type=integer, default=None, help="steps between relinks (default 1)")
    links.add_argument("--link-seed", type=integer, default=None,
                       help="key of the weights of pairs the network does not link (default: a digest of the network)")
    motion = p.add_argument_group("leaders that move, robots with inertia")
    motion.add_argument("--leader-velocity", metavar="VX,VY", type=_numbers,
                        help="every leader moves at this common velocity, m/s (e.g. 0.05,0)")
    motion.add_argument("--waypoints", metavar="JSON",
                        help='per-leader waypoints, e.g. \'{"3": [[5, 5], [8, 2]]}\' (with --leader-speed)')
    motion.add_argument("--leader-speed", type=float, default=None, help="the leaders' speed along --waypoints, m/s")
    motion.add_argument("--accel-max", type=float, default=None,
                        help="saturated, double_integrator: acceleration bound, m/s^2 (inf: none)")
    motion.add_argument("--k-p", type=float, default=None, help="double_integrator: consensus gain k_p (> 0)")
    motion.add_argument("--k-d", type=float, default=None, help="double_integrator: damping k_d, 1/s (> 0)")
    p.add_argument(
        "--option", action="append", default=[], metavar="KEY=VALUE",
        help="model option, repeatable (the model's OPTIONS; e.g. wheel_accel=20, arena=[0,0,10,10], "
        "anchor_leaders=true); VALUE is read as JSON when it parses, else as a string; inf is infinity")
    add_formation_arguments(p)
    p.add_argument("--seed", type=int, default=None,
                   help="seed for --method and epuck2 headings, an integer >= 0 (default: fresh entropy, printed)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument("--quiet", action="store_true",
                   help="no progress lines (a long run prints one on stderr every 20 s)")
    p.add_argument("--plot", metavar="PNG", help="draw the trajectories to this image file (.png, .svg, .pdf, ...)")
    p.add_argument("--record-every", type=positive_int, default=None,
                   help="steps between recorded states for --plot (default: about 500 frames)")
    p.set_defaults(func=_simulate)


def _simulate(args):
    import numpy as np

    from .._errors import LeaderlabError
    from ..dynamics._registry import check_model_options, model_observables, model_options
    from ..dynamics._simulate import MAX_STEPS, simulate
    from ..network._validation import check_positive_int, check_seed

    options = parse_options(args.option, model_options(args.model))
    if args.v_max is not None or args.cap is not None:
        if args.model != "saturated":
            raise LeaderlabError("--v-max and --cap apply to --model saturated only")
        if args.v_max is not None:
            options["v_max"] = args.v_max
        if args.cap is not None:
            options["cap"] = args.cap
    # A model takes changing links when it declares all four options.
    linking = {"link_radius", "hysteresis", "relink_every", "link_seed"} <= set(model_options(args.model) or {})
    for name in ("link_radius", "hysteresis", "relink_every", "link_seed"):
        value = getattr(args, name)
        if value is not None:
            if not linking:
                raise LeaderlabError(f"--{name.replace('_', '-')} applies to the models with changing links "
                                     f"(euler, saturated), not {args.model!r}")
            options[name] = value
    options.update(_motion_options(args, model_options(args.model) or {}))
    options = check_model_options(args.model, options)  # before the network is read
    shape = formation_arguments(args)

    if args.plot:
        check_output_path(args.plot, figure=True)
    if args.record_every is not None:
        check_positive_int(args.record_every, "--record-every", maximum=MAX_STEPS)
    seed = fresh_seed() if args.seed is None else args.seed
    check_seed(seed)
    net = load(args.network)
    if net.positions is None:
        raise LeaderlabError(f"network {args.network!r} has no positions, which are the followers' initial "
                             "states: use a file that keeps them (.npz, or .graphml with x and y)")
    args.seed = seed  # the leaders (--method) and the model draw from the printed seed
    leaders = chosen_leaders(net, args)
    common = dict(model=args.model, error=args.error, dt=args.dt, max_steps=args.max_steps,
                  criterion=args.criterion, seed=seed, **shape, **options)
    from ..experiments._progress import RunProgress

    # A run that steps for minutes says how far it is, on stderr; the result is the same.
    result = simulate(net, leaders, progress=RunProgress(args.dt, quiet=args.quiet), **common)
    if args.plot:
        import math

        span = result.steps or (int(result.time / args.dt) if math.isfinite(result.time) else args.max_steps)
        every = args.record_every or max(1, (span or 1) // 500)
        traced = simulate(net, leaders, record_every=every, progress=RunProgress(args.dt, quiet=args.quiet),
                          **common)
        _plot(traced, net, args.plot)
    declared = model_observables(result.model)
    summary = {
        "leaders": np.asarray(result.leaders).tolist(), "model": result.model,
        "converged": result.converged, "time": result.time, "steps": result.steps,
        "rate": result.rate, "max_speed": result.max_speed, "status": result.status,
        "reason": result.reason, "seed": seed, "params": result.params,
    }
    summary.update(result.observables)  # beside the core, one key each, as declared
    if "formation" in (result.info or {}):
        summary["formation"] = result.info["formation"]
    if args.json:
        print_json(summary)
        return 0
    print(f"leaders    {','.join(map(str, summary['leaders']))}")
    print(f"model      {result.model}")
    print(f"status     {result.status}")
    if result.converged:
        print(f"time       {result.time:.6g} s ({result.steps} steps)")
    else:
        print(f"time       inf: not converged ({result.reason})")
    print(f"rate       {result.rate:.6g} 1/s")
    print(f"max speed  {result.max_speed:.6g} m/s")
    print(f"seed       {seed}")
    if "formation" in summary:
        f = summary["formation"]
        print(f"formation  {f['shape']}" + ("" if f["shift"] is None else
              f", goal shifted by ({f['shift'][0]:g}, {f['shift'][1]:g}) m, rotated {f['rotation']:g} rad, layout "
              f"spread by up to {f['spread']:.3g} m, closest goal pair {f['closest']:.3g} m "
              f"({'at least' if f['feasible'] else 'below'} {f['clearance']:g} m)"))
    # A run that measured none of them (leaders that did not move, fixed links) prints none.
    if declared and any(result.observables[o.name] is not None for o in declared):
        print(f"measured by {result.model}:")
        width = max(len(o.name) for o in declared)
        values = [_value(result.observables[o.name], o) for o in declared]
        vwidth = max(map(len, values))
        for obs, text in zip(declared, values):
            print(f"  {obs.name:<{width}}  {text:<{vwidth}}  {obs.description}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0


def _numbers(text):
    import argparse

    try:
        return [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def _motion_options(args, declared):
    """The options of the motion and inertia flags, for models that declare them."""
    import json

    from .._errors import LeaderlabError

    flags = {"leader_velocity": ("--leader-velocity", args.leader_velocity),
             "waypoints": ("--waypoints", args.waypoints), "leader_speed": ("--leader-speed", args.leader_speed),
             "accel_max": ("--accel-max", args.accel_max), "k_p": ("--k-p", args.k_p), "k_d": ("--k-d", args.k_d)}
    out = {}
    for name, (flag, value) in flags.items():
        if value is None:
            continue
        if name not in declared:
            raise LeaderlabError(f"{flag} does not apply to --model {args.model}")
        if name == "waypoints":
            try:
                value = json.loads(value)
            except ValueError:
                raise LeaderlabError(f"--waypoints must be JSON such as '{{\"3\": [[5, 5]]}}', got {value!r}") from None
        out[name] = value
    return out


def _value(value, obs):
    """An observable's value for people: yes/no, an integer, or 6 digits and its unit."""
    if value is None:
        return "-"
    if obs.kind == "bool":
        return "yes" if value else "no"
    if obs.kind == "int":
        return str(int(value))
    unit = f" {obs.unit}" if obs.unit else ""
    if obs.time and value == float("inf"):
        return "never"
    return f"{value:.6g}{unit}"


def _plot(result, net, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..report._trajectory_plot import plot_trajectories

    fig, ax = plt.subplots(figsize=(6, 6))
    plot_trajectories(result, net, ax=ax)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
