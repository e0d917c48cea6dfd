"""An mp4 of a run: a camera for people (the scenario's) next to the two eye views, with the phase written in."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from dualservo.errors import DualservoError
from dualservo.experiments.runner import Run
from dualservo.runtime import TickRecord
from dualservo.sim.rendering import Renderer


class VideoRecorder:
    """Renders the scenario's camera for people at ``fps`` and composes it with the newest eye frame."""

    def __init__(self, run: Run, path: Path, fps: float = 10.0, size: tuple[int, int] = (640, 480)) -> None:
        self.run = run
        self.camera = run.scenario.video_camera
        self.path = path
        self.period = 1.0 / fps
        self.size = size
        self._next = 0.0
        self._renderer = Renderer(run.backend.model, *size)
        width, height = size
        self._frame_size = (width + width // 2, height)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = cv2.VideoWriter(str(path), cv2.VideoWriter.fourcc(*"mp4v"), fps, self._frame_size)
        if not self._writer.isOpened():
            raise DualservoError(f"cannot write a video to {path} (OpenCV has no mp4 encoder here)")

    def __call__(self, run: Run, record: TickRecord) -> None:
        if record.time + 1e-9 < self._next:
            return
        self._next += self.period
        width, height = self.size
        overview = self._renderer.render(run.backend.data, self.camera)
        frame = run.backend.latest_frame  # not read(): that draws sensor noise and changes the run
        eyes = np.zeros((height, width // 2, 3), np.uint8)
        if frame is not None:
            small = [cv2.resize(np.asarray(frame.image(s)), (width // 2, height // 2)) for s in ("left", "right")]
            eyes = np.vstack(small)
        picture = np.ascontiguousarray(np.hstack([overview, eyes]))
        cv2.putText(picture, f"t = {record.time:5.1f} s   {record.phase}", (10, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7,
                    (255, 255, 255), 2, cv2.LINE_AA)
        cv2.putText(picture, "left eye", (width + 6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
        cv2.putText(picture, "right eye", (width + 6, height // 2 + 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45,
                    (255, 255, 255), 1)
        self._writer.write(cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))

    def close(self) -> Path:
        self._writer.release()
        self._renderer.close()
        return self.path
