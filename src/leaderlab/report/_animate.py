"""Animations of a swarm converging: a GIF (matplotlib's PillowWriter) or an MP4 (ffmpeg).

The frames come from a recorded trajectory: ``simulate(net, leaders, record_every=N)`` returns
``trajectory`` (frames x agents x 2, m) and ``trajectory_times`` (s). Leaders are drawn as red
stars (they do not move), followers as dots, the network's edges in grey, the time in a corner.
Robots with bodies (model ``physical``) are drawn as discs of their true radius, each with a
line along its heading, so contacts can be seen, and each leader marked by a gold star of a fixed
size on top of its body; the view follows the swarm (each frame fits the bodies, :func:`view_limits`),
so that bodies that gather are drawn larger: in the paper's 10 m square a 74 mm body is 3 px
across, in the 1 m crowd around one leader 30 px.
"""

import shutil
from pathlib import Path

import numpy as np

from .._errors import LeaderlabError
from ._trajectory_plot import view_limits

__all__ = ["animate_trajectory", "animate_swarm", "ffmpeg_available", "view_limits", "has_bodies"]


def ffmpeg_available():
    """True when an ``ffmpeg`` executable is on the PATH (needed for MP4)."""
    import matplotlib.animation as animation

    return shutil.which("ffmpeg") is not None or animation.writers.is_available("ffmpeg")


def animate_trajectory(trajectory, times, leaders, path, *, edges=None, fps=20, max_frames=120, title=None,
                       dpi=None, progress=None, radius=None, headings=None):
    """Write an animation of ``trajectory`` (``(m, n, 2)`` positions, m) to ``path``.

    ``times`` (``(m,)`` seconds) is shown on each frame. At most ``max_frames`` frames are kept,
    evenly spaced, always including the first and the last. The format follows the suffix:
    ``.gif`` (Pillow) or ``.mp4`` (ffmpeg; a clear error when it is missing). ``progress``, if
    given, is called with a short status text as frames are drawn. With ``radius`` (m) the robots
    are drawn as discs of that radius centred at the positions, ``headings`` (``(m, n)`` rad) as a
    line from each centre to its rim, leaders marked by stars, and each frame's view fits the
    bodies (:func:`view_limits`); without, one view holds the whole run. ``dpi`` defaults to 80
    (110 with bodies). Returns the path.
    """
    import matplotlib.animation as animation
    from matplotlib.figure import Figure

    from .plot import plot_swarm

    path = Path(path)
    traj = np.asarray(trajectory, dtype=float)
    if traj.ndim != 3 or traj.shape[2] < 2:
        raise LeaderlabError(f"trajectory must have shape (frames, agents, 2), got {traj.shape}")
    traj = traj[:, :, :2]
    times = np.asarray(times, dtype=float)
    suffix = path.suffix.lower()
    if suffix == ".gif":
        writer = animation.PillowWriter(fps=fps)
    elif suffix == ".mp4":
        if not ffmpeg_available():
            raise LeaderlabError("writing .mp4 needs ffmpeg, which is not installed; write a .gif instead")
        writer = animation.FFMpegWriter(fps=fps)
    else:
        raise LeaderlabError(f"animation file must end in .gif or .mp4, got {path.name!r}")
    if not path.parent.is_dir():
        raise LeaderlabError(f"cannot write {str(path)!r}: directory {str(path.parent)!r} does not exist")
    m = traj.shape[0]
    idx = np.unique(np.linspace(0, m - 1, min(m, max_frames)).round().astype(int))
    if radius is None:
        lo, hi = traj.min(axis=(0, 1)), traj.max(axis=(0, 1))
        pad = 0.05 * max(float((hi - lo).max()), 1e-9)
        limits = ((lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad))
    else:
        limits = view_limits(traj[idx[0]], radius)
    dpi = dpi or (80 if radius is None else 110)

    fig = Figure(figsize=(5.6, 5.6), dpi=dpi, layout="constrained")
    ax = fig.subplots()
    heads = None if headings is None else np.asarray(headings, dtype=float)
    drawn = plot_swarm(traj[0], leaders, ax=ax, edges=edges, time=float(times[0]), limits=limits,
                       radius=radius, headings=None if heads is None else heads[0])
    if title:
        ax.set_title(title)
    lead = np.zeros(traj.shape[1], dtype=bool)
    lead[np.asarray(leaders, dtype=int)] = True
    e = np.asarray(edges, dtype=int) if edges is not None and len(edges) else None

    fig.canvas.draw()  # lay out once; later frames only move artists
    fig.set_layout_engine("none")
    with writer.saving(fig, str(path), dpi):
        for j, i in enumerate(idx):
            if progress is not None:
                progress(f"drawing frame {j + 1} of {idx.size}")
            x = traj[i]
            drawn["followers"].set_offsets(x[~lead])
            drawn["leaders"].set_offsets(x[lead])
            if drawn["marks"] is not None:
                drawn["marks"].set_offsets(x[lead])
                view = view_limits(x, radius)
                ax.set_xlim(*view[0])
                ax.set_ylim(*view[1])
            if drawn["edges"] is not None:
                drawn["edges"].set_segments(x[e])
            if drawn["headings"] is not None:
                from .plot import _heading_segments

                drawn["headings"].set_segments(_heading_segments(x, heads[i], radius))
            drawn["clock"].set_text(f"t = {times[i]:.3f} s")
            writer.grab_frame()
    return path


