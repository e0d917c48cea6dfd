"""Experiment V-B: grasp a cup and a juice carton in parallel, then pour by decoupled dual-arm visual servoing.

The robot stands before the counter. It finds both objects, grasps the cup
with its left hand and the carton with its right at the same time (the wok's
bimanual grasp, IV-D: one object per hand), lifts both, brings the cup before
its chest and the carton beside it, tilts the carton over the cup, holds it
there while the juice runs out, and tilts it back (IV-E, decoupled: each
object's pose from its hand, eq. 6, each hand's target from its object's
desired pose, eq. 7).

Success: both objects held at the end, at least ``MIN_POURED`` of the juice out
of the carton, the cup upright (tilted at most ``MAX_CUP_TILT_DEG`` at any
time) and holding at least ``MIN_IN_CUP`` of what left the carton.

The arm's reach shapes the motion: ARMAR-III's right wrist turns the carton
outwards (to its right) far more easily than inwards, so the cup is brought
before the middle of the chest, a little to the right, and the carton comes to
it from behind and tips forwards and to the right over it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.controller_settings import ControllerSettings
from dualservo.experiments.scenario import Scenario, register, standing_x
from dualservo.gaze import AttentionPlanner, FixationIK, GazeSearch
from dualservo.geometry import planar_pose, transform
from dualservo.model import NominalModel
from dualservo.robot.profile import RobotProfile, Side
from dualservo.tasks.base import Task
from dualservo.tasks.bimanual import BimanualGrasp
from dualservo.tasks.decoupled import DecoupledPour
from dualservo.tasks.find import FindObjects
from dualservo.tasks.poses import TaughtTask
from dualservo.tasks.sequence import Step, TaskSequence

ROBOT_AT = (0.05, 0.0)  # [m] the robot's place before the counter (kitchen frame), facing +x
CUP_AT = (0.50, 0.10)  # [m] kitchen frame
CARTON_AT = (0.50, -0.15)
PRE_DISTANCE = 0.07  # [m] the pre-pose stands this far behind the grasp, along the hand's axis, ...
PRE_RISE = 0.03  # [m] ... and this much higher (the arms reach farther back from there)
OFF_CENTRE = 0.013  # [m] the object sits this far towards the fingers from the TCP: the thumb opens less

# The hands, relative to their objects: level, rolled so that the fingers close sideways round the object.
CUP_HAND = {"yaw_deg": -15.0, "roll_deg": 90.0, "back": 0.025, "height": 0.05}  # left hand
# the carton's TCP stands 25 mm short of its axis: at 15 mm the palm came within 2 mm of the carton, and a few mm
# of error pushed it back (the taught held relation, not this pose, carries the carton)
CARTON_HAND = {"yaw_deg": 37.0, "roll_deg": -90.0, "back": 0.025, "height": 0.10}  # right hand
# The pour: the cup before the chest, raised 5 cm and turned (it is round); the carton beside it, upright; then
# tipped by READY_DEG about a level axis at AXIS_DEG (platform frame) with its spout (the lid corner lowest when
# pouring) ABOVE the cup's rim, BACK from its axis against the way the juice will shoot out, still short of
# pouring; then turned about the spout to TILT_DEG.
CUP_POUR = (0.44, 0.0, 0.95, -45.0)  # x, y, z [m], yaw [deg] of the cup's base in the platform frame; the yaw
# turns the left hand round the (round) cup, out of the carton's way
BESIDE = (0.0, -0.10, 0.05)  # [m] the carton's base from the cup's rim centre, upright (platform axes)
AXIS_DEG, READY_DEG, TILT_DEG, ABOVE, BACK = 55.0, 85.0, 112.0, 0.015, 0.03

MIN_POURED = 0.5  # of the juice
MIN_IN_CUP = 0.9  # of what was poured
MAX_CUP_TILT_DEG = 20.0


def hand_pose(yaw_deg: float, roll_deg: float, back: float, height: float) -> np.ndarray:
    """T_object_tcp: the hand level at ``height``, turned by ``yaw_deg`` about the object's z, rolled by
    ``roll_deg`` about its own axis, its TCP ``back`` short of the object's axis and the object off-centre
    towards the fingers."""
    R = Rotation.from_euler("ZX", [yaw_deg, roll_deg], degrees=True).as_matrix()
    return transform(R, -R[:, 0] * back - R[:, 2] * OFF_CENTRE + [0.0, 0.0, height])


def pour_poses(cup_height: float, carton_width: float, carton_body_height: float) -> dict[str, np.ndarray]:
    """The manipulation's poses: the cup in the platform frame; the carton beside it, ready (spout over the cup,
    not yet pouring) and pouring, in the cup's frame."""
    x, y, z, yaw = CUP_POUR
    T_platform_cup = planar_pose(x, y, np.radians(yaw), z)
    rim = np.array([x, y, z + cup_height])
    beside = transform(np.eye(3), rim + BESIDE)
    axis = np.array([np.cos(np.radians(AXIS_DEG)), np.sin(np.radians(AXIS_DEG)), 0.0])
    R_pour = Rotation.from_rotvec(np.radians(TILT_DEG) * axis).as_matrix()
    R_ready = Rotation.from_rotvec(np.radians(READY_DEG) * axis).as_matrix()
    half = carton_width / 2
    corners = np.array([[sx * half, sy * half, carton_body_height] for sx in (-1, 1) for sy in (-1, 1)])
    spout = corners[np.argmin((corners @ R_pour.T)[:, 2])]
    downstream = np.cross(axis, [0.0, 0.0, 1.0])  # the way the carton's top tips, and the juice shoots
    over = rim + [0.0, 0.0, ABOVE] - BACK * downstream
    inverse = np.linalg.inv(T_platform_cup)
    return {"cup_pour": T_platform_cup, "carton_beside": inverse @ beside,
            "carton_ready": inverse @ transform(R_ready, over - R_ready @ spout),
            "carton_pour": inverse @ transform(R_pour, over - R_pour @ spout)}


