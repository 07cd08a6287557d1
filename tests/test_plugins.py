"""Methods, models and objectives from other packages, through entry points (leaderlab._plugins).

The loader on made-up entry points: read on first use, never at import; a clash with a built-in
name or another package's, and a package that fails to load, are one-line errors naming the
entry point, raised again on every later use. Then a real package outside the repository
(tests/data/leaderlab-toy: a model with an observable of its own, a method, an objective),
installed into a temporary environment, in a sweep with two worker processes, the database,
``leaderlab export``, ``leaderlab simulate`` and the report, with no change to leaderlab.
"""

import json
import math
import os
import subprocess
import sys
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import leaderlab as ll
import leaderlab._plugins as plugins
from leaderlab import LeaderlabError
from leaderlab._plugins import EntryPointLoader, PluginRegistry

TOY = Path(__file__).parent / "data" / "leaderlab-toy"


# -- the loader -----------------------------------------------------------------------------------
def _registry(monkeypatch, eps, builtin=("max_degree",)):
    """A fresh registry with ``builtin`` entries whose group holds ``eps``; ``added`` records
    what its add function was given."""
    added = []
    monkeypatch.setattr(plugins, "entry_points", lambda group: tuple(eps) if group == "test.group" else ())
    reg = PluginRegistry()
    dict.update(reg, dict.fromkeys(builtin, "built-in"))

    def add(ep):
        obj = ep.load()
        added.append(ep.name)
        dict.__setitem__(reg, ep.name, obj)

    reg.bind(EntryPointLoader("test.group", "method", builtin=lambda: builtin, add=add))
    return reg, added


def test_entry_points_are_read_on_first_use_not_before(monkeypatch):
    ep = EntryPoint("mine", "json:dumps", "test.group")
    reg, added = _registry(monkeypatch, [ep])
    assert added == []  # made, bound: nothing read yet
    assert "mine" in reg and reg["mine"] is json.dumps and added == ["mine"]
    assert list(reg) == ["max_degree", "mine"] and len(reg) == 2
    assert reg.get("mine") is json.dumps and added == ["mine"]  # read once


@pytest.mark.parametrize("eps, words", [
    ([EntryPoint("max_degree", "json:dumps", "test.group")],
     ["entry point max_degree = 'json:dumps'", "clashes with the built-in method 'max_degree'"]),
    ([EntryPoint("twice", "json:dumps", "test.group"), EntryPoint("twice", "json:loads", "test.group")],
     ["two packages add the method 'twice'"]),
    ([EntryPoint("broken", "no_such_package_here.mod:f", "test.group")],
     ["cannot load the method 'broken'", "ModuleNotFoundError", "no_such_package_here"]),
    ([EntryPoint("missing", "json:no_such_function", "test.group")],
     ["cannot load the method 'missing'", "AttributeError"]),
])
def test_a_clash_or_a_failed_load_is_one_line_at_every_use(monkeypatch, eps, words):
    reg, _ = _registry(monkeypatch, eps)
    for _ in range(2):  # raised again, not forgotten after the first time
        with pytest.raises(LeaderlabError) as info:
            "anything" in reg  # noqa: B015
        text = str(info.value)
        assert "\n" not in text and all(w in text for w in words), text


def test_the_real_registries_read_their_groups(monkeypatch):
    # The groups each registry reads, and a model's entry point: recorded by import path, the
    # package's existence checked, nothing imported.
    from leaderlab.dynamics import _registry as models

    assert plugins.GROUPS == {"methods": "leaderlab.methods", "models": "leaderlab.models",
                              "objectives": "leaderlab.objectives"}
    for reg in (models.MODEL_MODULES, ll.METHODS, ll.METHOD_INFO):
        assert isinstance(reg, PluginRegistry)
    with pytest.raises(ModuleNotFoundError, match="no_such_package_here"):
        models._add_entry_point(EntryPoint("x", "no_such_package_here.model", "leaderlab.models"))
    with pytest.raises(LeaderlabError, match="names a module"):
        models._add_entry_point(EntryPoint("x", "json:dumps", "leaderlab.models"))
    from leaderlab.selection import _registry as methods

    with pytest.raises(LeaderlabError, match=r"not registered as the method 'dumps'.*register_method"):
        methods._add_entry_point(EntryPoint("dumps", "json:dumps", "leaderlab.methods"))


# -- a package outside the repository, installed into a temporary environment ------------------------
def _toy_environment(where):
    """A virtual environment that sees this one's packages (leaderlab included, not
    reinstalled) and has leaderlab-toy installed into it by pip. Returns its python."""
    import site
    import venv

    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(where)
    python = where / "bin" / "python"
    own = subprocess.run([str(python), "-c", "import site; print(site.getsitepackages()[0])"],
                         capture_output=True, text=True, check=True).stdout.strip()
    # This environment's site directories, with their .pth files (leaderlab's editable install).
    lines = [f"import site; site.addsitedir({d!r})" for d in site.getsitepackages()]
    Path(own, "leaderlab-parent.pth").write_text("\n".join(lines) + "\n")
    out = subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-build-isolation",
                          "--no-index", "--quiet", str(TOY)], capture_output=True, text=True,
                         cwd=where)
    assert out.returncode == 0, out.stdout + out.stderr
    return python


def _spread(net, leaders):
    # The toy objective computed here, apart from the package: mean follower-to-nearest-leader distance.
    pos = net.positions
    f = [i for i in range(net.n) if i not in set(leaders)]
    return float(np.mean([min(np.hypot(*(pos[i] - pos[j])) for j in leaders) for i in f]))


def _farthest(net, k):
    pos = net.positions
    chosen = [int(np.argmin([np.hypot(*(p - pos.mean(axis=0))) for p in pos]))]
    while len(chosen) < k:
        chosen.append(int(np.argmax([min(np.hypot(*(pos[i] - pos[j])) for j in chosen) for i in range(net.n)])))
    return sorted(chosen)


