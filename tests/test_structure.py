"""Structure that keeps the controller readable: short modules, short functions, no package cycles.

Controller code is the same list as in ``test_boundary.py``. Limits: a module
holds at most 250 lines, a function or method at most 50 (from its ``def`` line
to its last line, decorators excluded). Packages of ``dualservo`` (a top-level
module such as ``runtime.py`` is a node of its own) import one another without
a cycle, counting imports anywhere in a file, functions included.
"""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

from tests.test_boundary import PACKAGE, SRC_ROOT, controller_files, imports_of, is_within, module_name, source_files

MAX_MODULE_LINES = 250
MAX_FUNCTION_LINES = 50


# ---------------------------------------------------------------- the checkers


def long_modules(root: Path, limit: int = MAX_MODULE_LINES) -> list[str]:
    """Controller modules over ``limit`` lines, as ``path: N lines``."""
    offenders = []
    for path in controller_files(root):
        count = len(path.read_text(encoding="utf-8").splitlines())
        if count > limit:
            offenders.append(f"{path.relative_to(root)}: {count} lines")
    return offenders


def _functions(tree: ast.AST, prefix: str = "") -> list[tuple[str, ast.FunctionDef | ast.AsyncFunctionDef]]:
    """Every function and method under ``tree``, with a qualified name (``Class.method``, ``f.<locals>.g``)."""
    found = []
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            name = prefix + node.name
            found.append((name, node))
            found.extend(_functions(node, name + ".<locals>."))
        elif isinstance(node, ast.ClassDef):
            found.extend(_functions(node, prefix + node.name + "."))
        else:
            found.extend(_functions(node, prefix))
    return found


