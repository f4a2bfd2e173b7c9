"""Imports point one way: app.cli -> app.page -> app.logic -> annotators -> dante (read from the source);
no module holds more than one job (its length)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def imported(package: str) -> dict[str, set[str]]:
    """For each module file under `package` (a dotted name), every module it imports, at any depth."""
    found: dict[str, set[str]] = {}
    for path in sorted((ROOT / package.replace(".", "/")).rglob("*.py")):
        names: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module)
                names.update(f"{node.module}.{alias.name}" for alias in node.names)
        found[str(path.relative_to(ROOT))] = names
    return found


def offenders(package: str, forbidden: tuple[str, ...]) -> list[str]:
    return [f"{file} imports {name}" for file, names in imported(package).items() for name in sorted(names)
            if any(name == f or name.startswith(f + ".") for f in forbidden)]


@pytest.mark.parametrize(("package", "forbidden"), [
    ("dante", ("annotators", "app", "viser")),
    ("annotators", ("app", "viser")),
    ("app.logic", ("app.page", "app.cli", "viser")),
    ("app.page", ("app.cli",)),
])
def test_a_layer_imports_nothing_above_it(package, forbidden):
    """dante/ imports neither annotators/ nor app/; the page's logic imports no viser and nothing of the
    page or the command line; the page imports nothing of the command line."""
    assert offenders(package, forbidden) == []


@pytest.mark.parametrize("package", ["app", "annotators", "dante"])
def test_the_installed_packages_hold_no_test_support(package):
    """Driving a browser (playwright) and the page driver live beside the benchmarks, not in what installs."""
    assert offenders(package, ("playwright", "_page_driver", "pytest")) == []


def test_relative_imports_stay_inside_their_package():
    """app/ names its modules in full (app.logic.session), so a file's layer is read from its imports."""
    relative = [str(path.relative_to(ROOT)) for path in (ROOT / "app").rglob("*.py")
                if any(isinstance(n, ast.ImportFrom) and n.level for n in ast.walk(ast.parse(path.read_text())))]
    assert relative == []


MOST_LINES = 450  # a module longer than this holds more than one job: split it by job


def test_no_module_is_longer_than_one_job():
    """No module of app/, annotators/, dante/ or benchmarks/ is over MOST_LINES lines."""
    long = {str(p.relative_to(ROOT)): n for folder in ("app", "annotators", "dante", "benchmarks")
            for p in sorted((ROOT / folder).rglob("*.py")) if (n := len(p.read_text().splitlines())) > MOST_LINES}
    assert long == {}


@pytest.mark.parametrize("package", ["dante", "dante.data", "dante.learn", "dante.live", "annotators.human"])
def test_every_lazy_export_of_a_package_is_there(package):
    """Each name a package exports lazily (dante/lazy.py) resolves to the object its module defines."""
    import importlib

    module = importlib.import_module(package)
    missing = []
    for name in module.__all__:
        try:
            getattr(module, name)
        except (AttributeError, ImportError) as e:
            missing.append(f"{name}: {e}")
    assert missing == []


def import_graph() -> dict[str, set[str]]:
    """Module -> the project's modules it imports (deferred imports included; a package's __init__, which
    only names its lazy exports, left out)."""
    graph = {}
    for package in ("annotators", "app", "dante"):
        for file, names in imported(package).items():
            if not file.endswith("__init__.py"):
                graph[file[:-3].replace("/", ".")] = names

    def module_of(name: str) -> str:
        while name and name not in graph:
            name = name.rpartition(".")[0]
        return name

    return {m: {module_of(n) for n in names} - {"", m} for m, names in graph.items()}


def test_no_two_modules_import_each_other_at_any_depth():
    """No import cycle, not even one hidden by an import inside a function (methods <-> baselines was)."""
    graph, cycles = import_graph(), []

    def walk(module, path):
        for nxt in sorted(graph.get(module, ())):
            if nxt in path:
                cycles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in done:
                walk(nxt, path + [nxt])
        done.add(module)

    done: set[str] = set()
    for module in sorted(graph):
        if module not in done:
            walk(module, [module])
    assert cycles == []
