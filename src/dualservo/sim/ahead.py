"""Eye images drawn ahead, in a second process, while physics and control go on (``sim.frames = "ahead"``).

At each capture that the controller said it will look at (its command's
``frames_wanted``: its gaze is slow), the backend sends the scene's joint
positions to the drawing process, which sets them in its own copy of the
model, computes the kinematics and draws both eyes, with the image noise, into
a ring of shared memory slots; the frame's images are copied out when first
looked at. Frames not sent are drawn in the looking process if looked at. The
positions sent are those the physics step began from: the ones whose
kinematics MuJoCo leaves in ``MjData`` after ``mj_step``, which the serial
path draws; the pixels are the same.

A frame looked at so late that its slot was drawn over (more than
``slots`` frames sent later) is drawn again in the looking process, from the
same positions.
"""

from __future__ import annotations

import pickle
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.shared_memory import SharedMemory
from typing import Any

import numpy as np

from dualservo.errors import DualservoError
from dualservo.processes import Helper, connections, receive, send

SLOTS = 8  # frames in flight (captured, not yet copied out); at 30 Hz, 0.27 s of frames


@dataclass(frozen=True, slots=True)
class _Setup:
    model: bytes  # the pickled MjModel, with the reality gap applied
    cameras: tuple[str, str]
    width: int
    height: int
    noise: tuple[np.ndarray, np.ndarray] | None  # (plus, minus) windows of the image noise field
    memory: str  # the shared memory's name
    cull: bool  # leave out geoms outside the view (Renderer)
    lenses: dict[str, Any]  # per camera, its true lens (sim.lens.Lens)


def _serve(requests: Connection, replies: Connection) -> None:
    """The drawing process: draws each scene it is sent into its slot and says so."""
    import cv2
    import mujoco

    from dualservo.sim.gl import choose_gl_backend
    from dualservo.sim.rendering import Renderer

    choose_gl_backend()
    setup: _Setup = receive(requests)
    model = pickle.loads(setup.model)
    data = mujoco.MjData(model)
    renderer = Renderer(model, setup.width, setup.height, eyes=True, cull=setup.cull, lenses=setup.lenses)
    memory = SharedMemory(name=setup.memory)
    from multiprocessing import resource_tracker

    resource_tracker.unregister(memory._name, "shared_memory")  # type: ignore[attr-defined]  # the owner unlinks it
    images = np.ndarray((SLOTS, 2, setup.height, setup.width, 3), np.uint8, memory.buf)
    send(replies, "ready")
    while True:
        try:
            request = receive(requests)
        except (EOFError, OSError):  # the looking process went away without closing
            break
        if request is None:
            break
        sequence, slot, qpos, offsets = request
        data.qpos[:] = qpos
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        for k, camera in enumerate(setup.cameras):
            image = renderer.render(data, camera)
            if setup.noise is not None:
                plus, minus = setup.noise
                dy, dx = offsets[k]
                image = cv2.add(cv2.subtract(image, minus[dy : dy + setup.height, dx : dx + setup.width]),
                                plus[dy : dy + setup.height, dx : dx + setup.width])
            images[slot, k] = image
        send(replies, sequence)
    renderer.close()
    del images
    memory.close()


class AheadRenderer:
    """The looking process's side: sends scenes to draw, hands out the images when asked."""

    def __init__(self, model: Any, cameras: tuple[str, str], width: int, height: int,
                 noise: tuple[np.ndarray, np.ndarray] | None, cull: bool = True,
                 lenses: dict[str, Any] | None = None) -> None:
        self._memory = SharedMemory(create=True, size=SLOTS * 2 * height * width * 3)
        self._images = np.ndarray((SLOTS, 2, height, width, 3), np.uint8, self._memory.buf)
        setup = _Setup(pickle.dumps(model), cameras, width, height, noise, self._memory.name, cull, dict(lenses or {}))
        self._helper = Helper("dualservo.sim.ahead", setup, "the eye-drawing process (sim.frames = 'ahead')")
        self._drawn = -1  # newest sequence the drawing process has finished
        self._submitted = 0  # frames sent to be drawn
        self._slot_of: dict[int, int] = {}  # sequence: its slot, for frames sent and not yet copied out
        self._owner = [-1] * SLOTS  # the sequence drawn (or to be drawn) in each slot
        if not self._helper.ready():
            self.close()
            raise DualservoError("the eye-drawing process could not draw (sim.frames = 'ahead'); "
                                 "try sim.frames = 'on_demand'")

    def submit(self, sequence: int, qpos: np.ndarray, offsets: list[tuple[int, int]]) -> None:
        """Draw the scene at joint positions ``qpos`` as frame ``sequence`` (sequences increase; some may be
        left out, to be drawn by the looking process if it looks at them)."""
        self._collect(block=False)
        slot = self._submitted % SLOTS
        self._submitted += 1
        self._slot_of.pop(self._owner[slot], None)  # drawn over: that frame, if looked at, is drawn again
        self._slot_of[sequence] = slot
        self._owner[slot] = sequence
        send(self._helper.requests, (sequence, slot, qpos, offsets))

    def images(self, sequence: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Copies of frame ``sequence``'s images once drawn; None if it was not sent or its slot has since been
        drawn over."""
        slot = self._slot_of.get(sequence)
        if slot is None or self._owner[slot] != sequence:
            self._slot_of.pop(sequence, None)
            return None
        while self._drawn < sequence:
            self._collect(block=True)
        del self._slot_of[sequence]
        return self._images[slot, 0].copy(), self._images[slot, 1].copy()

    def _collect(self, block: bool) -> None:
        while block or self._helper.replies.poll():
            self._drawn = self._helper.receive()
            block = False

    def close(self) -> None:
        self._helper.close()
        del self._images
        self._memory.close()
        self._memory.unlink()


if __name__ == "__main__":  # the drawing process: python -m dualservo.sim.ahead REQUESTS_FD REPLIES_FD
    _serve(*connections())
