"""``export_webots``: one scenario (a network, its leaders, a seed) as a self-contained Webots
project, to run the paper's physical experiment in the simulator it used.

The project (Webots R2025a)::

    DIR/worlds/consensus.wbt         the world (``_world``): WorldInfo (basicTimeStep 1), a
                                     floor, one agent per node, the inspector
    DIR/controllers/leaderlab_inspector/leaderlab_inspector.py  the paper's inspector
    DIR/controllers/leaderlab_follower/leaderlab_follower.py    a follower moving itself
    DIR/controllers/leaderlab_leader/leaderlab_leader.py        a leader holding its wheels
    DIR/scenario.json                weights, rows, leaders, seed, limit state, reachability,
                                     requests per step, leaderlab's predictions (``_scenario``)
    DIR/README.md                    how to run it, what to expect and compare (``_readme``)

(each controller directory also holds ``leaderlab_common.py``, which they share). The
controllers use Webots' ``controller`` module and the standard library only; their sources are
package data in ``controllers/``, their design in their docstrings. The directory is written
whole or not at all (``_files``).
"""

import json
import math
import warnings
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from .._errors import LeaderlabError
from .._paper import DT as _PAPER_DT, ERROR as _PAPER_ERROR
from ..network._validation import check_leaders, check_network, check_positive_float
from ._files import ProjectWriter, check_project_dir
from ._proto import BODY_RADIUS, CONTROLLERS, MODES
from ._readme import readme_text
from ._scenario import predictions, reachability, scenario_dict, scenario_limit, start_overlaps
from ._world import world_text

__all__ = ["export_webots", "WebotsProject", "WebotsWarning", "MOVERS", "controller_source"]

MOVERS = ("inspector", "followers")
_COMMON = "leaderlab_common.py"
#: basicTimeStep 1 ms, the paper's step and Webots' smallest.
DT = _PAPER_DT
#: The longest run a scenario can ask for: simulate's 2**53 steps of 1 ms.
MAX_TIME = 2**53 * DT


class WebotsWarning(UserWarning):
    """The project is written, but Webots will not run it as the network says: the limit is
    unreachable with bodies, or robots overlap where they start."""


@dataclass(frozen=True, repr=False)
class WebotsProject:
    """What :func:`export_webots` wrote.

    Attributes
    ----------
    path : pathlib.Path
        The project directory.
    world : pathlib.Path
        ``path / "worlds" / "consensus.wbt"``.
    mode : str
        ``"wheels"`` or ``"saturated"``.
    bodies : bool
        E-puck robots with their bodies, or point robots.
    moved_by : str
        ``"inspector"`` or ``"followers"``: who moves the followers.
    leaders : ndarray of int64
    feasible : bool
        Whether the limit is reachable (always True for point robots).
    predicted : dict
        leaderlab's predicted runs, by model: ``{"converged", "time" (s or None), "steps",
        "max_speed"}``, and for ``physical`` its bodies' measures.
    scenario : dict
        The contents of ``scenario.json``.
    """

    path: Path
    world: Path
    mode: str
    bodies: bool
    moved_by: str
    leaders: np.ndarray
    feasible: bool
    predicted: dict = field(compare=False)
    scenario: dict = field(compare=False)

    def to_dict(self):
        return {"path": str(self.path), "world": str(self.world), "mode": self.mode,
                "bodies": self.bodies, "moved_by": self.moved_by,
                "leaders": self.leaders.tolist(), "feasible": self.feasible,
                "predicted": self.predicted}

    def __repr__(self):
        # The scenario holds every weight and position: the repr says what the project is.
        ids = self.leaders.tolist()
        shown = ids if len(ids) <= 8 else ids[:8] + ["..."]
        times = ", ".join(f"{m} {p['time']:.3f} s" if p["converged"] else f"{m} not converged"
                          for m, p in self.predicted.items())
        return (f"WebotsProject(path={str(self.path)!r}, mode={self.mode!r}, "
                f"bodies={self.bodies}, moved_by={self.moved_by!r}, n={self.scenario['n']}, "
                f"leaders={shown} ({len(ids)}), feasible={self.feasible}, predicted: {times})")


