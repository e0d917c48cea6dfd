"""The whole wok experiment against the simulator alone, with frames drawn at capture and on demand.

Run: ``.venv/bin/python benchmarks/bench_experiment.py`` (or ``make bench``). Prints figures; asserts nothing.

Each path runs the same seed end to end: ``sim.frames = "every"`` draws every captured stereo pair at capture,
``"on_demand"`` only the pairs someone looks at (the controller's perception, after its gaze gate), ``"ahead"`` at
capture in a second process, while physics and control go on, the pairs the controller said it would look at.
Perception runs in a process of its own, except in the serial path and in the last two runs (on demand and
ahead), which perceive in the loop. All give the same commands at every tick (``tests/test_wok.py``). The serial
path (the first run) draws every pair at capture, perceives in the loop and turns off the controller's own
savings, which change results slightly (the controller as it was before 2026-12-14): the numeric fixation IK, a
new platform plan at every sighting of the counter's edge, segmenting the whole of every image, one allocation
radius for every hand, and each percept used in the tick its frame came; and it draws every geom, also those
outside the eye's view (``sim.cull = False``, the same images), the robot's round parts at 48 slices, not 24
(``sim.slices``; the cup and the wok are meshes of 48 either way). The simulator alone is the backend
stepping a held command at the same rates, drawing every pair. The breakdown is the run's ``wall_breakdown_s``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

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
          "estimation.first_fix_radius": 0.0, "perception.delay_ticks": 0, "sim.cull": False,
          "sim.slices": 48}


def experiment(seed: int, frames: str, before: bool = False, inline: bool = False) -> dict:
    overrides = {"seed": seed, "sim.frames": frames, **(BEFORE if before else {}),
                 **({"perception.worker": "inline"} if inline else {})}
    run = prepare(WOK, load_settings(overrides=overrides, defaults=WOK.scene()))
    metrics = execute(run)
    stats = run.backend.stats
    metrics["frames"] = (stats.frames_drawn, stats.frames_captured)
    run.backend.close()
    return metrics


PATHS = {  # name: (frames, the controller as before, perceived in the loop)
    "every, controller as before (the serial path)": ("every", True, False),
    "every": ("every", False, False),
    "on_demand": ("on_demand", False, False),
    "ahead": ("ahead", False, False),
    "on_demand, perceived in the loop": ("on_demand", False, True),
    "ahead, perceived in the loop": ("ahead", False, True),
}


def main(seed: int, seconds: float, rounds: int) -> None:
    alone = simulator_alone(seconds)
    print(f"simulator alone (physics 500 Hz, every stereo pair drawn at 30 Hz, image noise): real-time factor "
          f"{alone:.2f}x")
    runs: dict[str, list[dict]] = {name: [] for name in PATHS}
    for _ in range(rounds):  # interleaved, so that the machine's drift falls on every path alike
        for name, (frames, before, inline) in PATHS.items():
            runs[name].append(experiment(seed, frames, before, inline))
    print(f"each path {rounds} times, interleaved; medians, then every run's wall time and controller's share")
    walls = {name: float(np.median([m["wall_time_s"] for m in ms])) for name, ms in runs.items()}
    for name, ms in runs.items():
        m = ms[0]
        drawn, captured = m["frames"]
        parts = {k: np.median([r["wall_breakdown_s"][k] for r in ms]) for k in m["wall_breakdown_s"]}
        print(f"whole wok experiment, frames {name}: {m['sim_time_s']:.1f} s simulated in {walls[name]:.1f} s, "
              f"real-time factor {m['sim_time_s'] / walls[name]:.2f}x "
              f"({m['sim_time_s'] / walls[name] / alone:.2f} of the simulator alone); "
              f"success {all(r['success'] for r in ms)}; {drawn} of {captured} pairs drawn")
        print(f"  wall time: physics {parts['physics']:.1f} s, rendering {parts['rendering']:.1f} s, perception "
              f"{parts['perception']:.1f} s, control {parts['control']:.1f} s, other {parts['other']:.1f} s; "
              f"the controller's share {parts['controller_share']:.1%} (goal <= 15 %)")
        print("  runs: " + ", ".join(f"{r['wall_time_s']:.1f} s ({r['wall_breakdown_s']['controller_share']:.1%})"
                                     for r in ms))
    serial = walls["every, controller as before (the serial path)"]
    for name in list(PATHS)[1:]:
        print(f"frames {name} against the serial path: {serial / walls[name]:.2f}x faster (goal 2x)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds of the simulator alone")
    parser.add_argument("--rounds", type=int, default=3, help="runs of each path, interleaved")
    args = parser.parse_args()
    main(args.seed, args.seconds, args.rounds)
