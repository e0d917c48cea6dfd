"""Teaching object-relative poses (paper IV-C, eq. 4).

A person guides the hands to the pre-grasp and grasp poses (on ARMAR-III with
zero-force control). Then the relative pose of each hand to its object is
measured *visually*, with the same perception and estimation as during
servoing:

    T_object_tcp = inv(T_world_object) @ T_world_tcp

The guiding is passed in as a callable, so this module stays on the
controller's side of the robot boundary (it runs on any backend); in the simulator the person is
``dualservo.sim.guide.TeachingGuide``. The object's pose is measured before the
hands come close (they hide parts of it at the grasp) and kept, as the
tracker keeps the last verified pose of an object that does not move.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.controller_settings import ControllerSettings
from dualservo.errors import DualservoError
from dualservo.gaze import GazeSearch
from dualservo.geometry import transform, yaw
from dualservo.model import NominalModel
from dualservo.perception import HeadEyeModel
from dualservo.robot.backend import RobotBackend
from dualservo.robot.loop import control_loop
from dualservo.robot.profile import SIDES, Side
from dualservo.runtime import Controller, TickRecord
from dualservo.tasks.poses import HandPoses, RelativePose, TaughtTask
from dualservo.tasks.teach import LookTask

# The person: moves one hand so that its true TCP sits at a pose given relative to its (true) object.
Guide = Callable[[Side, np.ndarray, bool], None]  # (hand, T_object_tcp, a pose to be taught: reach it exactly)
# The person again: holds the objects still (where they are on entry) while the hands let go of them.
Steady = Callable[[], contextlib.AbstractContextManager[None]]


@dataclass(frozen=True, slots=True)
class Measurement:
    relative: dict[Side, np.ndarray]  # T_object_tcp per hand
    frames: int  # stereo frames that contributed


def _mean_pose(poses: list[np.ndarray]) -> np.ndarray:
    rotation = Rotation.from_matrix(np.array([p[:3, :3] for p in poses])).mean().as_matrix()
    return transform(rotation, np.mean([p[:3, 3] for p in poses], axis=0))


class TeachingSession:
    """Runs the measuring loop on a backend while a guide places the hands."""

    def __init__(self, backend: RobotBackend, nominal: NominalModel, settings: ControllerSettings,
                 objects: dict[Side, str], head_eye: HeadEyeModel | None = None,
                 on_measured: Callable[[], None] | None = None) -> None:
        self.backend = backend
        self.objects = objects
        self.on_measured = on_measured  # told when the hands were measured (a simulator records its truth)
        self.task = LookTask(tuple(dict.fromkeys(objects.values())),
                             {s: nominal.profile.arms[s].tcp_frame for s in SIDES}, nominal)
        self.controller = Controller(nominal, settings, self.task, head_eye)

    def _ticks(self, seconds: float) -> int:
        return int(round(seconds / self.backend.control_period))

    def run(self, seconds: float) -> list[TickRecord]:
        return [record for _, record in control_loop(self.backend, self.controller, ticks=self._ticks(seconds))]

    def locate_objects(self, search: GazeSearch, dwell_s: float = 0.9, seconds: float = 1.5) -> dict[str, np.ndarray]:
        """Sweep the gaze over ``search``'s points until every object is tracked, then look at them for
        ``seconds`` more; returns their tracked poses (W)."""
        status = search.status()
        while not status.exhausted:
            assert status.point is not None
            self.task.point = status.point
            self.run(dwell_s)
            if not self._missing():
                break
            status = search.next()
        if missing := self._missing():
            why = self.controller.stereo_health.hint() or "put it in front of the robot"  # eyes that disagree?
            raise DualservoError(f"teaching: searched {status.total} gaze points and did not find "
                                 f"{', '.join(missing)}; {why}")
        poses = self._tracked()
        self.task.point = np.mean([T[:3, 3] for T in poses.values()], axis=0) + [0.0, 0.0, 0.05]
        self.run(seconds)
        return self._tracked()

    def _tracked(self) -> dict[str, np.ndarray]:
        estimates = self.controller.estimator.object_poses(self.backend.read().time)
        return {name: estimates[name] for name in self.task.objects if name in estimates}

    def _missing(self) -> list[str]:
        tracked = self._tracked()
        return [name for name in self.task.objects if name not in tracked]

    def measure(self, objects_W: dict[str, np.ndarray], seconds: float = 1.5) -> Measurement:
        """Look at the hands; average T_object_tcp over the frames in which both hands were fixed."""
        hands_W, frames = self.hands(seconds)
        relative = {s: np.linalg.solve(objects_W[self.objects[s]], hands_W[s]) for s in SIDES}
        if self.on_measured is not None:
            self.on_measured()
        return Measurement(relative, frames)

    def hands(self, seconds: float = 1.5) -> tuple[dict[Side, np.ndarray], int]:
        """Look at the hands; (T_world_tcp per hand averaged over the frames in which both were fixed, frames)."""
        self.task.point = None
        samples: dict[Side, list[np.ndarray]] = {s: [] for s in SIDES}
        frames = 0
        for _, record in control_loop(self.backend, self.controller, ticks=self._ticks(seconds)):
            if record.fixed == frozenset(SIDES):  # both hands fixed from the same stereo pair
                frames += 1
                assert record.estimate is not None
                for side in SIDES:
                    samples[side].append(np.array(record.estimate.hands[side].T_world_tcp))
        if frames < 5:
            raise DualservoError(f"teaching: both hands were seen in only {frames} frames; cannot measure")
        return {s: _mean_pose(samples[s]) for s in SIDES}, frames

    def close_hands(self, closure: float, seconds: float = 1.5) -> None:
        """Close (1) or open (0) the fingers, the arms held, and wait ``seconds``."""
        self.task.closure = closure
        self.run(seconds)

    def relocate(self, search: GazeSearch) -> dict[str, np.ndarray]:
        """The objects were moved (by the fingers): track them afresh and return their poses (W)."""
        for name in self.task.objects:
            self.controller.estimator.forget(name)
        return self.locate_objects(search)


def teach(session: TeachingSession, guide: Guide, design: dict[Side, tuple[np.ndarray, np.ndarray]],
          search: GazeSearch, task: str, robot: str, note: str, steady: Steady | None = None) -> TaughtTask:
    """Find the objects, guide each hand to its designed pre- and grasp pose, measure both visually.

    With ``steady`` (tasks that carry the objects) also how each object sits in the closed hand. Closing the
    fingers pushes an object towards the palm by 1-2 cm, so the relation measured with the hand open is not
    the one that holds while carrying. With the hands at the grasp poses the fingers close and the closed
    hands are measured (their markers stay in view); then, the person holding the objects still where the
    fingers pushed them, the fingers open and the hands go back to their pre-poses, and the objects are
    measured again: T_object_tcp (held) = inv(T_world_object after) @ T_world_tcp (closed).
    """
    objects_W = session.locate_objects(search)
    measured: dict[str, dict[Side, np.ndarray]] = {}
    for stage in ("pre", "grasp"):
        for side in SIDES:
            guide(side, design[side][0 if stage == "pre" else 1], True)
        session.run(0.6)  # the arms settle where the person let go
        measured[stage] = session.measure(objects_W).relative
    # Where the grasp centre sits in the platform frame: the approach reproduces the teaching geometry.
    q = session.backend.read().q
    state = session.controller.nominal.state(q)
    base = state.T_world(session.controller.profile.base_frame)
    centre = np.mean([objects_W[session.objects[s]] @ measured["grasp"][s] for s in SIDES], axis=0)[:3, 3]
    centre_P = np.linalg.solve(base, np.r_[centre, 1.0])[:3]
    object_yaw_P = math.degrees(yaw(np.linalg.solve(base, objects_W[session.objects["left"]])))
    in_hand: dict[Side, RelativePose | None] = {side: None for side in SIDES}
    if steady is not None:
        session.close_hands(1.0)
        closed_W, _ = session.hands()
        with steady():
            session.close_hands(0.0, seconds=1.0)
            for side in SIDES:
                guide(side, design[side][0], False)  # the hands taken away, as far as they go (a cup may roll)
            session.run(0.6)
        after_W = session.relocate(search)
        in_hand = {side: RelativePose.from_matrix(np.linalg.solve(after_W[session.objects[side]], closed_W[side]))
                   for side in SIDES}
    hands = {side: HandPoses(session.objects[side], RelativePose.from_matrix(measured["pre"][side]),
                             RelativePose.from_matrix(measured["grasp"][side]), in_hand[side]) for side in SIDES}
    return TaughtTask(task, robot, hands["left"], hands["right"], (float(centre_P[0]), float(centre_P[1])),
                      object_yaw_P, note)
