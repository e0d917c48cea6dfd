"""Perception speed: median time for the full perception of one 640x480 stereo pair.

Both markers and all objects, over seeded random scenes, on one core
(OpenCV limited to one thread). Run: ``.venv/bin/python benchmarks/bench_perception.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import cv2
import numpy as np

from dualservo.evaluation.perception import random_scene
from dualservo.model import NominalModel
from dualservo.perception import Perception
from dualservo.perception.regions import Focus
from dualservo.settings import load_settings
from dualservo.sim import SimBackend


def main(scenes: int = 20, repeats: int = 20) -> None:
    cv2.setNumThreads(1)
    settings = load_settings()
    backend = SimBackend(settings)
    nominal = NominalModel(backend.profile)
    perception = Perception(nominal, settings.perception, settings.objects)
    focused = Perception(nominal, dataclasses.replace(settings.perception, focus=True), settings.objects)
    posed = Perception(nominal, dataclasses.replace(settings.perception, focus=True, hand_orientation="vision"),
                       settings.objects)  # the hands' cyan and magenta balls looked for too
    rng = np.random.default_rng(0)
    times, parts, focus_times, pose_times = [], {"markers": 0, "objects": 0}, [], []
    fitted_times, held_times = [], []  # the cup and the carton fitted on the table, or checked as held
    for _ in range(scenes):
        random_scene(backend, nominal, rng)
        frame = backend.read().stereo
        assert frame is not None
        _ = frame.left, frame.right  # drawn now (frames are drawn when first looked at), not inside the timing
        for _ in range(repeats):
            start = time.perf_counter()
            percept = perception.perceive(frame)
            times.append(time.perf_counter() - start)
        parts["markers"] += len(percept.markers)
        parts["objects"] += len(percept.objects)
        # Predictions where the whole-image percept found things, as a fresh track would give them.
        objects = {name: (o.T_world_object, 0.03 + 0.002) for name, o in percept.objects.items() if o.complete}
        focus = Focus(tuple(m.position for m in percept.markers), 0.05 + 0.015, objects)
        for _ in range(repeats):  # interleaved: the paper's marker alone, then the hands' orientation too
            start = time.perf_counter()
            focused.perceive(frame, list(objects), focus=focus)
            focus_times.append(time.perf_counter() - start)
            start = time.perf_counter()
            posed.perceive(frame, list(objects), focus=focus)
            pose_times.append(time.perf_counter() - start)
        carried = {name: objects[name][0] for name in ("cup", "carton") if name in objects}
        for _ in range(repeats if carried else 0):  # interleaved: the same frame, the same objects
            start = time.perf_counter()
            perception.perceive(frame, list(carried))
            fitted_times.append(time.perf_counter() - start)
            start = time.perf_counter()
            perception.perceive(frame, [], held=carried)
            held_times.append(time.perf_counter() - start)
    backend.close()
    ms = np.array(times) * 1e3
    print(f"full perception of a stereo pair (markers, wok, cup, carton), {scenes} scenes x {repeats}: "
          f"median {np.median(ms):.2f} ms, p90 {np.percentile(ms, 90):.2f} ms, one core "
          f"({parts['markers'] / scenes:.1f} markers and {parts['objects'] / scenes:.1f} objects found per scene)")
    ms = np.array(focus_times) * 1e3
    print(f"  searching only around fresh predictions (perception.focus): median {np.median(ms):.2f} ms, "
          f"p90 {np.percentile(ms, 90):.2f} ms (goal 3 ms)")
    ms = np.array(pose_times) * 1e3
    print(f"  the same, the hands' cyan and magenta balls looked for too (perception.hand_orientation = vision): "
          f"median {np.median(ms):.2f} ms, p90 {np.percentile(ms, 90):.2f} ms")
    fitted, held = np.array(fitted_times) * 1e3, np.array(held_times) * 1e3
    print(f"  the cup and the carton, in the {len(fitted) // repeats} scenes that showed them, whole image, "
          f"interleaved: fitted as objects on the table median {np.median(fitted):.2f} ms; checked as held "
          f"against their poses (the pour's carrying) median {np.median(held):.2f} ms")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    main(args.scenes, args.repeats)
