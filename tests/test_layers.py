"""The package's shape: layers point one way, the import graph has no cycles, no function is longer
than a screen (60 lines; a class may be longer), and no free function reaches into an object's private
state. See acbook/__init__.py."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "acbook"
MAX_LINES = 60   # a function's lines, from its def to its last line (the docstring included)

# Layer of each module (higher layers may import lower ones and their own, never higher ones).
NETWORKS = {"nets", "envs", "buffers", "fitting", "configs"}  # fitting: critics fitted to targets (ch. 4-5)
EXPERIMENT_TOOLS = {"render"}  # acbook.render: a finished run's pictures, beside experiments/
# used by the chapters, above everything
BOOK_HELPERS = {"book", "exercises"}   # acbook.book: check, display, plots, profiles, evidence, report


def layer(module: str) -> int:
    parts = module.split(".")[1:]  # drop "acbook"
    head = parts[0] if parts else ""
    if head == "learners" or head == "policy":   # acbook.policy: a learner's trained policy on its own
        return 2
    if head == "experiments" or head in EXPERIMENT_TOOLS:
        return 3
    if head in ("cli", "__main__"):
        return 5
    if head in BOOK_HELPERS or head.startswith("exercises_"):   # each chapter's graders (exercises_ppo, ...)
        return 4
    if head in NETWORKS:
        return 1
    return 0  # the math: returns, tabular, losses, distributions, ...


def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PKG.rglob("*.py")):
        rel = path.relative_to(PKG.parent).with_suffix("")
        name = ".".join(rel.parts)
        out[name.removesuffix(".__init__")] = path
    return out


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """acbook modules imported by ``name`` (anywhere in the file, lazy imports included)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in known and t != name}
    return found


GRAPH = {name: imports(name, path, set(modules())) for name, path in modules().items()}


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_imports_point_down_the_layers(name):
    up = sorted(t for t in GRAPH[name] if layer(t) > layer(name) and t != "acbook")
    assert not up, f"{name} (layer {layer(name)}) imports higher layers: {up}"


def test_import_graph_has_no_cycles():
    state: dict[str, int] = {}

    def visit(n, stack):
        state[n] = 1
        for m in GRAPH[n]:
            if m == "acbook":
                continue
            if state.get(m) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(m):] + [m]))
            if m not in state:
                visit(m, stack + [m])
        state[n] = 2

    for n in GRAPH:
        if n not in state:
            visit(n, [n])


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_no_function_longer_than_a_screen(name):
    tree = ast.parse(modules()[name].read_text())
    long = [f"{n.name} ({n.end_lineno - n.lineno + 1} lines)" for n in ast.walk(tree)
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.end_lineno - n.lineno + 1 > MAX_LINES]
    assert not long, f"{name}: {long}"


def private_reaches(tree: ast.Module) -> list[str]:
    """``obj._name`` inside a module-level function, where ``obj`` is neither ``self``/``cls`` nor
    ``super()`` nor a module (a name the file imports, or a local bound to ``<module>.<attr>``):
    a free function reaching into another object's private state. Dunders are allowed."""
    imported = {(a.asname or a.name).split(".")[0] for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
                for a in n.names}
    found = []
    for fn in tree.body:
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        modules_here = set(imported)
        for n in ast.walk(fn):   # a local alias of a module's attribute: cpu = torch.cpu
            if isinstance(n, ast.Assign) and isinstance(n.value, ast.Attribute) and _root(n.value) in imported:
                modules_here |= {t.id for t in n.targets if isinstance(t, ast.Name)}
        for n in ast.walk(fn):
            if not isinstance(n, ast.Attribute) or not n.attr.startswith("_") or n.attr.endswith("__"):
                continue
            if isinstance(n.value, ast.Call) and isinstance(n.value.func, ast.Name) and n.value.func.id == "super":
                continue
            if isinstance(n.value, ast.Name) and n.value.id in {"self", "cls"} | modules_here:
                continue
            found.append(f"{fn.name}: {ast.unparse(n)} (line {n.lineno})")
    return found


def _root(node: ast.expr) -> str | None:
    while isinstance(node, ast.Attribute):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


@pytest.mark.parametrize("name", sorted(GRAPH))
def test_no_free_function_reaches_into_private_state(name):
    found = private_reaches(ast.parse(modules()[name].read_text()))
    assert not found, f"{name}: {found}"


def test_the_private_state_rule_sees_what_it_should():
    """The rule flags a free function's ``obj._x`` and lets methods, dunders, super() and modules pass."""
    code = ("import torch\n"
            "def bad(spec):\n    return spec._raw\n"
            "def fine(x):\n    cpu = torch.cpu\n    return x.__class__, torch._C, cpu._probe()\n"
            "class K:\n    def m(self, other):\n        return self._a, other._b\n")
    assert private_reaches(ast.parse(code)) == ["bad: spec._raw (line 3)"]
