"""The code's shape, read with ``ast``: small functions, short modules,
one-way package dependencies and no import cycles.

- No function or method of the project's packages, private and nested ones
  included, takes more than MAX_PARAMETERS parameters (self and cls not
  counted; keyword-only, *args and **kwargs counted) or spans more than
  MAX_LINES lines (``def`` to last line, docstring included).
- No module of the project's packages is longer than MAX_MODULE_LINES lines.
- Packages import one way: kinematics <- formats <- systems <- diagrams, and
  kinematics, formats <- identification. identification runs on real data
  with no simulator, so it never imports systems or diagrams (nor they it);
  only triadcal joins them.
- No module imports itself through others, within a package or across
  packages, function-level and relative imports included (an import inside a
  function hides a cycle from Python, not from this test).
"""

import ast
import textwrap

import pytest
from support import ROOT

MAX_PARAMETERS = 10
MAX_LINES = 100
MAX_MODULE_LINES = 800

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


def all_functions(tree):
    """(qualified name, node) of every function and method of a module,
    private and nested ones included: ``f``, ``C.m``, ``f.inner``,
    ``C.m.inner``, ``f.Local.m`` (functions inside ``if``/``try`` blocks
    too; lambdas are not functions here)."""
    out = []

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                out.append((prefix + child.name, child))
                visit(child, f"{prefix}{child.name}.")
            elif isinstance(child, ast.ClassDef):
                visit(child, f"{prefix}{child.name}.")
            else:
                visit(child, prefix)

    visit(tree, "")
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


def _absolute(node, module, is_package):
    """The dotted module an ``ImportFrom`` node names: its own for an absolute
    import; for a relative one, resolved from ``module`` (the importing
    module's dotted name, a package when ``is_package``), or None without it."""
    if node.level == 0:
        return node.module
    if module is None:
        return None
    parts = module.split(".") if is_package else module.split(".")[:-1]
    up = node.level - 1
    if up >= len(parts):
        return None
    base = parts[: len(parts) - up]
    return ".".join(base + ([node.module] if node.module else []))


