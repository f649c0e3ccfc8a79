"""The package's imports: no circle between modules, and its folders in layers that import only downwards.

Every import counts, at the top of a module or inside a function (a function-level import
only delays the circle to the first call). An import of a name from a package counts as an
import of the submodule where there is one (``from deeptrack_cli.data import dataset``).
At the folder level each folder of the package (``data/``) and each top-level module
(``files.py``) is one node; ``LAYERS`` orders them, bottom first, as docs/architecture.md
draws them. An import inside a function says why it is there (the heavy dependency it keeps
from loading); every other import goes at the top of its module.
"""

from __future__ import annotations

import ast
import io
import tokenize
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
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = absolute_base(node, path, module)
            found += [base, *(f"{base}.{alias.name}" for alias in node.names)]
    return found


def absolute_base(node: ast.ImportFrom, path: Path, module: str) -> str:
    """The module a ``from ... import`` names, a relative one made absolute."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    base = node.module or ""
    if node.level:
        parent = package.split(".")[:len(package.split(".")) - node.level + 1]
        base = ".".join([*parent, base] if base else parent)
    return base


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


# The package's layers, bottom first: a folder of the package ("data/") or a top-level module
# ("files.py") imports only from the layers below its own, never from its own layer or one above.
# docs/architecture.md draws the same order; a new folder or top-level module gets its place here.
LAYERS: list[set[str]] = [
    {"errors.py"},
    {"version.py", "formats.py", "monitor.py", "robot.py", "class_tables/", "streams.py"},
    {"paths.py", "provenance.py", "domain/"},
    {"files.py"},
    {"runs.py", "viz/"},
    {"perception/", "planning/", "control/"},
    {"tracking/"},
    {"configs/"},
    {"workers.py", "ray_head.py"},
    {"ray_jobs.py"},
    {"backends.py"},
    {"sim/", "vision/"},
    {"model/"},
    {"envs/", "follower_inputs.py"},
    {"pipeline.py", "pair_perception.py", "detector_perception.py"},
    {"follower.py"},
    {"policies/"},
    {"data/"},
    {"track/"},
    {"train/"},
    {"baseline/"},
    {"reproduce/"},
    {"cli/", "__init__.py"},
    {"__main__.py"},
]


def folder_of(module: str, package: Path) -> str:
    """The folder ('data/') or top-level module ('files.py') a module belongs to."""
    parts = module.split(".")
    if len(parts) == 1:
        return "__init__.py"
    return f"{parts[1]}/" if (package / parts[1]).is_dir() else f"{parts[1]}.py"


def folder_graph(graph: dict[str, set[str]], package: Path) -> dict[str, dict[str, list[tuple[str, str]]]]:
    """Folder -> the folders it imports -> the (module, module) imports that make each arrow."""
    folders: dict[str, dict[str, list[tuple[str, str]]]] = {}
    for module, targets in sorted(graph.items()):
        source = folder_of(module, package)
        arrows = folders.setdefault(source, {})
        for target in sorted(targets):
            if folder_of(target, package) != source:
                arrows.setdefault(folder_of(target, package), []).append((module, target))
    return folders


def arrows_not_down(folders: dict[str, dict[str, list]], layers: list[set[str]]) -> list[str]:
    """Every arrow that does not run to a lower layer, with the imports that make it."""
    level = {name: k for k, layer in enumerate(layers) for name in layer}
    found = []
    for source, arrows in sorted(folders.items()):
        for target, imports in sorted(arrows.items()):
            if level[target] >= level[source]:
                way = "within its layer" if level[target] == level[source] else "up"
                found.append(f"{source} -> {target} runs {way} ("
                             + "; ".join(f"{a} imports {b}" for a, b in imports) + ")")
    return found


def test_the_folders_import_only_downwards():
    graph = import_graph(PACKAGE)
    folders = folder_graph(graph, PACKAGE)
    assert {"data/", "train/", "files.py", "__init__.py"} <= set(folders) and "configs/" in folders["train/"]
    placed = [name for layer in LAYERS for name in layer]
    assert len(placed) == len(set(placed)), "a name is in two layers"
    assert set(placed) == set(folders), (f"not in a layer: {sorted(set(folders) - set(placed))}; "
                                         f"in a layer but not in the package: {sorted(set(placed) - set(folders))}")
    cycle = find_cycle({source: set(arrows) for source, arrows in folders.items()})
    assert cycle is None, "folder import circle: " + " -> ".join(cycle)
    wrong = arrows_not_down(folders, LAYERS)
    assert not wrong, "arrows that do not run down the layers:\n" + "\n".join(wrong)


def test_an_upward_arrow_is_named_with_its_imports(tmp_path):
    package = tmp_path / "deeptrack_cli"
    (package / "data").mkdir(parents=True)
    (package / "viz").mkdir()
    for path in ("__init__.py", "data/__init__.py", "viz/__init__.py", "files.py"):
        (package / path).write_text("")
    (package / "data" / "dataset.py").write_text("from deeptrack_cli.viz.gallery import tile\n")
    (package / "viz" / "gallery.py").write_text("import deeptrack_cli.files\n\n\ndef tile():\n"
                                                "    from deeptrack_cli.data import dataset\n")
    folders = folder_graph(import_graph(package), package)
    assert find_cycle({source: set(arrows) for source, arrows in folders.items()}) == ["data/", "viz/", "data/"]
    assert arrows_not_down(folders, [{"__init__.py", "files.py"}, {"viz/"}, {"data/"}]) == [
        "viz/ -> data/ runs up (deeptrack_cli.viz.gallery imports deeptrack_cli.data; "
        "deeptrack_cli.viz.gallery imports deeptrack_cli.data.dataset)"]
    assert arrows_not_down(folders, [{"__init__.py", "files.py"}, {"data/", "viz/"}])[0].startswith(
        "data/ -> viz/ runs within its layer")


def unexplained_function_imports(package: Path) -> list[str]:
    """Every import of a package module inside a function that gives no reason: a comment on its own line(s),
    on the line above, or above the run of imports it ends (``# torch: only when the command runs``)."""
    found = []
    for module, path in module_names(package).items():
        text = path.read_text()
        tree = ast.parse(text, str(path))
        comments = {token.start[0]: token.line.strip().startswith("#")
                    for token in tokenize.generate_tokens(io.StringIO(text).readline) if token.type == tokenize.COMMENT}
        inside = [(node.lineno, node.end_lineno) for node in ast.walk(tree)
                  if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)]
        for node in ast.walk(tree):
            for field in ("body", "orelse", "finalbody"):
                explained = False  # the statement before, an import with its reason
                statements = getattr(node, field, None)
                if not isinstance(statements, list):  # a lambda's or an if-expression's body is one expression
                    continue
                for before, statement in zip([None, *statements], statements, strict=False):
                    if not _package_import(statement, path, module, package.name):
                        explained = False
                        continue
                    adjacent = before is not None and before.end_lineno == statement.lineno - 1
                    explained = (any(line in comments for line in range(statement.lineno, statement.end_lineno + 1))
                                 or comments.get(statement.lineno - 1, False) or (explained and adjacent))
                    if not explained and any(a < statement.lineno <= b for a, b in inside):
                        found.append((str(path.relative_to(package.parent)), statement.lineno, ast.unparse(statement)))
    return [f"{file}:{line}: {text}" for file, line, text in sorted(set(found))]


