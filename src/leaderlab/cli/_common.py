"""Helpers shared by the command modules: argument types, loading, printing."""

import argparse
import contextlib
import json
import math

from .._errors import LeaderlabError

__all__ = ["leader_list", "load", "print_json", "to_jsonable", "chosen_leaders", "parse_options",
           "add_formation_arguments", "formation_arguments"]


def leader_list(text):
    """argparse type: '3,17,42' -> [3, 17, 42]."""
    try:
        values = [int(v) for v in text.replace(" ", "").split(",") if v != ""]
    except ValueError:
        raise argparse.ArgumentTypeError(f"leaders must be comma-separated integers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("leaders is empty")
    return values


def parse_options(items, declared=None):
    """['samples=100', 'start=greedy'] -> {'samples': 100, 'start': 'greedy'}; with the
    ``declared`` options of a method or model, ``inf`` is read as infinity where admitted."""
    from .._declare import decode_json_options

    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise LeaderlabError(f"--option must look like key=value, got {item!r}")
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return decode_json_options(declared, out) if declared is not None else out


_SHAPES = ("initial", "grid", "circle")  # dynamics._formation.SHAPES, without importing numpy here


def add_formation_arguments(p, what="the followers"):
    """``--formation``, ``--spacing``, ``--shift`` and ``--rotation`` (read by
    :func:`formation_arguments`)."""
    p.add_argument("--formation", metavar="SHAPE|OFFSETS",
                   help=f"{what} keep a shape: {', '.join(_SHAPES)}, a .npy file or a JSON array of (n, 2) "
                   "offsets in m (default none: the paper's protocol)")
    p.add_argument("--spacing", type=float, default=None, help="grid and circle: distance between slots, m (default 0.25)")
    p.add_argument("--shift", metavar="DX,DY", default=None,
                   help="the formation task: leaders at the formation translated by DX,DY m (write --shift=-5,0 "
                   "for a negative DX), followers from their spread initial layout")
    p.add_argument("--rotation", type=float, default=None, help="the formation task: the goal rotated by this, rad")


def formation_arguments(args):
    """``simulate``'s ``formation``, ``shift`` and ``rotation`` from :func:`add_formation_arguments`'
    arguments (an empty dict without ``--formation``); bad values are one-line errors."""
    if args.formation is None:
        if args.spacing is not None or args.shift is not None or args.rotation is not None:
            raise LeaderlabError("--spacing, --shift and --rotation need --formation")
        return {}
    text = args.formation
    if text in _SHAPES:
        formation = text if args.spacing is None else {"shape": text, "spacing": args.spacing}
    else:
        if args.spacing is not None:
            raise LeaderlabError("--spacing applies to --formation grid or circle")
        if text.lstrip().startswith("["):
            try:
                formation = json.loads(text)
            except ValueError as exc:
                raise LeaderlabError(f"--formation is not a JSON array of offsets: {exc}") from None
        elif text.endswith(".npy"):
            import numpy as np

            try:
                formation = np.load(text, allow_pickle=False)
            except (OSError, ValueError) as exc:
                raise LeaderlabError(f"--formation {text!r}: cannot read the offsets: {exc}") from None
        else:
            raise LeaderlabError(f"--formation == {text!r}: must be one of {', '.join(_SHAPES)}, a .npy file or "
                                 "a JSON array of (n, 2) offsets")
    shift = None
    if args.shift is not None:
        try:
            shift = tuple(float(v) for v in args.shift.split(","))
        except ValueError:
            raise LeaderlabError(f"--shift == {args.shift!r}: must be two finite numbers DX,DY in m") from None
        if len(shift) != 2 or not all(math.isfinite(v) for v in shift):
            raise LeaderlabError(f"--shift == {args.shift!r}: must be two finite numbers DX,DY in m")
    rotation = 0.0 if args.rotation is None else args.rotation
    return {"formation": formation, "shift": shift, "rotation": rotation}


def chosen_leaders(net, args):
    """The leaders of ``--leaders`` or of ``--method`` with ``-k`` (and ``--seed``)."""
    if args.method is not None:
        if args.k is None:
            raise LeaderlabError("--method needs -k, the number of leaders")
        from ..selection import select_leaders

        return select_leaders(net, args.k, method=args.method, seed=args.seed)
    if args.k is not None:
        raise LeaderlabError("-k goes with --method, not with --leaders")
    return args.leaders


def load(path):
    from ..network._io import load_network

    return load_network(path)


def to_jsonable(obj):
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else ("inf" if v > 0 else "-inf" if v < 0 else "nan")
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def print_json(obj):
    print(json.dumps(to_jsonable(obj), indent=2))


def integer(text):
    """argparse type: an integer, also written like 2e6 (the range is the library's to check)."""
    try:
        return int(text)
    except ValueError:
        pass
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not math.isfinite(v) or v != int(v):
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}")
    return int(v)


def positive_int(text):
    v = integer(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {v}")
    return v


def fresh_seed():
    """A seed for a run given none: fresh entropy, printed so that the run can be repeated."""
    import secrets

    return secrets.randbits(32)


def positive_float(text):
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return v


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path beside ``path``; rename it to ``path`` when the block succeeds,
    remove it otherwise (a full disk then leaves nothing half-written, and an existing file as
    it was). The file gets the mode the umask gives new files. A symbolic link is written
    through; a FIFO or a character device gets the finished bytes written into it, never
    replaced by a regular file (:func:`leaderlab._files.replace_target`)."""
    import os
    import tempfile
    from pathlib import Path

    from .._files import copy_into, replace_target, temp_beside

    path, through = replace_target(path)
    directory = path.parent if str(path.parent) else Path(".")
    if through:  # a FIFO or a device: the finished file is copied into it, from a private temporary
        directory = Path(tempfile.gettempdir())
    fd, tmp = temp_beside(path, directory)
    os.close(fd)
    try:
        yield tmp
        if through:
            copy_into(tmp, path)
            os.unlink(tmp)
            return
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def check_output_path(path, *, figure=False):
    """Raise LeaderlabError unless ``path`` can be written (its directory exists, it is not a
    directory) and, for a ``figure``, matplotlib can write its format: before any work is done."""
    from pathlib import Path

    path = Path(path)
    parent = path.parent
    if str(parent) and not parent.is_dir():
        raise LeaderlabError(f"cannot write {str(path)!r}: directory {str(parent)!r} does not exist")
    if path.is_dir():
        raise LeaderlabError(f"cannot write {str(path)!r}: it is a directory")
    from .._files import replace_target

    replace_target(path)  # a block device or a socket: refused before any work
    if figure:
        from matplotlib.figure import Figure

        formats = Figure().canvas.get_supported_filetypes()
        suffix = path.suffix.lower().lstrip(".")
        if suffix not in formats:
            raise LeaderlabError(f"cannot tell the image format of {str(path)!r}: use one of "
                                 f"{', '.join('.' + f for f in sorted(formats))}")