def imported_modules(tree, module=None, is_package=False):
    """Dotted names of every import of the project in a module,
    function-level imports included (``from a.b import c`` gives a.b, and
    a.b.c too in case c is a module). Relative imports are resolved from
    ``module``, the module's own dotted name (a package's for an
    ``__init__``, ``is_package``), and skipped without it."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names if _subpackage(alias.name))
        elif isinstance(node, ast.ImportFrom):
            target = _absolute(node, module, is_package)
            if target and _subpackage(target):
                out.add(target)
                out.update(f"{target}.{alias.name}" for alias in node.names)
    return out


def imported_packages(tree, module=None, is_package=False):
    """The project packages a module imports (see `_subpackage`; arguments as
    `imported_modules`)."""
    return {_subpackage(m) for m in imported_modules(tree, module, is_package)}


def _sources():
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            yield package, path.relative_to(ROOT).as_posix(), path.read_text()


def _modules():
    for package, rel, text in _sources():
        yield package, rel, ast.parse(text)


def _module_name(rel: str) -> str:
    """Dotted name of a project file, e.g. systems/servo.py -> triadcal.systems.servo."""
    parts = rel[: -len(".py")].split("/")
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts if parts[0] == "triadcal" else ["triadcal", *parts])


def import_graph(modules):
    """{module: imported project modules} of ``modules`` {dotted name:
    (tree, is_package)}, edges to modules outside ``modules`` left out.

    An edge to a package names its ``__init__``; one that imports no project
    module has no edges of its own, so no cycle runs through it."""
    graph = {
        name: imported_modules(tree, name, is_package)
        for name, (tree, is_package) in modules.items()
    }
    return {name: {t for t in targets if t in graph} for name, targets in graph.items()}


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
                from ..motion.signal import lowpass

                def inner(a, *, b):
                    class Local:
                        def m(self):
                            pass

            if True:
                def h():
                    pass
            '''
        )
    )
    found = {name: (parameter_count(n), line_count(n)) for name, n in all_functions(tree)}
    assert found == {
        "f": (7, 3),
        "C.m": (1, 2),
        "C.k": (2, 2),
        "C._private": (12, 2),
        "_hidden": (0, 2),
        "g": (0, 10),
        "g.inner": (2, 4),
        "g.inner.Local.m": (0, 2),
        "h": (0, 2),
    }
    assert imported_packages(tree) == {"formats", "identification"}
    absolute = {
        "triadcal.formats.campaign",
        "triadcal.identification",
        "triadcal.identification.identify",
    }
    assert imported_modules(tree) == absolute
    # As the module triadcal.identification.report.plots: . is report, .. is
    # identification.
    assert imported_modules(tree, "triadcal.identification.report.plots") == absolute | {
        "triadcal.identification.report",
        "triadcal.identification.report.sibling",
        "triadcal.identification.motion.signal",
        "triadcal.identification.motion.signal.lowpass",
    }
    # As the package's __init__, . is the package itself.
    assert "triadcal.identification.report.sibling" in imported_modules(
        tree, "triadcal.identification.report", is_package=True
    )


def test_the_cycle_finder_on_a_known_graph():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a", "d"}, "e": {"f"}, "f": set()}
    assert sorted(import_cycles(graph)) == [["a", "b", "c"], ["d"]]


def test_the_cycle_check_sees_cycles_inside_a_package():
    def parse(source):
        return ast.parse(textwrap.dedent(source))

    modules = {
        # Module level one way, function level the other.
        "triadcal.formats.a": (parse("from triadcal.formats.b import x"), False),
        "triadcal.formats.b": (parse("def f():\n    import triadcal.formats.a"), False),
        # Relative imports, inside functions both ways.
        "triadcal.identification.report.c": (parse("def f():\n    from . import d"), False),
        "triadcal.identification.report.d": (parse("def f():\n    from .c import y"), False),
        # Through a package's __init__ that imports its module.
        "triadcal.systems": (parse("from .e import z"), True),
        "triadcal.systems.e": (parse("from triadcal.systems import w"), False),
        # No cycle: one way only.
        "triadcal.kinematics.f": (parse("from triadcal.kinematics import g"), False),
        "triadcal.kinematics.g": (parse("import numpy"), False),
    }
    assert sorted(import_cycles(import_graph(modules))) == [
        ["triadcal.formats.a", "triadcal.formats.b"],
        ["triadcal.identification.report.c", "triadcal.identification.report.d"],
        ["triadcal.systems", "triadcal.systems.e"],
    ]


def test_no_module_imports_itself_through_others():
    modules = {
        _module_name(rel): (tree, rel.endswith("__init__.py")) for _, rel, tree in _modules()
    }
    cycles = import_cycles(import_graph(modules))
    assert not cycles, f"import cycles: {cycles}"


def test_the_scan_sees_the_project():
    seen = {
        f"{rel}:{name}": parameter_count(node)
        for _, rel, tree in _modules()
        for name, node in all_functions(tree)
    }
    assert len(seen) > 500
    assert seen["identification/identify.py:identify_joint"] == 4
    assert seen["kinematics/dh.py:DHModel.forward_kinematics"] == 1
    # Private functions and nested ones.
    assert seen["systems/triaxial_accelerometer_params.py:_preset"] == 3
    assert seen["formats/campaign.py:read_campaign_header.sensor_float"] == 2
    assert seen["identification/report/dynamic_plots.py:motion_fundamental_hz.crossing"] == 1
    lines = {rel: len(text.splitlines()) for _, rel, text in _sources()}
    assert len(lines) > 80 and lines["identification/campaign/model.py"] > 100


def test_functions_are_small():
    over = {}
    for _, rel, tree in _modules():
        for name, node in all_functions(tree):
            n, lines = parameter_count(node), line_count(node)
            if n > MAX_PARAMETERS or lines > MAX_LINES:
                over[f"{rel}:{name}"] = f"{n} parameters, {lines} lines (line {node.lineno})"
    assert not over, (
        f"over {MAX_PARAMETERS} parameters or {MAX_LINES} lines (group options in a frozen "
        f"dataclass, split the function): {over}"
    )


def test_modules_are_short():
    over = {
        rel: f"{len(text.splitlines())} lines"
        for _, rel, text in _sources()
        if len(text.splitlines()) > MAX_MODULE_LINES
    }
    assert not over, f"over {MAX_MODULE_LINES} lines (split the module by its parts): {over}"


@pytest.mark.parametrize("package", PACKAGES)
def test_packages_import_one_way(package):
    wrong = {}
    for pkg, rel, tree in _modules():
        if pkg != package:
            continue
        imported = imported_packages(tree, _module_name(rel), rel.endswith("__init__.py"))
        bad = (imported & set(PACKAGES)) - ALLOWED_IMPORTS[package]
        if bad:
            wrong[rel] = sorted(bad)
    assert not wrong, f"{package} may import only {sorted(ALLOWED_IMPORTS[package])}: {wrong}"
