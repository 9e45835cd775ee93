"""Imports name the module that holds a name: no façade modules that only re-export others' names.

``experiments/validate.py`` and ``experiments/budget.py`` once re-exported the concern modules
of ``validation/`` and ``render_budget/``; they are gone, and these tests keep them (and any new
module made only of imports) from coming back.
"""

from __future__ import annotations

import ast
import importlib.util
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS: dict[str, str] = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
    "package-dir"
]

RETIRED = {
    "polarwater_experiments.validate": "polarwater_experiments.validation",
    "polarwater_experiments.budget": "polarwater_experiments.render_budget",
}
"""Retired façade -> the package whose concern modules hold its names."""

DOTTED = re.compile(r"polarwater_experiments\.(?:validate|budget)\b|experiments/(?:validate|budget)\.py\b")
"""A retired façade named in text: its dotted name (import, ``python -m``, registry string) or its file."""


def _python_files() -> list[Path]:
    folders = [*PACKAGE_DIRS.values(), "tests", "tools"]
    files = (p for folder in folders for p in (ROOT / folder).rglob("*.py"))
    return sorted(p for p in files if "__pycache__" not in p.parts)


def _text_files() -> list[Path]:
    docs = [ROOT / "README.md", ROOT / "Makefile", ROOT / "pyproject.toml", *(ROOT / "docs").rglob("*.md")]
    return _python_files() + [p for p in docs if p.is_file()] + sorted((ROOT / "tools").glob("*.sh"))


def retired_imports(source: str) -> list[str]:
    """The import statements of ``source`` that go through a retired façade, as ``line: module``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module, *(f"{node.module}.{alias.name}" for alias in node.names)]
        elif isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        else:
            continue
        found += [f"{node.lineno}: {name}" for name in names if name in RETIRED]
    return found


def test_no_module_imports_through_a_retired_facade():
    found = {
        str(path.relative_to(ROOT)): hits
        for path in _python_files()
        if (hits := retired_imports(path.read_text(encoding="utf-8")))
    }
    assert not found, f"import from the concern modules instead ({RETIRED}): {found}"
    # the scan sees each way of importing through a façade, and passes the concern modules
    assert retired_imports("import numpy\nfrom polarwater_experiments import report, budget as b") == [
        "2: polarwater_experiments.budget"
    ]
    assert retired_imports("def f():\n    from polarwater_experiments.validate import SOURCES") == [
        "2: polarwater_experiments.validate"
    ]
    assert retired_imports("import polarwater_experiments.budget") == ["1: polarwater_experiments.budget"]
    assert retired_imports("from polarwater_experiments.validation.cases import SOURCES") == []


def test_no_code_string_or_doc_names_a_retired_facade():
    found = [
        f"{path.relative_to(ROOT)}:{number}"
        for path in _text_files()
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if DOTTED.search(line) and path.name != Path(__file__).name
    ]
    assert not found, found
    assert DOTTED.search('STUDY = "polarwater_experiments.validate:run"')  # a registry string counts
    assert not DOTTED.search("polarwater_experiments.validation.cases")


def test_the_retired_facades_are_not_importable():
    for name in RETIRED:
        assert importlib.util.find_spec(name) is None, name


def _only_imports(tree: ast.Module) -> bool:
    """Whether a module defines nothing of its own: a docstring, imports and ``__all__`` at most."""
    for node in tree.body:
        if isinstance(node, ast.Import | ast.ImportFrom):
            continue
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            continue
        targets = node.targets if isinstance(node, ast.Assign) else []
        if targets and all(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            continue
        return False
    return any(isinstance(node, ast.ImportFrom) for node in tree.body)


def test_no_package_module_is_a_facade_of_imports():
    modules = [p for folder in PACKAGE_DIRS.values() for p in (ROOT / folder).rglob("*.py")]
    facades = [
        str(p.relative_to(ROOT))
        for p in modules
        if p.name not in ("__init__.py", "__main__.py")
        and _only_imports(ast.parse(p.read_text(encoding="utf-8")))
    ]
    assert not facades, f"modules that only re-export: {facades}"
    assert _only_imports(ast.parse('"""A façade."""\nfrom a.b import c\n__all__ = ["c"]\n'))
    assert not _only_imports(ast.parse("from a.b import c\n\ndef d():\n    return c\n"))
