"""Networks that follow the agents' positions: the proximity rule, each pair's one weight, and the
network a run will end in (predicted by iterating the static limit and relinking).

The rule (the paper's, applied at every relink instead of once): agents ``i`` and ``j`` are
linked when ``sqrt(dx**2 + dy**2) <= radius`` (the generator's own distance formula, so that the
links at the initial positions are exactly the paper network's edges); with ``hysteresis`` h > 0
a link that exists stays while the distance is at most ``radius + h``, and a new link forms only
within ``radius``.

Each pair has one weight for the whole run, so a link that returns has its old weight: the
initial network's weight for its edges, and for a pair that was never linked in it, a weight
drawn once from the paper's uniform ``(0, 50]`` by a counter-based generator keyed by the pair
and a 64-bit key, ``w = 50 (1 - u)``, ``u = (splitmix64(key + (i n + j + 1) * golden) >> 11)
2**-53`` for ``i < j`` (:func:`pair_weights`). The key is ``link_seed`` when given, else a
digest (BLAKE2b) of the initial network's weights and positions: the same network gives the
same weights to the same pairs whatever the leaders, the model or the trajectory, and weights
are never stored for pairs that do not link.
"""

import hashlib

import numpy as np
import scipy.sparse as sp
from scipy.spatial import cKDTree

from .._errors import LeaderlabError
from .._paper import WEIGHTS
from ..network._network import Network
from ..network._validation import check_leaders, check_network
from ._grounded_laplacian import followers_of, leaderless_mask
from ._limit_state import limit_state

__all__ = ["link_key", "pair_weights", "proximity_network", "relink", "predict_final_network",
           "FinalNetworkPrediction", "GOLDEN", "MIX1", "MIX2"]

GOLDEN = np.uint64(0x9E3779B97F4A7C15)
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
_HIGH = float(WEIGHTS[1])


def link_key(net, link_seed=None):
    """The 64-bit key of the weights of pairs ``net`` does not link: ``link_seed`` itself, or a
    BLAKE2b digest of the network's CSR weights and positions (see the module docstring)."""
    if link_seed is not None:
        return int(link_seed) & (2**64 - 1)
    w = net.weights
    h = hashlib.blake2b(digest_size=8)
    h.update(np.int64(net.n).tobytes())
    for a in (w.indptr.astype(np.int64), w.indices.astype(np.int64), w.data.astype(np.float64)):
        h.update(np.ascontiguousarray(a).tobytes())
    if net.positions is not None:
        h.update(np.ascontiguousarray(net.positions, dtype=np.float64).tobytes())
    return int.from_bytes(h.digest(), "little")


def pair_weights(key, n, i, j):
    """The drawn weights of the pairs ``(i, j)`` (arrays, ``i != j``; symmetric), in ``(0, 50]``.

    Examples
    --------
    >>> w = pair_weights(7, 10, [1, 4], [4, 1])
    >>> bool(w[0] == w[1] and 0 < w[0] <= 50)
    True
    """
    i = np.asarray(i, dtype=np.int64)
    j = np.asarray(j, dtype=np.int64)
    lo, hi = np.minimum(i, j).astype(np.uint64), np.maximum(i, j).astype(np.uint64)
    with np.errstate(over="ignore"):
        z = np.uint64(key) + (lo * np.uint64(n) + hi + np.uint64(1)) * GOLDEN
        z = (z ^ (z >> np.uint64(30))) * MIX1
        z = (z ^ (z >> np.uint64(27))) * MIX2
        z = z ^ (z >> np.uint64(31))
    u = (z >> np.uint64(11)).astype(np.float64) * 2.0**-53
    return _HIGH * (1.0 - u)


def _pairs_within(pos, reach):
    """Pairs ``i < j`` with ``sqrt(dx**2 + dy**2) <= reach``, sorted, and their distances."""
    if pos.shape[0] < 2:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    pairs = cKDTree(pos).query_pairs(reach * (1 + 1e-9) + 1e-12, output_type="ndarray")
    if pairs.size == 0:
        return np.zeros((0, 2), np.int64), np.zeros(0)
    pairs = np.sort(pairs, axis=1).astype(np.int64)
    d = pos[pairs[:, 0]] - pos[pairs[:, 1]]
    dist = np.sqrt(d[:, 0] ** 2 + d[:, 1] ** 2)
    keep = dist <= reach
    pairs, dist = pairs[keep], dist[keep]
    order = np.lexsort((pairs[:, 1], pairs[:, 0]))
    return pairs[order], dist[order]


