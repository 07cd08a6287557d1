"""Non-finite states and physically impossible set-ups are statuses of their own (issue 27),
never ``converged = True``."""

import functools
import math

import numpy as np
import pytest

import leaderlab as ll
from leaderlab._declare import IMPOSSIBLE, NONFINITE


@pytest.fixture(scope="module")
def net():
    return ll.random_geometric_network(100, seed=1)


def test_an_arena_that_cannot_hold_the_robots_is_impossible(net):
    # 100 e-puck2 bodies (radius 37 mm) in an 8 x 8 cm arena: 0.43 m^2 of discs in 0.0064 m^2.
    pts = np.random.default_rng(0).uniform(0, 0.08, (100, 2))
    crowded = ll.Network(net.weights, positions=pts)
    r = ll.simulate(crowded, [0, 5], model="physical", arena=(0, 0, 0.08, 0.08), max_steps=500, seed=1)
    assert r.status == IMPOSSIBLE and not r.converged and r.time == math.inf and r.steps == 0
    assert "cannot hold 100 bodies" in r.reason
    # Capacity by the densest packing: 100 discs of radius 37 mm need 100 pi r^2 / (pi / sqrt 12).
    need = 100 * math.pi * 0.037**2 / (math.pi / math.sqrt(12))
    assert f"{need:.3g}" in r.reason


def test_bodies_that_cannot_be_separated_are_impossible(net):
    from leaderlab.dynamics._physical import impossible_start

    # Two leaders on one point cannot both stay put: the separation leaves their overlap.
    centres = np.zeros((3, 2))
    assert impossible_start(centres, 0.037, None).startswith("the bodies still overlap by 0.074 m")
    apart = np.array([[0.0, 0.0], [0.1, 0.0], [0.2, 0.0]])
    assert impossible_start(apart, 0.037, None) is None
    assert impossible_start(apart, 0.037, (0.0, 0.0, 0.25, 0.25)) is None


def test_the_paper_set_up_is_possible(net):
    r = ll.simulate(net, [0, 5, 9], model="physical", max_steps=300, seed=1)
    assert r.status != IMPOSSIBLE


def test_non_finite_states_are_their_own_status(net, monkeypatch):
    from leaderlab.dynamics import _euler

    real = _euler.run

    # run's signature kept (functools.wraps): the registry checks the declared OPTIONS against it,
    # and this test must not depend on another test having cached that check first.
    @functools.wraps(real)
    def nan_run(problem, **options):
        # a model whose run ends with NaN states and says it converged
        out = real(problem, **options)
        validate_only = options.get("validate_only", False)
        if validate_only:
            return out
        out["final_state"] = np.full_like(out["final_state"], np.nan)
        return out

    monkeypatch.setattr(_euler, "run", nan_run)
    r = ll.simulate(ll.path_network(5), [0], model="euler", initial=np.arange(5.0))
    assert r.status == NONFINITE and not r.converged and r.time == math.inf
    assert "non-finite" in r.reason and "5 of 5" in r.reason
