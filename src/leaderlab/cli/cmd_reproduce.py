"""``leaderlab reproduce`` and ``leaderlab animate``."""

from .._errors import LeaderlabError
from ._common import check_output_path, fresh_seed, leader_list, load, positive_float, positive_int
from .cmd_report import add_role_option, print_outcome, roles_of

ORDER = 50


def register(sub):
    r = sub.add_parser(
        "reproduce",
        help="re-run the paper's study and write its figures, claims and a report",
        description="Runs the 'paper' preset (or 'paper-quick' with --quick) through the experiment "
        "engine into a results database (resumed if it exists), computes each method's distance from "
        "the optimum (see: leaderlab optimality), runs the robots-with-bodies study 'paper-bodies' "
        "('paper-bodies-quick') into DIR/bodies.sqlite, then writes into DIR the paper's "
        "figures (PNG and SVG), extended figures, report.md and a self-contained report.html with "
        "the paper's six claims checked against the data, and claims 1 to 3 with bodies.",
    )
    r.add_argument("--quick", action="store_true",
                   help="the paper-quick preset: k = 1..9, 10 repetitions (with --preset P: P-quick)")
    r.add_argument("--preset", default=None,
                   help="another built-in preset (see: leaderlab presets), e.g. links: changing links")
    r.add_argument("--out", default="reproduction", help="output directory (default: ./reproduction)")
    r.add_argument("--db", default=None, help="results database (default: DIR/results.sqlite)")
    r.add_argument("--executor", choices=["serial", "processes", "dask"], default=None,
                   help="where tasks run (default: processes; dask when --scheduler is given)")
    r.add_argument("--workers", type=positive_int, default=None, help="worker processes (default: every core)")
    r.add_argument("--scheduler", default=None, help="dask scheduler address, e.g. tcp://10.0.0.1:8786")
    r.add_argument("--quiet", action="store_true", help="no estimate, progress bar or messages")
    r.add_argument("--no-formations", action="store_true",
                   help="skip the formation task (paper-formations, or paper-formations-quick with --quick)")
    r.add_argument("--no-bodies", action="store_true",
                   help="skip the robots-with-bodies study (paper-bodies, or paper-bodies-quick with --quick)")
    r.add_argument("--no-motion", action="store_true",
                   help="skip the moving-leaders and inertia study (beyond-paper-motion, or its -quick with --quick)")
    add_role_option(r)
    r.set_defaults(func=_reproduce)

    a = sub.add_parser(
        "animate",
        help="animate a swarm converging (GIF, or MP4 with ffmpeg)",
        description="Simulates the network with the given leaders and writes an animation: followers "
        "move, leaders (red stars) stay, the time is shown. Give --leaders, or --method and -k.",
    )
    a.add_argument("network", help="network file (with positions)")
    g = a.add_mutually_exclusive_group(required=True)
    g.add_argument("--leaders", type=leader_list, help="comma-separated leader ids, e.g. 3,17,42")
    g.add_argument("--method", help="a leader-selection method (with -k)")
    a.add_argument("-k", type=positive_int, default=None, help="number of leaders for --method")
    a.add_argument("--model", default="epuck2", help="dynamics model (default: epuck2)")
    a.add_argument("--seed", type=int, default=None,
                   help="seed for the selection and the model, an integer >= 0 (default: fresh entropy, printed)")
    a.add_argument("--record-every", type=positive_int, default=None,
                   help="record every N steps (default: about --frames frames over the run)")
    a.add_argument("--error", type=positive_float, default=None, help="convergence error, m (default: simulate's)")
    a.add_argument("--max-steps", type=positive_int, default=None,
                   help="step budget (default: simulate's 2e6; robots with bodies may never settle)")
    a.add_argument("--fps", type=positive_int, default=20, help="frames per second (default 20)")
    a.add_argument("--frames", type=positive_int, default=120, help="at most this many frames, 2 to 10000 (default 120)")
    a.add_argument("-o", "--output", required=True, help="output file, .gif or .mp4")
    a.add_argument("--quiet", action="store_true", help="no progress lines")
    a.set_defaults(func=_animate)


def _executor(args):
    return args.executor or ("dask" if args.scheduler else "processes")


def _reproduce(args):
    from ..report._reproduce import reproduce

    if args.db:
        check_output_path(args.db)
    from pathlib import Path

    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise LeaderlabError(f"--out {args.out!r} is a file; reproduce writes a directory (give a new or "
                             "existing directory)")
    out = reproduce(args.out, quick=args.quick, db=args.db, preset_name=args.preset, executor=_executor(args),
                    workers=args.workers, scheduler=args.scheduler, quiet=args.quiet, bodies=not args.no_bodies,
                    formations=not args.no_formations,
                    roles=roles_of(args), motion=not args.no_motion)
    print_outcome(out)
    print(f"results in {out['db']}; total {out['seconds']:.1f} s")
    return 0


def _animate(args):
    from ..experiments._progress import Heartbeat
    from ..report._animate import animate_swarm

    check_output_path(args.output)
    if not args.output.lower().endswith((".gif", ".mp4")):
        raise LeaderlabError(f"output must end in .gif or .mp4, got {args.output!r}")
    from ..network._validation import check_seed

    seed = fresh_seed() if args.seed is None else args.seed
    check_seed(seed)
    net = load(args.network)
    if net.positions is None:
        raise LeaderlabError(f"network {args.network!r} has no positions to animate")
    from ..report._animate import check_animation

    # Everything that can be refused is, before the selection and the simulations.
    check_animation(net.n, model=args.model, path=args.output, max_frames=args.frames,
                    record_every=args.record_every, max_steps=args.max_steps)
    if args.leaders is not None:
        if args.k is not None:
            raise LeaderlabError("-k goes with --method, not with --leaders")
        leaders = args.leaders
    else:
        if args.k is None:
            raise LeaderlabError("--method needs -k, the number of leaders")
        from ..selection import select_leaders

        leaders = select_leaders(net, args.k, method=args.method, seed=seed)
    opts = {} if args.error is None else {"error": args.error}
    if args.max_steps is not None:
        opts["max_steps"] = args.max_steps
    with Heartbeat(f"animating {net.n} agents ({args.model}) into {args.output!r}", quiet=args.quiet,
                   interval=10.0) as beat:
        path, res = animate_swarm(net, leaders, args.output, model=args.model, record_every=args.record_every,
                                  seed=seed, fps=args.fps, max_frames=args.frames,
                                  progress=lambda text: setattr(beat, "status", text), **opts)
    state = f"converged at t = {res.time:.3f} s" if res.converged else f"did not converge ({res.reason})"
    print(f"wrote {path}: {len(leaders)} leaders, model {args.model}, {state}, seed {seed}")
    return 0
