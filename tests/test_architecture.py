"""The layering of docs/architecture.md, checked on the source itself (ast, no imports run).

* each layer imports only the layers below it (robot < sim < task < envs; controllers sit
  on robot/sim/task; baselines on everything), at module level or inside functions; inside
  baselines, its sub-layers likewise (suites < engine < stats/rollout/plots <
  tuning/report/rl/paper < benchmark/score < fidelity_track < the command);
* no import cycle between modules;
* no module reaches into another module's private names or another object's private
  attributes (``obj._x`` with ``obj`` other than ``self``/``cls``/``super()`` or a class of
  the same module).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("schonflies_env", "controllers", "baselines")

# layer -> the layers it may import (itself included)
ALLOWED = {
    "schonflies_env.robot": {"schonflies_env.robot"},
    "schonflies_env.sim": {"schonflies_env.robot", "schonflies_env.sim"},
    "schonflies_env.task": {"schonflies_env.robot", "schonflies_env.sim", "schonflies_env.task"},
    "schonflies_env.envs": {"schonflies_env.robot", "schonflies_env.sim", "schonflies_env.task",
                            "schonflies_env.envs", "schonflies_env"},
    "schonflies_env": {"schonflies_env.robot", "schonflies_env.sim", "schonflies_env"},
    "controllers": {"schonflies_env.robot", "schonflies_env.sim", "schonflies_env.task",
                    "controllers"},
    "baselines": {"schonflies_env.robot", "schonflies_env.sim", "schonflies_env.task",
                  "schonflies_env.envs", "schonflies_env", "controllers", "baselines"},
}


def modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = f
    return out


def layer(module: str) -> str | None:
    for name in sorted(ALLOWED, key=len, reverse=True):
        if module == name or module.startswith(name + "."):
            return name
    return None


def imports(path: Path, module: str) -> list[str]:
    """Every project module ``module`` imports (absolute and relative, at any depth)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = module.split(".")[: -node.level] if path.name != "__init__.py" else \
                    module.split(".")[: len(module.split(".")) - node.level + 1]
                base = ".".join(pkg + ([base] if base else []))
            found.append(base)
            found += [f"{base}.{a.name}" for a in node.names]
    return [m for m in found if m.split(".")[0] in PACKAGES]


MODS = modules()


def resolve(name: str) -> str | None:
    """The project module a dotted import name refers to (a name inside it resolves to it)."""
    while name and name not in MODS:
        name = name.rpartition(".")[0]
    return name or None


@pytest.mark.parametrize("module", sorted(MODS))
def test_layers_import_downward_only(module: str) -> None:
    own = layer(module)
    assert own is not None, f"{module} belongs to no layer of docs/architecture.md"
    bad = sorted({m for m in imports(MODS[module], module) if layer(resolve(m) or m) not in
                  ALLOWED[own]})
    assert not bad, f"{module} ({own}) imports {bad}, above its layer"


EXPERIMENT_FLOORS: dict[str, int] = {
    "baselines.suites": 0,      # the episodes: the versioned suite, the held-out scenarios
    "baselines.engine": 1,      # policies -> records (the compiled fast path, the rules)
    "baselines.stats": 2, "baselines.rollout": 2, "baselines.plots": 2,
    "baselines.tuning": 4, "baselines.report": 4, "baselines.rl": 4, "baselines.paper": 4,
    "baselines.pareto": 4, "baselines.animate": 4,
    "baselines.benchmark": 5, "baselines.score": 5,
    "baselines.fidelity_track": 6,
    "baselines.cli": 7, "baselines.__main__": 8,  # the command, over every tool
}
"""The experiments floor's sub-layers (docs/architecture.md): a module imports from its own
package and from packages on lower floors only, never from a sibling on its own floor."""


def floor_room(module: str) -> str | None:
    """The sub-layer of a baselines module (its package or top-level module), or None for
    the ``baselines`` package itself."""
    parts = module.split(".")
    return ".".join(parts[:2]) if parts[0] == "baselines" and len(parts) > 1 else None


