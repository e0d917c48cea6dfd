"""Control speed: single-arm servo step, one control cycle without perception, whole-experiment real-time factor.

Run: ``.venv/bin/python benchmarks/bench_control.py`` (or ``make bench``). Prints figures; asserts nothing.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from dualservo.control import ArmServo, ArmServoSettings
from dualservo.experiments.runner import execute, prepare
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.model import KinematicState, NominalModel
from dualservo.robot import load_profile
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
    q = state.q.copy()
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


def experiment(seed: int = 0) -> None:
    run = prepare(SCENARIOS["wok"], seed=seed)
    metrics = execute(run)
    ticks = np.array(run.trace.tick_seconds) * 1e6
    phases = np.array(run.trace.phase)
    servoing = np.isin(phases, ["approach", "grasp", "lift", "hold"]) & np.array(
        [bool(run.trace.stage["left"][k]) or phases[k] in ("lift", "hold") for k in range(len(phases))])
    perception = np.array([s for s in run.trace.perception_seconds if s > 0]) * 1e3
    print(f"control cycle without perception (both arms, estimation, forces, gaze, task), while servoing: "
          f"median {np.median(ticks[servoing]):.0f} us, p90 {np.percentile(ticks[servoing], 90):.0f} us")
    print(f"perception per used frame during the run: median {np.median(perception):.2f} ms")
    rendering = run.backend.stats.render_seconds
    print(f"whole wok experiment with rendering and perception: {metrics['sim_time_s']:.1f} s simulated in "
          f"{metrics['wall_time_s']:.1f} s, real-time factor {metrics['realtime_factor']:.2f}x (goal 10x); "
          f"rendering {rendering:.1f} s of it; success {metrics['success']}")
    run.backend.close()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    servo_step()
    experiment(args.seed)
