"""The code's shape, read with ``ast``: small public functions, one-way
package dependencies and no import cycles.

- No public function or method of the project's packages takes more than
  MAX_PARAMETERS parameters (self and cls not counted; keyword-only, *args and
  **kwargs counted) or spans more than MAX_LINES lines (``def`` to last line,
  docstring included).
- Packages import one way: kinematics <- formats <- systems <- diagrams, and
  kinematics, formats <- identification. identification runs on real data
  with no simulator, so it never imports systems or diagrams (nor they it);
  only triadcal joins them.
- No module imports itself through others, function-level imports included
  (an import inside a function hides a cycle from Python, not from this
  test).
"""

import ast
import pathlib
import textwrap

import pytest

ROOT = pathlib.Path(__file__).resolve().parent.parent

MAX_PARAMETERS = 10
MAX_LINES = 100

#: Project packages each package may import (itself included); third-party
#: imports are not restricted.
ALLOWED_IMPORTS = {
    "kinematics": {"kinematics"},
    "formats": {"kinematics", "formats"},
    "systems": {"kinematics", "formats", "systems"},
    "diagrams": {"kinematics", "formats", "systems", "diagrams"},
    "identification": {"kinematics", "formats", "identification"},
    "triadcal": {"kinematics", "formats", "systems", "diagrams", "identification", "triadcal"},
}
PACKAGES = tuple(ALLOWED_IMPORTS)

#: Functions still over a limit, each to be reshaped in its own package
#: (issue 9); an entry that is no longer needed fails the test, so the list
#: only shrinks.
KNOWN_OVER_LIMIT = set()


def _is_public(name):
    return not name.startswith("_") or (name.startswith("__") and name.endswith("__"))


def public_functions(tree):
    """(qualified name, node) of the module-level functions and the methods
    of module-level classes whose names are public (dunder methods included)."""
    out = []
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _is_public(node.name):
            out.append((node.name, node))
        elif isinstance(node, ast.ClassDef) and _is_public(node.name):
            for item in node.body:
                if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)) and _is_public(
                    item.name
                ):
                    out.append((f"{node.name}.{item.name}", item))
    return out


def parameter_count(node):
    """Parameters of a function node: positional-only, positional and
    keyword-only, plus one each for *args and **kwargs, without a leading
    self or cls."""
    a = node.args
    names = [p.arg for p in a.posonlyargs + a.args + a.kwonlyargs]
    if names and names[0] in ("self", "cls"):
        names = names[1:]
    return len(names) + (a.vararg is not None) + (a.kwarg is not None)


def line_count(node):
    """Lines from the ``def`` (decorators excluded) to the function's last line."""
    return node.end_lineno - node.lineno + 1


def _subpackage(module: str) -> str | None:
    """The project package a dotted module name belongs to: ``triadcal.X``
    for a top-level subpackage X, else ``triadcal`` (its command line);
    None for a third-party module."""
    parts = module.split(".")
    if parts[0] != "triadcal":
        return None
    if len(parts) > 1 and parts[1] in PACKAGES:
        return parts[1]
    return "triadcal"


def imported_modules(tree):
    """Dotted names of every absolute import of the project in a module,
    function-level imports included (``from a.b import c`` gives a.b, and
    a.b.c too in case c is a module)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names if _subpackage(alias.name))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if _subpackage(node.module):
                out.add(node.module)
                out.update(f"{node.module}.{alias.name}" for alias in node.names)
    return out


def imported_packages(tree):
    """The project packages a module imports (see `_subpackage`)."""
    return {_subpackage(m) for m in imported_modules(tree)}


def _modules():
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            yield package, path.relative_to(ROOT).as_posix(), ast.parse(path.read_text())


def _module_name(rel: str) -> str:
    """Dotted name of a project file, e.g. systems/servo.py -> triadcal.systems.servo."""
    parts = rel[: -len(".py")].split("/")
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts if parts[0] == "triadcal" else ["triadcal", *parts])


def import_cycles(graph):
    """Strongly connected components of more than one module, or a module
    importing itself, of ``graph`` {module: imported modules} (Tarjan)."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_measures_on_a_known_source():
    tree = ast.parse(
        textwrap.dedent(
            '''
            def f(a, b, /, c, *args, d, e=1, **kw):
                """Doc."""
                return 1

            class C:
                def m(self, x):
                    pass

                @classmethod
                def k(cls, x, y):
                    pass

                def _private(self, a, b, c, d, e, f, g, h, i, j, k, l):
                    pass

            def _hidden():
                pass

            def g():
                import triadcal.formats.campaign
                from triadcal.identification import identify
                from . import sibling
            '''
        )
    )
    found = {name: (parameter_count(n), line_count(n)) for name, n in public_functions(tree)}
    assert found == {"f": (7, 3), "C.m": (1, 2), "C.k": (2, 2), "g": (0, 4)}
    assert imported_packages(tree) == {"formats", "identification"}
    assert imported_modules(tree) == {
        "triadcal.formats.campaign",
        "triadcal.identification",
        "triadcal.identification.identify",
    }


def test_the_cycle_finder_on_a_known_graph():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a", "d"}, "e": {"f"}, "f": set()}
    assert sorted(import_cycles(graph)) == [["a", "b", "c"], ["d"]]


def test_no_module_imports_itself_through_others():
    graph = {}
    for _, rel, tree in _modules():
        graph[_module_name(rel)] = imported_modules(tree)
    # A package's __init__ is imported with any of its modules: not an edge
    # that a cycle may use unless the __init__ itself imports.
    packages = {_module_name(rel) for _, rel, _ in _modules() if rel.endswith("__init__.py")}
    for name, targets in graph.items():
        graph[name] = {t for t in targets if t in graph} - (packages - {name})
    cycles = import_cycles(graph)
    assert not cycles, f"import cycles: {cycles}"


def test_the_scan_sees_the_project():
    seen = {
        f"{rel}:{name}": parameter_count(node)
        for _, rel, tree in _modules()
        for name, node in public_functions(tree)
    }
    assert len(seen) > 200
    assert seen["identification/identify.py:identify_joint"] == 4
    assert seen["kinematics/dh.py:DHModel.forward_kinematics"] == 1


def test_public_functions_are_small():
    over = {}
    for _, rel, tree in _modules():
        for name, node in public_functions(tree):
            n, lines = parameter_count(node), line_count(node)
            if n > MAX_PARAMETERS or lines > MAX_LINES:
                over[f"{rel}:{name}"] = f"{n} parameters, {lines} lines (line {node.lineno})"
    new = {k: v for k, v in over.items() if k not in KNOWN_OVER_LIMIT}
    assert not new, (
        f"over {MAX_PARAMETERS} parameters or {MAX_LINES} lines (group options in a frozen "
        f"dataclass, split the function): {new}"
    )
    fixed = KNOWN_OVER_LIMIT - set(over)
    assert not fixed, f"within the limits now, remove from KNOWN_OVER_LIMIT: {sorted(fixed)}"


@pytest.mark.parametrize("package", PACKAGES)
def test_packages_import_one_way(package):
    wrong = {}
    for pkg, rel, tree in _modules():
        if pkg != package:
            continue
        bad = (imported_packages(tree) & set(PACKAGES)) - ALLOWED_IMPORTS[package]
        if bad:
            wrong[rel] = sorted(bad)
    assert not wrong, f"{package} may import only {sorted(ALLOWED_IMPORTS[package])}: {wrong}"
