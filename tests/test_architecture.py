"""Architecture rules of docs/reference/api/index.md, checked on the sources.

- Dependencies point one way: plant <- controller <- identify, and datasets (the synthetic rigs and
  what runs on them: ``identify simulate``, ``identify demo``, a plan's rehearsal) on top of all
  three. Only the command's dispatch table (identify/cli.py) names a datasets module, and a few
  identify packages keep a datasets name importable where users import it (a lazy re-export).
- No import cycle among the modules, counting every import: module level, inside functions and
  under ``TYPE_CHECKING``.
- Every package's ``__init__`` loads its names through the one lazy-import helper.
- No module over ~600 lines; no ``import *``.
"""

from __future__ import annotations

import ast
from collections.abc import Collection
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: bottom to top: a layer imports only itself and the layers before it
LAYERS = ("plant", "controller", "identify", "datasets")
#: identify modules that may name a datasets module: the dispatch table, and the lazy re-exports of
#: names users import from identify (``servopneu.identify.demo``, ``servopneu.identify.plan.rehearse``);
#: neither imports datasets until that command or name is used
DATASETS_NAMED_IN = frozenset({"identify/cli.py", "identify/demo.py", "identify/plan/__init__.py"})


def _modules(layer: str) -> list[Path]:
    return sorted((ROOT / layer).rglob("*.py"))


def _module_name(path: Path) -> tuple[str, bool]:
    """The dotted name of a source file and whether it is a package ``__init__``."""
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[0] != "servopneu":
        parts = ("servopneu", *parts)
    package = parts[-1] == "__init__"
    return ".".join(parts[:-1] if package else parts), package


def _all_modules() -> dict[str, tuple[Path, bool]]:
    paths = [p for layer in LAYERS for p in _modules(layer)] + sorted((ROOT / "servopneu").glob("*.py"))
    return {name: (path, package) for path in paths for name, package in [_module_name(path)]}


def _imports(path: Path, package: bool, modules: Collection[str] = (), *, runtime: bool = False) -> set[str]:
    return _imports_in(path.read_text(encoding="utf-8"), _module_name(path)[0], package, modules, runtime=runtime)


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes inside ``if TYPE_CHECKING:`` blocks (never executed)."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for stmt in node.body:
                inside.update(id(n) for n in ast.walk(stmt))
    return inside


def _imports_in(source: str, name: str, package: bool, modules: Collection[str] = (), *,
                runtime: bool = False) -> set[str]:
    """Every module name an import statement anywhere in ``source`` (module ``name``) names
    (functions included; TYPE_CHECKING blocks too unless ``runtime``), relative imports resolved;
    ``from X import y`` names ``X.y`` if that is one of ``modules``, else ``X``."""
    here = name.split(".") if package else name.split(".")[:-1]
    found: set[str] = set()
    tree = ast.parse(source)
    skip = _type_checking_nodes(tree) if runtime else set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = ".".join(here[: len(here) - node.level + 1] + ([node.module] if node.module else []))
            else:
                base = node.module or ""
            found.update(f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names)
    return found


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "servopneu" and len(parts) > 1 and parts[1] in LAYERS else None


def _graph() -> dict[str, set[str]]:
    """module -> the project modules it imports when it runs, at module level or in a function (a
    package's ``__init__`` counts as the package; annotations-only imports under TYPE_CHECKING are
    not edges: they never execute)."""
    modules = _all_modules()
    return {name: (_imports(path, package, modules, runtime=True) & modules.keys()) - {name}
            for name, (path, package) in modules.items()}


@pytest.mark.parametrize("layer", LAYERS)
def test_imports_point_one_way(layer: str) -> None:
    allowed = set(LAYERS[: LAYERS.index(layer) + 1])
    for path in _modules(layer):
        _, package = _module_name(path)
        bad = {_layer(m) for m in _imports(path, package)} - allowed - {None}
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}; {layer} may import only {sorted(allowed)}"


