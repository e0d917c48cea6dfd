"""A recording of a run for the rerun viewer (``rerun FILE.rrd``): look inside a trial.

Logged on the robot-time timeline:

* ``eyes``: both eye images of a perceived frame (every 0.1 s) with the
  detections, estimates and epipolar lines drawn (``perception.debug``);
* ``world/estimate/...``: the controller's hand and object estimates and the
  hands' targets, mapped into the kitchen frame K through the platform's true
  start pose, so that odometry drift shows as it happened;
* ``world/truth/...``: the true TCPs and objects (simulator truth, for people);
* ``phase`` as text, ``force/left|right`` [N] and ``error/left|right`` [mm]
  as scalars (states every 0.05 s).

The recorder only watches: it reads the tick records and truth, never the
backend's sensors, so a run with a recording is the run without one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dualservo.errors import DualservoError
from dualservo.experiments.runner import Run
from dualservo.perception.debug import debug_image
from dualservo.robot.profile import SIDES
from dualservo.runtime import TickRecord

COLOURS = {"left": (60, 200, 60), "right": (60, 120, 240)}


class RerunRecorder:
    def __init__(self, run: Run, path: Path, state_period_s: float = 0.05, image_period_s: float = 0.1) -> None:
        try:
            import rerun as rr
        except ImportError:
            raise DualservoError("--record needs the rerun SDK: pip install 'dualservo[viz]'") from None
        self.rr = rr
        self.path = path
        path.parent.mkdir(parents=True, exist_ok=True)
        self.stream = rr.RecordingStream(application_id="dualservo", recording_id=f"{run.scenario.name}-"
                                         f"{run.settings.seed}-{run.controller.mode.name}")
        self.stream.save(str(path))
        # W is odometry: the platform's start. Its base frame at zero platform joints is where the true one stood.
        T_W_base = run.controller.nominal.state().T_world(run.backend.profile.base_frame)
        self.T_K_W = run.truth.T_kitchen_platform() @ np.linalg.inv(T_W_base)
        self.state_period_s = state_period_s
        self.image_period_s = image_period_s
        self._next_state = 0.0
        self._next_image = 0.0
        self._phase = ""
        self.stream.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    def _K(self, T_world: np.ndarray) -> np.ndarray:
        return self.T_K_W @ T_world

    def __call__(self, run: Run, record: TickRecord) -> None:
        rr, stream = self.rr, self.stream
        stream.set_time("robot_time", duration=record.time)
        if record.phase != self._phase:
            self._phase = record.phase
            stream.log("phase", rr.TextLog(record.phase))
        self._images(run, record)
        if record.time + 1e-9 < self._next_state:
            return
        self._next_state = record.time + self.state_period_s
        for side in SIDES:
            stream.log(f"force/{side}", rr.Scalars(float(np.linalg.norm(record.forces.get(side, np.zeros(3))))))
            if side in record.position_error:
                stream.log(f"error/{side}", rr.Scalars(record.position_error[side] * 1e3))
            true_tcp = run.truth.T_kitchen_tcp(side)
            stream.log(f"world/truth/hands/{side}", rr.Points3D(true_tcp[:3, 3], colors=COLOURS[side], radii=0.008))
            target = record.output.arm_targets.get(side)
            if target is not None:
                stream.log(f"world/estimate/targets/{side}",
                           rr.Points3D(self._K(target)[:3, 3], colors=(250, 200, 40), radii=0.01))
            if record.estimate is not None:
                hand = self._K(np.asarray(record.estimate.hands[side].T_world_tcp))
                stream.log(f"world/estimate/hands/{side}",
                           rr.Transform3D(translation=hand[:3, 3], mat3x3=hand[:3, :3]))
                stream.log(f"world/estimate/hands/{side}/axes", rr.TransformAxes3D(0.05))
        if record.estimate is not None:
            for name, obj in record.estimate.objects.items():
                T = self._K(np.asarray(obj.T_world_object))
                stream.log(f"world/estimate/objects/{name}", rr.Points3D(T[:3, 3], colors=(240, 80, 80), radii=0.02))
        for name in run.start_heights:
            T = run.truth.T_kitchen_object(name)
            stream.log(f"world/truth/objects/{name}", rr.Points3D(T[:3, 3], colors=(160, 160, 160), radii=0.02))

    def _images(self, run: Run, record: TickRecord) -> None:
        percept = record.percept
        if percept is not None and record.time + 1e-9 >= self._next_image:
            self._next_image = record.time + self.image_period_s
            frame = run.backend.latest_frame
            if frame is not None and frame.sequence == percept.sequence:
                picture = debug_image(frame, percept, run.settings.objects)
                self.stream.log("eyes", self.rr.Image(picture).compress(jpeg_quality=80))

    def close(self) -> Path:
        self.stream.flush()
        self.rr.disconnect(self.stream)
        return self.path
