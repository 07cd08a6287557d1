"""The stages import one way: cli -> report -> experiments / webots -> dynamics / selection ->
spectral -> network (docs/ARCHITECTURE.md), and no module imports itself back through others.

Every ``import`` and ``from ... import`` of a leaderlab module anywhere in a module (in functions
too), and every ``importlib.import_module`` of a literal name, is an edge. The top-level package
(the public facade that re-exports every stage) and ``__main__`` may import anything and no stage
may import them.
"""

import ast
import importlib.util
from pathlib import Path

import pytest

import leaderlab

ROOT = Path(leaderlab.__file__).parent

#: Stage of each top-level part; an import must go to a strictly earlier stage, or stay in its
#: own part. selection and dynamics are one stage, experiments and webots another: neither of a
#: pair imports the other.
STAGES = {
    "_errors": 0, "_lazy": 0, "_version": 0, "_threads": 0, "_jit": 0,
    "_files": 0.25,  # paths that are not what they seem; raises _errors' LeaderlabError
    "_paper": 0,  # the paper's facts: plain constants, imports nothing
    "_plugins": 0.5,  # entry points of other packages; raises _errors' LeaderlabError
    "_declare": 0.5,  # the vocabulary of declarations; raises _errors' LeaderlabError
    "_roles": 0.5,  # which model plays each part of a study: vocabulary over _paper's bindings
    "network": 1,
    "spectral": 2,
    "selection": 3, "dynamics": 3,
    "experiments": 4, "webots": 4,
    "report": 5,
    "cli": 6,
}
FACADE = {"leaderlab", "leaderlab.__main__"}


def module_name(path):
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _resolve(module, level, name, is_package):
    if level == 0:
        return name
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _exists(name):
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def imports_of(path):
    """The leaderlab modules imported by the module at ``path`` (set of dotted names)."""
    module = module_name(path)
    is_package = path.name == "__init__.py"
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node.level, node.module, is_package)
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                # "from . import _degree" imports a module; "from ._registry import METHODS" a name.
                found.add(sub if _exists(sub) else target)
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None))
              in ("import_module", "__import__") and node.args
              and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            name = node.args[0].value
            if name.startswith("."):
                pkg = module if is_package else module.rsplit(".", 1)[0]
                name = importlib.util.resolve_name(name, pkg)
            found.add(name)
    return {m for m in found if m == "leaderlab" or m.startswith("leaderlab.")} - {module}


def import_graph(root=ROOT):
    return {module_name(p): imports_of(p) for p in sorted(root.rglob("*.py"))}


def part(module):
    """The top-level part of a leaderlab module: 'network', 'cli', '_errors', ..."""
    return module.split(".")[1] if "." in module else None


def layering_violations(graph):
    bad = []
    for src, targets in graph.items():
        if src in FACADE:
            continue
        for dst in targets:
            if dst in FACADE:
                bad.append(f"{src} imports the top-level facade {dst}")
                continue
            a, b = part(src), part(dst)
            if a == b:
                continue
            if a not in STAGES or b not in STAGES:
                bad.append(f"{src} -> {dst}: part {a if a not in STAGES else b!r} has no stage")
            elif STAGES[b] >= STAGES[a]:
                bad.append(f"{src} (stage {a}) imports {dst} (stage {b}), which is not earlier")
    return sorted(bad)


def cycles(graph):
    """Every strongly connected component with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_every_part_has_a_stage():
    parts = {part(m) for m in import_graph() if m not in FACADE}
    assert parts <= set(STAGES), parts - set(STAGES)


def test_imports_go_from_later_stages_to_earlier_ones():
    assert layering_violations(import_graph()) == []


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_the_checks_catch_a_backward_import_and_a_cycle(tmp_path):
    # A copy of the package with two bad imports added: the checks must see both.
    graph = import_graph()
    graph["leaderlab.network._network"] = graph["leaderlab.network._network"] | {
        "leaderlab.dynamics._simulate"}
    graph["leaderlab.selection._registry"] = graph["leaderlab.selection._registry"] | {
        "leaderlab.selection._local_search"}
    assert any("leaderlab.network._network (stage network) imports leaderlab.dynamics._simulate" in v
               for v in layering_violations(graph))
    # The cycle holds both (and whatever else _local_search reaches that imports _registry).
    assert any({"leaderlab.selection._local_search", "leaderlab.selection._registry"} <= set(c)
               for c in cycles(graph))


@pytest.mark.parametrize("source, expected", [
    ("from ..dynamics._simulate import simulate\n", "leaderlab.dynamics._simulate"),
    ("def f():\n    from leaderlab.report import plot\n", "leaderlab.report.plot"),
    ("import importlib\nimportlib.import_module('leaderlab.cli')\n", "leaderlab.cli"),
])
def test_imports_are_found_wherever_they_are_written(tmp_path, source, expected):
    pkg = tmp_path / "leaderlab" / "network"
    pkg.mkdir(parents=True)
    path = pkg / "_probe.py"
    path.write_text(source)
    global ROOT
    old, ROOT = ROOT, tmp_path / "leaderlab"
    try:
        assert expected in imports_of(path)
    finally:
        ROOT = old
