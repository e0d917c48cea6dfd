"""One trial: build the robot a seed stands for, run the scenario in a vision mode, judge it against truth.

``run_trial`` is what every executor calls (in this process, in a pool worker,
on a Ray node). It never raises for what happens inside the run: a limit that
the controller broke or an error deep inside is a failed trial with its
reason, so one bad draw does not lose an evaluation.
"""

from __future__ import annotations

import contextlib
import dataclasses
import tempfile
import time as wallclock
import traceback
from pathlib import Path
from typing import Any

import numpy as np

from dualservo import __version__, config
from dualservo.estimation.modes import VISION_MODES
from dualservo.evaluation.spec import TrialSpec
from dualservo.robot.profile import Side
from dualservo.settings import Settings, load_settings


def trial_settings(spec: TrialSpec, calibration: Path | None = None, arm_calibration: Path | None = None) -> Settings:
    """The settings of a trial: the scenario's scene, then the settings file, then the seed and the gap."""
    from dualservo.experiments.scenarios import SCENARIOS

    scenario = SCENARIOS[spec.scenario]
    # perceived in the trial's own process: an evaluation runs one trial per core (the percepts are the same)
    overrides: dict[str, Any] = {"seed": spec.seed, "sim.gap.preset": spec.gap, "perception.worker": "inline"}
    if spec.robot is not None:
        overrides["robot"] = spec.robot
    if calibration is not None:
        overrides["perception.calibration"] = str(calibration)
    if arm_calibration is not None:
        overrides["arm_calibration"] = str(arm_calibration)
    return load_settings(spec.settings_file, overrides, defaults=scenario.scene())


# Where a person holds the board for the lenses, from where it stands for the head: a shift (kitchen frame [m]),
# a turn about the vertical and a tilt [deg]; nearer and farther, turned and tilted, so that Zhang's method sees
# it at several distances and angles. The eyes find it from the ready gaze in each.
LENS_BOARD_MOVES = (
    ((-0.08, 0.04, 0.0), 30.0, 0.0),
    ((0.12, -0.05, 0.03), -30.0, 0.0),
    ((0.04, 0.0, -0.03), 0.0, 25.0),
    ((0.0, 0.06, 0.02), 15.0, -20.0),
)


def held_boards(settings: Settings) -> list[Settings]:
    """The calibration scene with the board held elsewhere (``LENS_BOARD_MOVES``), the same robot."""
    from scipy.spatial.transform import Rotation

    from dualservo.sim.settings import BoardPlacement

    placement = settings.scene.board
    if placement is None:
        return []
    out = []
    for shift, turn, tilt in LENS_BOARD_MOVES:
        fx, fy, fz = (float(v) for v in Rotation.from_euler("yz", [tilt, turn], degrees=True).apply(placement.facing))
        cx, cy, cz = (float(v) for v in np.add(placement.centre, shift))
        held = BoardPlacement((cx, cy, cz), (fx, fy, fz))
        out.append(dataclasses.replace(settings, scene=dataclasses.replace(settings.scene, board=held)))
    return out


def held_backends(stack: contextlib.ExitStack[Any], settings: Settings, profile: Any) -> list[Any]:
    """Simulators of the same robot with the board held elsewhere (``held_boards``), closed with ``stack``."""
    from dualservo.sim import SimBackend

    return [stack.enter_context(SimBackend(s, profile)) for s in held_boards(settings)]


def calibrate_robot(seed: int, gap: str, folder: Path, settings_file: str | None = None, views: int = 24,
                    robot: str | None = None) -> Path:
    """Head-eye calibration (II-C) of the robot a seed stands for, as `dualservo calibrate head` does it: the
    lenses first, from the board held in several places, then the head."""
    from dualservo.calibration.run import calibrate_head
    from dualservo.model import NominalModel
    from dualservo.sim import SimBackend

    overrides: dict[str, Any] = {"seed": seed, "sim.gap.preset": gap, "scene.board": {}, "scene.objects": {}}
    if robot is not None:
        overrides["robot"] = robot
    settings = load_settings(settings_file, overrides)
    with SimBackend(settings) as backend, contextlib.ExitStack() as stack:
        run = calibrate_head(backend, NominalModel(backend.profile), settings.objects.board, views,
                             np.random.default_rng(seed), held_backends(stack, settings, backend.profile))
    return run.result.calibration.save(folder / f"head_seed{seed}.toml")


def calibrate_arms_robot(seed: int, gap: str, folder: Path, settings_file: str | None = None,
                         calibration: Path | None = None, robot: str | None = None, poses: int = 30) -> Path:
    """The arms' calibration of the robot a seed stands for, as `dualservo calibrate arms` does it (nothing on
    the counter; the head calibration ``calibration`` if there is one)."""
    from dualservo.calibration.arms import calibrate_arms
    from dualservo.model import NominalModel
    from dualservo.perception import load_head_eye
    from dualservo.sim import SimBackend

    overrides: dict[str, Any] = {"seed": seed, "sim.gap.preset": gap, "scene.objects": {}}
    if calibration is not None:  # else the settings file's, as the run's
        overrides["perception.calibration"] = str(calibration)
    if robot is not None:
        overrides["robot"] = robot
    settings = load_settings(settings_file, overrides)
    with SimBackend(settings) as backend:
        nominal = NominalModel(backend.profile)
        result = calibrate_arms(backend, nominal, load_head_eye(nominal, settings.perception.calibration),
                                settings.perception, poses, np.random.default_rng(seed),
                                settings.controller.control.force)
    return result.save(folder / f"arms_seed{seed}.toml")


