"""No import circle in the package: the module import graph of deeptrack_cli has no cycle.

Every import counts, at the top of a module or inside a function (a function-level import
only delays the circle to the first call). An import of a name from a package counts as an
import of the submodule where there is one (``from deeptrack_cli.data import dataset``).
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).parents[1] / "deeptrack_cli"


def module_names(package: Path) -> dict[str, Path]:
    """Every module of ``package`` by its dotted name (a package by its own name, for its __init__.py)."""
    names = {}
    for path in sorted(package.rglob("*.py")):
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        names[".".join(parts)] = path
    return names


def imported_names(path: Path, module: str) -> list[str]:
    """The dotted names ``path`` imports anywhere in its body, relative imports made absolute."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[:len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, base] if base else parent)
            found += [base, *(f"{base}.{alias.name}" for alias in node.names)]
    return found


def import_graph(package: Path) -> dict[str, set[str]]:
    """Module -> the modules of the same package it imports."""
    modules = module_names(package)

    def owner(name: str) -> str | None:  # the module a dotted name lies in: 'a.b.func' -> 'a.b'
        while name and name not in modules:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for module, path in modules.items():
        targets = {owner(name) for name in imported_names(path, module) if name.split(".")[0] == package.name}
        graph[module] = {target for target in targets if target and target != module}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle as [a, b, ..., a], or None (depth-first search, in sorted order)."""
    state: dict[str, str] = {}  # module -> "open" while on the path, "done" after
    path: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = "open"
        path.append(module)
        for target in sorted(graph.get(module, ())):
            if state.get(target) == "open":
                return [*path[path.index(target):], target]
            if target not in state and (cycle := visit(target)):
                return cycle
        state[module] = "done"
        path.pop()
        return None

    for module in sorted(graph):
        if module not in state and (cycle := visit(module)):
            return cycle
    return None


def test_the_package_has_no_import_circle():
    graph = import_graph(PACKAGE)
    assert len(graph) > 100 and "deeptrack_cli.train.kinds.base" in graph["deeptrack_cli.train.trainer"]
    cycle = find_cycle(graph)
    assert cycle is None, "import circle: " + " -> ".join(cycle)


def test_the_domain_imports_nothing_above_it():
    """Class tables, `v, w` lines and placements are used by every layer and use none of them."""
    graph = import_graph(PACKAGE)
    domain = {module for module in graph if module.startswith("deeptrack_cli.domain")}
    assert {f"deeptrack_cli.domain.{name}" for name in ("classes", "vw_lines", "placements")} <= domain
    upward = {module: sorted(graph[module] - domain - {"deeptrack_cli.errors"}) for module in domain}
    assert not any(upward.values()), f"the domain imports upward: {upward}"


def test_a_circle_through_a_function_level_import_is_found(tmp_path):
    package = tmp_path / "deeptrack_cli"
    (package / "data").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "data" / "__init__.py").write_text("")
    (package / "data" / "collect.py").write_text("def run():\n    from .episodes import merge\n")
    (package / "data" / "episodes.py").write_text("from deeptrack_cli.data.collect import run\n")
    (package / "data" / "layout.py").write_text("import deeptrack_cli.data.collect\n")
    assert find_cycle(import_graph(package)) == ["deeptrack_cli.data.collect", "deeptrack_cli.data.episodes",
                                                 "deeptrack_cli.data.collect"]
    (package / "data" / "collect.py").write_text("def run():\n    pass\n")
    assert find_cycle(import_graph(package)) is None