def relink(positions, radius, *, hysteresis=0.0, previous=None):
    """The linked pairs ``(u, v)`` (``u < v``, sorted) at ``positions``: within ``radius``, or
    within ``radius + hysteresis`` for pairs in ``previous`` (a set of ``(u, v)`` tuples, or a
    Network whose edges are the previous links)."""
    pos = np.asarray(positions, dtype=np.float64)
    reach = radius + hysteresis if hysteresis > 0 else radius
    pairs, dist = _pairs_within(pos, reach)
    keep = dist <= radius
    if hysteresis > 0 and previous is not None:
        if isinstance(previous, Network):
            u, v, _ = previous.edges()
            previous = set(zip(u.tolist(), v.tolist()))
        was = np.array([(int(a), int(b)) in previous for a, b in pairs], dtype=bool)
        keep |= was
    pairs = pairs[keep]
    return pairs[:, 0].copy(), pairs[:, 1].copy()


def proximity_network(base, u, v, key, positions=None):
    """The Network of the links ``(u, v)`` (``u < v``), each with its one weight: ``base``'s
    weight where ``base`` links the pair, else :func:`pair_weights`."""
    n = base.n
    u = np.asarray(u, dtype=np.int64)
    v = np.asarray(v, dtype=np.int64)
    bw = base.weights
    w = pair_weights(key, n, u, v)
    if u.size:
        old = np.asarray(bw[u, v]).ravel()
        w = np.where(old > 0, old, w)
    full = sp.coo_array((np.concatenate([w, w]), (np.concatenate([u, v]), np.concatenate([v, u]))),
                        shape=(n, n))
    return Network(sp.csr_array(full), positions)


class FinalNetworkPrediction:
    """What :func:`predict_final_network` returns: ``network`` (the predicted final Network),
    ``limit`` (the full (n, 2) limit state on it), ``rounds`` (relinks done), ``settled``
    (True when relinking at the limit left the links unchanged; False: ``max_rounds`` reached
    or a cycle), ``rate`` (lambda_min of its L_FF; 0.0 when followers are cut off),
    ``lost`` (followers without a path to a leader in it)."""

    __slots__ = ("network", "limit", "rounds", "settled", "rate", "lost")

    def __init__(self, network, limit, rounds, settled, rate, lost):
        self.network, self.limit, self.rounds = network, limit, rounds
        self.settled, self.rate, self.lost = settled, rate, lost

    def to_dict(self):
        u, v, w = self.network.edges()
        return {"edges": [u.tolist(), v.tolist(), w.tolist()], "rounds": self.rounds,
                "settled": self.settled, "rate": self.rate, "lost": self.lost}


def predict_final_network(net, leaders, *, radius, hysteresis=0.0, link_seed=None, initial=None,
                          max_rounds=50):
    """The network a run with changing links is predicted to end in: the links at the initial
    positions, then repeatedly the links at that network's limit state (the static limit
    ``x_F* = -L_FF^{-1} L_FL x_L``; a leaderless component's limit is its mean), until relinking
    leaves them unchanged.

    The prediction ignores the path: links that form or break on the way to the limit, and so
    change where the followers go, are not seen (how often it is right is measured by the
    moving runs' ``prediction_right``).

    Parameters
    ----------
    net : Network
        The initial network (with positions); its weights are the pairs' weights.
    leaders : sequence of int
    radius, hysteresis, link_seed
        As the models' options (:mod:`leaderlab.dynamics._links`).
    initial : (n, 2) array_like, optional
        Initial positions (default: the network's).
    max_rounds : int
        Relinks at most; a prediction that has not settled by then is returned with
        ``settled=False``.

    Returns
    -------
    FinalNetworkPrediction

    Examples
    --------
    >>> from leaderlab import random_geometric_network
    >>> net = random_geometric_network(40, side=6.0, seed=3)
    >>> p = predict_final_network(net, [0, 1], radius=3.0)
    >>> p.settled, p.network.n
    (True, 40)
    """
    from ._convergence_rate import convergence_rate

    net = check_network(net)
    leaders = check_leaders(leaders, net.n)
    pos = np.asarray(net.positions if initial is None else initial, dtype=np.float64)
    if pos.shape != (net.n, 2):
        raise LeaderlabError(f"the positions must have shape ({net.n}, 2), got {pos.shape}")
    key = link_key(net, link_seed)
    u, v = relink(pos, radius)
    cur = proximity_network(net, u, v, key)
    seen = set()
    followers = followers_of(net.n, leaders)
    rounds = 0
    settled = False
    while rounds < max_rounds:
        lim = pos.copy()
        lim[followers] = limit_state(cur, leaders, pos)
        prev = set(zip(u.tolist(), v.tolist()))
        u2, v2 = relink(lim, radius, hysteresis=hysteresis, previous=prev)
        rounds += 1
        if u2.size == u.size and np.array_equal(u2, u) and np.array_equal(v2, v):
            settled = True
            break
        sig = (u2.tobytes(), v2.tobytes())
        if sig in seen:
            break
        seen.add(sig)
        u, v = u2, v2
        cur = proximity_network(net, u, v, key)
    lim = pos.copy()
    lim[followers] = limit_state(cur, leaders, pos)
    lost = int(leaderless_mask(cur, leaders, followers).sum())
    rate = 0.0 if lost else float(convergence_rate(cur, leaders))
    return FinalNetworkPrediction(cur, lim, rounds, settled, rate, lost)
