"""Simulator speed: physics steps per second, milliseconds per stereo frame, real-time factor.

Run: ``.venv/bin/python benchmarks/bench_sim.py [--scene pour]`` (or ``make bench``). Prints figures; asserts
nothing. ``--scene NAME`` measures an experiment's kitchen (the pour's: cup, carton and its juice) instead of the
default one.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

import dualservo.sim  # noqa: F401  (picks the OpenGL platform before mujoco loads)
from dualservo.experiments.scenarios import SCENARIOS
from dualservo.robot import Command
from dualservo.settings import load_settings
from dualservo.sim import SimBackend
from dualservo.sim.rendering import Renderer


def main(seconds: float = 5.0, frames: int = 200, scene: str | None = None) -> None:
    overrides: dict[str, object] = dict(SCENARIOS[scene].scene()) if scene else {}
    overrides["sim.frames"] = "every"  # every pair drawn: the simulator's cost
    backend = SimBackend(load_settings(overrides=overrides))
    if scene:
        juice = backend.settings.scene.juice
        print(f"scene: {scene}" + (f", {juice.particles} juice particles" if juice else ""))
    model, data = backend.model, backend.data
    print(f"model: nq={model.nq} nv={model.nv} nbody={model.nbody} ngeom={model.ngeom} "
          f"timestep={model.opt.timestep * 1e3:.1f} ms")

    steps = int(seconds / model.opt.timestep)
    start = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    elapsed = time.perf_counter() - start
    print(f"physics alone: {steps / elapsed:,.0f} steps/s ({elapsed / steps * 1e6:.0f} us/step, "
          f"{data.ncon} contacts at the end)")

    camera = backend.profile.cameras["left"]
    renderer = Renderer(model, camera.width, camera.height, eyes=True)
    renderer.render(data, camera.device)  # warm up
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        for side in ("left", "right"):
            renderer.render(data, backend.profile.cameras[side].device)
        times.append(time.perf_counter() - t0)
    ms = np.array(times) * 1e3
    print(f"stereo frame {camera.width}x{camera.height} (both eyes): median {np.median(ms):.2f} ms, "
          f"p90 {np.percentile(ms, 90):.2f} ms")
    # The same image with every geom drawn (sim.cull = False), and from the model's largest offscreen buffer (what
    # mujoco.Renderer makes, every geom drawn), interleaved with Renderer's, so that all see the same machine.
    everything = Renderer(model, camera.width, camera.height, eyes=True, cull=False)
    largest = mujoco.Renderer(model, height=camera.height, width=camera.width)
    times = {"culled": [], "all": [], "largest": []}
    for _ in range(frames):
        t0 = time.perf_counter()
        renderer.render(data, camera.device)
        t1 = time.perf_counter()
        everything.render(data, camera.device)
        t2 = time.perf_counter()
        largest.update_scene(data, camera=camera.device)
        largest.render()
        times["culled"].append(t1 - t0)
        times["all"].append(t2 - t1)
        times["largest"].append(time.perf_counter() - t2)
    median = {name: np.median(t) * 1e3 for name, t in times.items()}
    print(f"one eye image, interleaved: buffer the image's size, geoms outside the view left out "
          f"({renderer.left_out} of {renderer.geoms}) {median['culled']:.2f} ms; every geom drawn "
          f"{median['all']:.2f} ms; every geom, the model's "
          f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} buffer {median['largest']:.2f} ms")
    for r in (largest, everything, renderer):
        r.close()

    backend.reset()
    hold = Command.zero(backend.profile)
    ticks = int(seconds / backend.control_period)
    render_before = backend.stats.render_seconds
    start = time.perf_counter()
    for _ in range(ticks):
        backend.send(hold)
        backend.step()
    elapsed = time.perf_counter() - start
    rendering = backend.stats.render_seconds - render_before
    print(f"backend (physics {backend.settings.sim.physics_rate_hz:.0f} Hz + stereo "
          f"{backend.settings.sim.camera_rate_hz:.0f} Hz, image noise): real-time factor "
          f"{seconds / elapsed:.1f}x ({rendering / elapsed:.0%} of the time rendering)")
    backend.close()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated seconds per measurement")
    parser.add_argument("--frames", type=int, default=200, help="stereo frames to time")
    parser.add_argument("--scene", choices=sorted(SCENARIOS), help="an experiment's kitchen (default: the plain one)")
    args = parser.parse_args()
    main(args.seconds, args.frames, args.scene)
