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
