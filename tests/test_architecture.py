"""Architecture rules of docs/reference/api/index.md, checked on the sources.

- Dependencies point one way: plant <- controller <- datasets <- identify.
- No module over ~600 lines; no ``import *``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("plant", "controller", "datasets", "identify")


def _modules(layer: str) -> list[Path]:
    return sorted((ROOT / layer).rglob("*.py"))


def _imported_layers(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: set[str] = set()
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        for name in names:
            parts = name.split(".")
            if parts[0] == "servopneu" and len(parts) > 1 and parts[1] in LAYERS:
                found.add(parts[1])
    return found


@pytest.mark.parametrize("layer", LAYERS)
def test_imports_point_one_way(layer: str) -> None:
    allowed = set(LAYERS[: LAYERS.index(layer) + 1])
    for path in _modules(layer):
        bad = _imported_layers(path) - allowed
        assert not bad, f"{path.relative_to(ROOT)} imports {sorted(bad)}; {layer} may import only {sorted(allowed)}"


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
