"""What an experiment is: its scene, how it was taught, its task, and how success is judged.

Scenarios are registered by name (``wok``, ``pour``); the runner, the CLI and
the contract tests treat them alike.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import numpy as np

from dualservo.controller_settings import ControllerSettings
from dualservo.gaze import FixationIK
from dualservo.geometry import planar_pose
from dualservo.model import NominalModel
from dualservo.robot.profile import RobotProfile, Side
from dualservo.sim.settings import CounterSettings
from dualservo.tasks.base import Task
from dualservo.tasks.poses import TaughtTask

COUNTER_CLEARANCE = 0.03  # [m] from the platform's footprint to the counter's front where a robot is taught
TEACHING_MARGIN_DEG = 15.0  # [deg] every arm joint this far inside its limits at the taught poses (room for jitter)
BACK_OFF_STEP, BACK_OFF_STEPS = 0.02, 15  # [m], how often: the robot steps back until its arms reach comfortably


def standing_x(profile: RobotProfile, targets: Mapping[Side, list[np.ndarray]], y: float = 0.0) -> float:
    """Where a robot is taught (the kitchen x of its platform's centre, facing +x): as near the counter as the
    circle round its footprint allows, then back in 2 cm steps until its nominal IK reaches every taught pose
    ``targets`` (kitchen frame) with each joint ``TEACHING_MARGIN_DEG`` inside its limits. ARMAR-III stands at
    0.05 m, where it always stood; PR2, whose level gripper cannot come near its chest, farther back."""
    from dualservo.tasks.reach import ArmReach

    nominal = NominalModel(profile)
    arms = {side: ArmReach(nominal, side, TEACHING_MARGIN_DEG) for side in targets}
    seed = profile.posture("ready") if "ready" in profile.postures else np.zeros(profile.nq)
    closest = round(CounterSettings().front_x - COUNTER_CLEARANCE - profile.platform.radius, 4)
    for step in range(BACK_OFF_STEPS):
        x = round(closest - step * BACK_OFF_STEP, 4)
        T_platform_kitchen = np.linalg.inv(planar_pose(x, y, 0.0))
        if all(arms[side].solve(T_platform_kitchen @ T, seed).within(0.002, np.radians(1.0))
               for side, poses in targets.items() for T in poses):
            return x
    return closest


class Scenario(ABC):
    name: str
    task_file: str  # shipped taught poses, by name
    timeout_s: float = 90.0
    video_camera: str = "overview"  # the kitchen's camera for people that the run's video shows (sim/world.py)
    carries_objects: bool = False  # the hands carry their objects after the grasp: teach how they sit in them

    @abstractmethod
    def scene(self) -> Mapping[str, Any]:
        """Settings overrides (dotted keys) that set up the experiment's kitchen and start."""

    @abstractmethod
    def teaching_scene(self, profile: RobotProfile) -> Mapping[str, Any]:
        """Settings overrides for teaching: the robot already where it will grasp."""

    @abstractmethod
    def teaching_design(self, settings: ControllerSettings,
                        ) -> tuple[dict[Side, str], dict[Side, tuple[np.ndarray, np.ndarray]]]:
        """(object per hand, (T_object_pre, T_object_grasp) per hand) where the teaching person puts the hands."""

    def taught_poses(self, settings: ControllerSettings) -> dict[str, np.ndarray]:
        """The manipulation's own poses that teaching stores beside the grasps (by name; none by default)."""
        return {}

    @abstractmethod
    def build_task(self, nominal: NominalModel, settings: ControllerSettings, taught: TaughtTask,
                   ik: FixationIK) -> Task:
        """The task the controller runs; ``ik`` is the controller's own fixation IK (its head-eye model)."""

    @abstractmethod
    def judge(self, run: Any) -> dict[str, Any]:
        """Success and the scenario's own metrics from a finished run (truth, evaluation only)."""


SCENARIOS: dict[str, Scenario] = {}


def register(scenario: Scenario) -> Scenario:
    SCENARIOS[scenario.name] = scenario
    return scenario
