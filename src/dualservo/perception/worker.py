"""Perception in a process of its own, beside the control loop (``perception.worker = "process"``).

The controller's vision computer: a fresh interpreter that builds the same
:class:`Perception` from the same robot profile, settings, objects and
head-eye calibration, and perceives each frame it is sent. The images go
through shared memory, everything else through a pipe; the percept comes back
pickled. Perception keeps no state from frame to frame that the loop would
see differently, so the percepts are the same as perceiving in the loop
(``tests/test_pipeline.py``). A process, not a thread: perception is many
small OpenCV and NumPy calls, and a thread would wait for Python's lock as
often as it ran (measured: no gain).
"""

from __future__ import annotations

import traceback
from collections.abc import Mapping
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory

import numpy as np

from dualservo.errors import DualservoError, HelperStoppedError
from dualservo.model.calibration import ArmCalibration
from dualservo.objects import ObjectCatalog
from dualservo.perception.head_eye import HeadEyeCalibration
from dualservo.perception.perceiver import Percept, Perception
from dualservo.perception.regions import Focus
from dualservo.perception.settings import PerceptionSettings
from dualservo.processes import Helper, connections, receive, send
from dualservo.robot.profile import SIDES, RobotProfile
from dualservo.robot.types import StereoFrame


@dataclass(frozen=True, slots=True)
class _Setup:
    profile: RobotProfile
    settings: PerceptionSettings
    catalog: ObjectCatalog
    calibration: HeadEyeCalibration | None
    memory: str  # the shared memory's name: both images of one frame
    arm_calibration: ArmCalibration | None = None  # the loop's model of the arms


def _serve(requests: Connection, replies: Connection) -> None:
    """The perceiving process: perceives each frame it is sent and sends the percept back."""
    from multiprocessing import resource_tracker

    import cv2

    from dualservo.model import NominalModel
    from dualservo.perception.head_eye import HeadEyeModel

    cv2.setNumThreads(1)  # one core: the loop has the other
    setup: _Setup = receive(requests)
    nominal = NominalModel(setup.profile, setup.arm_calibration)
    perception = Perception(nominal, setup.settings, setup.catalog, HeadEyeModel(nominal, setup.calibration))
    camera = setup.profile.cameras["left"]
    memory = SharedMemory(name=setup.memory)
    resource_tracker.unregister(memory._name, "shared_memory")  # type: ignore[attr-defined]  # the owner unlinks it
    images = np.ndarray((2, camera.height, camera.width, 3), np.uint8, memory.buf)
    send(replies, "ready")
    while True:
        try:
            request = receive(requests)
        except (EOFError, OSError):  # the loop went away without closing
            break
        if request is None:
            break
        capture_time, q_capture, sequence, pictures, wanted, priors, table_height, focus, held = request
        left, right = pictures if pictures is not None else (images[0], images[1])
        try:
            frame = StereoFrame(left, right, capture_time, q_capture, sequence)
            reply: Percept | str = perception.perceive(frame, wanted, priors, None, table_height, focus, held)
        except Exception:  # reported in the loop, which raises it
            reply = traceback.format_exc()
        send(replies, reply)
    del images
    memory.close()


class PerceptionProcess:
    """The loop's side: sends a frame to perceive, then takes its percept."""

    def __init__(self, profile: RobotProfile, settings: PerceptionSettings, catalog: ObjectCatalog,
                 calibration: HeadEyeCalibration | None, arm_calibration: ArmCalibration | None = None) -> None:
        camera = profile.cameras["left"]
        self._shape = (camera.height, camera.width, 3)
        if any(profile.cameras[s].height != camera.height or profile.cameras[s].width != camera.width
               for s in SIDES):
            raise DualservoError("perception.worker = 'process' needs both eyes' images of one size")
        self._memory = SharedMemory(create=True, size=2 * int(np.prod(self._shape)))
        self._images: np.ndarray | None = np.ndarray((2, *self._shape), np.uint8, self._memory.buf)
        self._helper = Helper("dualservo.perception.worker", _Setup(profile, settings, catalog, calibration,
                                                                    self._memory.name, arm_calibration),
                              "the perception process (perception.worker = 'process')")

    def ready(self, wait_s: float = 0.0) -> bool:
        """Whether the process has started (waiting up to ``wait_s`` for it); a clear error if it could not."""
        started = self._helper.ready(wait_s)
        if started is False:
            self.close()
            raise DualservoError("the perception process could not start (perception.worker = 'process'); "
                                 "try perception.worker = 'inline'")
        return bool(started)

    def submit(self, frame: StereoFrame, wanted: list[str], priors: Mapping[str, np.ndarray],
               table_height: float | None, focus: Focus | None,
               held: Mapping[str, np.ndarray] | None = None) -> None:
        """Send a frame to perceive (once :meth:`ready`)."""
        left, right = frame.left, frame.right
        pictures = None
        assert self._images is not None
        if all(i.dtype == np.uint8 and i.shape == self._shape for i in (left, right)):
            self._images[0], self._images[1] = left, right
        else:  # not what a camera gives: sent as they are, for perception to judge
            pictures = (left, right)
        self._helper.send((frame.capture_time, frame.q_capture, frame.sequence, pictures, wanted, dict(priors),
                           table_height, focus, dict(held or {})))

    @property
    def pid(self) -> int:
        return self._helper.process.pid

    def check(self) -> None:
        """``HelperStoppedError`` if the process has stopped (while it is open)."""
        if self._images is not None and self._helper.process.poll() is not None:
            raise HelperStoppedError(f"{self._helper.what} stopped (exit status {self._helper.process.returncode})")

    def result(self, timeout_s: float | None = None) -> Percept:
        """The percept of the frame last submitted (waiting at most ``timeout_s``: else HelperStoppedError)."""
        reply = self._helper.receive(timeout_s)
        if isinstance(reply, str):  # it raised (a bug): no more percepts, as if it had stopped
            raise HelperStoppedError(f"the perception process failed:\n{reply}")
        percept: Percept = reply
        return percept

    def close(self) -> None:
        if self._images is None:
            return
        self._helper.close()
        self._images = None
        self._memory.close()
        self._memory.unlink()


if __name__ == "__main__":  # the perceiving process: python -m dualservo.perception.worker REQUESTS_FD REPLIES_FD
    _serve(*connections())
