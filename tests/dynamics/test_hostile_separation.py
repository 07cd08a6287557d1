"""The initial separation of overlapping bodies (issue 27) finds pairs in a hash grid: it moves
every disc exactly as the plain double loop over pairs does (bit for bit), in about n log n
per round instead of n^2 (2,000 robots on one point took 90 s)."""

import numba
import numpy as np
import pytest

from leaderlab.dynamics._physical._loop import separate


@numba.njit
def plain_separate(c, movable, radius, arena, has_arena, max_rounds):
    # The double loop over pairs that separate() replaced, as it was.
    n = c.shape[0]
    lim = 2.0 * radius + 1e-9
    for rnd in range(max_rounds):
        moved = False
        for i in range(n):
            for j in range(i + 1, n):
                dx = c[j, 0] - c[i, 0]
                dy = c[j, 1] - c[i, 1]
                d = np.sqrt(dx * dx + dy * dy)
                if d >= lim:
                    continue
                if d == 0.0:
                    dx, dy, d = 1.0, 0.0, 1.0
                    d0 = 0.0
                else:
                    d0 = d
                gap = lim - d0 + 1e-9
                wi = 1.0 if movable[i] else 0.0
                wj = 1.0 if movable[j] else 0.0
                if wi + wj == 0.0:
                    wi = wj = 1.0
                ux = dx / d
                uy = dy / d
                c[i, 0] -= ux * gap * wi / (wi + wj)
                c[i, 1] -= uy * gap * wi / (wi + wj)
                c[j, 0] += ux * gap * wj / (wi + wj)
                c[j, 1] += uy * gap * wj / (wi + wj)
                moved = True
        if has_arena:
            for i in range(n):
                for k in range(2):
                    lo = arena[k] + radius
                    hi = arena[k + 2] - radius
                    if c[i, k] < lo:
                        c[i, k] = lo
                        moved = True
                    elif c[i, k] > hi:
                        c[i, k] = hi
                        moved = True
        if not moved:
            return rnd
    return max_rounds + 1


CASES = [
    ("paper network", 100, 10.0, None, 0.037),
    ("crowd", 150, 1.0, None, 0.037),
    ("one point", 120, 0.0, None, 0.037),
    ("crowd in an arena", 80, 0.5, (0.0, 0.0, 1.5, 1.5), 0.037),
    ("large bodies", 60, 10.0, None, 2.0),
    ("far from the origin", 50, 1.0, None, 0.037),
]


@pytest.mark.parametrize("name, n, side, arena, radius", CASES, ids=[c[0] for c in CASES])
def test_separation_equals_the_double_loop(name, n, side, arena, radius):
    rng = np.random.default_rng(n)
    c = rng.uniform(0, side, (n, 2))
    if name == "far from the origin":
        c += 1e7
    movable = rng.uniform(size=n) > 0.1
    box = np.asarray(arena if arena is not None else (0.0, 0.0, 0.0, 0.0), dtype=np.float64)
    a, b = c.copy(), c.copy()
    ra = separate(a, movable, radius, box, arena is not None, 10_000)
    rb = plain_separate(b, movable, radius, box, arena is not None, 10_000)
    assert ra == rb and np.array_equal(a, b)  # bit for bit
    if ra <= 10_000 and n > 1:
        from scipy.spatial.distance import pdist

        assert pdist(a).min() >= 2 * radius


@pytest.mark.slow
def test_a_crowd_on_one_point_separates_as_the_double_loop():
    # 600 discs on one point: the rounds run out (10,000) with either, at the same positions.
    n = 600
    movable = np.ones(n, dtype=np.bool_)
    a, b = np.zeros((n, 2)), np.zeros((n, 2))
    ra = separate(a, movable, 0.037, np.zeros(4), False, 10_000)
    rb = plain_separate(b, movable, 0.037, np.zeros(4), False, 10_000)
    assert ra == rb and np.array_equal(a, b)


# -- crowds (issue 27: 2,000 robots on one point were 'impossible') -----------------------------------

from leaderlab.dynamics._physical import OFFSET  # noqa: E402
from leaderlab.dynamics._physical._loop import CROWD, spread_crowds  # noqa: E402


