"""``leaderlab report``: the figures and the report from any results database; the ``--role``
option it shares with ``leaderlab reproduce``."""

import argparse

ORDER = 55

ROLE_HELP = ("which model plays a role of the report and which of its observables is the time, "
             "repeatable: NAME=MODEL[:OBSERVABLE], NAME one of no_limits, limits, bodies (default "
             "the run config's [report.roles], else no_limits=euler, limits=saturated, "
             "bodies=physical:settle_time)")


def register(sub):
    p = sub.add_parser(
        "report",
        help="build the figures and the report from any results database",
        description="Figures (PNG, SVG), report.md and a self-contained report.html for the methods, "
        "ks and models the database holds; figures whose data is absent are skipped and listed.",
    )
    p.add_argument("db", help="results database (SQLite)")
    p.add_argument("--out", required=True, help="output directory (created if missing)")
    p.add_argument("--no-network", action="store_true", help="skip the network picture")
    p.add_argument("--bodies", default=None, metavar="DB",
                   help="a results database with the model that plays bodies (physical; paper-bodies) for the "
                   "section 'With bodies'")
    p.add_argument("--formations", default=None, metavar="DB",
                   help="a results database of the formation task (paper-formations) for the section 'With "
                   "bodies, keeping the shape'")
    p.add_argument("--motion", default=None, metavar="DB",
                   help="a results database of beyond-paper-motion for the section 'Leaders that move, robots "
                   "with inertia'")
    p.add_argument("--formats", default="png,svg", type=_formats,
                   help="comma-separated figure formats (default png,svg; png is always written)")
    add_role_option(p)
    p.set_defaults(func=_report)


def add_role_option(parser):
    parser.add_argument("--role", action="append", type=_role, default=None, metavar="NAME=MODEL[:OBSERVABLE]",
                        help=ROLE_HELP)


def _role(text):
    from .._errors import LeaderlabError
    from .._roles import parse_role

    try:
        return parse_role(text, where="")
    except LeaderlabError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def roles_of(args):
    """``{name: Role}`` from the repeated ``--role`` options (None when none was given)."""
    from .._errors import LeaderlabError

    if not args.role:
        return None
    out = {}
    for role in args.role:
        if role.name in out:
            raise LeaderlabError(f"--role {role.name} given twice ({out[role.name].spec}, {role.spec})")
        out[role.name] = role
    return out


def _formats(text):
    fmts = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in fmts if f not in ("png", "svg", "pdf")]
    if bad or not fmts:
        raise argparse.ArgumentTypeError(f"formats must be among png, svg, pdf; got {text!r}")
    return tuple(dict.fromkeys(["png", *fmts]))


def print_outcome(out):
    """What a report wrote, its skipped figures and each claim's status, one line each."""
    figs = [f for f in out["figures"] if not f.skipped]
    skipped = [f for f in out["figures"] if f.skipped]
    print(f"wrote {out['report_md']} and {out['report_html']} with {len(figs)} figures")
    for f in skipped:
        print(f"  not drawn: {f.name} ({f.skipped})")
    for c in out["claims"]:
        print(f"  claim {c.number}: {c.status}")
    for n, _, points, bodies in out.get("bodies_claims") or []:
        print(f"  claim {n} with bodies: {bodies.status if bodies else 'not evaluable'} "
              f"(points: {points.status if points else 'not evaluable'})")
    for setting, claims in (out.get("motion_claims") or {}).items():
        print(f"  {setting}: " + ", ".join(f"claim {c.number} {c.status}" for c in claims))


def _report(args):
    from pathlib import Path

    from ..experiments._progress import say
    from ..report._reproduce import report_from_db

    bodies = args.bodies
    beside = Path(args.db).parent / "bodies.sqlite"
    if bodies is None and Path(args.db).name != "bodies.sqlite" and beside.is_file():
        # reproduce writes the bodies study beside the results: a report of its directory has
        # the section "With bodies" without being told
        bodies = str(beside)
        say(f"the section 'With bodies' from {bodies!r}, found beside the database (--bodies DB for another)")
    out = report_from_db(args.db, args.out, network=not args.no_network, formats=args.formats,
                         bodies_db=bodies, roles=roles_of(args), formations_db=args.formations,
                         motion_db=args.motion)
    print_outcome(out)
    if not out.get("bodies_claims"):
        say("no section 'With bodies': the database has no rows of the model that plays bodies; "
            "give --bodies DB (the paper-bodies study, DIR/bodies.sqlite of reproduce)")
    return 0