def long_functions(root: Path, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """Controller functions and methods over ``limit`` lines, as ``path:line name: N lines``."""
    offenders = []
    for path in controller_files(root):
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for name, node in _functions(tree):
            count = (node.end_lineno or node.lineno) - node.lineno + 1
            if count > limit:
                offenders.append(f"{path.relative_to(root)}:{node.lineno} {name}: {count} lines")
    return offenders


def _node(module: str) -> str:
    """The graph node of a module: ``dualservo.control.pbvs`` -> ``control``, ``dualservo`` -> ``__init__``."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def package_graph(root: Path) -> dict[tuple[str, str], list[str]]:
    """Edges ``(importer, imported)`` between packages of ``dualservo``, each with the imports that make it."""
    edges: dict[tuple[str, str], list[str]] = {}
    for path in source_files(root):
        source = _node(module_name(path, root))
        for imported in sorted(imports_of(path, root, runtime_only=True)):
            if not is_within(imported, PACKAGE):
                continue
            target = _node(imported)
            if target != source:
                edges.setdefault((source, target), []).append(f"{path.relative_to(root)} imports {imported}")
    return edges


def _strongly_connected(graph: dict[str, list[str]]) -> list[list[str]]:
    """Tarjan's components, deterministic for a graph with sorted adjacency."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for succ in graph[node]:
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            components.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return components


def _cycle_in(component: list[str], graph: dict[str, list[str]]) -> list[str]:
    """A shortest cycle through the component's first node, as ``[a, b, ..., a]`` (breadth first)."""
    start, members = component[0], set(component)
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for succ in graph[node]:
                if succ == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return [*reversed(path), start]
                if succ in members and succ not in parent:
                    parent[succ] = node
                    following.append(succ)
        frontier = following
    raise AssertionError(f"no cycle in component {component}")  # unreachable for a component of two or more


def package_cycles(root: Path) -> list[str]:
    """Each group of mutually dependent packages: a shortest cycle in it, then every edge inside it with its imports."""
    edges = package_graph(root)
    graph: dict[str, list[str]] = {}
    for source, target in sorted(edges):
        graph.setdefault(source, []).append(target)
        graph.setdefault(target, [])
    reports = []
    for component in _strongly_connected(graph):
        if len(component) < 2:
            continue
        lines = [" -> ".join(_cycle_in(component, graph)) + f"   (tangle: {', '.join(component)})"]
        for source, target in sorted(edges):
            if source in component and target in component:
                lines.append(f"    {source} -> {target}: " + "; ".join(edges[(source, target)]))
        reports.append("\n".join(lines))
    return reports


# ---------------------------------------------------------------- the rules


def test_controller_modules_are_at_most_250_lines() -> None:
    offenders = long_modules(SRC_ROOT)
    assert offenders == [], f"controller modules over {MAX_MODULE_LINES} lines:\n  " + "\n  ".join(offenders)


def test_controller_functions_are_at_most_50_lines() -> None:
    offenders = long_functions(SRC_ROOT)
    assert offenders == [], f"controller functions over {MAX_FUNCTION_LINES} lines:\n  " + "\n  ".join(offenders)


def test_packages_import_one_another_without_cycles() -> None:
    cycles = package_cycles(SRC_ROOT)
    assert cycles == [], "import cycles between packages of dualservo:\n" + "\n".join(cycles)


# ---------------------------------------------------------------- the checkers can fail


def _plant(root: Path, files: dict[str, str]) -> None:
    for relative, text in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")


def _function(name: str, lines: int, indent: str = "") -> str:
    """A function of exactly ``lines`` lines (``def`` line included), with a decorator above it."""
    body = "".join(f"{indent}    x{i} = {i}\n" for i in range(lines - 2))
    return f"{indent}@staticmethod\n{indent}def {name}():\n{body}{indent}    return 0\n"


def test_long_functions_finds_a_planted_one(tmp_path: Path) -> None:
    module = (
        _function("fits", MAX_FUNCTION_LINES)
        + "class Servo:\n"
        + _function("too_long", MAX_FUNCTION_LINES + 1, "    ")
        + "def outer():\n"
        + _function("inner", MAX_FUNCTION_LINES + 2, "    ")
        + "    return inner\n"
    )
    _plant(
        tmp_path, {"dualservo/__init__.py": "", "dualservo/control/__init__.py": "", "dualservo/control/law.py": module}
    )
    # lines: fits 1-51 (decorator first), class 52, too_long 54-104, outer 105-159, inner 107-158
    path = Path("dualservo/control/law.py")
    assert long_functions(tmp_path) == [
        f"{path}:54 Servo.too_long: 51 lines",
        f"{path}:105 outer: 55 lines",
        f"{path}:107 outer.<locals>.inner: 52 lines",
    ]


def test_long_modules_finds_a_planted_one(tmp_path: Path) -> None:
    _plant(
        tmp_path,
        {
            "dualservo/__init__.py": "",
            "dualservo/gaze/__init__.py": "x = 0\n" * MAX_MODULE_LINES,
            "dualservo/runtime.py": "x = 0\n" * (MAX_MODULE_LINES + 1),
            "dualservo/experiments/long.py": "x = 0\n" * 1000,  # not controller code
        },
    )
    assert long_modules(tmp_path) == [f"{Path('dualservo/runtime.py')}: {MAX_MODULE_LINES + 1} lines"]


def test_package_cycles_finds_a_planted_one(tmp_path: Path) -> None:
    _plant(
        tmp_path,
        {
            "dualservo/__init__.py": "",
            "dualservo/runtime.py": "from dualservo.control import law\nfrom dualservo import geometry\n",
            "dualservo/geometry.py": "import numpy\n",
            "dualservo/control/__init__.py": "",
            "dualservo/control/law.py": "from ..tasks import grasp\n",
            "dualservo/tasks/__init__.py": "",
            "dualservo/tasks/grasp.py": """
                from dualservo.geometry import rotate


                def f():
                    import dualservo.gaze.ik
            """,
            "dualservo/gaze/__init__.py": "",
            "dualservo/gaze/ik.py": "from dualservo.control.law import step\nimport dualservo.gaze.other\n",
        },
    )
    assert package_cycles(tmp_path) == [
        "control -> tasks -> gaze -> control   (tangle: control, gaze, tasks)\n"
        f"    control -> tasks: {Path('dualservo/control/law.py')} imports dualservo.tasks.grasp\n"
        f"    gaze -> control: {Path('dualservo/gaze/ik.py')} imports dualservo.control.law\n"
        f"    tasks -> gaze: {Path('dualservo/tasks/grasp.py')} imports dualservo.gaze.ik"
    ]
    _plant(tmp_path, {"dualservo/gaze/ik.py": "import dualservo.geometry\n"})
    assert package_cycles(tmp_path) == []