def test_every_experiment_module_has_a_floor() -> None:
    rooms = {floor_room(m) for m in MODS if m.startswith("baselines.")}
    assert rooms - set(EXPERIMENT_FLOORS) == set(), "give these a floor in EXPERIMENT_FLOORS"


@pytest.mark.parametrize("module", sorted(m for m in MODS if floor_room(m)))
def test_the_experiments_floor_imports_downward_only(module: str) -> None:
    own = floor_room(module)
    bad = []
    for imp in imports(MODS[module], module):
        target = floor_room(resolve(imp) or imp)
        if target is None or target == own:
            continue
        if EXPERIMENT_FLOORS[target] >= EXPERIMENT_FLOORS[own]:
            bad.append(imp)
    assert not bad, (f"{module} (floor {EXPERIMENT_FLOORS[own]}) imports {sorted(set(bad))}, "
                     "on its own floor or above")


def test_no_import_cycles() -> None:
    graph = {m: {r for i in imports(p, m) if (r := resolve(i)) and r != m} for m, p in MODS.items()}
    # a package's __init__ re-exporting its modules is not a cycle of the code
    graph = {m: {r for r in deps if not m.startswith(r + ".")} for m, deps in graph.items()}
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for d in graph[m]:
            if state.get(d) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(d):] + [d]))
            if d not in state:
                visit(d, path + [d])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [m])


THIRD_PARTY_PRIVATE = {
    "schonflies_env.robot.compile_notice": "numba's dispatcher has no public API to ask whether "
                                           "a kernel is in its on-disk cache",
}
"""Modules that read a third-party library's private attributes, with the reason."""


@pytest.mark.parametrize("module", sorted(MODS))
def test_no_private_access_across_modules(module: str) -> None:
    if module in THIRD_PARTY_PRIVATE:
        pytest.skip(THIRD_PARTY_PRIVATE[module])
    tree = ast.parse(MODS[module].read_text(encoding="utf-8"))
    own_classes = {n.name for n in ast.walk(tree) if isinstance(n, ast.ClassDef)}
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and \
                node.module.split(".")[0] in PACKAGES:
            bad += [f"from {node.module} import {a.name}" for a in node.names
                    if a.name.startswith("_") and not a.name.startswith("__")]
        if isinstance(node, ast.Attribute) and node.attr.startswith("_") and \
                not node.attr.startswith("__"):
            owner = node.value
            own = isinstance(owner, ast.Name) and owner.id in ("self", "cls", *own_classes)
            hook = isinstance(owner, ast.Call) and getattr(owner.func, "id", "") == "super"
            if not (own or hook):  # a subclass may extend its base's protected hook
                bad.append(f"line {node.lineno}: .{node.attr}")
    assert not bad, f"{module} uses private names of other modules/objects: {bad}"


MAX_FUNCTION_LINES = 80
"""chosen: a function longer than a screen does more than one thing; the numba kernels are
exempt (a compiled loop body is written flat on purpose: no calls per control period)."""


@pytest.mark.parametrize("module", sorted(MODS))
def test_functions_are_short_outside_the_numba_kernels(module: str) -> None:
    tree = ast.parse(MODS[module].read_text(encoding="utf-8"))
    long = [f"{n.name} ({n.end_lineno - n.lineno + 1} lines, line {n.lineno})"
            for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))
            and n.end_lineno - n.lineno + 1 > MAX_FUNCTION_LINES
            and not any("jit" in ast.unparse(d) for d in n.decorator_list)]
    assert not long, f"{module}: functions over {MAX_FUNCTION_LINES} lines: {long}"


@pytest.mark.stored
def test_docs_architecture_names_every_module() -> None:
    """docs/architecture.md's layout block names every module (its last name), so the map of
    the code cannot fall behind the code."""
    doc = (ROOT / "docs" / "architecture.md").read_text(encoding="utf-8")
    start = doc.index("```")
    block = doc[start:doc.index("```", start + 3)]
    words = set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", block))
    missing = [m for m in sorted(MODS)
               if m.split(".")[-1] not in words and not m.endswith("__main__")]
    assert not missing, f"docs/architecture.md does not name {missing}"
