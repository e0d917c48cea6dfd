"""Running an experiment on the simulated robot, with truth recorded for evaluation.

The loop is the robot's: read, controller tick, send, step. Next to it, and
never fed back, the runner records simulator truth (true TCPs, true object
poses, true targets) so that metrics and plots can say how well it really went.
"""

from __future__ import annotations

import dataclasses
import time as wallclock
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dualservo.experiments.scenario import Scenario
from dualservo.model import NominalModel
from dualservo.perception import load_head_eye
from dualservo.robot.profile import SIDES, Side
from dualservo.runtime import Controller, TickRecord
from dualservo.settings import Settings, load_settings
from dualservo.sim import SimBackend, SimTruth
from dualservo.tasks.poses import TaughtTask, load_task


@dataclass(slots=True)
class Trace:
    """Per-tick series for plots and metrics (W: controller's world, K: kitchen truth)."""

    time: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    estimated_error: dict[Side, list[float]] = field(default_factory=lambda: {s: [] for s in SIDES})  # [m]
    true_error: dict[Side, list[float]] = field(default_factory=lambda: {s: [] for s in SIDES})  # [m]
    error_vector: dict[Side, list[np.ndarray]] = field(default_factory=lambda: {s: [] for s in SIDES})
    fixed: dict[Side, list[bool]] = field(default_factory=lambda: {s: [] for s in SIDES})
    stage: dict[Side, list[str]] = field(default_factory=lambda: {s: [] for s in SIDES})
    platform_distance: list[np.ndarray | None] = field(default_factory=list)
    object_height: dict[str, list[float]] = field(default_factory=dict)  # [m] true base height above start
    object_tilt: dict[str, list[float]] = field(default_factory=dict)  # [rad]
    force: dict[Side, list[float]] = field(default_factory=lambda: {s: [] for s in SIDES})  # [N] |F_ext|
    tick_seconds: list[float] = field(default_factory=list)
    perception_seconds: list[float] = field(default_factory=list)


