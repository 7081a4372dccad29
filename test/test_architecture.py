"""The layers show in the tree and only import downward (docs/architecture.md):

    core < control < analysis < report, sim.mission < ros < experiments < launcher, sim.cli,
    parameter_table

No module imports one of a higher layer, no two modules import each other (directly or round a
circle, function-level imports included), the model never sees rclpy, and only report.py draws.
"""
import ast
from pathlib import Path

import angle_coverage_ros

ROOT = Path(angle_coverage_ros.__file__).parent
PACKAGE = "angle_coverage_ros"
RANKS = {"paths": 0, "parameter_table": 6, "core": 0, "control": 1, "analysis": 2, "report": 3, "sim.mission": 3,
         "ros": 4, "experiments": 5, "launcher": 6, "sim.cli": 6, "sim": 3,
         "commands": 6}


def modules() -> dict[str, Path]:
    out = {}
    for f in ROOT.rglob("*.py"):
        parts = list(f.relative_to(ROOT).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


def imports(f: Path) -> set[str]:
    """Every module a file imports (anywhere in it), as dotted names."""
    out = set()
    for node in ast.walk(ast.parse(f.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{f}: relative import (write it absolute, {PACKAGE}....)"
            out.add(node.module)
            out |= {f"{node.module}.{a.name}" for a in node.names}
    return out


def internal_graph() -> dict[str, set[str]]:
    mods = modules()
    graph = {}
    for name, f in mods.items():
        deps = set()
        for imp in imports(f):
            if imp.startswith(PACKAGE + "."):
                dep = imp[len(PACKAGE) + 1:]
                while dep and dep not in mods:
                    dep = dep.rpartition(".")[0]
                if dep and dep != name and not name.startswith(dep + "."):
                    deps.add(dep)
        graph[name] = deps
    return graph


def rank(module: str) -> int:
    parts = module.split(".")
    for k in range(len(parts), 0, -1):
        key = ".".join(parts[:k])
        if key in RANKS:
            return RANKS[key]
    raise AssertionError(f"{module}: in no layer of test_architecture.RANKS")


def test_every_module_belongs_to_a_layer():
    for name in modules():
        if name:
            rank(name)


def test_no_module_imports_from_a_layer_above():
    bad = [(m, d) for m, deps in internal_graph().items() if m for d in deps if rank(d) > rank(m)]
    assert not bad, bad


def test_no_import_circles():
    graph = internal_graph()
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                raise AssertionError("import circle: " + " -> ".join(path[path.index(d):] + [d]))
            if d not in state:
                visit(d)
        path.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)


def test_the_model_and_the_layers_above_it_never_import_rclpy():
    for name, f in modules().items():
        if not name.startswith(("ros", "launcher")):
            assert not any(i.split(".")[0] == "rclpy" for i in imports(f)), f


def test_only_the_report_draws():
    for name, f in modules().items():
        if name != "report":
            assert not any(i.split(".")[0] == "matplotlib" for i in imports(f)), f
