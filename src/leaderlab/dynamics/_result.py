"""The outcome of one consensus run: :class:`SimulationResult`."""

from dataclasses import dataclass, field, fields

import numpy as np

from .._declare import CONVERGED, STATUSES, check_status
from .._errors import LeaderlabError

__all__ = ["SimulationResult", "FORMER_FIELDS", "STATUSES"]

#: Observables that were fields of the result before models declared them (``physical``'s):
#: attributes of every result still, None where the model does not declare them.
FORMER_FIELDS = ("feasible", "settle_time", "residual_error", "contacts", "min_distance",
                 "leader_displacement")


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """The outcome of one consensus run (see :func:`simulate`).

    A small core every model fills, plus ``observables``, the quantities the model declares
    (``OBSERVABLES`` in its module; :func:`leaderlab.dynamics._registry.model_observables`),
    each also readable as an attribute (``result.settle_time``), as scipy's ``OptimizeResult``
    carries solver-specific attributes beside its ``status``.

    Attributes
    ----------
    converged : bool
        True when the convergence criterion was met within the step budget.
    time : float
        Convergence time in seconds (``steps * dt`` for the time-stepping models, the root of
        the error norm for ``continuous``); ``inf`` when not converged.
    steps : int
        Time steps taken (0 for ``continuous``, which does not step).
    rate : float
        Convergence rate ``lambda_min(L_FF)`` in 1/s; 0.0 when some follower has no leader.
    limit_state : ndarray, shape (n, d)
        The limit of every agent: leaders at their fixed states, followers at
        ``-L_FF^{-1} L_FL x_L``.
    final_state : ndarray, shape (n, d)
        The state at the end of the run (at the convergence time when converged).
    max_speed : float
        Largest follower speed (2-norm of its velocity vector, m/s) during the run.
    reason : str or None
        Why the run did not converge, for people; None when it did.
    model : str
    params : dict
        Every parameter of the run, model options included, with defaults filled in.
    leaders : ndarray of int64
    trajectory : ndarray, shape (m, n, d), or None
        States at ``trajectory_steps`` when ``record_every`` was given.
    trajectory_steps : ndarray of int64, shape (m,), or None
        Step numbers of the recorded states (multiples of ``record_every``, and the last step).
    info : dict
        Model-specific diagnostics (e.g. how ``euler`` counted its steps, wheel speeds of
        ``epuck2``).
    status : str
        How the run ended, a code of :data:`leaderlab._declare.STATUSES` (``"converged"``,
        ``"max_steps"``, ``"leaderless"``, ``"diverged"``, ``"overflow"``, and for robots with
        bodies ``"infeasible"``, ``"settled"``): what scripts and reports branch on.
    observables : dict
        The model's declared observables, name -> value (empty for the linear models). The
        ``physical`` model's: ``feasible, settle_time, residual_error, contacts, min_distance,
        leader_displacement`` (see :mod:`leaderlab.dynamics._physical`). Each value is None
        when the run was not run, so nothing was measured: ``"leaderless"`` and ``"overflow"``
        runs are decided before the first step.

    Notes
    -----
    Those six were fields of their own before models declared their observables; they are
    still attributes of every result, None for the models that do not declare them.
    """

    converged: bool
    time: float
    steps: int
    rate: float
    limit_state: np.ndarray
    final_state: np.ndarray
    max_speed: float
    reason: str | None
    status: str
    model: str
    params: dict
    leaders: np.ndarray
    trajectory: np.ndarray | None = None
    trajectory_steps: np.ndarray | None = None
    info: dict = field(default_factory=dict)
    observables: dict = field(default_factory=dict)

    def __post_init__(self):
        check_status(self.status)
        if self.converged != (self.status == CONVERGED):
            raise TypeError(f"status {self.status!r} contradicts converged == {self.converged}")
        # Frozen means frozen: the arrays are read-only too (copy them to modify).
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, np.ndarray):
                v.flags.writeable = False

    def __getattr__(self, name):
        # Called only for names that are not fields: the model's observables, then the former
        # fields. vars() rather than self.observables: during unpickling nothing is set yet.
        if not name.startswith("_"):
            observables = vars(self).get("observables") or {}
            if name in observables:
                return observables[name]
            if name in FORMER_FIELDS:
                return None
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    @property
    def trajectory_times(self):
        """Times (s) of the recorded states, or None."""
        if self.trajectory_steps is None:
            return None
        return self.trajectory_steps * self.params["dt"]

    def to_dict(self):
        """All fields as plain Python values (arrays as nested lists), ready for JSON; the
        observables also at the top level, beside the core (and the former fields, None where
        the model does not declare them)."""
        out = {}
        for f in fields(self):
            out[f.name] = _plain(getattr(self, f.name))
        for name in FORMER_FIELDS:
            out[name] = None
        out.update(_plain(self.observables))
        return out

    def to_pandas(self):
        """The recorded trajectory in long form: one row per (step, agent).

        Columns ``step, time, agent, leader, x, y`` (``x0, x1, ...`` when d != 2).

        Raises
        ------
        LeaderlabError
            If no trajectory was recorded (pass ``record_every``).
        """
        import pandas as pd

        if self.trajectory is None:
            raise LeaderlabError("no trajectory was recorded: pass record_every to simulate")
        m, n, d = self.trajectory.shape
        names = ["x", "y"] if d == 2 else [f"x{j}" for j in range(d)]
        is_leader = np.zeros(n, dtype=bool)
        is_leader[self.leaders] = True
        data = {
            "step": np.repeat(self.trajectory_steps, n),
            "time": np.repeat(self.trajectory_times, n),
            "agent": np.tile(np.arange(n), m),
            "leader": np.tile(is_leader, m),
        }
        flat = self.trajectory.reshape(m * n, d)
        for j, name in enumerate(names):
            data[name] = flat[:, j]
        return pd.DataFrame(data)

    def __repr__(self):
        state = "converged" if self.converged else f"not converged ({self.status}: {self.reason})"
        return (
            f"SimulationResult(model={self.model!r}, {state}, time={self.time:.6g} s, "
            f"steps={self.steps}, rate={self.rate:.6g})"
        )


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v
