"""Pictures of the scene for people: eye views, overview, interactive viewer."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from dualservo.sim.backend import SimBackend
from dualservo.sim.rendering import Renderer
from dualservo.sim.world import OVERVIEW_CAMERA

OVERVIEW_SIZE = (960, 720)  # [px]

if TYPE_CHECKING:  # the simulator is built from the full settings (dualservo.settings holds its own)
    from dualservo.settings import Settings


def write_png(path: Path, rgb: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"cannot write {path}")
    return path


def write_snapshot(settings: Settings, out: Path) -> list[Path]:
    """Write ``left.png`` and ``right.png`` (the eyes' first delivered frame) and ``overview.png``."""
    with SimBackend(settings) as backend:
        while backend.read().stereo is None:
            backend.step()
        frame = backend.read().stereo
        assert frame is not None
        overview = Renderer(backend.model, *OVERVIEW_SIZE)
        try:
            picture = overview.render(backend.data, OVERVIEW_CAMERA)
        finally:
            overview.close()
    return [
        write_png(out / "left.png", frame.left),
        write_png(out / "right.png", frame.right),
        write_png(out / "overview.png", picture),
    ]


def open_viewer(settings: Settings) -> None:
    """MuJoCo's passive viewer on a backend that holds the robot still."""
    import mujoco.viewer

    backend = SimBackend(settings)
    with mujoco.viewer.launch_passive(backend.model, backend.data) as viewer:
        while viewer.is_running():
            backend.step()
            viewer.sync()