def test_identification_side_names_datasets_only_in_the_dispatch_and_reexports() -> None:
    """Beyond import statements: no ``importlib.import_module("servopneu.datasets...")`` or lazy
    table naming a datasets module, except in :data:`DATASETS_NAMED_IN`."""
    for path in _modules("identify"):
        rel = path.relative_to(ROOT).as_posix()
        if rel in DATASETS_NAMED_IN:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        named = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and isinstance(n.value, str)
                 and n.value.startswith("servopneu.datasets") and " " not in n.value]
        assert not named, f"{rel} names {named}: the identification side does not load the synthetic-data package"


def test_the_scan_sees_every_import() -> None:
    """The scan finds an import inside a function, under TYPE_CHECKING, and a relative one (so the
    rules above cannot pass by not looking)."""
    source = ("from typing import TYPE_CHECKING\n"
              "from .layout import METADATA_RIG\n"
              "if TYPE_CHECKING:\n    from ..valve import pipeline\n"
              "def f():\n    import servopneu.datasets.rigs\n")
    found = _imports_in(source, "servopneu.identify.logs.probe", package=False,
                        modules={"servopneu.identify.logs.layout", "servopneu.identify.valve.pipeline"})
    assert {"servopneu.identify.logs.layout", "servopneu.identify.valve.pipeline", "servopneu.datasets.rigs"} <= found
    assert _layer("servopneu.datasets.rigs") == "datasets"
    # the cycle check counts what runs: the annotations-only import is not an edge there
    ran = _imports_in(source, "servopneu.identify.logs.probe", package=False,
                      modules={"servopneu.identify.logs.layout", "servopneu.identify.valve.pipeline"}, runtime=True)
    assert "servopneu.identify.valve.pipeline" not in ran and "servopneu.datasets.rigs" in ran


def test_no_import_cycles() -> None:
    graph = _graph()
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(module: str) -> None:
        state[module] = 1
        path.append(module)
        for other in sorted(graph[module]):
            if state.get(other) == 1:
                cycle = path[path.index(other):] + [other]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if other not in state:
                visit(other)
        path.pop()
        state[module] = 2

    for module in sorted(graph):
        if module not in state:
            visit(module)
    assert len(graph) > 100  # the scan found the project's modules


def test_packages_load_lazily_through_one_helper() -> None:
    """Every package ``__init__`` takes its ``__getattr__``/``__dir__`` from servopneu._lazy, and no
    other module writes its own."""
    for layer in LAYERS:
        for path in _modules(layer):
            text = path.read_text(encoding="utf-8")
            rel = path.relative_to(ROOT)
            assert "def __getattr__" not in text, f"{rel} defines its own __getattr__: use servopneu._lazy.lazy_namespace"
            if path.name == "__init__.py":
                assert "lazy_namespace(__name__" in text, f"{rel} does not use servopneu._lazy.lazy_namespace"


@pytest.mark.parametrize("layer", LAYERS)
def test_modules_are_small_and_explicit(layer: str) -> None:
    for path in _modules(layer):
        text = path.read_text(encoding="utf-8")
        assert text.count("\n") <= 600, f"{path.relative_to(ROOT)} has {text.count(chr(10))} lines (limit ~600)"
        tree = ast.parse(text)
        stars = [n for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and any(a.name == "*" for a in n.names)]
        assert not stars, f"{path.relative_to(ROOT)} uses import *"


@pytest.mark.parametrize("layer", LAYERS)
def test_no_public_name_is_also_a_submodule(layer: str) -> None:
    """A package attribute named like one of its submodules is replaced by that module as soon as
    anything imports the submodule (``servopneu.datasets.generate`` once did this)."""
    import importlib

    package = importlib.import_module(f"servopneu.{layer}")
    submodules = {p.stem for p in (ROOT / layer).glob("*.py")} | {p.name for p in (ROOT / layer).iterdir() if p.is_dir()}
    clashes = sorted(set(package.__all__) & submodules)
    assert not clashes, f"servopneu.{layer} exports {clashes}, which are also its submodules"
