"""The layering, read from the tree's imports alone (docs/architecture.md): no circle, nothing imports a floor above
its own, the loose modules of twin/ are the four the layout allows, and the heavy libraries stay where they belong.

Every import counts, at the top of a module or inside a function (a function-local import is still a dependency).
"""

import ast
import collections
from pathlib import Path

import pytest
from conftest import ROOT

# The floors, lowest first (docs/architecture.md): a module may import from its own
# floor's package and from the floors below, never from one above.
FLOORS = (
    ("twin.errors", "twin.io"),
    ("controllers",),
    ("twin.machine", "twin.paths", "twin.metrics"),
    ("twin.recording",),
    ("twin.loop",),
    ("twin.engine",),
    ("twin.identification", "twin.measured", "twin.iso230", "twin.gcode", "twin.tune"),
    ("twin.sweep", "twin.gsa"),
    ("twin.paper",),
    ("twin.api",),
    ("twin.cli", "twin.__main__"),
    ("twin",),
)
LOOSE = {"__init__.py", "__main__.py", "errors.py", "api.py"}
SIMULATION = ("twin.machine.sim", "twin.machine.drive", "twin.machine.drivetrain", "twin.machine.mjcf",
              "twin.machine.friction", "twin.machine.linearise", "twin.machine.params", "twin.machine.axis_params")


def _modules() -> dict[str, Path]:
    files = {}
    for pkg in ("twin", "controllers"):
        for f in (ROOT / pkg).rglob("*.py"):
            files[".".join(f.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")] = f
    return files


def _imports(files: dict[str, Path]) -> dict[str, set[tuple[str, int]]]:
    """Module -> the project modules (or outside packages) it imports, with the line."""

    def resolve(name):
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name

    edges = collections.defaultdict(set)
    for mod, path in files.items():
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(pkg.split(".")[: len(pkg.split(".")) - node.level + 1] + ([base] if base else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names]
            else:
                continue
            for t in targets:
                inside = resolve(t)
                edges[mod].add((inside or t, node.lineno))
    return edges


def _floor(mod: str) -> tuple[int, str] | None:
    best = None
    for i, floor in enumerate(FLOORS):
        for prefix in floor:
            if (mod == prefix or mod.startswith(prefix + ".")) and (best is None or len(prefix) > len(best[1])):
                best = (i, prefix)
    return best


@pytest.fixture(scope="module")
def graph():
    files = _modules()
    return files, _imports(files)


def test_every_module_has_a_floor(graph):
    files, _ = graph
    assert [m for m in files if _floor(m) is None] == []


def test_nothing_imports_from_a_floor_above_its_own(graph):
    files, edges = graph
    upward = []
    for mod, deps in edges.items():
        own = _floor(mod)
        for target, line in deps:
            if target in files and _floor(target)[0] > own[0]:
                upward.append(f"{files[mod].relative_to(ROOT)}:{line} imports {target} ({own[1]} is below "
                              f"{_floor(target)[1]})")
    assert upward == []


def test_the_package_has_no_import_circle(graph):
    files, edges = graph
    g = {m: sorted({t for t, _ in edges[m] if t in files and t != m}) for m in files}
    index, low, stack, on_stack, circles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                circles.append(" <-> ".join(sorted(component)))

    for v in g:
        if v not in index:
            visit(v)
    assert circles == []


def test_the_checker_finds_a_circle_and_an_upward_import(tmp_path, monkeypatch):
    # The walk itself on a made-up tree: a loop imports the api (upward) and two modules import each other.
    import test_architecture as arch

    for rel, text in {"twin/__init__.py": "", "twin/api.py": "", "twin/loop/__init__.py": "",
                      "twin/loop/a.py": "from twin.loop import b\nimport twin.api\n",
                      "twin/loop/b.py": "from . import a\n", "controllers/__init__.py": ""}.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    monkeypatch.setattr(arch, "ROOT", tmp_path)
    files = arch._modules()
    edges = arch._imports(files)
    assert ("twin.loop.b", 1) in edges["twin.loop.a"] and ("twin.loop.a", 1) in edges["twin.loop.b"]
    assert ("twin.api", 2) in edges["twin.loop.a"] and _floor("twin.api")[0] > _floor("twin.loop.a")[0]


def test_twin_holds_only_the_allowed_loose_modules():
    assert {p.name for p in (ROOT / "twin").glob("*.py")} == LOOSE


def test_the_recording_core_knows_no_feature(graph):
    _, edges = graph
    features = ("twin.sweep", "twin.gsa", "twin.iso230", "twin.gcode", "twin.measured", "twin.identification",
                "twin.paper", "twin.loop", "twin.engine")
    bad = [(m, t) for m, deps in edges.items() if m.startswith("twin.recording") for t, _ in deps
           if t.startswith(features)]
    assert bad == []


def test_the_heavy_libraries_stay_where_they_belong(graph):
    _, edges = graph

    def uses(mod, lib):
        return any(t == lib or t.startswith(lib + ".") for t, _ in edges[mod])

    assert [m for m in edges if m.startswith("controllers") and (uses(m, "mujoco") or uses(m, "rerun"))] == []
    assert [m for m in edges if m.startswith("controllers") and uses(m, "twin")] == []
    assert [m for m in SIMULATION if uses(m, "rerun") or uses(m, "control")] == []
    assert [m for m in edges if m.startswith("twin.engine") and uses(m, "mujoco")] == []  # the engine runs any point


def test_no_circle_between_folders_either(graph):
    # Folders of one floor may lean on one another (machine -> paths -> metrics), in one direction only.
    files, edges = graph

    def folder(m):
        parts = m.split(".")
        return ".".join(parts[:2]) if parts[0] == "twin" and len(parts) > 1 else parts[0]

    pairs = {(folder(m), folder(t)) for m, deps in edges.items() for t, _ in deps
             if t in files and folder(t) != folder(m)}
    both_ways = sorted((a, b) for a, b in pairs if (b, a) in pairs and a < b)
    assert both_ways == []
