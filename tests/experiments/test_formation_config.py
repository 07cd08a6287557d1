"""The config key ``formation``: resolved, checked, hashed only when present, and a sweep's rows
equal to ``simulate``'s with the same formation."""

import numpy as np
import pytest

import leaderlab as ll
from leaderlab.cli import main
from leaderlab.experiments import load_config, preset, read_results, run_sweep
from leaderlab.experiments._config import config_hash, formation_arguments


def base(**extra):
    return {"name": "f", "seed": 3, "repetitions": 2, "ks": "1:2", "models": ["euler", "saturated"],
            "error": 1e-6, "max_steps": 100000, "network": {"generator": "random_geometric", "n": 12, "side": 3.0,
                                                            "radius": 1.5},
            "methods": {"kmeans": {}, "max_degree": {}}, **extra}


def test_formation_is_resolved_and_loads_as_itself():
    cfg = load_config(base(formation={"shape": "grid", "spacing": 0.3, "shift": [5, 0]}))
    assert cfg["formation"] == {"shape": "grid", "offsets": None, "spacing": 0.3, "shift": [5.0, 0.0],
                                "rotation": 0.0}
    assert load_config(cfg)["formation"] == cfg["formation"]
    assert formation_arguments(cfg) == {"formation": {"shape": "grid", "spacing": 0.3}, "shift": (5.0, 0.0),
                                        "rotation": 0.0}
    assert load_config(base(formation="initial"))["formation"]["shape"] == "initial"
    offsets = np.arange(24.0).reshape(12, 2).tolist()
    assert load_config(base(formation=offsets))["formation"]["offsets"] == offsets


def test_configs_without_formation_keep_their_hash():
    cfg = load_config(base())
    assert "formation" not in cfg and formation_arguments(cfg) == {}
    assert config_hash(cfg) != config_hash(load_config(base(formation="initial")))
    assert "formation" not in preset("paper-quick")


@pytest.mark.parametrize("value, message", [
    ("triangle", "formation == 'triangle'"),
    ([[0.0, 1.0]], r"offsets must have shape \(12, 2\)"),
    ({"shape": "initial", "offsets": [[0, 0]] * 12}, "exactly one of"),
    ({"shape": "grid", "spacing": 0}, "spacing"),
    ({"shape": "initial", "shift": [1, "a"]}, "shift"),
    ({"shape": "initial", "shift": [1, float("nan")]}, "shift"),
    ({"shape": "initial", "turn": 1}, "unknown key 'turn'"),
    (3, "must be a shape's name"),
])
def test_bad_formations_name_the_key(value, message):
    with pytest.raises(ll.LeaderlabError, match=message) as info:
        load_config(base(formation=value))
    assert "formation" in str(info.value) and "\n" not in str(info.value)


def test_run_refuses_a_bad_formation_with_exit_2(tmp_path, capsys):
    (tmp_path / "c.toml").write_text(
        'ks = "1:2"\nformation = "blob"\n[network]\ngenerator = "random_geometric"\nn = 12\n[methods.kmeans]\n')
    code = main(["run", str(tmp_path / "c.toml"), "--db", str(tmp_path / "r.sqlite")])
    err = capsys.readouterr().err
    assert code == 2 and "formation" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r.sqlite").exists()


def test_sweep_rows_are_simulates_with_the_formation(tmp_path):
    cfg = load_config(base(formation={"shape": "initial", "shift": [2.0, 1.0]}))
    run_sweep(cfg, tmp_path / "r.sqlite", executor="serial", quiet=True)
    rows = read_results(tmp_path / "r.sqlite")
    assert len(rows) == 2 * 2 * 2 * 2
    from leaderlab.experiments._tasks import task_network

    for _, row in rows.iterrows():
        net, _ = task_network(cfg, int(row["repetition"]), int(row["attempt"]))
        leaders = np.array(eval(row["leaders"]), dtype=np.int64)
        r = ll.simulate(net, leaders, model=row["model"], error=1e-6, max_steps=100000, formation="initial",
                        shift=(2.0, 1.0))
        assert (int(row["steps"]), bool(row["converged"])) == (r.steps, r.converged)
        plain = ll.simulate(net, leaders, model=row["model"], error=1e-6, max_steps=100000)
        assert r.rate == plain.rate  # the rate is the paper's: offsets change the limit, not L_FF
