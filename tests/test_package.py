"""The package as a whole: its public API, its subpackages' exports, every docstring example, and
what the command line's start-up imports."""

import doctest
import importlib
import pkgutil
import subprocess
import sys

import pytest

import leaderlab

# leaderlab.__all__ before the move into stage subpackages (every name must stay importable),
# and the names added since (certified_rate, fast_greedy: issue #26).
PUBLIC_API = [
    "LeaderlabError", "Network", "random_geometric_network", "erdos_renyi_network", "path_network",
    "ring_network", "star_network", "complete_network", "grid_network", "load_network",
    "save_network", "laplacian", "grounded_laplacian", "leaderless_followers", "limit_state",
    "convergence_rate", "certified_rate", "select_leaders", "METHODS", "METHOD_INFO", "fast_greedy",
    "simulate", "convergence_time",
    "SimulationResult", "MODELS", "load_config", "preset", "run_sweep", "read_results",
    "read_run_info", "export_webots",
]

SUBPACKAGE_EXPORTS = {
    "network": ["Network", "random_geometric_network", "load_network", "save_network"],
    "spectral": ["laplacian", "grounded_laplacian", "limit_state", "convergence_rate"],
    "selection": ["select_leaders", "METHODS", "METHOD_INFO", "register_method"],
    "dynamics": ["simulate", "convergence_time", "SimulationResult", "MODELS"],
    "experiments": ["load_config", "preset", "run_sweep", "read_results", "read_run_info"],
    "webots": ["export_webots", "check_project_dir", "WebotsProject", "run_webots"],
    "report": ["evaluate_claims", "write_report", "reproduce"],
}


def _modules():
    out = []
    for info in pkgutil.walk_packages(leaderlab.__path__, "leaderlab."):
        if info.name.endswith("__main__"):
            continue
        out.append(info.name)
    return sorted(out)


def test_public_api_is_unchanged():
    assert leaderlab.__all__ == PUBLIC_API
    for name in PUBLIC_API:
        assert getattr(leaderlab, name) is not None, name
    # The top level's names are the subpackages' own objects, not copies.
    assert leaderlab.simulate is importlib.import_module("leaderlab.dynamics").simulate
    assert leaderlab.METHODS is importlib.import_module("leaderlab.selection").METHODS
    assert isinstance(leaderlab.METHODS, dict) and len(leaderlab.METHODS) >= 13
    # The paper's models first, in the order the docs list them; other packages' after them.
    assert tuple(leaderlab.MODELS[:5]) == ("continuous", "euler", "saturated", "epuck2", "physical")
    assert len(set(leaderlab.MODELS)) == len(leaderlab.MODELS)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        leaderlab.nope  # noqa: B018


@pytest.mark.parametrize("package", sorted(SUBPACKAGE_EXPORTS))
def test_each_subpackage_exports_its_public_names(package):
    mod = importlib.import_module(f"leaderlab.{package}")
    for name in SUBPACKAGE_EXPORTS[package]:
        assert name in mod.__all__, (package, name)
        assert getattr(mod, name) is not None
    assert set(mod.__all__) <= set(dir(mod))


@pytest.mark.parametrize("module", [m for m in _modules()
                                    if ">>>" in (importlib.util.find_spec(m).loader.get_source(m) or "")])
def test_docstring_examples_run(module):
    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0 and result.attempted > 0


def test_import_and_help_load_no_numerical_library():
    # `leaderlab --help` and `import leaderlab` must answer at once: no scipy, scikit-learn,
    # numba or matplotlib (nor numpy) until a command needs them.
    code = ("import sys, leaderlab; from leaderlab.cli import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'scipy', 'sklearn', 'numba', 'matplotlib', 'pandas') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
    help_text = subprocess.run([sys.executable, "-m", "leaderlab", "--help"], capture_output=True, text=True)
    assert help_text.returncode == 0 and "simulate" in help_text.stdout


def test_no_merge_conflict_markers_in_the_sources():
    # A conflict resolved by committing both sides once left markers in the README's table.
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    starts = ("<" * 7 + " ", ">" * 7 + " ")
    bad = []
    for top in ("src", "tests", "benchmarks", "docs", ".ci"):
        for path in (root / top).rglob("*"):
            if any(part.endswith(".egg-info") or part == "__pycache__" for part in path.parts):
                continue  # build output, rewritten by pip
            if path.suffix in {".py", ".md", ".toml", ".txt", ".cfg", ".html", ""} and path.is_file():
                try:
                    text = path.read_text()
                except (UnicodeDecodeError, OSError):
                    continue
                bad += [f"{path.relative_to(root)}:{i}" for i, line in enumerate(text.splitlines(), 1)
                        if line.startswith(starts)]
    for name in ("README.md", "BENCHMARKS.md", "pyproject.toml"):
        lines = (root / name).read_text().splitlines()
        bad += [f"{name}:{i}" for i, line in enumerate(lines, 1) if line.startswith(starts)]
    assert not bad, bad
