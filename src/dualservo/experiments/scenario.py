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
from dualservo.model import NominalModel
from dualservo.robot.profile import PlatformProfile, RobotProfile, Side
from dualservo.sim.settings import CounterSettings
from dualservo.tasks.base import Task
from dualservo.tasks.poses import TaughtTask

COUNTER_CLEARANCE = 0.03  # [m] from the circle round the platform's footprint to the counter's front when taught


def standing_x(platform: PlatformProfile) -> float:
    """Where a robot is taught (the kitchen x of its platform's centre, facing +x): the circle round its footprint
    just clear of the counter, so that a larger robot stands farther back (ARMAR-III at 0.05 m, PR2 at -0.10 m)."""
    return round(CounterSettings().front_x - COUNTER_CLEARANCE - platform.radius, 4)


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
    def teaching_design(self, settings: ControllerSettings, profile: RobotProfile,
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
