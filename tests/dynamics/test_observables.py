"""Declared observables and status codes: every model's declaration read without running it,
every run's observables checked against it, a status on every result (each early exit's too),
the result's small core and the former fields, and ``leaderlab simulate`` printing them."""

import json
import pickle
import sys
import types

import numpy as np
import pytest

import leaderlab as ll
from leaderlab import LeaderlabError
from leaderlab._declare import STATUSES, Observable
from leaderlab.dynamics._registry import (BUILTIN_MODELS, MODEL_MODULES, RESERVED_NAMES, check_observables,
                                          model_observables)
from leaderlab.dynamics._result import FORMER_FIELDS, SimulationResult

BODIES = ("feasible", "settle_time", "residual_error", "contacts", "min_distance", "leader_displacement")
LINKS = ("link_changes", "rate_min", "rate_final", "cutoff_time", "cutoff_count", "lost_followers",
         "last_change_time", "prediction_right")  # changing links (issue 23)
MOTION = ("lag_max", "lag_mean", "tracking_time", "tracking_error")  # leaders that move (issue 22)
DECLARED = {"physical": BODIES, "epuck2": (), "double_integrator": ("lambda_min", "critical_lambda_min") + MOTION,
            "euler": MOTION + LINKS, "saturated": MOTION + LINKS}


@pytest.mark.parametrize("model", BUILTIN_MODELS)
def test_every_run_has_a_status_and_exactly_its_models_observables(model):
    declared = model_observables(model)
    assert all(isinstance(o, Observable) for o in declared)
    assert [o.name for o in declared] == list(DECLARED.get(model, MOTION))
    net = ll.random_geometric_network(12, side=3.0, radius=1.5, seed=4)
    for kw in ({"error": 1e-4}, {"max_steps": 3}):
        r = ll.simulate(net, [0, 5], model=model, seed=1, **kw)
        assert r.status in STATUSES and (r.status == "converged") == r.converged
        assert list(r.observables) == [o.name for o in declared]
        if not r.converged:
            assert r.status in ("max_steps", "infeasible", "settled") and r.reason
    settle = [o for o in declared if o.time]
    assert [o.name for o in settle] == (["settle_time"] if model == "physical" else [] if model == "epuck2"
                                        else ["tracking_time"])


def test_each_early_exit_has_its_status():
    net = ll.random_geometric_network(20, seed=1)
    two = ll.Network(np.array([[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]], dtype=float),
                     positions=np.arange(8.0).reshape(4, 2))
    for model in BUILTIN_MODELS:
        r = ll.simulate(two, [0], model=model)
        assert r.status == "leaderless" and r.rate == 0.0 and set(r.observables) == {o.name for o in
                                                                                    model_observables(model)}
        assert all(v is None for v in r.observables.values())
        r = ll.simulate(net, [0, 1], model=model, initial=np.full((20, 2), 1e300), max_steps=10)
        assert r.status == "overflow" and "too large" in r.reason
    lam_max = np.linalg.eigvalsh(ll.grounded_laplacian(net, [0])[0].toarray())[-1]
    r = ll.simulate(net, [0], model="euler", dt=2.5 / lam_max)
    assert r.status == "diverged" and "unstable" in r.reason
    r = ll.simulate(net, [0], model="continuous", max_steps=1)
    assert r.status == "max_steps" and "horizon" in r.reason
    assert ll.simulate(net, [0], model="euler", max_steps=5).status == "max_steps"


def test_the_result_core_its_status_and_the_former_fields():
    net = ll.random_geometric_network(20, seed=5)
    a = ll.simulate(net, [1, 4], model="physical", seed=7, max_steps=3000)
    assert a.settle_time == a.observables["settle_time"] and a.contacts == a.observables["contacts"]
    assert type(a.feasible) is bool and type(a.contacts) is int
    d = a.to_dict()
    json.dumps(d, default=str)
    assert d["status"] == a.status and d["observables"] == a.observables
    assert all(d[k] == a.observables[k] for k in BODIES)
    b = pickle.loads(pickle.dumps(a))
    assert b.observables == a.observables and b.status == a.status and b.min_distance == a.min_distance
    e = ll.simulate(net, [1, 4], model="euler")
    assert e.observables == dict.fromkeys(MOTION + LINKS) and all(getattr(e, k) is None for k in FORMER_FIELDS)
    assert all(e.to_dict()[k] is None for k in FORMER_FIELDS)
    with pytest.raises(AttributeError, match="no attribute 'bogus'"):
        e.bogus  # noqa: B018
    fields = dict(converged=True, time=1.0, steps=1, rate=1.0, limit_state=np.zeros((2, 2)),
                  final_state=np.zeros((2, 2)), max_speed=0.0, reason=None, model="euler", params={},
                  leaders=np.array([0]))
    with pytest.raises(TypeError, match="contradicts"):
        SimulationResult(status="max_steps", **fields)
    with pytest.raises(TypeError, match="unknown status"):
        SimulationResult(status="done", **fields)
    assert "max_steps" in repr(ll.simulate(net, [1], model="saturated", max_steps=2))


