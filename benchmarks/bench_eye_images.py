"""What the eye images cost in a whole wok run, with and without the two drawing savings.

Run: ``.venv/bin/python benchmarks/bench_eye_images.py | tee docs/results/bench/eye_images.txt``. Prints figures;
asserts nothing.

Seed 0 on demand, four ways, interleaved: MuJoCo's own round geoms at 24 or 48 slices (``sim.slices``; the cup and
the wok are meshes of 48 either way), and the geoms outside the eye's view left out or not (``sim.cull``, the same
pixels). The figure is the backend's drawing time (with the image noise) per stereo pair drawn.
"""

from __future__ import annotations

import argparse

import dualservo.sim  # noqa: F401  (picks the OpenGL platform before mujoco loads)
from dualservo.experiments.runner import execute, prepare
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.settings import load_settings

WOK = SCENARIOS["wok"]
WAYS = {"24 slices, culled (the default)": (24, True), "24 slices, every geom": (24, False),
        "48 slices, culled": (48, True), "48 slices, every geom (as before 2026-12-17)": (48, False)}


def per_pair(seed: int, slices: int, cull: bool) -> tuple[float, float]:
    run = prepare(WOK, load_settings(overrides={"seed": seed, "sim.slices": slices, "sim.cull": cull},
                                     defaults=WOK.scene()))
    metrics = execute(run)
    stats = run.backend.stats
    run.backend.close()
    return stats.render_seconds / max(stats.frames_drawn, 1) * 1e3, metrics["wall_time_s"]


def main(seed: int, rounds: int) -> None:
    results: dict[str, list[tuple[float, float]]] = {name: [] for name in WAYS}
    for _ in range(rounds):
        for name, (slices, cull) in WAYS.items():
            results[name].append(per_pair(seed, slices, cull))
    for name, runs in results.items():
        print(f"{name}: " + ", ".join(f"{ms:.1f} ms a pair ({wall:.1f} s wall)" for ms, wall in runs))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--rounds", type=int, default=1)
    args = parser.parse_args()
    main(args.seed, args.rounds)
