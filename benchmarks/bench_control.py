"""Control speed: single-arm servo step, one control cycle without perception, whole-experiment real-time factor.

Run: ``.venv/bin/python benchmarks/bench_control.py`` (or ``make bench``). Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import time
from collections.abc import Iterator

import numpy as np

from dualservo.control import ArmServo, ArmServoSettings
from dualservo.experiments.runner import Run, execute, prepare
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.gaze import FixationIK
from dualservo.model import KinematicState, NominalModel
from dualservo.perception import load_head_eye
from dualservo.robot import load_profile
from dualservo.robot.profile import SIDES
from dualservo.robot.types import Command, SensorReading, frozen_array
from dualservo.runtime import Controller, TickRecord, compose
from visp_anchor import visp_step_us


def _servo_case(at_limit: bool) -> tuple[ArmServo, KinematicState, np.ndarray, np.ndarray]:
    """The left arm in its tucked posture reaching for a target 9 cm away; ``at_limit`` puts the elbow at its
    margin with the target asking it to bend on, so the step holds a joint and re-solves."""
    profile = load_profile("armar3")
    nominal = NominalModel(profile)
    servo = ArmServo(nominal, "left", ArmServoSettings())
    q = profile.posture("tucked")
    frame = profile.arms["left"].tcp_frame
    offset = np.array([0.08, -0.03, -0.02])
    if at_limit:
        joint = int(servo.columns[3])
        q[joint] = servo.position_limit.lower[3] + 1e-3
        J = nominal.state(q).jacobian(frame, servo.columns)
        offset = -0.09 * J[:3, 3] / np.linalg.norm(J[:3, 3])  # where bending the elbow further would go
    state = nominal.state(q)
    target = state.T_world(frame).copy()
    target[:3, 3] += offset
    estimate = state.T_world(frame)
    step = servo.step(state, target, estimate)
    assert step.limited == at_limit, "the benchmark case is not what it claims"
    return servo, state, target, estimate


def _time_step(case: tuple[ArmServo, KinematicState, np.ndarray, np.ndarray], repeats: int) -> float:
    """[us] per step: the kinematic state moved to the readings (FK and the arm's Jacobian) plus the law."""
    servo, state, target, estimate = case
    q = frozen_array(state.q)  # as a sensor reading holds it
    for _ in range(1000):
        state.update(q)
        servo.step(state, target, estimate)
    start = time.perf_counter()
    for _ in range(repeats):
        state.update(q)
        servo.step(state, target, estimate)
    return (time.perf_counter() - start) / repeats * 1e6


def servo_step(repeats: int = 50000, rounds: int = 5) -> None:
    """Ours free and at a joint limit, and ViSP's step, interleaved in rounds; medians and ratios."""
    free, limit = _servo_case(False), _servo_case(True)
    ours: dict[str, list[float]] = {"free": [], "at a joint limit": []}
    visp: list[float] = []
    note = ""
    for _ in range(rounds):
        ours["free"].append(_time_step(free, repeats))
        ours["at a joint limit"].append(_time_step(limit, repeats))
        value, note = visp_step_us(repeats * 2)
        if value is not None:
            visp.append(value)
    anchor = float(np.median(visp)) if visp else None
    print("single-arm servo step (state update with FK and the arm's Jacobian, feature, gain, damping, "
          f"limits, solve), median of {rounds} rounds:")
    for name, values in ours.items():
        median = float(np.median(values))
        ratio = f", {median / anchor:.2f}x ViSP" if anchor else ""
        print(f"  {name}: {median:.1f} us{ratio}")
    if anchor:
        print(f"  ViSP PBVS step (vpServo, 6 features, 7 joints, Jacobian given), same run: {anchor:.1f} us ({note})")
        print("  goal: <= 1.0x ViSP free, <= 2.0x at a joint limit")
    else:
        print(f"  ViSP not measured: {note}")


SERVOING = ("approach", "grasp", "lift", "hold")


def fixation_ik(repeats: int = 20) -> None:
    """Median time of one fixation solve, numeric and analytic Jacobian, for targets the eyes reach alone and
    targets that need the neck."""
    profile = load_profile("armar3")
    nominal = NominalModel(profile)
    head_eye = load_head_eye(nominal, "")
    q = profile.posture("tucked")
    targets = {"eyes only": np.array([0.62, 0.05, 1.0]), "with the neck": np.array([0.5, 0.55, 1.0])}
    figures = []
    for jacobian in ("numeric", "analytic"):
        ik = FixationIK(nominal, head_eye, jacobian=jacobian)
        for name, target in targets.items():
            times = []
            for _ in range(repeats):
                start = time.perf_counter()
                ik.solve(q, target)
                times.append(time.perf_counter() - start)
            figures.append(f"{jacobian} {name} {np.median(times) * 1e3:.2f} ms")
    print("fixation IK solve (median): " + "; ".join(figures))


def _fresh_controller(run: Run) -> Controller:
    """A new controller for ``run``'s robot and task, built as :func:`prepare` builds one."""
    settings, nominal = run.settings.controller, run.controller.nominal
    head_eye = load_head_eye(nominal, settings.perception.calibration)
    return compose(nominal, settings, lambda ik: run.scenario.build_task(nominal, settings, run.taught, ik), head_eye)


def _cycle_figures(seconds: np.ndarray, phases: np.ndarray) -> str:
    servoing = np.isin(phases, SERVOING)
    return (f"median {np.median(seconds[servoing]):.0f} us while servoing (p90 "
            f"{np.percentile(seconds[servoing], 90):.0f}), {np.median(seconds):.0f} us over all ticks")


def experiment(seed: int = 0, replays: int = 3) -> None:
    """The wok run with rendering; then its sensor readings replayed through fresh controllers on this core.

    The replay times the controller alone (no renderer or physics sharing the core and its caches) and
    checks that it is deterministic: the same readings give the same commands. It keeps the run's stereo
    frames in memory (about 1.3 GB).
    """
    run = prepare(SCENARIOS["wok"], seed=seed)
    readings: list[SensorReading] = []
    commands: list[Command] = []
    tick = run.controller.tick

    def recording(reading: SensorReading) -> TickRecord:
        record = tick(reading)
        readings.append(reading)
        commands.append(record.command)
        return record

    run.controller.tick = recording  # type: ignore[method-assign]
    metrics = execute(run)
    phases = np.array(run.trace.phase)
    print(f"control cycle without perception (both arms, estimation, forces, gaze, task), in the run with "
          f"rendering: {_cycle_figures(np.array(run.trace.tick_seconds) * 1e6, phases)}")
    medians, worst = [], 0.0
    with one_core():
        for _ in range(replays):
            controller, seconds = _fresh_controller(run), []
            for reading, command in zip(readings, commands, strict=True):
                record = controller.tick(reading)
                seconds.append(record.seconds * 1e6)
                worst = max(worst, _difference(record.command, command))
            medians.append(_cycle_figures(np.array(seconds), phases))
    print(f"  the same {len(readings)} readings replayed on one core, {replays} times: " + "; ".join(medians))
    print(f"  largest difference from the run's commands in the replays: {worst:.3g} (goal: <= 150 us median)")
    perception = np.array([s for s in run.trace.perception_seconds if s > 0]) * 1e3
    print(f"perception per used frame during the run: median {np.median(perception):.2f} ms")
    rendering = run.backend.stats.render_seconds
    print(f"whole wok experiment with rendering and perception: {metrics['sim_time_s']:.1f} s simulated in "
          f"{metrics['wall_time_s']:.1f} s, real-time factor {metrics['realtime_factor']:.2f}x (goal 10x); "
          f"rendering {rendering:.1f} s of it; success {metrics['success']}")
    run.backend.close()


def _difference(a: Command, b: Command) -> float:
    parts = [a.arms[side] - b.arms[side] for side in SIDES] + [a.head - b.head, a.platform_twist - b.platform_twist]
    return float(max(np.abs(part).max() for part in parts))


@contextlib.contextmanager
def one_core() -> Iterator[None]:
    """Run on one core only (the goals are per core; a steady core gives steady figures), then on all again."""
    if not hasattr(os, "sched_setaffinity"):
        yield
        return
    cores = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {max(cores)})
    try:
        yield
    finally:
        os.sched_setaffinity(0, cores)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    with one_core():
        servo_step()
        fixation_ik()
    experiment(args.seed)