def teach_robot(scenario_name: str, seed: int, gap: str, folder: Path, settings_file: str | None = None,
                calibration: Path | None = None, mode: str = "servo", robot: str | None = None,
                arm_calibration: Path | None = None, truth_out: dict[Side, np.ndarray] | None = None) -> Path:
    """Teach the scenario's poses on the robot a seed stands for (IV-C), as `dualservo teach` does it: the
    paper's protocol, where the person teaches on the robot that will grasp. The teaching layout wins over the
    settings file's scene (a file that draws the wok anywhere still teaches it where the scenario teaches it).
    A ``mode`` that takes the hands' orientation from vision measures the taught poses with it too.
    ``truth_out`` gets each hand's true T_object_tcp when its grasp pose was measured."""
    from dualservo.experiments.scenarios import SCENARIOS
    from dualservo.experiments.teaching import teach_scenario
    from dualservo.robot import load_profile

    scenario = SCENARIOS[scenario_name]
    own = config.load_toml(Path(settings_file)) if settings_file is not None else {}
    profile = load_profile(robot if robot is not None else load_settings(defaults=own).robot)
    overrides: dict[str, Any] = {**scenario.teaching_scene(profile), "seed": seed, "sim.gap.preset": gap,
                                 "perception.worker": "inline"}  # one trial per core (see trial_settings)
    if calibration is not None:
        overrides["perception.calibration"] = str(calibration)
    if arm_calibration is not None:
        overrides["arm_calibration"] = str(arm_calibration)
    if VISION_MODES[mode].hand_orientation:
        overrides["perception.hand_orientation"] = "vision"
    if robot is not None:
        overrides["robot"] = robot
    own.pop("scene", None)  # the file's scene is for the run; the rest of it (perception, control) teaches too
    _, path, _ = teach_scenario(scenario, load_settings(overrides=overrides, defaults=own),
                                folder / f"taught_seed{seed}.toml", truth_out)
    return path


def run_trial(spec: TrialSpec) -> dict[str, Any]:
    """Run one trial; returns ``{"spec", "metrics", "version", "wall_time_s"}`` (metrics: ``runner.Run.metrics``)."""
    from dualservo.experiments.runner import execute, prepare
    from dualservo.experiments.scenarios import SCENARIOS

    _one_thread()
    start = wallclock.perf_counter()
    with tempfile.TemporaryDirectory(prefix="dualservo-trial-") as tmp:
        run = None
        try:
            calibration = calibrate_robot(spec.seed, spec.gap, Path(tmp), spec.settings_file,
                                          robot=spec.robot) if spec.calibrate else None
            arms = calibrate_arms_robot(spec.seed, spec.gap, Path(tmp), spec.settings_file, calibration,
                                        spec.robot) if spec.calibrate_arms else None
            teaching: dict[Side, np.ndarray] = {}  # the true taught grasp, for the error's breakdown
            taught = teach_robot(spec.scenario, spec.seed, spec.gap, Path(tmp), spec.settings_file, calibration,
                                 spec.mode, spec.robot, arms, teaching) if spec.teach else None
            run = prepare(SCENARIOS[spec.scenario], trial_settings(spec, calibration, arms), mode=spec.mode,
                          task_file=str(taught) if taught is not None else None)
            run.teaching_truth = teaching or None
            metrics = execute(run, time_limit_s=spec.time_limit_s)
        except Exception as e:  # the trial failed; the evaluation goes on and reports why
            metrics = _crashed(run, spec, e)
        finally:
            if run is not None:
                run.backend.close()
    return {"spec": spec.to_dict(), "metrics": metrics, "version": __version__,
            "wall_time_s": round(wallclock.perf_counter() - start, 3)}  # all of it: calibrating, teaching


def _crashed(run: Any, spec: TrialSpec, error: Exception) -> dict[str, Any]:
    where = traceback.extract_tb(error.__traceback__)[-1]
    kind = "limit violated" if isinstance(error, AssertionError) else f"error ({type(error).__name__})"
    reason = f"{kind}: {error} [{Path(where.filename).name}:{where.lineno}]"
    if run is None:  # before the run existed (calibration, settings)
        return {"scenario": spec.scenario, "seed": spec.seed, "gap": spec.gap, "mode": spec.mode, "success": False,
                "failure": reason, "failure_phase": "setup", "tcp_error_mm": None, "grasp_error": None,
                "phase_durations_s": {}, "sim_time_s": 0.0, "wall_time_s": 0.0, "realtime_factor": 0.0}
    run.failure = reason
    metrics: dict[str, Any] = run.metrics()
    metrics["success"] = False
    return metrics


def _one_thread() -> None:
    """One core per trial: executors run one trial per core, and threads inside one would only contend."""
    import cv2

    cv2.setNumThreads(1)
