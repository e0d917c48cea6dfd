"""The one boundary that matters: the controller never sees simulator state.

Only ``dualservo.sim`` imports mujoco, and no controller module imports the
simulator, the experiments, evaluation, the CLI or the full settings (which
hold the simulator's); the controller has its own ``dualservo.controller_settings``
(ARCHITECTURE.md, "Cuts that keep it open").

The static scan reads every import statement, anywhere in a file (module level,
functions, ``if TYPE_CHECKING:`` blocks), and resolves it to module names. A
fresh interpreter then checks what importing the controller really loads.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC_ROOT = Path(__file__).resolve().parents[1] / "src"
PACKAGE = "dualservo"
CONTROLLER_PACKAGES = (
    "robot",
    "model",
    "objects",
    "perception",
    "estimation",
    "gaze",
    "control",
    "tasks",
    "calibration",
)
CONTROLLER_MODULES = ("runtime.py", "geometry.py", "errors.py", "config.py", "controller_settings.py")
FORBIDDEN_FOR_CONTROLLER = (
    "dualservo.sim",
    "dualservo.experiments",
    "dualservo.evaluation",
    "dualservo.cli",
    "dualservo.settings",
)


# ---------------------------------------------------------------- the scanner


def module_name(path: Path, root: Path) -> str:
    """``root/dualservo/control/pbvs.py`` -> ``dualservo.control.pbvs``; ``__init__.py`` names its package."""
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package_of(path: Path, root: Path) -> str:
    name = module_name(path, root)
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def _is_module(name: str, root: Path) -> bool:
    base = root.joinpath(*name.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def _is_first_party(name: str, root: Path) -> bool:
    top = name.partition(".")[0]
    return (root / top).is_dir() or (root / f"{top}.py").is_file()


def _resolve_relative(module: str | None, level: int, package: str) -> str:
    """``from ..sim import y`` in package ``dualservo.control`` -> ``dualservo.sim``."""
    if level == 0:
        return module or ""
    parts = package.split(".") if package else []
    if level - 1 > len(parts) or (level - 1 == len(parts) and not module):
        raise ValueError(f"relative import beyond the top-level package: level {level} in {package!r}")
    parts = parts[: len(parts) - (level - 1)]
    if module:
        parts.append(module)
    return ".".join(parts)


def _from_import(base: str, names: list[str], root: Path) -> set[str]:
    """``from base import a, b``: each name is the submodule ``base.a`` if there is one, else an attribute of base."""
    found: set[str] = set()
    for name in names:
        candidate = f"{base}.{name}"
        if name != "*" and _is_first_party(base, root) and _is_module(candidate, root):
            found.add(candidate)
        else:
            found.add(base)
    return found


def _literal(node: ast.expr | None) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def _dynamic_import(call: ast.Call, package: str) -> str | None:
    """``importlib.import_module("a.b")``, ``import_module(".b", "a")`` or ``__import__("a.b")`` with a literal."""
    func = call.func
    if isinstance(func, ast.Attribute):
        callee = func.attr
    elif isinstance(func, ast.Name):
        callee = func.id
    else:
        return None
    if callee not in ("import_module", "__import__") or not call.args:
        return None
    name = _literal(call.args[0])
    if name is None:
        return None
    if callee == "import_module" and name.startswith("."):
        anchor_node = call.args[1] if len(call.args) > 1 else None
        anchor_node = next((k.value for k in call.keywords if k.arg == "package"), anchor_node)
        anchor = _literal(anchor_node) or package
        stripped = name.lstrip(".")
        return _resolve_relative(stripped or None, len(name) - len(stripped), anchor)
    return name


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    """ids of the nodes inside ``if TYPE_CHECKING:`` blocks (imports for annotations only)."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and (getattr(node.test, "id", None) == "TYPE_CHECKING"
                                         or getattr(node.test, "attr", None) == "TYPE_CHECKING"):
            for child in node.body:
                inside.update(id(n) for n in ast.walk(child))
    return inside


