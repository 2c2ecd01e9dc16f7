"""The packages' layering: ``recorder → sessions ← localizer ← viewer``, the wiring (``magloc_app``,
``magloc_cli``) above them all, and no import circle between modules (lazy imports inside functions
count; imports under ``if TYPE_CHECKING:`` do not)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("sessions", "recorder", "localizer", "viewer", "magloc_app")
MAY_IMPORT = {
    "sessions": set(),
    "recorder": {"sessions"},
    "localizer": {"sessions"},
    "viewer": {"localizer", "sessions"},
    "magloc_app": {"localizer", "sessions", "recorder", "viewer"},
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _type_checking_lines(tree: ast.Module) -> set[int]:
    lines: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            for child in node.body:
                lines.update(range(child.lineno, (child.end_lineno or child.lineno) + 1))
    return lines


def _imports(path: Path) -> set[str]:
    """Every module this file imports, resolved to absolute names."""
    tree = ast.parse(path.read_text())
    skip = _type_checking_lines(tree)
    name = _module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(tree):
        if getattr(node, "lineno", 0) in skip:
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)  # `from . import model` names a module
    return out


def _graph() -> dict[str, set[str]]:
    files = [p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")]
    modules = {_module_name(p): p for p in files}
    return {m: {i for i in _imports(p) if i in modules and i != m} for m, p in modules.items()}


def test_no_package_imports_one_above_it() -> None:
    wrong = []
    for module, deps in _graph().items():
        own = module.split(".")[0]
        for dep in deps:
            other = dep.split(".")[0]
            if other != own and other not in MAY_IMPORT[own]:
                wrong.append(f"{module} imports {dep}")
    assert not wrong, wrong


def test_no_import_circles() -> None:
    graph = _graph()
    cycles: list[list[str]] = []
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(graph[m]):
            if state.get(d) == 1:
                cycles.append([*stack[stack.index(d) :], d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m)
    # a package's __init__ re-exporting its modules is not a circle of ideas: skip cycles through one
    real = [c for c in cycles if not any(_is_facade(graph, m) for m in c)]
    assert not real, real


def _is_facade(graph: dict[str, set[str]], module: str) -> bool:
    """A package __init__ (it may import its submodules, which may import names from it)."""
    return any(other.startswith(module + ".") for other in graph) and module in PACKAGES


def test_the_graph_sees_the_known_edges() -> None:
    """The checks above can fail: the parser finds edges that exist."""
    graph = _graph()
    assert "sessions" in graph["recorder.survey"] or "sessions.hdf5" in graph["recorder.survey"]
    assert "localizer.estimator" in graph["magloc_app.demo"] or any(
        d.startswith("localizer") for d in graph["magloc_app.demo"]
    )
    assert "localizer.placement" in graph["localizer.joins"]
