"""The rooms of the package (issue 17): `harness.fmi` opens and calls FMUs and imports nothing
of `harness` but `harness.errors`; only `harness.cli` (and `python -m harness`) imports
`harness.cli`; neither `harness` nor `continuation` has an import circle (every import
counted, also those inside functions, except those only for type checkers)."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("harness", "continuation")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _type_checking_lines(tree: ast.Module) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def _imports(path: Path) -> set[str]:
    """The modules of PACKAGES that the file at `path` imports (a name imported from a package
    counts as its submodule when there is one)."""
    module = _module_name(path)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = _type_checking_lines(tree)
    found: set[str] = set()
    for node in ast.walk(tree):
        if getattr(node, "lineno", None) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            submodules = {f"{target}.{a.name}" for a in node.names if _exists(f"{target}.{a.name}")}
            # `from . import x` imports the package's __init__ only when x is not a submodule
            whole = len(submodules) == len(node.names)
            found.update(submodules if whole else submodules | {target})
    return {m for m in found if m.split(".")[0] in PACKAGES and _exists(m)}


def _exists(module: str) -> bool:
    path = ROOT.joinpath(*module.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _graph() -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py") if "fmus" not in p.parts]
    return {_module_name(p): _imports(p) - {_module_name(p)} for p in files}


GRAPH = _graph()


def test_the_fmi_room_imports_only_the_errors():
    outside = {(m, d) for m, deps in GRAPH.items() if m.startswith("harness.fmi")
               for d in deps if d.startswith("harness") and not d.startswith("harness.fmi")
               and d not in ("harness", "harness.errors")}
    assert not outside, sorted(outside)


def test_only_the_command_line_imports_the_command_line():
    # harness.__main__ (`python -m harness`) is the command line's front door
    users = {m for m, deps in GRAPH.items()
             if not m.startswith("harness.cli") and m != "harness.__main__"
             and any(d.startswith("harness.cli") for d in deps)}
    assert not users, sorted(users)


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_circle(package):
    # A package's __init__ may name its submodules (lazy exports); an edge into an __init__
    # is an edge into the package, so package -> submodule -> package is not a circle here.
    graph = {m: {d for d in deps if d.startswith(package) and d != package}
             for m, deps in GRAPH.items() if m.startswith(package) and m != package}
    circles = []
    state: dict[str, int] = {}

    def visit(node: str, path: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                circles.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert not circles, circles
