"""Experiment V-A: locate the wok, drive up to the counter, grasp it with both hands, lift it.

The robot starts about 1.5 m from the counter, finds the wok, servos its
platform in front of it (III-C), grasps both handles by bimanual visual
servoing (IV-D) and raises the wok by 10 cm as one coupled object (IV-E).
Success: both handles held (finger and thumb contacts), the wok at least 8 cm
up, held for 3 s, tilted by at most 10 degrees.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.controller_settings import ControllerSettings
from dualservo.experiments.scenario import Scenario, register, standing_x
from dualservo.gaze import AttentionPlanner, FixationIK, GazeSearch
from dualservo.model import NominalModel
from dualservo.robot.profile import SIDES, RobotProfile, Side
from dualservo.tasks.approach import PlatformApproach
from dualservo.tasks.base import Task
from dualservo.tasks.bimanual import BimanualGrasp
from dualservo.tasks.coupled import CoupledLift
from dualservo.tasks.poses import TaughtTask
from dualservo.tasks.sequence import Step, TaskSequence

WOK_AT = (0.58, 0.0)  # [m] the wok's place on the counter (kitchen frame)
PRE_DISTANCE = 0.10  # [m] the pre-pose stands this far behind the grasp, along the hand's axis


class WokScenario(Scenario):
    name = "wok"
    task_file = "wok"
    timeout_s = 90.0

    def scene(self) -> Mapping[str, Any]:
        return {
            "scene.robot.pose": [-1.25, 0.55, 20.0],
            "scene.robot.pose_jitter": [0.1, 0.1, 8.0],
            "scene.robot.posture": "tucked",
            "scene.objects": {
                "wok": {"position": list(WOK_AT), "position_jitter": [0.02, 0.03], "yaw_jitter_deg": 8.0},
                "cup": {"position": [0.80, 0.62]},
                "carton": {"position": [0.82, -0.66]},
            },
            "gaze.search": {"x": [1.2, 2.2], "y": [-1.0, 0.6], "z": 0.95, "columns": 4, "rows": 2},
        }

    def teaching_scene(self, profile: RobotProfile) -> Mapping[str, Any]:
        return {"scene.robot.pose": [standing_x(profile.platform), 0.0, 0.0], "scene.robot.posture": "tucked",
                "scene.objects": {"wok": {"position": list(WOK_AT)}},
                # the wok is found by looking over the counter in front of the robot, as during servoing
                "gaze.search": {"x": [0.5, 0.8], "y": [-0.2, 0.2], "z": 0.95, "columns": 3, "rows": 2}}

    def teaching_design(self, settings: ControllerSettings, profile: RobotProfile,
                        ) -> tuple[dict[Side, str], dict[Side, tuple[np.ndarray, np.ndarray]]]:
        wok = settings.objects.wok
        design = {}
        for side, centre in zip(SIDES, wok.handle_centres_O, strict=True):
            # the hand pointing away from the robot, fingers above and thumb below the handle; level, or pitched
            # down about the handle's axis as the robot's arm needs (its wrist and forearm above the counter's edge)
            grasp = np.eye(4)
            grasp[:3, :3] = Rotation.from_euler("y", profile.arms[side].handle_pitch_deg, degrees=True).as_matrix()
            grasp[:3, 3] = centre
            back = np.eye(4)
            back[0, 3] = -PRE_DISTANCE
            design[side] = (grasp @ back, grasp)  # the pre-pose behind the grasp along the hand's axis
        return {side: "wok" for side in SIDES}, design

    def build_task(self, nominal: NominalModel, settings: ControllerSettings, taught: TaughtTask,
                   ik: FixationIK) -> Task:
        attention = AttentionPlanner(ik, settings.gaze)
        approach = PlatformApproach(nominal, taught, settings.tasks.approach, GazeSearch(settings.gaze.search))
        steps: list[Step] = [
            approach,
            BimanualGrasp(taught, settings.tasks.grasp, attention, approach.planner, nominal.profile, approach),
            CoupledLift(settings.tasks.lift),
        ]
        return TaskSequence(self.name, steps, taught.objects)

    def judge(self, run: Any) -> dict[str, Any]:
        return run.judge_wok()


WOK = register(WokScenario())
