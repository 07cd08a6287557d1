"""The spacing of a leader set's rendezvous limit: the closest pair of limit positions.

What robots with bodies need of their leaders (discs of radius r fit at the limit when the
spacing is at least 2 r): the score of the ``spacing`` objective
(:mod:`leaderlab.selection._objectives`) and the constraint of ``feasible_rate``
(:mod:`leaderlab.selection._feasible`).
"""

import math

import numpy as np

from .._errors import LeaderlabError
from ..network._validation import check_leaders, check_network
from ..spectral._limit_state import limit_state

__all__ = ["limit_spacing", "limit_positions", "spacing_tie_tol", "positions_of"]


def positions_of(net, what):
    if net.positions is None:
        raise LeaderlabError(f"{what} needs a network with positions (the leaders' places, m); "
                             "this network has none")
    return net.positions


def limit_spacing(net, leaders):
    """The closest pair of the rendezvous limit's positions, leaders included, in metres.

    The followers' limit is ``limit_state(net, leaders, net.positions)`` (a leaderless follower
    component rests at its mean, as there); the leaders stay at their positions. ``inf`` when
    fewer than two agents.

    Parameters
    ----------
    net : Network
        A network with positions.
    leaders : sequence of int

    Returns
    -------
    float

    Examples
    --------
    >>> import numpy as np
    >>> from leaderlab import Network
    >>> w = np.array([[0, 1, 0], [1, 0, 1], [0, 1, 0]], dtype=float)
    >>> net = Network(w, positions=[[0.0, 0.0], [5.0, 5.0], [2.0, 0.0]])
    >>> round(limit_spacing(net, [0, 2]), 12)  # the middle agent's limit is (1, 0)
    1.0
    """
    from scipy.spatial import cKDTree

    net = check_network(net)
    leaders = check_leaders(leaders, net.n)
    pos = positions_of(net, "the spacing objective")
    if net.n < 2:
        return math.inf
    full = limit_positions(net, leaders)
    dist, _ = cKDTree(full).query(full, k=2)
    return float(dist[:, 1].min())


def limit_positions(net, leaders):
    """Every agent's rendezvous limit position, (n, 2): the leaders' own positions, the
    followers' limit state (``leaders`` a checked int64 array)."""
    full = np.array(net.positions, dtype=np.float64)
    if leaders.size < net.n:
        mask = np.ones(net.n, dtype=bool)
        mask[leaders] = False
        full[mask] = limit_state(net, leaders, net.positions)
    return full


def spacing_tie_tol(net):
    """Spacings of ``net`` closer than this tie: 1e-12 of the positions' extent (the limit solve's
    rounding is far below it on the networks studied here)."""
    pos = positions_of(net, "the spacing objective")
    extent = float(np.ptp(pos, axis=0).max()) if net.n else 0.0
    return 1e-12 * max(extent, 1e-300)
