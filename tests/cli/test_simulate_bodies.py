"""Every option of robots with bodies on ``leaderlab simulate`` (issue 21, item 7): each one
reaches the model (the JSON result equals the API's run with the same option, and differs from
the default run where the option changes the physics), and a bad value is one line, exit 2."""

import json

import numpy as np
import pytest

import leaderlab as ll
from leaderlab.cli import main

LEADERS = [0, 1, 4, 8, 10]  # feasible_rate's set on this network: the limit fits the bodies
STEPS = 6000


@pytest.fixture(scope="module")
def net_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("bodies") / "net.npz"
    ll.save_network(ll.random_geometric_network(12, side=1.0, radius=0.5, seed=1), path)
    return path


def cli(capsys, net_file, *options):
    argv = ["simulate", str(net_file), "--leaders", ",".join(map(str, LEADERS)), "--model", "physical",
            "--seed", "1", "--max-steps", str(STEPS), "--json"]
    for opt in options:
        argv += ["--option", opt]
    code = main(argv)
    out = capsys.readouterr()
    assert code == 0, out.err
    return json.loads(out.out)


def api(net_file, **options):
    return ll.simulate(ll.load_network(net_file), LEADERS, model="physical", seed=1, max_steps=STEPS, **options)


FIELDS = ("steps", "residual_error", "contacts", "min_distance", "leader_displacement", "max_speed")


def same(got, ref):
    for f in FIELDS:
        assert got[f] == getattr(ref, f), f
    assert got["settle_time"] == ("inf" if not np.isfinite(ref.settle_time) else ref.settle_time)


@pytest.fixture(scope="module")
def default(net_file):
    return api(net_file)


@pytest.mark.parametrize("option, value, differs", [
    # A box just around the swarm: walls the bodies run into.
    ("arena", [0.05, 0.05, 0.95, 0.95], "residual_error"),
    ("anchor_leaders", True, "leader_displacement"),
    ("settle_window", 0.25, "steps"),  # settled at 4.1 s either way; the run stops a window later
    # Shell friction: the push is along the line of centres, so the same numbers here may hold
    # (the docstring says so); the option must reach the model all the same (params).
    ("body_friction", 1.0, None),
    ("avoidance", "barrier", "contacts"),
])
def test_each_option_reaches_the_model(capsys, net_file, default, option, value, differs):
    text = json.dumps(value) if not isinstance(value, str) else value
    got = cli(capsys, net_file, f"{option}={text}")
    assert got["params"][option] == value
    ref = api(net_file, **{option: value})
    same(got, ref)
    if differs is not None:
        assert getattr(ref, differs) != getattr(default, differs)


def test_avoidance_parameters_and_several_options_together(capsys, net_file):
    got = cli(capsys, net_file, "avoidance=barrier", "avoidance_margin=0.02", "avoidance_range=0.3",
              "anchor_leaders=true")
    ref = api(net_file, avoidance="barrier", avoidance_margin=0.02, avoidance_range=0.3, anchor_leaders=True)
    same(got, ref)
    assert got["params"]["avoidance_margin"] == 0.02 and got["params"]["avoidance_range"] == 0.3


@pytest.mark.parametrize("option, words", [
    ("arena=[0, 0, 1]", "option arena"),
    ("anchor_leaders=maybe", "option anchor_leaders"),
    ("settle_window=-1", "option settle_window == -1"),
    ("body_friction=-0.5", "option body_friction == -0.5"),
    ("avoidance=reactive", "option avoidance == 'reactive'"),
    ("avoidance_range=-0.1", "option avoidance_range == -0.1"),
])
def test_bad_values_are_one_line_exit_2(capsys, net_file, option, words):
    code = main(["simulate", str(net_file), "--leaders", "0", "--model", "physical", "--option", option])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and words in err and "Traceback" not in err


def test_the_formation_task_on_the_command_line(capsys, net_file):
    """``--formation`` and ``--shift`` (issue 20's options, on every model): the task the JSON
    reports is the API's run with the same formation, and differs from rendezvous."""
    code = main(["simulate", str(net_file), "--leaders", ",".join(map(str, LEADERS)), "--model", "physical",
                 "--seed", "1", "--max-steps", str(STEPS), "--json", "--formation", "initial", "--shift=1,0",
                 "--option", "avoidance=barrier"])
    out = capsys.readouterr()
    assert code == 0, out.err
    got = json.loads(out.out)
    ref = api(net_file, formation="initial", shift=(1.0, 0.0), avoidance="barrier")
    same(got, ref)
    assert got["formation"]["shape"] == "initial" and got["formation"]["shift"] == [1.0, 0.0]
    assert ref.residual_error != api(net_file, avoidance="barrier").residual_error
