"""The library's layout holds its aims (issue 10): no import cycle inside ``mpcgraph_lib``, no
private name of one library module used by another, no module over 800 lines and no function
over 80 lines of code (docstring, blank and comment lines not counted).

Read from the source with :mod:`ast` (imports inside functions count too: a lazy import hides a
cycle from the interpreter, not from the reader).  Known exceptions are listed with their reason;
a listed exception that no longer occurs fails too, so the lists only shrink.
"""

from __future__ import annotations

import ast
from pathlib import Path

import mpcgraph_lib

PACKAGE = Path(mpcgraph_lib.__file__).parent
MAX_MODULE_LINES = 800
MAX_FUNCTION_LOC = 80

#: Functions still over the limit, with the reason (to be split by their owners).
LONG_FUNCTIONS: dict[str, str] = {}

#: Private names still used across modules, with the reason.
PRIVATE_USES: dict[tuple[str, str, str], str] = {}

#: Modules still over the limit, with the reason.
LONG_MODULES: dict[str, str] = {}


def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def imports(name: str, path: Path, known: dict[str, Path]) -> tuple[set[str], list[tuple[str, str]]]:
    """Library modules imported by a module, and the private names it takes from them."""
    tree = ast.parse(path.read_text())
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    targets: set[str] = set()
    private: list[tuple[str, str]] = []
    aliases: dict[str, str] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = ".".join(package[: len(package) - node.level + 1] + [node.module or ""]).strip(".")
            if node.level == 0:
                base = node.module or ""
            if not base.startswith("mpcgraph_lib"):
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if sub in known:
                    targets.add(sub)
                    aliases[alias.asname or alias.name] = sub
                else:
                    targets.add(base)
                    if alias.name.startswith("_"):
                        private.append((base, alias.name))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in known:
                    targets.add(alias.name)
                    aliases[alias.asname or alias.name] = alias.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases:
            if node.attr.startswith("_") and not node.attr.startswith("__"):
                private.append((aliases[node.value.id], node.attr))
    targets.discard(name)
    return targets, [(mod, attr) for mod, attr in private if mod != name]


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in graph:
        if v not in index:
            visit(v)
    return groups


def lines_of_code(node: ast.AST, source: list[str]) -> int:
    body = getattr(node, "body", [])
    doc: set[int] = set()
    if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
        if isinstance(body[0].value.value, str):
            doc = set(range(body[0].lineno, body[0].end_lineno + 1))
    return sum(
        1
        for i in range(node.lineno, node.end_lineno + 1)
        if i not in doc and source[i - 1].strip() and not source[i - 1].strip().startswith("#")
    )


def test_no_import_cycle():
    known = modules()
    graph = {name: {t for t in imports(name, path, known)[0] if t in known} for name, path in known.items()}
    # a package imports its own submodules to re-export them: that edge is not a cycle
    for name in graph:
        graph[name] = {t for t in graph[name] if not t.startswith(name + ".")}
    assert cycles(graph) == []


def test_no_private_name_used_across_modules():
    known = modules()
    found = {(name, mod, attr) for name, path in known.items() for mod, attr in imports(name, path, known)[1]}
    assert found == set(PRIVATE_USES), sorted(found ^ set(PRIVATE_USES))


def test_module_size():
    long = {name: n for name, path in modules().items() if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES}
    assert set(long) == set(LONG_MODULES), {k: long.get(k) for k in set(long) ^ set(LONG_MODULES)}


def test_function_size():
    long = {}
    for name, path in modules().items():
        source = path.read_text().splitlines()
        for node in ast.walk(ast.parse("\n".join(source))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = lines_of_code(node, source)
                if n > MAX_FUNCTION_LOC:
                    long[f"{name}.{node.name}"] = n
    assert set(long) == set(LONG_FUNCTIONS), {k: long.get(k) for k in set(long) ^ set(LONG_FUNCTIONS)}


def test_public_api_is_reexported_lazily():
    """``mpcgraph_lib.prepare`` and friends are the topic modules' objects, and importing the
    package alone loads none of them (numpy, CasADi stay unloaded until a name is used)."""
    import importlib
    import subprocess
    import sys

    for name in mpcgraph_lib.__all__:
        if name == "__version__":
            continue
        obj = getattr(mpcgraph_lib, name)
        assert obj.__module__.startswith("mpcgraph_lib."), name
        assert getattr(importlib.import_module(obj.__module__), name) is obj, name
    probe = "import sys, mpcgraph_lib; print(sorted(m for m in ('numpy', 'casadi', 'mpcgraph_lib.simulate') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]", out
