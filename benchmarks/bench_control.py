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
from dualservo.model import NominalModel
from dualservo.robot import load_profile


def servo_step(repeats: int = 20000) -> None:
    profile = load_profile("armar3")
    nominal = NominalModel(profile)
    servo = ArmServo(nominal, "left", ArmServoSettings())
    q = profile.posture("tucked")
    state = nominal.state(q)
    target = state.T_world(profile.arms["left"].tcp_frame).copy()
    target[:3, 3] += [0.08, -0.03, -0.02]
    p = state.T_world(profile.arms["left"].tcp_frame)[:3, 3].copy()
    for _ in range(1000):
        servo.step(q, target, p)
    start = time.perf_counter()
    for _ in range(repeats):
        servo.step(q, target, p)
    per_step = (time.perf_counter() - start) / repeats * 1e6
    print(f"single-arm servo step (FK, Jacobian, eq. 5 law with limits): {per_step:.1f} us (goal 8 us)")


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
