"""The import graph: no cycle between modules, and no edge up the layers of docs/architecture.md."""

import ast
from pathlib import Path

import evoskill

ROOT = Path(evoskill.__file__).parent

# Lower layers first; a module may import the layers below its own, and its own package.
LAYERS = [
    {"errors", "suggest", "validation", "blas"},
    {"tomlfile", "atomic"},
    {"data", "preprocess", "cluster", "hmm"},  # the datasets and the engines
    {"qs"},
    {"candidate", "feature_cache", "fitness"},
    {"search"},
    {"automaton", "report"},
    {"cli"},
]
SAME_LAYER = {("preprocess", "data"), ("fitness", "candidate"), ("fitness", "feature_cache"), ("report", "automaton")}  # (importer, imported)


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports() -> dict[str, set[str]]:
    """Module -> the evoskill modules it imports (anywhere in its body, lazily or not)."""
    graph = {}
    for path in ROOT.rglob("*.py"):
        name = module_name(path)
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        targets = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names if a.name.startswith("evoskill")}
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                    module = f"{base}.{node.module}" if node.module else base
                else:
                    module = node.module or ""
                if module.startswith("evoskill"):
                    submodules = {f"{module}.{a.name}" for a in node.names if _is_module(f"{module}.{a.name}")}
                    targets |= submodules or {module}
        # importing a submodule imports its packages first: those edges are no dependency
        graph[name] = {t for t in targets if t != name and not name.startswith(t + ".")}
    return graph


def _is_module(name: str) -> bool:
    path = ROOT.parent / name.replace(".", "/")
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def top(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "evoskill"


def layer(module: str) -> int:
    name = top(module)
    for index, members in enumerate(LAYERS):
        if name in members:
            return index
    raise AssertionError(f"{module} is in no layer of tests/test_architecture.py")


def test_no_import_goes_up_a_layer():
    def allowed(a: str, b: str) -> bool:
        if "evoskill" in (top(a), top(b)) or top(a) == top(b):
            return True
        return layer(b) < layer(a) or (top(a), top(b)) in SAME_LAYER

    assert [f"{a} -> {b}" for a, targets in imports().items() for b in targets if not allowed(a, b)] == []


def test_the_module_graph_has_no_cycle():
    graph = imports()
    state: dict[str, int] = {}
    cycles = []

    def visit(node, path):
        state[node] = 1
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                cycles.append(" -> ".join(path[path.index(target):] + [target]))
            elif target in graph and target not in state:
                visit(target, path + [target])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert cycles == []
