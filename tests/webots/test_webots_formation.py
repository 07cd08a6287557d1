"""The Webots export of a formation task (``export_webots(..., formation=, shift=)`` and
``leaderlab webots export --formation``), run on the double of Webots' controller API."""

import json

import _webots_double
import numpy as np
import pytest

import leaderlab as ll
from leaderlab.cli import main
from leaderlab.dynamics._formation import formation_limit
from leaderlab.dynamics._physical import RADIUS

pytestmark = pytest.mark.filterwarnings("ignore::leaderlab.webots._export.WebotsWarning")

MODEL = {"wheels": "epuck2", "saturated": "saturated"}
SHIFT = (3.0, 0.5)


@pytest.fixture(scope="module")
def scene():
    """Eight agents over 2 x 2 m and two k-means leaders: with the formation translated by
    (3, 0.5) m, the followers' paths never bring two bodies within two radii (checked below)."""
    net = ll.random_geometric_network(8, side=2.0, radius=1.2, seed=15)
    return net, ll.select_leaders(net, 2, "kmeans", seed=1)


@pytest.mark.parametrize("mode", ["wheels", "saturated"])
def test_a_reachable_formation_runs_to_convergence_without_touching(tmp_path, scene, mode):
    net, leaders = scene
    project = ll.export_webots(net, leaders, tmp_path / "p", mode=mode, seed=1, formation="initial",
                               shift=SHIFT)
    sc = project.scenario
    # The goal is the (spread) initial layout translated, and it is the scenario's limit.
    task = ll.dynamics._formation.formation_task(net.positions, leaders, "initial", shift=SHIFT)
    followers = np.setdiff1d(np.arange(net.n), leaders)
    np.testing.assert_allclose(sc["limit_state"], task.goal[followers], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(sc["positions"], task.initial)
    assert np.allclose(formation_limit(net, leaders, task.initial, task.offsets), sc["limit_state"],
                       rtol=0, atol=1e-12)
    assert sc["formation"]["feasible"] and project.feasible
    assert all(len(sc["rows"][str(i)]["bias"]) == 2 for i in followers)
    world = _webots_double.World(project.path, check_bodies=True)
    result = world.run_lockstep()
    assert world.warnings == []
    assert result["converged"] and max(result["error"]) <= 5e-10
    assert world.overlap_steps == [] and world.min_body_distance > 2 * RADIUS
    assert result["steps"] == project.predicted[MODEL[mode]]["steps"]
    points = np.array(world.controlled_points(sc["robot"]["point_offset"]))
    np.testing.assert_allclose(points[followers], task.goal[followers], rtol=0, atol=1e-9)


def test_the_rendezvous_of_the_same_scene_is_unreachable(tmp_path, scene):
    # Why the formation is needed: the same leaders' rendezvous puts bodies on top of each other.
    net, leaders = scene
    with pytest.raises(ll.LeaderlabError, match="unreachable with bodies"):
        ll.export_webots(net, leaders, tmp_path / "p", mode="wheels", seed=1)


def test_cli_exports_the_formation(tmp_path, scene, capsys):
    net, leaders = scene
    ll.save_network(net, tmp_path / "net.npz")
    code = main(["webots", "export", str(tmp_path / "net.npz"), "--leaders", ",".join(map(str, leaders)),
                 "--seed", "1", "--formation", "initial", "--shift=3,0.5", "-o", str(tmp_path / "w")])
    assert code == 0
    sc = json.loads((tmp_path / "w" / "scenario.json").read_text())
    assert sc["formation"]["shift"] == [3.0, 0.5] and sc["formation"]["shape"] == "initial"


@pytest.mark.parametrize("args, message", [
    (["--formation", "blob"], "--formation == 'blob'"),
    (["--formation", "initial", "--shift", "1"], "--shift == '1'"),
    (["--shift=1,2"], "need --formation"),
])
def test_cli_bad_formation_is_one_line_exit_2(tmp_path, scene, capsys, args, message):
    net, _ = scene
    ll.save_network(net, tmp_path / "net.npz")
    code = main(["webots", "export", str(tmp_path / "net.npz"), "--leaders", "0", *args,
                 "-o", str(tmp_path / "w")])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "w").exists()