class PourScenario(Scenario):
    name = "pour"
    task_file = "pour"
    timeout_s = 90.0
    video_camera = "counter"
    carries_objects = True

    def scene(self) -> Mapping[str, Any]:
        return {
            "scene.robot.pose": [*ROBOT_AT, 0.0],
            "scene.robot.pose_jitter": [0.02, 0.02, 3.0],
            "scene.robot.posture": "tucked",
            "scene.objects": {
                "cup": {"position": list(CUP_AT), "position_jitter": [0.02, 0.02]},
                "carton": {"position": list(CARTON_AT), "position_jitter": [0.02, 0.02], "yaw_jitter_deg": 5.0},
            },
            "scene.juice": {},
            "gaze.search": {"x": [0.45, 0.7], "y": [-0.3, 0.3], "z": 0.95, "columns": 3, "rows": 2},
        }

    def teaching_scene(self, profile: RobotProfile) -> Mapping[str, Any]:
        # the carton full, as it will be carried: its weight shapes how closing the fingers moves it in the hand
        return {"scene.robot.pose": [standing_x(profile.platform), ROBOT_AT[1], 0.0],
                "scene.robot.posture": "tucked",
                "scene.objects": {"cup": {"position": list(CUP_AT)}, "carton": {"position": list(CARTON_AT)}},
                "scene.juice": {},
                "gaze.search": {"x": [0.45, 0.7], "y": [-0.3, 0.3], "z": 0.95, "columns": 3, "rows": 2}}

    def teaching_design(self, settings: ControllerSettings, profile: RobotProfile,
                        ) -> tuple[dict[Side, str], dict[Side, tuple[np.ndarray, np.ndarray]]]:
        objects: dict[Side, str] = {"left": "cup", "right": "carton"}
        design: dict[Side, tuple[np.ndarray, np.ndarray]] = {}
        hands: tuple[tuple[Side, dict[str, float]], ...] = (("left", CUP_HAND), ("right", CARTON_HAND))
        for side, hand in hands:
            grasp = hand_pose(**hand)
            pre = grasp.copy()
            pre[:3, 3] += -PRE_DISTANCE * grasp[:3, 0] + [0.0, 0.0, PRE_RISE]
            design[side] = (pre, grasp)
        return objects, design

    def taught_poses(self, settings: ControllerSettings) -> dict[str, np.ndarray]:
        catalog = settings.objects
        return pour_poses(catalog.cup.height, catalog.carton.width, catalog.carton.body_height)

    def build_task(self, nominal: NominalModel, settings: ControllerSettings, taught: TaughtTask,
                   ik: FixationIK) -> Task:
        attention = AttentionPlanner(ik, settings.gaze)
        platform = nominal.profile.index(nominal.profile.platform.joints)
        find = FindObjects(taught.objects, GazeSearch(settings.gaze.search), settings.tasks.approach.search_dwell_s,
                           settings.tasks.approach.fresh_s)
        steps: list[Step] = [
            find,
            BimanualGrasp(taught, settings.tasks.grasp, attention, profile=nominal.profile),
            DecoupledPour(taught, settings.tasks.pour, lambda q: planar_pose(*q[platform])),
        ]
        return TaskSequence(self.name, steps, taught.objects)

    def judge(self, run: Any) -> dict[str, Any]:
        return run.judge_pour()


POUR = register(PourScenario())
