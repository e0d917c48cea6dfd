"""The one boundary that matters: the controller never sees simulator state.

Only ``dualservo.sim`` imports mujoco, and no controller package imports the
simulator at all (ARCHITECTURE.md).
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "dualservo"
CONTROLLER_PACKAGES = ("robot", "model", "objects", "perception", "estimation", "gaze", "control", "tasks")


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_only_the_simulator_imports_mujoco() -> None:
    offenders = []
    for path in SRC.rglob("*.py"):
        if "sim" in path.relative_to(SRC).parts[:1]:
            continue
        if any(name == "mujoco" or name.startswith("mujoco.") for name in _imports(path)):
            offenders.append(str(path.relative_to(SRC)))
    assert offenders == [], f"mujoco imported outside dualservo.sim: {offenders}"


def test_controller_packages_do_not_import_the_simulator() -> None:
    offenders = []
    for package in CONTROLLER_PACKAGES:
        for path in (SRC / package).rglob("*.py") if (SRC / package).exists() else []:
            if any(name.startswith("dualservo.sim") for name in _imports(path)):
                offenders.append(str(path.relative_to(SRC)))
    assert offenders == [], f"controller code imports the simulator: {offenders}"


def test_the_scan_sees_the_simulator_import() -> None:
    """The check above can fail: the simulator's own modules do import mujoco."""
    assert any("mujoco" in _imports(p) for p in (SRC / "sim").glob("*.py"))