def _package_import(statement: ast.stmt, path: Path, module: str, name: str) -> bool:
    if isinstance(statement, ast.Import):
        return any(alias.name.split(".")[0] == name for alias in statement.names)
    return isinstance(statement, ast.ImportFrom) and absolute_base(statement, path, module).split(".")[0] == name


def test_every_function_level_import_says_why():
    """An import inside a function only keeps a heavy dependency (torch, pybullet, matplotlib) from loading
    where the module is imported; it says which, on its line or the line above. Any other goes at the top."""
    missing = unexplained_function_imports(PACKAGE)
    assert not missing, "function-level imports without a reason:\n" + "\n".join(missing)


def test_a_function_level_import_without_a_reason_is_found(tmp_path):
    package = tmp_path / "deeptrack_cli"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "cli.py").write_text(
        "import json\n\n"
        "def run():\n"
        "    # torch: only when the command runs\n"
        "    from deeptrack_cli.train import fit\n"
        "    from deeptrack_cli.train import score\n\n"
        "    from deeptrack_cli import files\n"
        "    from .model import load  # torch\n"
        "    import json\n"
        "    if True:\n"
        "        import deeptrack_cli.data\n")
    assert unexplained_function_imports(package) == ["deeptrack_cli/cli.py:8: from deeptrack_cli import files",
                                                     "deeptrack_cli/cli.py:12: import deeptrack_cli.data"]
