"""Crowds below 64 bodies a cell (issue 27, bounded work: the initial separation). Piles on a
few nearby points, each of fewer than ``CROWD`` bodies, and wide regions packed past the densest
packing were left to pushing pairs apart, whose rounds grow with the pile's size squared and
the region's area: 3 piles of 42 ran out of its 10,000 rounds with overlaps left (a run reported
impossible), 1,500 bodies at 60 a cell took 15 s. Such crowds are now found by windows of cells
(``CROWD_WINDOWS``) and go onto the spiral; sparse set-ups move exactly as before."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

import leaderlab as ll
from leaderlab.dynamics._physical._loop import CROWD, CROWD_WINDOWS, separate, spread_crowds

R = 0.037
SIZE = 2 * R + 1e-9
NO_ARENA = np.zeros(4)


def piles(per, k, gap=1):
    """``k`` points ``gap`` cells apart on a square, ``per`` centres on each."""
    side = int(np.ceil(np.sqrt(k)))
    spots = [(np.array([a, b]) * gap + 0.5) * SIZE for a in range(side) for b in range(side)][:k]
    return np.concatenate([np.tile(s, (per, 1)) for s in spots])


def closest(c):
    return cKDTree(c).query(c, k=2)[0][:, 1].min()


@pytest.mark.parametrize("per, k, gap", [(42, 3, 1), (64, 4, 1), (32, 8, 1), (42, 3, 3), (63, 2, 1)])
def test_piles_below_a_crowd_a_cell_are_spread(per, k, gap):
    c = piles(per, k, gap)
    movable = np.ones(len(c), dtype=np.bool_)
    movable[0] = False  # a leader: the spiral's centre, it stays
    start = c.copy()
    assert per <= CROWD  # no cell is a crowd by itself
    assert spread_crowds(c, movable, R) == len(c)
    assert separate(c, movable, R, NO_ARENA, False, 10_000) == 0
    assert closest(c) >= 2 * R and np.array_equal(c[0], start[0])


def test_pushing_alone_runs_out_of_rounds_on_three_piles():
    # what the fallback did: 10,000 rounds (1 s) and overlaps left
    c = piles(42, 3)
    assert separate(c, np.ones(len(c), dtype=np.bool_), R, NO_ARENA, False, 10_000) == 10_001
    assert closest(c) < 2 * R


def test_a_wide_packed_region_is_spread_at_once():
    rng = np.random.default_rng(0)
    side = 40  # 2 centres a cell on 40 x 40 cells: 1.7 times the densest packing
    c = np.concatenate([(np.array([a, b]) + rng.uniform(0.01, 0.99, (2, 2))) * SIZE
                        for a in range(side) for b in range(side)])
    n = len(c)
    centroid = c.mean(axis=0)
    movable = np.ones(n, dtype=np.bool_)
    assert spread_crowds(c, movable, R) == n
    assert separate(c, movable, R, NO_ARENA, False, 10_000) == 0 and closest(c) >= 2 * R
    # a disc about the centroid within 30% of the densest packing's radius for n bodies
    hexagonal = 2 * R * np.sqrt(n * np.sqrt(3) / 2 / np.pi)
    assert np.hypot(*(c - centroid).T).max() <= 1.3 * hexagonal


@pytest.mark.parametrize("seed", range(40))
def test_sparse_set_ups_are_left_as_they_are(seed):
    # paper-like networks (100 robots in 10 x 10 m), and 1,200 bodies at half the densest
    # packing: no crowd, nothing moves (their separation is the pushing of before, bit for bit)
    rng = np.random.default_rng(seed)
    for c in (rng.uniform(0, 10, (100, 2)), rng.uniform(0, 3.37, (1200, 2))):
        before = c.copy()
        assert spread_crowds(c, np.ones(len(c), dtype=np.bool_), R) == 0
        assert np.array_equal(c, before)


def test_the_windows_thresholds_are_what_the_docstring_says():
    assert CROWD_WINDOWS == ((CROWD, 2.0), (2 * CROWD, 0.8))


def test_a_run_from_three_piles_starts_apart_instead_of_impossible():
    c = piles(42, 3)
    net = ll.random_geometric_network(len(c), side=1.0, radius=0.3, seed=4)
    r = ll.simulate(net, [0], model="physical", initial=c, max_steps=0, seed=1)
    # the limit of 126 robots on three points cannot hold bodies (infeasible), the start can
    assert r.status != "impossible" and r.info["crowd_at_start"] == len(c)
    assert r.info["separation_rounds"] == 0 and r.info["max_overlap"] == 0.0
