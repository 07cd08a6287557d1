"""What every dynamics model is given: the :class:`Problem` of one run, built once by ``simulate``."""

import functools
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .._errors import LeaderlabError
from ..network._validation import check_leaders
from ..spectral._grounded_laplacian import SMALL_DENSE, dense_laplacian, followers_of
from ..spectral._limit_state import limit_state

__all__ = ["Problem", "build_problem", "grounded_rows_matrix", "initial_state", "CRITERIA"]

CRITERIA = ("per_axis", "norm")


@dataclass(frozen=True)
class Problem:
    """What every model needs, built once by :func:`simulate`.

    ``x0`` is the full (n, d) initial state; ``target`` the followers' limit (nf, d);
    ``indptr, indices, data`` the CSR Laplacian with the leaders' rows emptied (columns
    sorted). The grounded Laplacian, ``l_ff`` (csr_array) and ``l_ff_dense``, is built on
    first use: the time-stepping models never need it. ``offsets`` (n, d) are a formation's,
    given only to the models that run formations on the true positions (``_formation``): the
    followers then run the protocol on ``x - offsets`` and ``target`` is that protocol's limit;
    ``task`` says that the run is a formation task (the goal must hold bodies, or it is not run).
    ``progress``, when given, is called as ``progress(steps_done, max_steps)`` by the models
    whose loops run long (``saturated``, ``physical``) between chunks of steps
    (:func:`._stepping.progress_chunk`); it sees the run, never changes it.
    """

    net: object
    n: int
    d: int
    leaders: np.ndarray
    followers: np.ndarray
    x0: np.ndarray
    target: np.ndarray
    limit_full: np.ndarray
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    error: float
    dt: float
    max_steps: int
    criterion: str
    record_every: int | None
    offsets: np.ndarray | None = None
    task: bool = False
    progress: object = None

    @functools.cached_property
    def l_ff(self):
        return sp.csr_array(self.net.laplacian[self.followers][:, self.followers])

    @functools.cached_property
    def l_ff_dense(self):
        if self.n <= SMALL_DENSE:
            return dense_laplacian(self.net)[np.ix_(self.followers, self.followers)]
        return self.l_ff.toarray()

    @property
    def use_norm(self):
        return self.criterion == "norm"

    def crit(self, per_axis_norms):
        """The criterion's value from per-axis 2-norms of the deviation (last axis)."""
        a = np.asarray(per_axis_norms)
        if self.criterion == "norm":
            return np.sqrt(np.sum(a * a, axis=-1))
        return np.max(a, axis=-1)


def build_problem(net, leaders, x0, *, error, dt, max_steps, criterion="per_axis",
                  record_every=None, offsets=None, task=False):
    """The :class:`Problem` of a run from validated inputs (``leaders`` sorted, ``x0`` the full
    (n, d) C-order initial state, ``offsets`` None or a formation's (n, d) offsets); also for
    studies of the models' internals."""
    followers = followers_of(net.n, leaders)
    if offsets is None:
        target = np.ascontiguousarray(limit_state(net, leaders, x0))
    else:
        target = np.ascontiguousarray(limit_state(net, leaders, x0 - offsets) + offsets[followers])
    limit_full = x0.copy()
    limit_full[followers] = target
    indptr, indices, data = _grounded_rows(net, leaders)
    return Problem(
        net=net, n=net.n, d=x0.shape[1], leaders=leaders, followers=followers, x0=x0,
        target=target, limit_full=limit_full, indptr=indptr, indices=indices, data=data,
        error=error, dt=dt, max_steps=max_steps, criterion=criterion, record_every=record_every,
        offsets=offsets, task=task,
    )


def _grounded_rows(net, leaders):
    """CSR arrays of the Laplacian with the leaders' rows emptied (the paper's L_LL = L_LF = 0)."""
    lap = net.laplacian
    keep = np.ones(net.n, dtype=bool)
    keep[leaders] = False
    counts = np.diff(lap.indptr)
    counts[~keep] = 0
    rows = np.repeat(np.arange(net.n), np.diff(lap.indptr))
    mask = keep[rows]
    indptr = np.zeros(net.n + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    return (indptr, np.ascontiguousarray(lap.indices[mask], dtype=np.int64),
            np.ascontiguousarray(lap.data[mask], dtype=np.float64))


def grounded_rows_matrix(net, leaders):
    """The Laplacian with the leaders' rows set to zero, as a ``csr_array`` (for reference loops)."""
    leaders = check_leaders(leaders, net.n)
    indptr, indices, data = _grounded_rows(net, leaders)
    return sp.csr_array((data, indices, indptr), shape=(net.n, net.n))


def initial_state(net, initial):
    if initial is None:
        if net.positions is None:
            raise LeaderlabError(
                "the network has no positions: give the initial states (initial=, an (n, d) array)"
            )
        return np.array(net.positions, dtype=np.float64, order="C")
    x = np.array(initial, dtype=np.float64, order="C")
    if x.ndim == 1:
        x = x.reshape(-1, 1)
    if x.ndim != 2 or x.shape[0] != net.n or x.shape[1] < 1:
        raise LeaderlabError(f"initial must have shape ({net.n},) or ({net.n}, d), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise LeaderlabError("initial contains NaN or infinite values")
    return x
