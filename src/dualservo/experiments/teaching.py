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
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.guide import TeachingGuide
from dualservo.tasks.poses import RelativePose, TaughtTask, shipped_task
from dualservo.teaching import TeachingSession, teach


def teach_scenario(scenario: Scenario, settings: Settings, out: Path | None,
                   truth_out: dict[Side, np.ndarray] | None = None) -> tuple[TaughtTask, Path, str]:
    """Teach on the simulated robot; returns the taught task, the file it went to and a report for people.
    ``truth_out`` gets each hand's true T_object_tcp when its grasp pose was measured (for evaluation)."""
    with SimBackend(settings) as backend:
        objects, design = scenario.teaching_design(settings.controller, backend.profile)
        nominal = load_nominal(backend.profile, settings.arm_calibration)
        guide = TeachingGuide(backend)
        truth = SimTruth(backend)
        measured: list[dict[Side, np.ndarray]] = []  # the true T_object_tcp at each measurement: pre, grasp

        def place(side: Side, T_object_tcp: np.ndarray, exact: bool) -> None:
            guide.move_hand(side, guide.object_pose(objects[side]) @ T_object_tcp, exact=exact)

        def record() -> None:
            measured.append({side: np.linalg.solve(truth.T_kitchen_object(objects[side]), truth.T_kitchen_tcp(side))
                             for side in SIDES})

        session = TeachingSession(backend, nominal, settings.controller, objects,
                                  load_head_eye(nominal, settings.perception.calibration), record)
        note = f"dualservo teach {scenario.name}; robot seed {settings.seed}, gap {settings.sim.gap.preset}"
        if session.controller.perception.settings.orientation_from_vision:
            note += "; the hands' orientation from vision"
        taught = teach(session, place, design, GazeSearch(settings.gaze.search), scenario.name, backend.profile.name,
                       note, steady=(lambda: guide.steady(tuple(objects.values()))) if scenario.carries_objects
                       else None)
        poses = scenario.taught_poses(settings.controller)
        if poses:  # the manipulation's poses, as designed (the guide does not demonstrate them)
            taught = dataclasses.replace(taught, poses={name: RelativePose.from_matrix(T) for name, T in poses.items()})
        lines = ["taught pose against where the guide put the hand; against where the hand truly was when measured "
                 "(it settles when let go: the sag) (position mm, rotation deg):"]
        for side in SIDES:
            for stage, k in (("pre", 0), ("grasp", 1)):
                pose = (taught.hand(side).pre if stage == "pre" else taught.hand(side).grasp).matrix
                position, rotation = pose_distance_mm_deg(pose, design[side][k])
                true_mm, true_deg = pose_distance_mm_deg(pose, measured[k][side])
                sag_mm, sag_deg = pose_distance_mm_deg(measured[k][side], design[side][k])
                lines.append(f"  {side} {stage}: {position:.1f} mm, {rotation:.2f} deg; against the true hand "
                             f"{true_mm:.1f} mm, {true_deg:.2f} deg (sag {sag_mm:.1f} mm, {sag_deg:.2f} deg)")
            held = taught.hand(side).held
            if held is not None:
                position, rotation = pose_distance_mm_deg(held.matrix, design[side][1])
                lines.append(f"  {side} held: the closed hand {position:.1f} mm, {rotation:.2f} deg from its grasp "
                             f"pose on the object where the fingers left it")
    if truth_out is not None:
        truth_out.update(measured[1])
    path = taught.save(out if out is not None else shipped_task(scenario.task_file, taught.robot))
    return taught, path, "\n".join(lines)
