"""The pour's simulation on one core: a recorded pour replayed through the simulator, every stereo pair drawn.

Run: ``.venv/bin/python benchmarks/bench_pour.py [--seed N]`` (or ``make bench``). Prints figures; asserts
nothing.

The pour runs once, closed loop, and its commands are kept. Then a second process, pinned to one core (and its
renderer to one thread), builds the same simulator and sends it the same commands, tick by tick: physics at 500 Hz
with the juice, every stereo pair drawn at capture at 30 Hz with its noise (``sim.frames = "every"``: a camera
streams whether or not anyone looks), the sensors read each tick. That is the simulator's whole cost, without the
controller; its real-time factor is robot time over wall time, overall and in each phase of the pour. The replay
is the run itself: the same commands give the same physics, checked by the particles' count at the end.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import time
from collections import defaultdict
from typing import Any


def record(seed: int) -> tuple[list[Any], list[str], dict[str, Any]]:
    """Run the pour closed loop; (commands, phase of each tick, the run's metrics)."""
    import dualservo.sim  # noqa: F401  (picks the OpenGL platform before mujoco loads)
    from dualservo.experiments.runner import execute, prepare
    from dualservo.experiments.scenarios import SCENARIOS

    commands, phases = [], []

    def keep(run: Any, tick: Any) -> None:
        commands.append(tick.command)
        phases.append(tick.phase)

    run = prepare(SCENARIOS["pour"], seed=seed)
    metrics = execute(run, on_tick=keep)
    run.backend.close()
    return commands, phases, metrics


def replay(seed: int, commands: list[Any], phases: list[str]) -> dict[str, Any]:
    """In a process of its own on one core: the simulator alone, sent the recorded commands."""
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    os.environ["LP_NUM_THREADS"] = "1"  # llvmpipe draws in one thread (it would start one a core)
    import dualservo.sim  # noqa: F401
    from dualservo.experiments.scenarios import SCENARIOS
    from dualservo.settings import load_settings
    from dualservo.sim import SimBackend
    from dualservo.sim.truth import SimTruth

    overrides = {**SCENARIOS["pour"].scene(), "seed": seed, "sim.frames": "every"}
    backend = SimBackend(load_settings(overrides=overrides))
    truth = SimTruth(backend)
    wall: dict[str, float] = defaultdict(float)
    drawing: dict[str, float] = defaultdict(float)
    ticks: dict[str, int] = defaultdict(int)
    start = time.perf_counter()
    for command, phase in zip(commands, phases, strict=True):
        t0, r0 = time.perf_counter(), backend.stats.render_seconds
        backend.read()
        backend.send(command)
        backend.step()
        wall[phase] += time.perf_counter() - t0
        drawing[phase] += backend.stats.render_seconds - r0
        ticks[phase] += 1
    elapsed = time.perf_counter() - start
    juice = truth.juice()
    result = {"robot_s": len(commands) * backend.control_period, "wall_s": elapsed,
              "physics_s": backend.stats.physics_seconds, "render_s": backend.stats.render_seconds,
              "pairs": backend.stats.frames_drawn, "period": backend.control_period,
              "phases": {p: (ticks[p], wall[p], drawing[p]) for p in ticks},
              "in_cup": None if juice is None else juice.in_cup}
    backend.close()
    return result


def main(seed: int) -> None:
    commands, phases, metrics = record(seed)
    print(f"pour, seed {seed}: success {metrics['success']}, {metrics['sim_time_s']:.2f} s of robot time, "
          f"{metrics['in_cup']} of {metrics['particles']} particles in the cup")
    with multiprocessing.get_context("spawn").Pool(1) as pool:
        result = pool.apply(replay, (seed, commands, phases))
    same = "the same as the run" if result["in_cup"] == metrics["in_cup"] else "NOT the same as the run"
    print(f"replayed on one core: {result['in_cup']} particles in the cup at the end ({same})")
    print(f"simulator alone, one core (physics 500 Hz with the juice, {result['pairs']} stereo pairs drawn at "
          f"30 Hz with noise, sensors read each tick): real-time factor {result['robot_s'] / result['wall_s']:.2f}x "
          f"(physics {result['physics_s'] / result['robot_s'] * 1e3:.0f} ms, drawing "
          f"{result['render_s'] / result['robot_s'] * 1e3:.0f} ms, the rest "
          f"{(result['wall_s'] - result['physics_s'] - result['render_s']) / result['robot_s'] * 1e3:.0f} ms "
          f"a robot second)")
    for phase, (count, wall, drawing) in result["phases"].items():
        robot = count * result["period"]
        print(f"  {phase:9s} {robot:5.2f} s  real-time factor {robot / wall:5.2f}x  "
              f"(drawing {drawing / wall:4.0%})")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=1, help="the pour's draw (default 1, a development seed)")
    main(parser.parse_args().seed)
