"""The package's structure: no import circle between lietraj's modules (counting imports inside functions too), every
subpackage installed, no module over 400 lines."""

from __future__ import annotations

import ast
from pathlib import Path

import lietraj

PACKAGE = Path(lietraj.__file__).resolve().parent


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports_of(path: Path, modules: set[str]) -> set[str]:
    """The lietraj modules ``path`` imports, anywhere in it (a name imported from a package counts as its
    module when it is one, else as the package)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names if alias.name in modules}
        elif isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            source = node.module if node.level == 0 else ".".join(p for p in (base, node.module) if p)
            for alias in node.names:
                if f"{source}.{alias.name}" in modules:
                    found.add(f"{source}.{alias.name}")
                elif source in modules:
                    found.add(source)
    return found - {name}


def import_graph(root: Path) -> dict[str, set[str]]:
    paths = sorted(root.rglob("*.py"))
    modules = {module_name(p) for p in paths}
    return {module_name(p): imports_of(p, modules) for p in paths}


def circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (a list of modules, its first repeated at its end), or None."""
    state: dict[str, str] = {}
    stack: list[str] = []

    def visit(module: str) -> list[str] | None:
        state[module] = "open"
        stack.append(module)
        for target in sorted(graph.get(module, ())):
            if state.get(target) == "open":
                return stack[stack.index(target):] + [target]
            if target not in state and (found := visit(target)):
                return found
        state[module] = "done"
        stack.pop()
        return None

    for module in sorted(graph):
        if module not in state and (found := visit(module)):
            return found
    return None


def test_the_circle_finder_finds_a_circle():
    assert circle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert circle({"a": {"b"}, "b": set()}) is None


def test_no_import_circle():
    """Once cli -> ablation -> report -> ablation; the study's row helpers now live in lietraj.study.rows."""
    graph = import_graph(PACKAGE)
    assert graph["lietraj.study.report"] >= {"lietraj.study.ablation", "lietraj.study.rows"}  # the graph sees imports
    assert "lietraj.study.report" in graph["lietraj.study.cli"]  # and imports inside functions
    assert circle(graph) is None


def test_every_subpackage_is_installed():
    """pyproject lists its packages by hand: a package folder missing from the list works from the source
    tree (as the tests run) but not from `pip install .`."""
    import tomllib

    listed = set(tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    folders = {"lietraj." + ".".join(init.parent.relative_to(PACKAGE).parts) if init.parent != PACKAGE else "lietraj"
               for init in PACKAGE.rglob("__init__.py")}
    assert folders <= listed, sorted(folders - listed)


#: The longest a module of lietraj may be, in lines.
MAX_LINES = 400


def test_no_module_is_over_400_lines():
    lengths = {str(path.relative_to(PACKAGE)): len(path.read_text().splitlines()) for path in PACKAGE.rglob("*.py")}
    assert len(lengths) > 50 and max(lengths.values()) > 100  # every module is counted
    assert {name: n for name, n in lengths.items() if n > MAX_LINES} == {}