def has_bodies(result):
    """Whether a run's robots are drawn as bodies: ``physical``'s, or ``epuck2``'s with avoidance
    (which keeps their bodies apart)."""
    info = result.info or {}
    return "trajectory_headings" in info and ("radius" in result.params or bool(result.params.get("avoidance")))


#: At most this many frames in an animation (a GIF of 10,000 frames at 20 fps runs 8 min 20 s).
MAX_FRAMES = 10_000
#: At most this many recorded frames to draw them from (100,000 frames of 100 agents: 400 MB).
RECORD_MAX_FRAMES = 100_000


def check_animation(n, *, model, path, max_frames, record_every=None, max_steps=None):
    """Refuse, before anything is simulated, an animation that cannot be made: an unknown model,
    more than :data:`MAX_FRAMES` frames, a folder that cannot be written, or a recorded
    trajectory (``max_steps / record_every`` frames of ``n`` agents) that cannot fit in memory."""
    import tempfile

    from .._paper import MAX_STEPS as PAPER_MAX_STEPS
    from ..dynamics._registry import MODELS
    from ..network._validation import check_memory

    if not isinstance(model, str) or model not in MODELS:
        raise LeaderlabError(f"model == {model!r}, must be one of {', '.join(sorted(MODELS))}")
    if isinstance(max_frames, bool) or not isinstance(max_frames, (int, np.integer)) \
            or not 2 <= max_frames <= MAX_FRAMES:
        raise LeaderlabError(f"max_frames == {max_frames!r}, must be an integer from 2 to {MAX_FRAMES}")
    parent = Path(path).parent if str(Path(path).parent) else Path(".")
    if not parent.is_dir():
        raise LeaderlabError(f"cannot write {str(path)!r}: directory {str(parent)!r} does not exist")
    try:
        tempfile.TemporaryFile(dir=parent).close()
    except OSError as exc:
        raise LeaderlabError(f"cannot write {str(path)!r}: directory {str(parent)!r} is not writable "
                             f"({exc.strerror or exc})") from None
    if record_every is not None:
        steps = PAPER_MAX_STEPS if max_steps is None else int(max_steps)
        frames = steps // max(int(record_every), 1) + 2
        if frames > RECORD_MAX_FRAMES:
            raise LeaderlabError(f"record_every == {record_every} would record up to {frames} frames of the "
                                 f"{steps} steps; at most {RECORD_MAX_FRAMES} are recorded (only max_frames are "
                                 f"drawn): give record_every >= {-(-steps // RECORD_MAX_FRAMES)}, or none")
        # points, headings and the bodies' centres per frame (float64)
        check_memory(frames * n * 5 * 8, f"a trajectory of {frames} recorded frames of {n} agents "
                                         f"(--max-steps {steps} / --record-every {record_every})")


def animate_swarm(net, leaders, path, *, model="epuck2", record_every=None, seed=None, fps=20, max_frames=120,
                  progress=None, **simulate_options):
    """Simulate ``net`` with ``leaders`` under ``model`` and write the animation to ``path``.

    ``record_every`` defaults to a value giving about ``max_frames`` frames over the run (it
    needs one simulation to learn the run's length). Returns ``(path, SimulationResult)``.
    """
    from ..dynamics._simulate import simulate

    leaders = np.asarray(leaders, dtype=np.int64)
    check_animation(net.n, model=model, path=path, max_frames=max_frames, record_every=record_every,
                    max_steps=simulate_options.get("max_steps"))
    progress = progress or (lambda text: None)
    if record_every is None:
        progress("simulating once to learn the run's length")
        probe = simulate(net, leaders, model=model, seed=seed, **simulate_options)
        record_every = max(1, int(probe.steps) // max(max_frames - 1, 1))
    progress("simulating with the trajectory recorded")
    res = simulate(net, leaders, model=model, seed=seed, record_every=record_every, **simulate_options)
    u, v, _ = net.edges()
    # The status code, not the reason (for people, too long for a title): e.g. "max_steps".
    state = "converged" if res.converged else f"not converged: {res.status}"
    title = f"{model}: {len(leaders)} leaders, {state} at t = {res.time:.3f} s" if res.converged else \
        f"{model}: {len(leaders)} leaders, {state}"
    traj, bodies = res.trajectory, {}
    if has_bodies(res):
        # Robots with bodies: draw each disc at its centre, offset behind its controlled point.
        from ._trajectory_plot import body_frames

        traj, th, radius = body_frames(res)
        bodies = {"radius": radius, "headings": th}
    animate_trajectory(traj, res.trajectory_times, leaders, path, edges=np.stack([u, v], axis=1),
                       fps=fps, max_frames=max_frames, title=title, progress=progress, **bodies)
    return Path(path), res