@dataclass(slots=True)
class Run:
    scenario: Scenario
    settings: Settings
    backend: SimBackend
    truth: SimTruth
    controller: Controller
    taught: TaughtTask
    trace: Trace = field(default_factory=Trace)
    failure: str | None = None
    done: bool = False
    wall_seconds: float = 0.0
    start_heights: dict[str, float] = field(default_factory=dict)
    events: dict[str, Any] = field(default_factory=dict)

    # --- truth ---------------------------------------------------------------------------

    def true_target(self, side: Side, record: TickRecord) -> np.ndarray | None:
        """Where the hand's current target truly is: the taught relative pose on the true object."""
        target = record.output.arm_targets.get(side)
        stage = record.output.stages.get(side)
        if target is None or stage is None:
            return None
        hand = self.taught.hand(side)
        relative = hand.pre.matrix if stage == "pre" else hand.grasp.matrix
        return self.truth.T_world_object(hand.object) @ relative

    def handle_grip(self, handle: str, side: Side) -> tuple[bool, bool]:
        """(fingers touch it, thumb touches it) for one hand and one object geom."""
        model, data = self.backend.model, self.backend.data
        target = model.geom(handle).id
        fingers, thumb = False, False
        suffix = "_r" if side == "right" else "_l"
        for k in range(data.ncon):
            g1, g2 = int(data.contact.geom1[k]), int(data.contact.geom2[k])
            if target not in (g1, g2):
                continue
            body = model.body(model.geom_bodyid[g2 if g1 == target else g1]).name
            if body.endswith(suffix):
                fingers |= body.startswith("finger")
                thumb |= body.startswith("thumb")
        return fingers, thumb

    # --- metrics -------------------------------------------------------------------------

    def tcp_errors(self) -> dict[str, dict[str, float | None]]:
        """True TCP error [mm] when each hand left its pre-pose and when the fingers closed."""
        out: dict[str, dict[str, float | None]] = {}
        for side in SIDES:
            pre = grasp = None
            stages, errors = self.trace.stage[side], self.trace.true_error[side]
            for k in range(1, len(stages)):
                if stages[k - 1] == "pre" and stages[k] == "grasp" and pre is None:
                    pre = errors[k - 1] * 1e3
            closing = [k for k, p in enumerate(self.trace.phase) if p == "close"]
            if closing and not np.isnan(errors[closing[0]]):
                grasp = errors[closing[0]] * 1e3
            out[side] = {"pre": pre, "grasp": grasp}
        return out

    def phase_durations(self) -> dict[str, float]:
        durations: dict[str, float] = {}
        dt = self.backend.control_period
        for phase in self.trace.phase:
            durations[phase] = durations.get(phase, 0.0) + dt
        return {k: round(v, 3) for k, v in durations.items()}

    def judge_wok(self) -> dict[str, Any]:
        heights = np.array(self.trace.object_height.get("wok", [0.0]))
        tilts = np.degrees(np.array(self.trace.object_tilt.get("wok", [0.0])))
        hold = [k for k, p in enumerate(self.trace.phase) if p == "hold"]
        grips = {side: self.handle_grip(f"wok_handle_{side}", side) for side in SIDES}
        held = all(all(g) for g in grips.values())
        hold_heights = heights[hold] if hold else np.array([0.0])
        hold_tilts = tilts[hold] if hold else np.array([90.0])
        lifted = float(hold_heights.min())
        success = bool(self.done and held and lifted >= 0.08 and hold_tilts.max() <= 10.0
                       and len(hold) * self.backend.control_period >= self.settings.tasks.lift.hold_s - 0.05)
        return {
            "success": success,
            "handles_held": {side: {"fingers": grips[side][0], "thumb": grips[side][1]} for side in SIDES},
            "lift_height_mm": round(float(heights.max()) * 1e3, 1),
            "lift_height_held_mm": round(lifted * 1e3, 1),
            "max_tilt_deg": round(float(hold_tilts.max()), 2) if hold else None,
        }

    def metrics(self) -> dict[str, Any]:
        sim_time = self.backend.time
        base = {
            "scenario": self.scenario.name,
            "seed": self.settings.seed,
            "gap": self.settings.sim.gap.preset,
            "open_loop": self.controller.open_loop,
            "failure": self.failure,
            "tcp_error_mm": self.tcp_errors(),
            "phase_durations_s": self.phase_durations(),
            "sim_time_s": round(sim_time, 3),
            "wall_time_s": round(self.wall_seconds, 3),
            "realtime_factor": round(sim_time / max(self.wall_seconds, 1e-9), 3),
            "velocity_clips": self.backend.stats.velocity_clips,
            "visual_updates": {"used": self.controller.gate.passed, "blocked": self.controller.gate.blocked},
            "max_force_n": {s: round(max(self.trace.force[s] or [0.0]), 2) for s in SIDES},
        }
        base.update(self.scenario.judge(self))
        return base


def prepare(scenario: Scenario, settings: Settings | None = None, open_loop: bool = False,
            task_file: str | None = None, seed: int | None = None, gap: str | None = None) -> Run:
    """Build the backend, the controller and the scenario's task."""
    if settings is None:
        overrides: dict[str, Any] = dict(scenario.scene())
        if seed is not None:
            overrides["seed"] = seed
        if gap is not None:
            overrides["sim.gap.preset"] = gap
        settings = load_settings(overrides=overrides)
    taught = load_task(task_file or scenario.task_file)
    backend = SimBackend(settings)
    nominal = NominalModel(backend.profile)
    head_eye = load_head_eye(nominal, settings.perception.calibration)
    task = scenario.build_task(nominal, settings, taught)
    controller = Controller(nominal, settings, task, head_eye, open_loop=open_loop)
    run = Run(scenario, settings, backend, SimTruth(backend), controller, taught)
    for name in settings.scene.objects:
        run.start_heights[name] = float(run.truth.T_world_object(name)[2, 3])
    return run