@pytest.fixture
def fake_model(monkeypatch):
    """A model module of our own making, registered under 'fake' for one test."""
    mod = types.ModuleType("leaderlab_test_fake_model")
    mod.OBSERVABLES = (Observable("width", "m", "lower", "a width"), Observable("hits", "", "none", "a count",
                                                                                  kind="int"))
    mod.returned = {"width": 0.5, "hits": 3.0}

    def run(problem, *, seed=None, validate_only=False):
        if validate_only:
            return {}
        return dict(converged=True, time=0.0, steps=0, rate=1.0, final_state=problem.x0.copy(),
                    max_speed=0.0, status="converged", reason=None, params={}, observables=mod.returned)

    mod.run = run
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    monkeypatch.setitem(MODEL_MODULES, "fake", mod.__name__)
    return mod


def test_a_run_is_checked_against_its_declaration(fake_model):
    net = ll.path_network(4)
    r = ll.simulate(net, [0], model="fake", initial=np.arange(4.0))
    assert r.observables == {"width": 0.5, "hits": 3} and type(r.hits) is int
    fake_model.returned = {"width": 0.5}
    with pytest.raises(LeaderlabError, match=r"missing: hits; undeclared: none"):
        ll.simulate(net, [0], model="fake", initial=np.arange(4.0))
    fake_model.returned = {"width": 0.5, "hits": 1, "depth": 2.0}
    with pytest.raises(LeaderlabError, match=r"undeclared: depth"):
        ll.simulate(net, [0], model="fake", initial=np.arange(4.0))
    assert check_observables("fake", {"width": None, "hits": None}) == {"width": None, "hits": None}


@pytest.mark.parametrize("declared, words", [
    ((Observable("rate", "1/s", "higher", "clashes with the core"),), "name of a field"),
    ((Observable("k", "", "none", "clashes with a row column"),), "name of a field"),
    ((Observable("w", "m", "lower", "a"), Observable("w", "m", "lower", "b")), "declared twice"),
    (("width",), "must hold Observable declarations"),
])
def test_bad_declarations_are_refused(monkeypatch, declared, words):
    mod = types.ModuleType(f"leaderlab_test_bad_{abs(hash(words))}")
    mod.OBSERVABLES = declared
    mod.run = lambda problem, **kw: {}
    monkeypatch.setitem(sys.modules, mod.__name__, mod)
    monkeypatch.setitem(MODEL_MODULES, "bad", mod.__name__)
    assert {"rate", "k", "network_seed", "status"} <= RESERVED_NAMES
    with pytest.raises(LeaderlabError, match=words):
        model_observables("bad")


def test_cli_simulate_prints_the_status_and_the_declared_observables(tmp_path, capsys):
    from leaderlab.cli import main

    ll.save_network(ll.random_geometric_network(20, seed=5), tmp_path / "n.npz")
    argv = ["simulate", str(tmp_path / "n.npz"), "--leaders", "1,4", "--seed", "7", "--max-steps", "3000"]
    assert main(argv + ["--model", "physical", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    api = ll.simulate(ll.load_network(tmp_path / "n.npz"), [1, 4], model="physical", seed=7, max_steps=3000)
    assert got["status"] == api.status
    for name in BODIES:
        want = api.observables[name]
        assert got[name] == ("inf" if want == np.inf else want), name
    assert main(argv + ["--model", "physical"]) == 0
    text = capsys.readouterr().out
    assert f"status     {api.status}" in text and "measured by physical:" in text
    for obs in model_observables("physical"):
        assert obs.name in text and obs.description in text
    assert main(argv + ["--model", "euler"]) == 0
    text = capsys.readouterr().out
    assert "status     max_steps" in text and "measured by" not in text