def imports_of(path: Path, root: Path, runtime_only: bool = False) -> set[str]:
    """Every module the source file at ``path`` imports, as absolute dotted names.

    ``root`` is the directory that holds the top-level package (``src``); it is
    used to resolve relative imports and to tell submodules from attributes in
    ``from package import name``. With ``runtime_only``, imports for type
    annotations alone (``if TYPE_CHECKING:``) are left out: they load nothing.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = _package_of(path, root)
    skip = _type_checking_nodes(tree) if runtime_only else set()
    found: set[str] = set()
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_relative(node.module, node.level, package)
            found |= _from_import(base, [alias.name for alias in node.names], root)
        elif isinstance(node, ast.Call):
            name = _dynamic_import(node, package)
            if name:
                found.add(name)
    return found


def is_within(name: str, prefix: str) -> bool:
    """``dualservo.sim.world`` is within ``dualservo.sim``; ``dualservo.simple`` is not."""
    return name == prefix or name.startswith(prefix + ".")


def source_files(root: Path) -> list[Path]:
    return sorted((root / PACKAGE).rglob("*.py"))


def controller_files(root: Path) -> list[Path]:
    """The controller's source files: its packages and its top-level modules (those that exist)."""
    top = root / PACKAGE
    files: list[Path] = []
    for package in CONTROLLER_PACKAGES:
        files.extend(sorted((top / package).rglob("*.py")))
    files.extend(top / name for name in CONTROLLER_MODULES if (top / name).is_file())
    return files


def mujoco_outside_sim(root: Path) -> list[str]:
    """Files outside ``dualservo.sim`` that import mujoco, with what they import."""
    offenders = []
    for path in source_files(root):
        if is_within(module_name(path, root), f"{PACKAGE}.sim"):
            continue
        bad = sorted(name for name in imports_of(path, root) if is_within(name, "mujoco"))
        if bad:
            offenders.append(f"{path.relative_to(root)}: {', '.join(bad)}")
    return offenders


def controller_boundary_violations(root: Path) -> list[str]:
    """Controller files that import the simulator or another non-controller package, with what they import."""
    offenders = []
    for path in controller_files(root):
        imported = imports_of(path, root)
        bad = sorted(n for n in imported if any(is_within(n, p) for p in FORBIDDEN_FOR_CONTROLLER + ("mujoco",)))
        if bad:
            offenders.append(f"{path.relative_to(root)}: {', '.join(bad)}")
    return offenders


# ---------------------------------------------------------------- the boundary


def test_only_the_simulator_imports_mujoco() -> None:
    offenders = mujoco_outside_sim(SRC_ROOT)
    assert offenders == [], "mujoco imported outside dualservo.sim:\n  " + "\n  ".join(offenders)


def test_controller_does_not_import_simulator_experiments_evaluation_cli_or_full_settings() -> None:
    offenders = controller_boundary_violations(SRC_ROOT)
    assert offenders == [], "controller code crosses the boundary:\n  " + "\n  ".join(offenders)


def test_the_controller_list_is_real() -> None:
    """The scan covers files that exist: each controller package and the runtime are there."""
    present = {module_name(p, SRC_ROOT) for p in controller_files(SRC_ROOT)}
    missing = [pkg for pkg in CONTROLLER_PACKAGES if f"{PACKAGE}.{pkg}" not in present]
    assert missing == [], f"controller packages not found under {SRC_ROOT / PACKAGE}: {missing}"
    assert f"{PACKAGE}.runtime" in present


_PROBE = textwrap.dedent(
    """
    import json, sys
    import dualservo.runtime, dualservo.control, dualservo.tasks, dualservo.calibration
    loaded = sorted(k for k in sys.modules
                    if k == "mujoco" or k.startswith("mujoco.") or k.startswith("dualservo.sim"))
    print(json.dumps(loaded))
    """
)


def test_importing_the_controller_loads_no_simulator_module() -> None:
    """A fresh interpreter: importing the controller loads neither mujoco nor any ``dualservo.sim`` module."""
    result = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, f"importing the controller failed:\n{result.stderr}"
    loaded = json.loads(result.stdout.strip().splitlines()[-1])
    assert loaded == [], f"importing the controller loaded simulator modules: {loaded}"


# ---------------------------------------------------------------- the scan can fail


def _plant(root: Path, files: dict[str, str]) -> None:
    for relative, text in files.items():
        path = root / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text), encoding="utf-8")


def _skeleton(root: Path) -> None:
    _plant(
        root,
        {
            "dualservo/__init__.py": "",
            "dualservo/settings.py": "",
            "dualservo/sim/__init__.py": "",
            "dualservo/sim/world.py": "import mujoco\n",
            "dualservo/control/__init__.py": "",
            "dualservo/control/clean.py": "import numpy as np\nfrom dualservo.control import clean\n",
        },
    )


