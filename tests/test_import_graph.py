"""The module-level imports of ``python/gacar`` form no cycle and never go up a layer.

``gacar/__init__`` is the front door that imports everything, so an inner module that
imported it back (``from gacar import X``) would only work thanks to the order of the
front door's lines; inner modules import from the defining module or ``gacar._core``.
The graph is read with ``ast`` from the source, without importing anything: imports at
module level (also inside ``if``, ``try``, ``with`` and class bodies, which run on
import) are edges; those under ``if TYPE_CHECKING:`` and inside functions are not.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "python" / "gacar"

#: The package's layers, lowest first: each imports only from itself and those before it.
LAYERS = ("core", "simulation", "terrain", "learning", "storage", "commands and pages")

#: The layer of each module; an entry for a package covers its modules too (the longest
#: entry that names a module or one of its packages wins).
MODULE_LAYERS = {
    # The compiled core and the groundwork every layer shares, knowing nothing of cars:
    # the errors, value checks, safe file input, format envelopes, a run file's bytes.
    "gacar._core": "core",
    "gacar.errors": "core",
    "gacar.checks": "core",
    "gacar.inputs": "core",
    "gacar.documents": "core",
    "gacar.runs.codec": "core",
    "gacar.runs.arrays": "core",
    "gacar.runs.frames": "core",
    "gacar.runs.writer": "core",
    "gacar.random_state": "core",
    # Cars and networks driven by the core, here or on a Ray cluster.
    "gacar.networks": "simulation",
    "gacar.sensors": "simulation",
    "gacar.simulator": "simulation",
    "gacar.batch": "simulation",
    "gacar.driving_score": "simulation",
    "gacar.evaluators": "simulation",
    # Roads: their geometry, generation, seeds, rules, road files and reference drives.
    "gacar.geometry": "terrain",
    "gacar.terrain": "terrain",
    "gacar.roads": "terrain",
    "gacar.rules": "terrain",
    "gacar.road_file": "terrain",
    "gacar.limit": "terrain",
    # Training: what a run is, how it searches, scores, validates and is tested.
    "gacar.fitness": "learning",
    "gacar.ga": "learning",
    "gacar.lifetime": "learning",
    "gacar.validation": "learning",
    "gacar.strategies": "learning",
    "gacar.imitation": "learning",
    "gacar.test_system": "learning",
    "gacar.config": "learning",
    "gacar.generations": "learning",
    "gacar.trainer": "learning",
    # Saved runs and networks: their records, checks, loading and writing.
    "gacar.network_file": "storage",
    "gacar.runs": "storage",
    # What a person uses: the CLI and its output folders, the pictures, the pages (the
    # viewer, the live page, a replayed run's and a format comparison's), Gymnasium, and
    # the front door that gathers every public name.
    "gacar": "commands and pages",
    "gacar.cli": "commands and pages",
    "gacar.commands": "commands and pages",
    "gacar.outputs": "commands and pages",
    "gacar.runs.folder": "commands and pages",
    "gacar.runs.formats": "commands and pages",
    "gacar.runs.replay": "commands and pages",
    "gacar.charts": "commands and pages",
    "gacar.figures": "commands and pages",
    "gacar.terrain_plot": "commands and pages",
    "gacar.network_drawing": "commands and pages",
    "gacar.road_drives": "commands and pages",
    "gacar.viewer": "commands and pages",
    "gacar.live": "commands and pages",
    "gacar.envs": "commands and pages",
}


def module_files(package: Path) -> dict[str, Path]:
    """Every module of ``package`` by dotted name (a package by its ``__init__.py``); a
    compiled module is known by its ``.pyi`` stub."""
    modules = {}
    for path in sorted([*package.rglob("*.py"), *package.rglob("*.pyi")]):
        parts = path.relative_to(package.parent).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules.setdefault(".".join(parts), path)
    return modules


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _run_on_import(body: Sequence[ast.stmt]) -> Iterator[ast.stmt]:
    """The statements of ``body`` that run when the module is imported: into blocks and
    class bodies, not into functions nor ``if TYPE_CHECKING:``."""
    for node in body:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            yield from _run_on_import(node.orelse)
            continue
        yield node
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for name in ("body", "orelse", "finalbody"):
            inner = getattr(node, name, None)
            if isinstance(inner, list):
                yield from _run_on_import(inner)
        for handler in getattr(node, "handlers", []):
            yield from _run_on_import(handler.body)


def imports_of(name: str, path: Path, modules: Mapping[str, Path]) -> set[str]:
    """The modules of ``modules`` that module ``name`` imports at module level.
    ``from P import X`` is an edge to ``P.X`` when that is a module, else to ``P``."""
    if path.suffix == ".pyi":
        return set()  # a stub's imports never run
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in _run_on_import(ast.parse(path.read_text(encoding="utf-8")).body):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parent, *([base] if base else [])])
            for alias in node.names:
                found.add(f"{base}.{alias.name}" if f"{base}.{alias.name}" in modules else base)
    return {module for module in found if module in modules and module != name}


def import_graph(package: Path) -> dict[str, set[str]]:
    """Module name -> the package's modules it imports at module level."""
    modules = module_files(package)
    return {name: imports_of(name, path, modules) for name, path in modules.items()}


