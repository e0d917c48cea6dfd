"""Teaching a scenario on the simulated robot: the guide places the hands, the robot measures."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from dualservo.experiments.runner import pose_distance_mm_deg
from dualservo.experiments.scenario import Scenario
from dualservo.gaze import GazeSearch
from dualservo.model import load_nominal
from dualservo.perception import load_head_eye
from dualservo.robot.profile import SIDES, Side
from dualservo.settings import Settings
from dualservo.sim import SimBackend
from dualservo.sim.guide import TeachingGuide
from dualservo.tasks.poses import RelativePose, TaughtTask, shipped_task
from dualservo.teaching import TeachingSession, teach


def teach_scenario(scenario: Scenario, settings: Settings, out: Path | None) -> tuple[TaughtTask, Path, str]:
    with SimBackend(settings) as backend:
        objects, design = scenario.teaching_design(settings.controller, backend.profile)
        nominal = load_nominal(backend.profile, settings.arm_calibration)
        guide = TeachingGuide(backend)

        def place(side: Side, T_object_tcp: np.ndarray, exact: bool) -> None:
            guide.move_hand(side, guide.object_pose(objects[side]) @ T_object_tcp, exact=exact)

        session = TeachingSession(backend, nominal, settings.controller, objects,
                                  load_head_eye(nominal, settings.perception.calibration))
        note = f"dualservo teach {scenario.name}; robot seed {settings.seed}, gap {settings.sim.gap.preset}"
        if session.controller.perception.settings.orientation_from_vision:
            note += "; the hands' orientation from vision"
        taught = teach(session, place, design, GazeSearch(settings.gaze.search), scenario.name, backend.profile.name,
                       note, steady=(lambda: guide.steady(tuple(objects.values()))) if scenario.carries_objects
                       else None)
        poses = scenario.taught_poses(settings.controller)
        if poses:  # the manipulation's poses, as designed (the guide does not demonstrate them)
            taught = dataclasses.replace(taught, poses={name: RelativePose.from_matrix(T) for name, T in poses.items()})
        lines = ["taught pose against where the guide put the hand (position mm, rotation deg):"]
        for side in SIDES:
            for stage, k in (("pre", 0), ("grasp", 1)):
                measured = (taught.hand(side).pre if stage == "pre" else taught.hand(side).grasp).matrix
                position, rotation = pose_distance_mm_deg(measured, design[side][k])
                lines.append(f"  {side} {stage}: {position:.1f} mm, {rotation:.2f} deg")
            held = taught.hand(side).held
            if held is not None:
                position, rotation = pose_distance_mm_deg(held.matrix, design[side][1])
                lines.append(f"  {side} held: the closed hand {position:.1f} mm, {rotation:.2f} deg from its grasp "
                             f"pose on the object where the fingers left it")
    path = taught.save(out if out is not None else shipped_task(scenario.task_file, taught.robot))
    return taught, path, "\n".join(lines)