PLANTED = {
    "plain import": ("dualservo/control/bad.py", "import dualservo.sim.world\n", "dualservo.sim.world"),
    "alias": ("dualservo/control/bad.py", "import dualservo.sim.world as w\n", "dualservo.sim.world"),
    "from package import subpackage": ("dualservo/control/bad.py", "from dualservo import sim\n", "dualservo.sim"),
    "relative import": ("dualservo/control/bad.py", "from ..sim import world\n", "dualservo.sim.world"),
    "relative from parent": ("dualservo/control/bad.py", "from .. import settings\n", "dualservo.settings"),
    "importlib with a literal": (
        "dualservo/control/bad.py",
        "import importlib\n\ndef f():\n    return importlib.import_module('dualservo.sim')\n",
        "dualservo.sim",
    ),
    "__import__ with a literal": (
        "dualservo/control/bad.py",
        "__import__('dualservo.settings')\n",
        "dualservo.settings",
    ),
    "import inside a function": ("dualservo/control/bad.py", "def f():\n    import mujoco\n", "mujoco"),
    "top-level controller module": (
        "dualservo/runtime.py",
        "from dualservo.sim.world import World\n",
        "dualservo.sim.world",
    ),
}


@pytest.mark.parametrize("kind", list(PLANTED))
def test_the_scan_reports_a_planted_violation(tmp_path: Path, kind: str) -> None:
    _skeleton(tmp_path)
    assert controller_boundary_violations(tmp_path) == []
    relative, text, expected = PLANTED[kind]
    _plant(tmp_path, {relative: text})
    assert controller_boundary_violations(tmp_path) == [f"{Path(relative)}: {expected}"]


def test_the_scan_reports_mujoco_outside_the_simulator(tmp_path: Path) -> None:
    _skeleton(tmp_path)
    assert mujoco_outside_sim(tmp_path) == []
    _plant(
        tmp_path,
        {"dualservo/experiments/__init__.py": "", "dualservo/experiments/run.py": "from mujoco import viewer\n"},
    )
    assert mujoco_outside_sim(tmp_path) == [f"{Path('dualservo/experiments/run.py')}: mujoco"]


def _resolved(tmp_path: Path, text: str, where: str = "dualservo/control/probe.py") -> set[str]:
    _skeleton(tmp_path)
    _plant(tmp_path, {where: text})
    return imports_of(tmp_path / where, tmp_path)


def test_the_scanner_resolves_names(tmp_path: Path) -> None:
    text = """
        import os.path as p, json
        from dualservo.control import clean, missing_attribute
        from . import clean as again
        from .clean import something
        from importlib import import_module
        import_module(".world", package="dualservo.sim")
        import_module(variable_name)
    """
    assert _resolved(tmp_path, text) == {
        "os.path",
        "json",
        "dualservo.control",
        "dualservo.control.clean",
        "importlib",
        "dualservo.sim.world",
    }


def test_relative_imports_in_a_package_init_resolve_against_that_package(tmp_path: Path) -> None:
    assert _resolved(tmp_path, "from .clean import x\nfrom ..sim import world\n", "dualservo/control/__init__.py") == {
        "dualservo.control.clean",
        "dualservo.sim.world",
    }


def test_no_controller_file_names_a_joint_link_or_frame_of_a_robot() -> None:
    """Issue 15: the controller knows a robot only through its description and profile. Oracle: the names in each
    shipped robot's description (every Pinocchio frame: joints, links, fixed frames, the adapter's) and profile;
    no string literal of a controller file is one of them. Left out: Pinocchio's root ("universe"), the root link
    the adapter itself adds ("odom", robot/description.py) and the joint group "head" (also an ARMAR-III link)."""
    import ast

    from dualservo.model import NominalModel
    from dualservo.robot import load_profile
    from dualservo.robot.profile import available_robots

    names: dict[str, str] = {}
    for robot in available_robots():
        nominal = NominalModel(load_profile(robot))
        for frame in nominal.model.frames:
            names.setdefault(frame.name, robot)
    for vocabulary in ("universe", "odom", "head"):
        names.pop(vocabulary, None)
    found = []
    for path in controller_files(SRC_ROOT):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in names:
                found.append(f"{path.relative_to(SRC_ROOT)}:{node.lineno}: {node.value!r} ({names[node.value]})")
    assert len(names) > 100  # both descriptions were read
    assert found == [], "controller code names a robot's parts:\n  " + "\n  ".join(found)