def find_cycle(graph: Mapping[str, set[str]]) -> list[str] | None:
    """A cycle of ``graph`` as ``[a, b, ..., a]`` (each node imports the next), or None."""
    done: set[str] = set()
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if target in path:
                return [*path[path.index(target) :], target]
            if target not in done and (cycle := visit(target)):
                return cycle
        path.pop()
        done.add(node)
        return None

    for node in sorted(graph):
        if node not in done and (cycle := visit(node)):
            return cycle
    return None


def layer_of(module: str, layers: Mapping[str, str]) -> str | None:
    """The layer of ``module``: that of the longest entry of ``layers`` naming it or one
    of its packages (None: no entry does)."""
    parts = module.split(".")
    for end in range(len(parts), 0, -1):
        if (found := layers.get(".".join(parts[:end]))) is not None:
            return found
    return None


def upward_imports(
    graph: Mapping[str, set[str]], layers: Mapping[str, str], order: Sequence[str] = LAYERS
) -> list[str]:
    """Every import of ``graph`` that goes up a layer (``order`` lowest first), as
    ``"module (layer) -> target (its layer)"``, sorted."""
    rank = {layer: k for k, layer in enumerate(order)}
    found = []
    for module, targets in graph.items():
        mine = layer_of(module, layers)
        for target in targets:
            theirs = layer_of(target, layers)
            if mine is not None and theirs is not None and rank[theirs] > rank[mine]:
                found.append(f"{module} ({mine}) -> {target} ({theirs})")
    return sorted(found)


def test_every_module_has_a_layer():
    graph = import_graph(PACKAGE)
    assert set(MODULE_LAYERS.values()) == set(LAYERS)
    assert sorted(set(MODULE_LAYERS) - set(graph)) == []  # each entry names a module
    assert [name for name in sorted(graph) if layer_of(name, MODULE_LAYERS) is None] == []


def test_no_module_level_import_goes_up_a_layer():
    assert upward_imports(import_graph(PACKAGE), MODULE_LAYERS) == []


def test_an_upward_import_is_caught():
    layers = {"p.low": "core", "p.mid": "learning", "p.top": "commands and pages", "p": "core"}
    graph = {"p.low": {"p.mid"}, "p.mid": {"p.low"}, "p.top": {"p.mid", "p.low"}, "p.low.x": {"p"}}
    assert layer_of("p.low.x", layers) == "core" and layer_of("q", layers) is None
    assert upward_imports(graph, layers) == ["p.low (core) -> p.mid (learning)"]
    assert upward_imports(graph, layers, order=LAYERS[::-1]) == [
        "p.mid (learning) -> p.low (core)",
        "p.top (commands and pages) -> p.low (core)",
        "p.top (commands and pages) -> p.mid (learning)",
    ]


def test_an_upward_import_planted_in_gacar_is_caught(tmp_path):
    """A copy of the package whose simulator imports the trainer fails the layer check,
    and only on that import (the copy's other imports are the package's own)."""
    copy = tmp_path / "gacar"
    for path in module_files(PACKAGE).values():
        target = copy / path.relative_to(PACKAGE)
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(path.read_text(encoding="utf-8"), encoding="utf-8")
    simulator = copy / "simulator.py"
    simulator.write_text(simulator.read_text() + "\nfrom gacar.trainer import Trainer\n")
    assert upward_imports(import_graph(copy), MODULE_LAYERS) == [
        "gacar.simulator (simulation) -> gacar.trainer (learning)"
    ]


def test_the_module_level_imports_of_gacar_form_no_cycle():
    cycle = find_cycle(import_graph(PACKAGE))
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_inner_modules_do_not_import_the_front_door():
    graph = import_graph(PACKAGE)
    assert len(graph) > 30 and "gacar.runs.codec" in graph["gacar"]
    assert sorted(name for name, targets in graph.items() if "gacar" in targets) == []


def test_the_cycle_finder_names_the_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"a"}}) == ["a", "a"]
    assert find_cycle({"d": {"b", "c"}, "b": {"c"}, "c": set()}) is None


def test_the_graph_holds_what_runs_on_import(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    files = {
        "__init__.py": "from pkg.a import A\n",
        "a.py": (
            "from typing import TYPE_CHECKING\n"
            "from pkg import b, NAME\n"
            "if TYPE_CHECKING:\n    import pkg.c\n"
            "try:\n    from . import d\nexcept ImportError:\n    import pkg.e\n"
            "class A:\n    import pkg.sub\n"
            "def f():\n    import pkg.f\n"
        ),
        "b.py": "from .sub.g import G\n",
        "c.py": "",
        "d.py": "",
        "e.py": "",
        "f.py": "",
        "_core.pyi": "import pkg.a\n",
        "sub/__init__.py": "from ..c import C\nfrom . import g\n",
        "sub/g.py": "",
    }
    for name, text in files.items():
        (pkg / name).write_text(text)
    graph = import_graph(pkg)
    assert graph["pkg"] == {"pkg.a"}
    assert graph["pkg.a"] == {"pkg", "pkg.b", "pkg.d", "pkg.e", "pkg.sub"}
    assert graph["pkg.b"] == {"pkg.sub.g"}
    assert graph["pkg.sub"] == {"pkg.c", "pkg.sub.g"}
    assert graph["pkg._core"] == set()
    assert find_cycle(graph) == ["pkg", "pkg.a", "pkg"]
