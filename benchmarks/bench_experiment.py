"""The whole wok experiment against the simulator alone, with frames drawn at capture and on demand.

Run: ``.venv/bin/python benchmarks/bench_experiment.py`` (or ``make bench``). Prints figures; asserts nothing.

Each path runs the same seed end to end: ``sim.frames = "every"`` draws every captured stereo pair at capture (the
serial path), ``"on_demand"`` only the pairs someone looks at (the controller's perception, after its gaze gate),
``"ahead"`` every pair at capture in a second process while physics and control go on. All give the same commands
at every tick (``tests/test_wok.py``). A last run turns off the controller's own savings, which change results
slightly (the controller as it was before 2026-12-14): the numeric fixation IK, a new platform plan at every sighting
of the counter's edge, segmenting the whole of every image, and one allocation radius for every hand. The
simulator alone is the backend stepping a held command at the same rates, drawing every pair. The breakdown is the
run's ``wall_breakdown_s``.
"""

from __future__ import annotations

import argparse
import time

import dualservo.sim  # noqa: F401  (picks the OpenGL platform before mujoco loads)
from dualservo.experiments.runner import execute, prepare
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.robot import Command
from dualservo.settings import load_settings
from dualservo.sim import SimBackend

WOK = SCENARIOS["wok"]


def simulator_alone(seconds: float) -> float:
    """Real-time factor of the backend alone: physics, every stereo pair drawn, image noise."""
    backend = SimBackend(load_settings(overrides={"sim.frames": "every"}, defaults=WOK.scene()))
    hold = Command.zero(backend.profile)
    start = time.perf_counter()
    for _ in range(int(seconds / backend.control_period)):
        backend.send(hold)
        backend.step()
    factor = seconds / (time.perf_counter() - start)
    backend.close()
    return factor


BEFORE = {"gaze.ik_jacobian": "numeric", "tasks.approach.replan_edge_distance": 0.0, "perception.focus": False,
          "estimation.first_fix_radius": 0.0, "perception.delay_ticks": 0}


def experiment(seed: int, frames: str, before: bool = False) -> dict:
    overrides = {"seed": seed, "sim.frames": frames, **(BEFORE if before else {})}
    run = prepare(WOK, load_settings(overrides=overrides, defaults=WOK.scene()))
    metrics = execute(run)
    stats = run.backend.stats
    metrics["frames"] = (stats.frames_drawn, stats.frames_captured)
    run.backend.close()
    return metrics


def main(seed: int, seconds: float) -> None:
    alone = simulator_alone(seconds)
    print(f"simulator alone (physics 500 Hz, every stereo pair drawn at 30 Hz, image noise): real-time factor "
          f"{alone:.2f}x")
    results = {"every, controller as before (the serial path)": experiment(seed, "every", before=True)}
    results.update({frames: experiment(seed, frames) for frames in ("every", "on_demand", "ahead")})
    for frames, m in results.items():
        b = m["wall_breakdown_s"]
        drawn, captured = m["frames"]
        print(f"whole wok experiment, frames {frames}: {m['sim_time_s']:.1f} s simulated "
              f"in {m['wall_time_s']:.1f} s, "
              f"real-time factor {m['realtime_factor']:.2f}x ({m['realtime_factor'] / alone:.2f} of the simulator "
              f"alone); success {m['success']}; {drawn} of {captured} pairs drawn")
        print(f"  wall time: physics {b['physics']:.1f} s, rendering {b['rendering']:.1f} s, perception "
              f"{b['perception']:.1f} s, control {b['control']:.1f} s, other {b['other']:.1f} s; the controller's "
              f"share {b['controller_share']:.1%} (goal <= 15 %)")
    serial = next(iter(results.values()))["wall_time_s"]
    for frames in ("every", "on_demand", "ahead"):
        print(f"frames {frames} against the serial path: {serial / results[frames]['wall_time_s']:.2f}x faster "
              f"(goal 2x)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds of the simulator alone")
    args = parser.parse_args()
    main(args.seed, args.seconds)