def execute(run: Run, on_tick: Any = None, limit_check: bool = True) -> dict[str, Any]:
    """Run to the end (done, failure or timeout); returns the metrics. ``on_tick(run, record)`` sees every tick."""
    backend, controller, trace = run.backend, run.controller, run.trace
    profile = backend.profile
    lower, upper = controller.nominal.lower, controller.nominal.upper
    arm_index = {side: profile.index(profile.arms[side].joints) for side in SIDES}
    start = wallclock.perf_counter()
    while backend.time < run.scenario.timeout_s:
        reading = backend.read()
        record = controller.tick(reading)
        if limit_check:
            _check_limits(reading.q, record, lower, upper, arm_index, profile)
        backend.send(record.command)
        backend.step()
        _trace(run, record)
        if on_tick is not None:
            on_tick(run, record)
        if record.output.failure is not None:
            run.failure = record.output.failure
            break
        if record.output.done:
            run.done = True
            break
    else:
        phase = trace.phase[-1] if trace.phase else "?"
        run.failure = f"timed out after {run.scenario.timeout_s:.0f} s (phase {phase})"
    run.wall_seconds = wallclock.perf_counter() - start
    return run.metrics()


def _check_limits(q: np.ndarray, record: TickRecord, lower: np.ndarray, upper: np.ndarray,
                  arm_index: dict[Side, np.ndarray], profile: Any) -> None:
    """Every tick: encoders inside the joint limits, commands inside the velocity limits (asserted)."""
    noise = np.radians(0.2)  # encoder noise may read a joint resting at a limit just beyond it
    for side in SIDES:
        index = arm_index[side]
        if np.any(q[index] < lower[index] - noise) or np.any(q[index] > upper[index] + noise):
            raise AssertionError(f"{side} arm beyond its joint limits at t={record.time:.2f} s")
        if np.any(np.abs(record.command.arms[side]) > profile.arm_max_velocity(side) + 1e-9):
            raise AssertionError(f"{side} arm command beyond its velocity limits at t={record.time:.2f} s")
    if np.any(np.abs(record.command.head) > profile.head_max_velocity + 1e-9):
        raise AssertionError(f"head command beyond its velocity limits at t={record.time:.2f} s")
    if np.any(np.abs(record.command.platform_twist) > profile.platform.max_twist + 1e-9):
        raise AssertionError(f"platform command beyond its limits at t={record.time:.2f} s")


def _trace(run: Run, record: TickRecord) -> None:
    trace, truth = run.trace, run.truth
    trace.time.append(record.time)
    trace.phase.append(record.phase)
    for side in SIDES:
        trace.estimated_error[side].append(record.position_error.get(side, np.nan))
        trace.error_vector[side].append(record.error_vector.get(side, np.full(3, np.nan)))
        trace.fixed[side].append(side in record.fixed)
        trace.stage[side].append(record.output.stages.get(side, ""))
        target = run.true_target(side, record)
        if target is None:
            trace.true_error[side].append(np.nan)
        else:
            trace.true_error[side].append(float(np.linalg.norm(truth.T_world_tcp(side)[:3, 3] - target[:3, 3])))
        trace.force[side].append(float(np.linalg.norm(record.forces.get(side, np.zeros(3)))))
    trace.platform_distance.append(record.platform_distance)
    for name, start in run.start_heights.items():
        T = truth.T_world_object(name)
        trace.object_height.setdefault(name, []).append(float(T[2, 3] - start))
        trace.object_tilt.setdefault(name, []).append(float(np.arccos(np.clip(T[2, 2], -1.0, 1.0))))
    trace.tick_seconds.append(record.seconds)
    trace.perception_seconds.append(record.percept.seconds if record.percept is not None else 0.0)


def with_seed(settings: Settings, seed: int) -> Settings:
    return dataclasses.replace(settings, seed=seed)