@pytest.mark.parametrize("name, n, side, arena, radius", CASES, ids=[c[0] for c in CASES])
def test_only_a_crowd_that_cannot_separate_is_spread(name, n, side, arena, radius):
    # Five of the six cases have no crowd: their runs separate exactly as above (spread_crowds
    # moves nothing). The sixth, 120 on one point, is one: separate() alone runs out of rounds.
    rng = np.random.default_rng(n)
    c = rng.uniform(0, side, (n, 2)) + (1e7 if name == "far from the origin" else 0.0)
    before = c.copy()
    movable = rng.uniform(size=n) > 0.1
    placed = spread_crowds(c, movable, radius)
    if name != "one point":
        assert placed == 0 and np.array_equal(c, before)
        return
    assert placed == n
    assert separate(before, movable, radius, np.zeros(4), False, 10_000) == 10_001
    assert separate(c, movable, radius, np.zeros(4), False, 10_000) == 0


@pytest.mark.parametrize("n, headings", [(2000, False), (3000, False), (2000, True), (3000, True)])
def test_a_crowd_on_one_point_spreads_on_a_spiral(n, headings):
    from scipy.spatial import cKDTree

    radius = 0.037
    rng = np.random.default_rng(n)
    c = np.full((n, 2), 3.0)
    if headings:  # one point for every robot, the bodies' centres OFFSET behind it
        th = rng.uniform(-np.pi, np.pi, n)
        c -= OFFSET * np.stack([np.cos(th), np.sin(th)], axis=1)
    start = c.copy()
    movable = np.ones(n, dtype=np.bool_)
    movable[[7, 11]] = False  # two leaders: the first stays, the other goes next to it
    placed = spread_crowds(c, movable, radius)
    rounds = separate(c, movable, radius, np.zeros(4), False, 10_000)
    # the spiral leaves the separation no overlapping pair: its first round finds none (the work
    # is the sort and one round of the hash grid, not 10,000 rounds of n^2 / 2 pairs)
    assert placed == n and rounds == 0
    d = cKDTree(c).query(c, k=2)[0][:, 1]
    assert d.min() >= 2 * radius  # no overlap at all (0.5 mm allowed)
    assert np.array_equal(c[7], start[7])
    # within 30% of the radius of the densest packing of n discs about the leader
    hexagonal = 2 * radius * np.sqrt(n * np.sqrt(3) / 2 / np.pi)
    assert np.linalg.norm(c - start[7], axis=1).max() <= 1.3 * hexagonal


def test_a_crowd_moves_and_its_neighbours_do_not():
    rng = np.random.default_rng(5)
    crowd = 0.01 * rng.uniform(size=(CROWD + 1, 2))  # one cell, one more than CROWD
    others = rng.uniform(2.0, 9.0, (30, 2))
    c = np.vstack([crowd, others])
    before = c.copy()
    movable = np.ones(len(c), dtype=np.bool_)
    assert spread_crowds(c, movable, 0.037) == CROWD + 1
    assert np.array_equal(c[CROWD + 1:], before[CROWD + 1:])
    # the body nearest the centroid goes to the centroid, the others around it
    centroid = crowd.mean(axis=0)
    first = np.argmin(np.hypot(*(crowd - centroid).T))
    assert np.allclose(c[first], centroid, rtol=0, atol=1e-15)
    one_less = np.vstack([crowd[:CROWD], others])
    assert spread_crowds(one_less.copy(), movable[:-1], 0.037) == 0


# 100 on one point with random headings still separate by pushing: no crowd; 150 are one. The
# too small arena costs the separation's 10,000 rounds (about 1 s per 30 robots here): 300 are slow.
@pytest.mark.parametrize("n", [150, pytest.param(300, marks=pytest.mark.slow)])
def test_a_crowd_on_one_point_runs_and_a_too_small_arena_stays_impossible(n):
    import leaderlab as ll

    net = ll.random_geometric_network(n, side=1.0, radius=0.3, seed=4)
    r = ll.simulate(net, [0], model="physical", initial=np.full((n, 2), 0.5), max_steps=0, seed=1)
    # spread: the limit of n robots on one point cannot hold bodies (infeasible), but the
    # start can (not impossible); the leader stays
    assert r.status == "infeasible" and r.info["crowd_at_start"] == n
    assert r.info["separation_rounds"] == 0 and r.info["max_overlap"] == 0.0
    assert r.info["initial_shift"] > 0.5 and r.info["leaders_moved_at_start"] is False
    small = ll.simulate(net, [0], model="physical", initial=np.full((n, 2), 0.5), max_steps=0, seed=1,
                        arena=[0.3, 0.3, 0.7, 0.7])
    assert small.status == "impossible" and f"cannot hold {n} bodies" in small.reason
    fits = ll.simulate(net, [0], model="physical", initial=np.full((n, 2), 1.5), max_steps=0, seed=1,
                       arena=[0.0, 0.0, 3.0, 3.0])
    assert fits.status == "infeasible" and fits.info["crowd_at_start"] == n
