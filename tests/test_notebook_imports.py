"""Every name a notebook imports from the package exists, checked without running the notebook.

Executing the notebooks takes minutes and belongs to the slow run; a module that moves or a
name that is renamed breaks a notebook at its first cell, and this quick check catches that in
the default run.
"""

from __future__ import annotations

import ast
import importlib
import json
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _code_of(path: pathlib.Path) -> str:
    cells = json.loads(path.read_text())["cells"]
    lines = []
    for cell in cells:
        if cell["cell_type"] != "code":
            continue
        for line in "".join(cell["source"]).splitlines():
            lines.append("" if line.lstrip().startswith(("%", "!")) else line)
    return "\n".join(lines)


def _package_imports(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("shiproute_jax"):
            for alias in node.names:
                yield node.module, alias.name
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("shiproute_jax"):
                    yield alias.name, None


def _top_level_uses(tree: ast.AST, alias: str):
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id == alias:
            yield node.attr


def test_the_notebooks_are_found():
    assert len(NOTEBOOKS) >= 5


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_imports_resolve(path):
    tree = ast.parse(_code_of(path), filename=str(path))
    missing = []
    for module_name, name in _package_imports(tree):
        module = importlib.import_module(module_name)
        if name is not None and name != "*" and not hasattr(module, name):
            missing.append(f"{module_name}.{name}")
    package = importlib.import_module("shiproute_jax")
    for attribute in set(_top_level_uses(tree, "sr")):
        if not hasattr(package, attribute):
            missing.append(f"shiproute_jax.{attribute} (as sr.{attribute})")
    assert not missing, f"{path.name} imports names that do not exist: {', '.join(sorted(missing))}"
