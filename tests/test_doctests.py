"""Run the numpydoc examples of every module of the four packages as tests.

The modules are found by walking the installed packages (``polarwater_simulator``,
``polarwater_detector``, ``polarwater_experiments``, ``polarwater_scenes``), not from a list,
so a new module's examples run without a line here. They are imported by their installed
names, so each is imported once, not a second time under its folder's name. Mitsuba plugin
modules, which cannot be imported before a variant is set, load the test variant first.
"""

from __future__ import annotations

import doctest
import importlib
import pkgutil
from types import ModuleType

import pytest

PACKAGES = ("polarwater_simulator", "polarwater_detector", "polarwater_experiments", "polarwater_scenes")
SKIPPED = {"polarwater_experiments.__main__"}  # runs the command line when imported
MIN_EXAMPLES = 203
"""Examples found over all modules when this runner replaced three hand-kept lists
(124 then ran, 192 existed; 203 after issue 24); adding examples raises it, losing one fails the count."""
KNOWN_FAILURES: dict[str, str] = {}
"""Modules whose examples are known to fail, with the reason (none now)."""
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def module_names() -> list[str]:
    """Every module and subpackage of :data:`PACKAGES`, but :data:`SKIPPED`."""
    names = []
    for package in PACKAGES:
        root = importlib.import_module(package)
        names.append(package)
        names += [info.name for info in pkgutil.walk_packages(root.__path__, f"{package}.")]
    return [name for name in names if name not in SKIPPED]


MODULES = module_names()


def needs_variant(error: Exception) -> bool:
    """Tell whether an import failed only because no Mitsuba variant is set."""
    return isinstance(error, AttributeError) and "before setting a variant" in str(error)


def load(name: str, request: pytest.FixtureRequest | None = None) -> ModuleType | None:
    """Import ``name``; a plugin module loads the test variant first (``None`` without ``request``)."""
    from polarwater_simulator.backend import configure_llvm

    configure_llvm()  # before a plugin module's import brings in drjit, as the variant fixture would
    try:
        return importlib.import_module(name)
    except AttributeError as error:
        if not needs_variant(error):
            raise
        if request is None:
            return None
        request.getfixturevalue("mi")
        return importlib.import_module(name)


def examples(module: ModuleType) -> int:
    """The number of examples in ``module``'s docstrings."""
    return sum(len(test.examples) for test in doctest.DocTestFinder().find(module))


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(name, marks=pytest.mark.xfail(reason=KNOWN_FAILURES[name]))
        if name in KNOWN_FAILURES
        else name
        for name in MODULES
    ],
)
def test_module_examples(name: str, request: pytest.FixtureRequest) -> None:
    module = load(name, request)
    assert module is not None
    result = doctest.testmod(module, optionflags=FLAGS, report=False)
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {name}"


def test_the_walk_finds_every_package_and_at_least_the_measured_examples(capsys) -> None:
    counts = {name: examples(module) for name in MODULES if (module := load(name)) is not None}
    total = sum(counts.values())
    with capsys.disabled():
        print(f"\n{total} doctest examples in {sum(map(bool, counts.values()))} of {len(MODULES)} modules")
    assert set(PACKAGES) <= set(MODULES) and "polarwater_detector.geometry_errors" in MODULES
    assert total >= MIN_EXAMPLES, f"{total} examples, fewer than the {MIN_EXAMPLES} measured"