def export_webots(net, leaders, out_dir, *, mode="wheels", bodies=True, moved_by=None, seed=None,
                  error=_PAPER_ERROR, max_time=2000.0, kinematic=False, allow_unreachable=False,
                  force=False, formation=None, shift=None, rotation=0.0):
    """Write a Webots project that runs the consensus experiment on ``net`` with ``leaders``.

    Parameters
    ----------
    net : Network
        Must have positions (metres): they become the robots' controlled points.
    leaders : sequence of int
        Leader ids (stubborn: their robots never move).
    out_dir : str or path
        The project directory. Its parent must exist; an existing non-empty directory is
        refused unless ``force``; a symbolic link is written through (see
        :func:`check_project_dir`).
    mode : {"wheels", "saturated"}
        ``"wheels"``: e-puck2 differential-drive robots driven through their wheel motors, the
        point 0.026 m ahead of the axle following the protocol, as leaderlab's ``epuck2``
        model with E-puck.proto's geometry (0.02 m wheels, 0.052 m axle); Webots' physics moves
        them. ``"saturated"``: the paper's update, each follower's velocity ``-(L x)_i`` capped
        at 0.154 m/s by its norm and applied kinematically (``translation`` set each step,
        headings fixed): leaderlab's ``saturated`` model in Webots' world.
    bodies : bool
        True (default): E-puck robots, each with the PROTO's 0.037 m bounding cylinder.
        False: point robots, body-less ``Robot`` nodes that collide with nothing, as the paper's
        speed-limited experiment assumes (``mode="saturated"`` only: wheels need a body).
    moved_by : {"inspector", "followers"} or None
        Who computes and applies the followers' moves in saturated mode: ``"inspector"`` (the
        default there, the paper's design: one supervisor reads every pose once per step, moves
        every follower and checks Definition 1; no follower process) or ``"followers"`` (each
        follower reads its neighbours and moves itself). Wheels mode is always ``"followers"``:
        each robot drives its own motors.
    seed : None, int, SeedSequence or Generator
        The robots' initial headings, the same draw as ``simulate(..., model="epuck2",
        seed=seed)``. None draws a fresh int seed, recorded in ``scenario.json``.
    error : float
        Definition 1's error (m) the inspector stops at. Default the paper's 5e-10 m.
    max_time : float
        The inspector stops after this many simulated seconds (default 2000 s: the paper's
        2e6 steps of 1 ms); at most 2**53 steps of 1 ms.
    kinematic : bool
        ``mode="wheels"`` only: E-puck's ``kinematic TRUE`` (Webots' 2-D kinematics) instead
        of its physics. Saturated mode is always kinematic.
    allow_unreachable : bool
        Write a scenario with bodies whose limit they cannot reach (two limit positions closer
        than two body radii), which is refused otherwise: its inspector can only stop at
        ``max_time``.
    force : bool
        Replace an existing non-empty ``out_dir``.
    formation, shift, rotation : optional
        A formation and its task, as for :func:`~leaderlab.simulate`: the followers run the
        protocol on ``x - d`` (their rows carry ``bias`` = ``(L d)_i``); with ``shift`` (m) or
        ``rotation`` (rad) the world starts from the spread layout with the leaders at the goal,
        and the limit every check, prediction and the inspector use is the formation's.

    Returns
    -------
    WebotsProject

    Raises
    ------
    LeaderlabError
        A network without positions, leaders out of range, a bad option, an unreachable limit
        with bodies (without ``allow_unreachable``), a destination that cannot be written (see
        :func:`check_project_dir`). Nothing is written then: the project is built in a
        temporary directory beside ``out_dir`` and put in place only when complete.

    Warns
    -----
    WebotsWarning
        With ``allow_unreachable``, that the scenario cannot converge; with bodies, that robots
        overlap where they start (Webots pushes them apart first).

    Notes
    -----
    ``scenario.json`` holds what the controllers read (each follower's row of the Laplacian
    ``L = D - W`` in column order, the robot constants, the limit state), whether the limit is
    reachable with bodies (the ``physical`` model's own test), the Supervisor requests a step
    makes, and leaderlab's predictions for the same scenario at the world's 1 ms step:
    ``saturated``, ``epuck2`` (E-puck.proto's geometry, the same headings) and ``euler``, and with
    bodies ``physical`` (settle time, residual error, contacts; it runs until its robots meet
    Definition 1, settle, or reach ``max_time``, which for a crowd that never comes to rest is
    the longest part of an export). The inspector writes
    ``result.json`` with Webots' run beside them; ``leaderlab webots run DIR`` runs it.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> import leaderlab as ll
    >>> net = ll.path_network(4)
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "webots"
    >>> project = ll.export_webots(net, [0], out, mode="saturated", bodies=False, seed=1,
    ...                            error=1e-3)
    >>> sorted(p.name for p in project.path.iterdir())
    ['README.md', 'controllers', 'scenario.json', 'worlds']
    >>> project.moved_by, project.predicted["saturated"]["converged"]
    ('inspector', True)
    """
    from ..dynamics._epuck2 import OFFSET, initial_headings
    from ..dynamics._formation import check_rotation, check_shift, formation_task
    from ..dynamics._saturated import V_MAX

    net = check_network(net)
    if net.positions is None:
        raise LeaderlabError("the network has no positions: a Webots world needs every agent's "
                             "(x, y) in metres")
    leaders = check_leaders(leaders, net.n)
    if mode not in MODES:
        raise LeaderlabError(f"mode == {mode!r}, must be one of {', '.join(MODES)}")
    for name, value in (("bodies", bodies), ("kinematic", kinematic),
                        ("allow_unreachable", allow_unreachable), ("force", force)):
        if not isinstance(value, (bool, np.bool_)):
            raise LeaderlabError(f"{name} must be True or False, got {value!r}")
    if moved_by is None:
        moved_by = "inspector" if mode == "saturated" else "followers"
    if moved_by not in MOVERS:
        raise LeaderlabError(f"moved_by == {moved_by!r}, must be one of {', '.join(MOVERS)}")
    if mode == "wheels" and moved_by != "followers":
        raise LeaderlabError("moved_by='inspector' applies to mode='saturated' (in wheels mode "
                             "each robot drives its own motors)")
    if not bodies and mode != "saturated":
        raise LeaderlabError("point robots (bodies=False) need mode='saturated': wheels need a body")
    if kinematic and mode != "wheels":
        raise LeaderlabError("kinematic applies to mode='wheels' (saturated mode is always kinematic)")
    error = check_positive_float(error, "error")
    max_time = check_positive_float(max_time, "max_time")
    if max_time > MAX_TIME:
        raise LeaderlabError(f"max_time == {max_time:g} s, must be at most {MAX_TIME:.6g} s "
                             "(2**53 steps of 1 ms)")
    max_steps = int(round(max_time / DT))
    if max_steps < 1:
        raise LeaderlabError(f"max_time == {max_time!r} s, must be >= {DT} s (one step)")
    positions = np.array(net.positions, dtype=np.float64)
    task = None
    if formation is not None:
        task = formation_task(positions, leaders, formation, shift=shift, rotation=rotation)
        positions = task.initial
    elif check_shift(shift) is not None or check_rotation(rotation) != 0.0:
        raise LeaderlabError("shift and rotation set a formation task: give a formation too")
    shown = out_dir
    dest = check_project_dir(out_dir, force=force)

    target, limit_full = scenario_limit(net, leaders, positions, None if task is None else task.offsets)
    reach = reachability(limit_full)
    if bodies and not reach.feasible and not allow_unreachable:
        i, j = reach.agents
        raise LeaderlabError(
            f"unreachable with bodies: {reach.pairs} pair{'s' if reach.pairs != 1 else ''} of "
            f"limit positions closer than two E-puck radii ({2 * BODY_RADIUS:g} m; closest "
            f"{reach.closest:.3g} m, agents {i} and {j}), so Definition 1 can never hold in "
            "Webots; export point robots (bodies=False, --point-robots, in saturated mode), "
            "choose leaders whose limit keeps the robots apart, or write it anyway with "
            "allow_unreachable=True (--allow-unreachable)")

    with ProjectWriter(dest, force=force, shown=shown) as writer:
        if seed is None:
            seed = int(np.random.SeedSequence().entropy)
        seed_record = int(seed) if isinstance(seed, (int, np.integer)) else repr(seed)
        if isinstance(seed, np.random.Generator):
            # A generator is consumed by a draw: take one state for both the world and epuck2.
            seed = int(seed.integers(2**63))
            seed_record = seed
        headings = initial_headings(net.n, seed)
        offset = OFFSET if mode == "wheels" else 0.0
        overlaps = start_overlaps(positions, headings, offset) if bodies else (0, math.inf, None)
        scenario = scenario_dict(
            net, leaders, positions=positions, headings=headings, target=target, mode=mode,
            bodies=bodies, moved_by=moved_by, kinematic=kinematic, seed_record=seed_record,
            error=error, dt=DT, max_time=max_time, max_steps=max_steps, offset=offset,
            v_max=V_MAX, reach=reach, overlaps=overlaps, formation=task)
        scenario["predicted"] = predictions(net, leaders, headings, error=error, dt=DT,
                                            max_steps=max_steps, bodies=bodies, initial=positions,
                                            offsets=None if task is None else task.offsets)
        writer.write({
            "worlds/consensus.wbt": world_text(scenario),
            "scenario.json": json.dumps(scenario, indent=1, allow_nan=False) + "\n",
            "README.md": readme_text(scenario),
            **{f"controllers/{c}/{c}.py": controller_source(f"{c}.py") for c in CONTROLLERS},
            **{f"controllers/{c}/{_COMMON}": controller_source(_COMMON) for c in CONTROLLERS},
        })
        writer.commit()
    out = Path(out_dir)
    if bodies and not reach.feasible:
        warnings.warn(f"{str(out)!r} cannot converge: its limit is unreachable with bodies "
                      f"({reach.pairs} pairs closer than {2 * BODY_RADIUS:g} m); the inspector "
                      f"will run to max_time ({max_time:g} s)", WebotsWarning, stacklevel=2)
    if overlaps[0]:
        i, j = overlaps[2]
        warnings.warn(f"{overlaps[0]} pair{'s' if overlaps[0] != 1 else ''} of robots overlap at "
                      f"the start (bodies closer than {2 * BODY_RADIUS:g} m; closest "
                      f"{overlaps[1]:.3g} m, agents {i} and {j}): Webots pushes them apart before "
                      "they move", WebotsWarning, stacklevel=2)
    return WebotsProject(path=out, world=out / "worlds" / "consensus.wbt", mode=mode,
                         bodies=bool(bodies), moved_by=moved_by, leaders=leaders,
                         feasible=bool(reach.feasible), predicted=scenario["predicted"],
                         scenario=scenario)


def controller_source(name):
    """The text of one of the exported controllers' files (package data in ``controllers/``)."""
    return resources.files("leaderlab.webots").joinpath("controllers", name).read_text(
        encoding="utf-8")