CONFIG = """name = "toy"
seed = 5
repetitions = 2
ks = [1, 3]
models = ["euler", "toy_bound"]
objectives = ["spread"]
error = 1e-6
max_steps = 200000

[network]
generator = "random_geometric"
n = 12
side = 3.0
radius = 1.5

[methods.toy_farthest]
[methods.random]
"""


def test_an_installed_package_adds_a_model_a_method_and_an_objective(tmp_path):
    from leaderlab.cli import main
    from leaderlab.experiments._config import make_network
    from leaderlab.experiments._results_db import read_declarations, read_results

    src = Path(ll.__file__).parent
    before = {p: p.stat().st_mtime_ns for p in src.rglob("*.py")}
    python = _toy_environment(tmp_path / "venv")
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    # The registries of that environment, and this one's without the package.
    probe = ("import leaderlab as ll; from leaderlab.selection import OBJECTIVES; "
             "from leaderlab.dynamics import model_observables; import json; "
             "print(json.dumps([list(ll.MODELS), 'toy_farthest' in ll.METHODS, list(OBJECTIVES), "
             "[o.name for o in model_observables('toy_bound')], ll.__file__]))")
    out = subprocess.run([str(python), "-c", probe], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    models, has_method, objectives, observables, where = json.loads(out.stdout)
    # leaderlab's own objectives in their order, then the package's.
    assert models[-1] == "toy_bound" and has_method and objectives == ["rate", "spacing", "lag", "mean_lag", "spread"]
    assert observables == ["initial_error"] and Path(where).parent == src  # leaderlab not reinstalled
    assert "toy_bound" not in ll.MODELS and "toy_farthest" not in ll.METHODS

    # A sweep using all three, with two worker processes (each reads the entry points itself).
    (tmp_path / "toy.toml").write_text(CONFIG)
    db = tmp_path / "toy.sqlite"
    out = subprocess.run([str(python), "-m", "leaderlab", "run", str(tmp_path / "toy.toml"), "--db", str(db),
                          "--executor", "processes", "--workers", "2", "--quiet"],
                         capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr

    # The database describes itself: read here, where the package is not installed.
    df = read_results(db)
    assert len(df) == 2 * 2 * 2 * 2 and {"initial_error", "spread"} <= set(df.columns)
    assert list(df.columns[-2:]) == ["initial_error", "spread"]
    declared = {(d["model"], d["name"]): d for d in read_declarations(db)}
    assert declared[("toy_bound", "initial_error")]["unit"] == "m"
    assert declared[("", "spread")]["role"] == "objective" and declared[("", "spread")]["better"] == "lower"
    assert df.attrs["declarations"] == read_declarations(db)
    toy = df[df["model"] == "toy_bound"]
    assert df.loc[df["model"] == "euler", "initial_error"].isna().all()
    assert (toy["status"] == "converged").all() and (toy["steps"] == 0).all()
    for (rep, k, method), g in df.groupby(["repetition", "k", "method"]):
        net = make_network({"generator": "random_geometric", "n": 12, "side": 3.0, "radius": 1.5,
                            "weights": [0.0, 50.0]}, seed=int(g["network_seed"].iloc[0]))
        leaders = json.loads(g["leaders"].iloc[0])
        if method == "toy_farthest":
            assert leaders == _farthest(net, k)
        # The objective once per task, on every row of it, as computed apart from the package.
        assert g["spread"].nunique() == 1 and g["spread"].iloc[0] == pytest.approx(_spread(net, leaders), rel=1e-12)
        t = g[g["model"] == "toy_bound"].iloc[0]
        limit = ll.limit_state(net, leaders, net.positions)
        followers = [i for i in range(12) if i not in leaders]
        e0 = np.max(np.linalg.norm(net.positions[followers] - limit, axis=0))
        assert t["initial_error"] == pytest.approx(e0, rel=1e-9)
        assert t["time"] == pytest.approx(math.log(e0 / 1e-6) / t["rate"], rel=1e-9)
        # An upper bound of the exact time of the same ODE.
        assert t["time"] >= ll.simulate(net, leaders, model="continuous", error=1e-6).time

    # Export and the report pick them up, here too.
    assert main(["export", str(db), "-o", str(tmp_path / "rows.csv")]) == 0
    rows = pd.read_csv(tmp_path / "rows.csv")
    assert {"initial_error", "spread", "status"} <= set(rows.columns) and len(rows) == len(df)
    assert main(["report", str(db), "--out", str(tmp_path / "rep"), "--no-network", "--formats", "png"]) == 0
    report = (tmp_path / "rep" / "report.md").read_text()
    assert "### Observables of model toy_bound" in report and "initial_error (m)" in report
    assert "### Selection objective spread (m), lower is better" in report

    # simulate in that environment: text and JSON from the declaration.
    ll.save_network(ll.random_geometric_network(12, side=3.0, radius=1.5, seed=2), tmp_path / "net.npz")
    cmd = [str(python), "-m", "leaderlab", "simulate", str(tmp_path / "net.npz"), "--method", "toy_farthest",
           "-k", "2", "--model", "toy_bound", "--seed", "1", "--error", "1e-6"]
    out = subprocess.run(cmd + ["--json"], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    got = json.loads(out.stdout)
    assert got["status"] == "converged" and got["initial_error"] > 0
    text = subprocess.run(cmd, capture_output=True, text=True, env=env).stdout
    assert "measured by toy_bound:" in text and "initial_error" in text and "criterion's value at t = 0" in text
    # Not one of leaderlab's files was touched.
    assert {p: p.stat().st_mtime_ns for p in src.rglob("*.py")} == before
