"""The house rules of the import graph, read from the source (every import statement, those inside
functions included; ``if TYPE_CHECKING:`` blocks are not imports at run time):

- no import circle: no module imports one that imports it back, directly or through others;
- tasnsc/ never imports sim/, experiments/, scenarios/ or SUMO;
- inside tasnsc/ the subpackages are layered: curbside < data < evaluation < learning < predictors
  (a module imports only its own layer and those below);
- no module of tasnsc/, sim/ or experiments/ is over 400 lines.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("tasnsc", "sim", "experiments", "scenarios")
LAYERS = ("curbside", "data", "evaluation", "learning", "predictors")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _runtime_imports(tree: ast.AST):
    """Import nodes outside ``if TYPE_CHECKING:`` blocks."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for b in node.body for n in ast.walk(b))
    return [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom)) and id(n) not in skip]


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = graph.setdefault(name, set())
        for node in _runtime_imports(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                base = node.module or ""
                if node.level:
                    up = package.split(".")
                    up = up[:len(up) - (node.level - 1)]
                    base = ".".join(up + ([node.module] if node.module else []))
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in mods else base for a in node.names]
            edges.update(t for t in targets if t in mods or t.split(".")[0] not in PACKAGES)
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n):
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if m not in graph:
                continue
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state:
                found = visit(m)
                if found:
                    return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state:
            found = visit(n)
            if found:
                return found
    return None


@pytest.fixture(scope="module")
def graph():
    return _graph()


def test_no_import_circles(graph):
    assert _cycle(graph) is None, " -> ".join(_cycle(graph) or [])


def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_the_library_never_imports_the_simulation_or_the_experiments(graph):
    banned = ("sim", "experiments", "scenarios", "libsumo", "traci", "sumolib", "sumo", "jupedsim")
    bad = sorted((m, t) for m, ts in graph.items() if m.startswith("tasnsc") for t in ts
                 if t.split(".")[0] in banned)
    assert not bad, bad


def test_the_library_subpackages_are_layered(graph):
    def layer(m):
        parts = m.split(".")
        return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None

    bad = sorted((m, t) for m, ts in graph.items() if layer(m) is not None for t in ts
                 if t.startswith("tasnsc.") and layer(t) is not None and layer(t) > layer(m))
    assert not bad, bad


def test_no_module_is_over_400_lines():
    long = {str(p.relative_to(ROOT)): n for pkg in ("tasnsc", "sim", "experiments") for p in (ROOT / pkg).rglob("*.py")
            if (n := len(p.read_text().splitlines())) > 400}
    assert not long, long
