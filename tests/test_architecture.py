"""The layering of docs/architecture.md, checked on the source itself (ast, no imports run).

* each layer imports only the layers below it (robot < sim < task < envs; controllers sit
  on robot/sim/task; baselines on everything), at module level or inside functions;
* no import cycle between modules;
* no module reaches into another module's private names or another object's private
  attributes (``obj._x`` with ``obj`` other than ``self``/``cls``/``super()`` or a class of
  the same module).
"""

from __future__ import annotations

import ast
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
