"""Running an experiment on the simulated robot, with truth recorded for evaluation.

The loop is the robot's: read, controller tick, send, step. Next to it, and
never fed back, the runner records simulator truth (true TCPs, true object
poses, true targets) so that metrics and plots can say how well it really went.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import time as wallclock
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from dualservo.errors import SettingsError
from dualservo.experiments.scenario import Scenario
from dualservo.geometry import pose_distance
from dualservo.model import load_nominal
from dualservo.perception import load_head_eye
from dualservo.robot.loop import control_loop
from dualservo.robot.profile import SIDES, Side, load_profile
from dualservo.runtime import Controller, TickRecord, compose
from dualservo.settings import Settings, load_settings
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.faults import PROCESS_FAULTS
from dualservo.sim.truth import JuiceCount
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
    true_force: dict[Side, list[float]] = field(default_factory=lambda: {s: [] for s in SIDES})  # [N] contacts, K
    tick_seconds: list[float] = field(default_factory=list)
    perception_seconds: list[float] = field(default_factory=list)
    juice: list[JuiceCount] = field(default_factory=list)  # where the juice is, per tick (scenes with juice)
    safety: list[str] = field(default_factory=list)  # the safety monitor's state per tick


@dataclass(frozen=True, slots=True)
class GraspSnapshot:
    """One hand when the fingers began to close: true poses, the robot's own kinematics and estimates (evaluation
    only). Relative to the platform: the true poses to the true platform, the robot's to its model's."""

    T_kitchen_tcp: np.ndarray  # (4, 4) true TCP, K
    T_kitchen_object: np.ndarray  # (4, 4) true object, K
    T_platform_tcp_true: np.ndarray  # (4, 4) true TCP relative to the true platform
    T_platform_tcp_fk: np.ndarray  # (4, 4) the nominal model's TCP from the encoders, relative to the platform
    T_platform_object_true: np.ndarray | None = None  # (4, 4) the true object, relative to the true platform
    T_platform_tcp_estimated: np.ndarray | None = None  # (4, 4) the fused hand (eq. 2) the servo law used
    T_platform_object_estimated: np.ndarray | None = None  # (4, 4) the object's track (None: not tracked)


def grasp_breakdown(shot: GraspSnapshot, taught: np.ndarray, teaching: np.ndarray | None = None,
                    design: np.ndarray | None = None) -> dict[str, tuple[float, float]]:
    """Where a hand's grasp error (true T_object_tcp against the ``taught`` one) comes from, as (mm, deg) each:
    *servo*, the estimated T_object_tcp against the taught one (what the law had left when the fingers closed);
    *estimate*, the estimated T_object_tcp against the true one; within it *hand* and *object*, each estimate
    against the truth relative to the platform; with the true T_object_tcp of the hand when it was taught
    (``teaching``), *teaching*, the taught pose against it (the robot's measurement), and with the pose the
    person put the hand at (``design``), *sag*, where the hand truly was against it (it settled before it was
    measured). With ``teaching`` too, *demonstrated*: the true T_object_tcp against the true one when taught (the
    grasp the person showed, as the robot saw it: what teach-and-repeat should reproduce; biases of the robot's
    measurement that are the same when taught and when grasping do not count here, and do in the error against
    the taught pose). The error against the taught pose is at most servo + estimate (a triangle)."""
    rows: dict[str, tuple[float, float]] = {}
    true = np.linalg.solve(shot.T_kitchen_object, shot.T_kitchen_tcp)
    if shot.T_platform_tcp_estimated is not None and shot.T_platform_object_estimated is not None \
            and shot.T_platform_object_true is not None:
        estimated = np.linalg.solve(shot.T_platform_object_estimated, shot.T_platform_tcp_estimated)
        rows["servo"] = pose_distance_mm_deg(estimated, taught)
        rows["estimate"] = pose_distance_mm_deg(estimated, true)
        rows["hand"] = pose_distance_mm_deg(shot.T_platform_tcp_estimated, shot.T_platform_tcp_true)
        rows["object"] = pose_distance_mm_deg(shot.T_platform_object_estimated, shot.T_platform_object_true)
    if teaching is not None:
        rows["demonstrated"] = pose_distance_mm_deg(true, teaching)
        rows["teaching"] = pose_distance_mm_deg(taught, teaching)
        if design is not None:
            rows["sag"] = pose_distance_mm_deg(teaching, design)
    return rows


def pose_distance_mm_deg(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(position [mm], rotation [deg]) between two poses, for people."""
    position, rotation = pose_distance(T_a, T_b)
    return position * 1e3, float(np.degrees(rotation))


TIMING_KEYS = ("wall_time_s", "realtime_factor", "wall_breakdown_s")  # the only metrics that depend on the machine
STOP_LINGER_S = 1.0  # [s] a run goes on this long after a safe stop: what the stopped robot does is measured too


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
    grasp_snapshot: dict[Side, GraspSnapshot] | None = None  # truth when the fingers began to close
    # the true T_object_tcp of each hand's grasp pose when it was measured in teaching (taught in this trial)
    teaching_truth: dict[Side, np.ndarray] | None = None

    # --- truth ---------------------------------------------------------------------------

    def true_target(self, side: Side, record: TickRecord) -> np.ndarray | None:
        """Where the hand's current target truly is: the taught relative pose on the true object."""
        if side in record.output.held:  # carrying its object: the target is the object's desired pose
            return None
        target = record.output.arm_targets.get(side)
        stage = record.output.stages.get(side)
        if target is None or stage not in ("pre", "grasp"):  # none, or a waypoint on the way (stage "clear")
            return None
        hand = self.taught.hand(side)
        relative = hand.pre.matrix if stage == "pre" else hand.grasp.matrix
        return self.truth.T_kitchen_object(hand.object) @ relative

    def handle_grip(self, handle: str, side: Side) -> tuple[bool, bool]:
        """(fingers touch it, thumb touches it) for one hand and one object geom."""
        model, data = self.backend.model, self.backend.data
        target = model.geom(handle).id
        fingers, thumb = False, False
        finger_links, thumb_links = self.backend.profile.arms[side].jaw_links
        for k in range(data.ncon):
            g1, g2 = int(data.contact.geom1[k]), int(data.contact.geom2[k])
            if target not in (g1, g2):
                continue
            body = model.body(model.geom_bodyid[g2 if g1 == target else g1]).name
            fingers |= body in finger_links
            thumb |= body in thumb_links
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

    def grasp_errors(self) -> dict[str, Any] | None:
        """True grasp error per hand when the fingers began to close: against the taught pose on the true
        object, against the pose the teaching was designed for, and the robot's own FK error there; then where
        it comes from (:func:`grasp_breakdown`)."""
        if self.grasp_snapshot is None:
            return None
        _, design = self.scenario.teaching_design(self.settings.controller, self.backend.profile)
        out: dict[str, Any] = {}
        for side, shot in self.grasp_snapshot.items():
            taught = shot.T_kitchen_object @ self.taught.hand(side).grasp.matrix
            designed = shot.T_kitchen_object @ design[side][1]
            rows = {"taught": pose_distance_mm_deg(shot.T_kitchen_tcp, taught),
                    "design": pose_distance_mm_deg(shot.T_kitchen_tcp, designed),
                    "fk": pose_distance_mm_deg(shot.T_platform_tcp_fk, shot.T_platform_tcp_true)}
            teaching = self.teaching_truth.get(side) if self.teaching_truth is not None else None
            rows.update(grasp_breakdown(shot, self.taught.hand(side).grasp.matrix, teaching, design[side][1]))
            out[side] = {f"{name}_{unit}": round(value, 3) for name, (mm, deg) in rows.items()
                         for unit, value in (("mm", mm), ("deg", deg))}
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
        hold_heights = heights[hold] if hold else np.array([0.0])
        hold_tilts = tilts[hold] if hold else np.array([90.0])
        lifted = float(hold_heights.min())
        held_s = len(hold) * self.backend.control_period
        unmet = []
        for side, (fingers, thumb) in grips.items():
            off = " and ".join(part for part, touch in (("fingers", fingers), ("thumb", thumb)) if not touch)
            if off:
                unmet.append(f"{side} handle not held ({off} off it)")
        if lifted < 0.08:
            unmet.append(f"held only {lifted * 1e3:.0f} mm up (80 mm needed)")
        if hold and hold_tilts.max() > 10.0:
            unmet.append(f"tilted {hold_tilts.max():.1f} deg (10 deg allowed)")
        if held_s < self.settings.tasks.lift.hold_s - 0.05:
            unmet.append(f"held for {held_s:.1f} s ({self.settings.tasks.lift.hold_s:.0f} s needed)")
        success = bool(self.done and not unmet)
        return {
            "success": success,
            "unmet": unmet if self.done else None,  # the success criteria a finished task did not meet
            "handles_held": {side: {"fingers": grips[side][0], "thumb": grips[side][1]} for side in SIDES},
            "lift_height_mm": round(float(heights.max()) * 1e3, 1),
            "lift_height_held_mm": round(lifted * 1e3, 1),
            "max_tilt_deg": round(float(hold_tilts.max()), 2) if hold else None,
        }

    def held_by(self, obj: str, side: Side) -> tuple[bool, bool]:
        """(fingers touch it, thumb touches it) for one hand and any collision geom of an object."""
        model = self.backend.model
        body = model.body(obj).id
        fingers = thumb = False
        for geom in range(model.ngeom):
            if int(model.geom_bodyid[geom]) == body and model.geom_contype[geom]:
                f, t = self.handle_grip(model.geom(geom).name, side)
                fingers, thumb = fingers or f, thumb or t
        return fingers, thumb

    def judge_pour(self) -> dict[str, Any]:
        from dualservo.experiments.pour import MAX_CUP_TILT_DEG, MIN_IN_CUP, MIN_POURED

        objects = {side: self.taught.hand(side).object for side in SIDES}
        grips = {side: self.held_by(objects[side], side) for side in SIDES}
        count = self.trace.juice[-1] if self.trace.juice else self.truth.juice()
        total = self.truth.juice_particles
        tilts = np.degrees(np.array(self.trace.object_tilt.get("cup", [0.0])))
        unmet = []
        for side, (fingers, thumb) in grips.items():
            off = " and ".join(part for part, touch in (("fingers", fingers), ("thumb", thumb)) if not touch)
            if off:
                unmet.append(f"{side} hand not holding the {objects[side]} ({off} off it)")
        poured = count.poured if count is not None else 0
        in_cup = count.in_cup if count is not None else 0
        fraction = in_cup / poured if poured else 0.0
        if total and poured < MIN_POURED * total:
            unmet.append(f"only {poured} of {total} particles left the carton ({MIN_POURED:.0%} needed)")
        if poured and fraction < MIN_IN_CUP:
            unmet.append(f"only {fraction:.0%} of the juice poured went into the cup ({MIN_IN_CUP:.0%} needed)")
        if tilts.max() > MAX_CUP_TILT_DEG:
            unmet.append(f"the cup tilted {tilts.max():.0f} deg ({MAX_CUP_TILT_DEG:.0f} deg allowed)")
        task = self.controller.task
        pour = getattr(task, "steps", [None])[-1]
        success = bool(self.done and not unmet)
        return {
            "success": success,
            "unmet": unmet if self.done else None,
            "objects_held": {side: {"object": objects[side], "fingers": grips[side][0], "thumb": grips[side][1]}
                             for side in SIDES},
            "particles": total,
            "poured_fraction": round(fraction, 4),
            "poured": poured,
            "in_cup": in_cup,
            "spilled": count.spilled if count is not None else 0,
            "in_carton": count.in_carton if count is not None else total,
            "cup_max_tilt_deg": round(float(tilts.max()), 2),
            "max_slip_mm": round(getattr(pour, "max_slip", 0.0) * 1e3, 1),  # the largest change from how it sat
            # how far out of where its hand holds it vision saw each object when the bring began (the grip settled)
            "grip_offset_mm": {name: round(v * 1e3, 1) for name, v in
                               (pour.grip_offsets() if hasattr(pour, "grip_offsets") else {}).items()},
        }

    def peak_contact_forces(self) -> dict[Side, float]:
        """[N] the largest true contact force on each hand before its fingers closed (truth, evaluation only)."""
        closing = [k for k, p in enumerate(self.trace.phase) if p in ("close", "lift", "hold", "done")]
        end = closing[0] if closing else len(self.trace.phase)
        return {s: round(max(self.trace.true_force[s][:end] or [0.0]), 2) for s in SIDES}

    def wall_breakdown(self) -> dict[str, float]:
        """[s] of the run's wall time: physics, drawing the eye images (with their noise), the controller's
        perception (inline, or waiting for its worker) and the rest of its ticks (control), and everything else
        (recording, observers); perception's own time wherever it ran; and the controller's share of the whole."""
        stats, timing = self.backend.stats, self.controller.timing
        parts = {"physics": stats.physics_seconds, "rendering": stats.render_seconds,
                 "perception": timing.perception, "control": timing.control}
        parts["other"] = self.wall_seconds - sum(parts.values())
        out = {name: round(value, 3) for name, value in parts.items()}
        out["perception_worker"] = round(timing.perception_worker, 3)  # perception's own time, beside the loop
        out["controller_share"] = round((timing.perception + timing.control) / max(self.wall_seconds, 1e-9), 4)
        return out

    def metrics(self) -> dict[str, Any]:
        sim_time = self.backend.time
        base = {
            "scenario": self.scenario.name,
            "seed": self.settings.seed,
            "gap": self.settings.sim.gap.preset,
            "mode": self.controller.mode.name,
            # where the hands' orientation came from (the mode, the settings or the robot's profile decide)
            "hand_orientation": "vision" if self.controller.perception.settings.orientation_from_vision
            else "kinematics",
            "head_calibrated": bool(self.settings.perception.calibration),
            "arms_calibrated": bool(self.settings.arm_calibration),
            "failure": self.failure,
            "failure_phase": (self.trace.phase[-1] if self.trace.phase else None) if self.failure else None,
            "tcp_error_mm": self.tcp_errors(),
            "grasp_error": self.grasp_errors(),
            "phase_durations_s": self.phase_durations(),
            "back_offs": list(getattr(self.controller.task, "back_offs", [])),  # a stuck hand: backed off, retried
            "sim_time_s": round(sim_time, 3),
            "wall_time_s": round(self.wall_seconds, 3),
            "realtime_factor": round(sim_time / max(self.wall_seconds, 1e-9), 3),
            "wall_breakdown_s": self.wall_breakdown(),
            "velocity_clips": self.backend.stats.velocity_clips,
            "position_clips": self.backend.stats.position_clips,  # physics steps a motor was stopped at a limit
            "visual_updates": {"used": self.controller.gaze.gate.passed, "blocked": self.controller.gaze.gate.blocked},
            "hand_fixes": {s: int(sum(self.trace.fixed[s])) for s in SIDES},  # ticks with a marker fix (eq. 1)
            # of those, fixes that saw the hand's orientation too (perception.hand_orientation = "vision")
            "hand_pose_fixes": {s: self.controller.estimator.hands[s].pose_fixes for s in SIDES},
            "stereo_mismatch_frames": self.controller.stereo_health.marker_mismatch,
            "rejected_fit_frames": len(self.controller.stereo_health.rejected),  # whole views fitted too loosely
            "max_force_n": {s: round(max(self.trace.force[s] or [0.0]), 2) for s in SIDES},  # as the robot sensed
            "max_true_contact_force_n": self.peak_contact_forces(),
            "safety": self.controller.safety.summary() if self.controller.safety is not None else None,
            # each injected fault's window as it came (None: timed from a phase the robot never reached)
            "faults": [{"kind": f.kind, "target": f.target, "after": f.after or None,
                        "start_s": None if math.isinf(start) else round(start, 3),
                        "end_s": None if math.isinf(end) else round(end, 3)}
                       for f, start, end in self.backend.faults.windows()],
        }
        base.update(self.scenario.judge(self))
        if self.done and not base["success"] and base["failure"] is None:
            base["failure"] = "finished, but " + "; ".join(base.get("unmet") or ["the success criteria were not met"])
            base["failure_phase"] = self.trace.phase[-1] if self.trace.phase else None
        return base


def prepare(scenario: Scenario, settings: Settings | None = None, mode: str = "servo",
            task_file: str | None = None, seed: int | None = None, gap: str | None = None) -> Run:
    """Build the backend, the controller (in vision ``mode``, see ``runtime.VISION_MODES``) and the task."""
    if settings is None:
        overrides: dict[str, Any] = dict(scenario.scene())
        if seed is not None:
            overrides["seed"] = seed
        if gap is not None:
            overrides["sim.gap.preset"] = gap
        settings = load_settings(overrides=overrides)
    profile = load_profile(settings.robot)
    taught = load_task(task_file or scenario.task_file, profile.name)
    if taught.robot != profile.name:
        raise SettingsError(f"{task_file or scenario.task_file}: its poses were taught on {taught.robot}, not on "
                            f"{profile.name}; teach them on this robot (--teach, or `dualservo teach`)")
    nominal = load_nominal(profile, settings.arm_calibration)
    head_eye = load_head_eye(nominal, settings.perception.calibration)
    # the controller first: its perception process starts while the simulation is built
    controller = compose(nominal, settings.controller, lambda ik: scenario.build_task(nominal, settings.controller,
                                                                                      taught, ik), head_eye, mode)
    backend = SimBackend(settings, profile)
    if controller.pipeline.pid is None and any(f.kind in PROCESS_FAULTS for f in settings.sim.faults):
        controller.close()
        backend.close()
        raise SettingsError("sim.faults: a perception_crash or perception_hang fault needs the perceiving process "
                            "(perception.worker = 'process', perception.delay_ticks > 0)")
    run = Run(scenario, settings, backend, SimTruth(backend), controller, taught)
    for name in settings.scene.objects:
        run.start_heights[name] = float(run.truth.T_kitchen_object(name)[2, 3])
    return run


def check_faults(settings: Settings, end_s: float) -> None:
    """Every injected fault starts before the run ends at ``end_s`` [s] (else it would never happen)."""
    for k, fault in enumerate(settings.sim.faults):
        if fault.start_s >= end_s:
            raise SettingsError(f"sim.faults[{k}].start_s: {fault.start_s:g} s is after the run's end ({end_s:g} s)")


def execute(run: Run, on_tick: Any = None, limit_check: bool = True, time_limit_s: float | None = None,
            ) -> dict[str, Any]:
    """Run to the end (done, failure or timeout); returns the metrics. ``on_tick(run, record)`` sees every tick.

    ``time_limit_s`` stops the run earlier than the scenario's timeout (short runs for tests and smoke checks).
    """
    backend, controller, trace = run.backend, run.controller, run.trace
    profile = backend.profile
    check_limits = _LimitCheck(profile, controller.nominal.lower, controller.nominal.upper) if limit_check else None
    controller.pipeline.start()  # the perception process up before the run (the same percepts either way)
    upsets = _ProcessFaults(run) if any(f.kind in PROCESS_FAULTS for f in run.settings.sim.faults) else None
    start = wallclock.perf_counter()
    timeout = run.scenario.timeout_s if time_limit_s is None else min(time_limit_s, run.scenario.timeout_s)
    stopped_at: float | None = None
    for reading, record in control_loop(backend, controller, until=timeout):
        if check_limits is not None:
            check_limits(reading.q, record)
        _trace(run, record)
        backend.faults.phase(record.phase, record.time)  # faults timed from a phase (the controller is not told)
        if upsets is not None:
            upsets(record.time)
        if on_tick is not None:
            on_tick(run, record)
        if record.phase == "close" and run.grasp_snapshot is None:
            run.grasp_snapshot = _grasp_snapshot(run, reading.q, record)
        if record.safety is not None and record.safety.stopped:
            stopped_at = record.time if stopped_at is None else stopped_at
            if record.time - stopped_at >= STOP_LINGER_S - 1e-9:
                run.failure = f"safe stop: {record.safety.reasons[0]}"
                break
            continue
        if record.output.failure is not None:
            run.failure = record.output.failure
            break
        if record.output.done:
            run.done = True
            break
    else:
        phase = trace.phase[-1] if trace.phase else "?"
        run.failure = f"timed out after {timeout:.0f} s (phase {phase})"
    run.wall_seconds = wallclock.perf_counter() - start
    if upsets is not None:
        upsets.end()
    controller.close()
    hint = controller.stereo_health.hint() if run.failure is not None else None
    if hint is not None:
        run.failure = f"{run.failure}; {hint}"
    return run.metrics()


class _ProcessFaults:
    """The controller's process faults (``PROCESS_FAULTS``), dealt from outside as the operating system would: its
    perceiving process killed, or suspended for a window (hung) and then resumed. The controller is not told."""

    def __init__(self, run: Run) -> None:
        self.faults = run.backend.faults
        self.pid = run.controller.pipeline.pid
        self.killed = self.suspended = False

    def __call__(self, time: float) -> None:
        if self.pid is None or self.killed:
            return
        due = self.faults.process_faults(time)
        if "perception_crash" in due:
            os.kill(self.pid, signal.SIGKILL)
            self.killed = True
        elif ("perception_hang" in due) != self.suspended:
            self.suspended = not self.suspended
            os.kill(self.pid, signal.SIGSTOP if self.suspended else signal.SIGCONT)

    def end(self) -> None:
        """Resume a process still suspended, so that it can be closed."""
        if self.pid is not None and self.suspended and not self.killed:
            os.kill(self.pid, signal.SIGCONT)


def _grasp_snapshot(run: Run, q: np.ndarray, record: TickRecord) -> dict[Side, GraspSnapshot]:
    """Each hand at the tick the fingers began to close (the truth after its step, the robot's at its readings)."""
    truth, profile = run.truth, run.backend.profile
    state = run.controller.nominal.state(q)
    T_W_platform = state.T_world(profile.base_frame)
    T_K_platform = truth.T_kitchen_platform()
    shots = {}
    for side in SIDES:
        tcp, name = profile.arms[side].tcp_frame, run.taught.hand(side).object
        T_K_object = truth.T_kitchen_object(name)
        estimate = record.estimate
        track = estimate.objects.get(name) if estimate is not None else None
        shots[side] = GraspSnapshot(
            truth.T_kitchen_tcp(side), T_K_object, truth.T_platform(tcp),
            np.linalg.solve(T_W_platform, state.T_world(tcp)), np.linalg.solve(T_K_platform, T_K_object),
            np.linalg.solve(T_W_platform, estimate.hands[side].T_world_tcp) if estimate is not None else None,
            np.linalg.solve(T_W_platform, track.T_world_object) if track is not None else None)
    return shots


class _LimitCheck:
    """Every tick: encoders inside the joint limits, commands inside the velocity limits (asserted)."""

    def __init__(self, profile: Any, lower: np.ndarray, upper: np.ndarray) -> None:
        noise = np.radians(0.2)  # encoder noise may read a joint resting at a limit just beyond it
        self._arms = []  # (side, joint indices, lowest and highest reading, fastest command) [rad, rad/s]
        for side in SIDES:
            index = profile.index(profile.arms[side].joints)
            self._arms.append((side, index, lower[index] - noise, upper[index] + noise,
                               profile.arm_max_velocity(side) + 1e-9))
        self._head = profile.head_max_velocity + 1e-9
        self._twist = profile.platform.max_twist + 1e-9

    def __call__(self, q: np.ndarray, record: TickRecord) -> None:
        for side, index, low, high, fastest in self._arms:
            arm = q[index]
            if (arm < low).any() or (arm > high).any():
                raise AssertionError(f"{side} arm beyond its joint limits at t={record.time:.2f} s")
            if (np.abs(record.command.arms[side]) > fastest).any():
                raise AssertionError(f"{side} arm command beyond its velocity limits at t={record.time:.2f} s")
        if (np.abs(record.command.head) > self._head).any():
            raise AssertionError(f"head command beyond its velocity limits at t={record.time:.2f} s")
        if (np.abs(record.command.platform_twist) > self._twist).any():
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
            trace.true_error[side].append(float(np.linalg.norm(truth.T_kitchen_tcp(side)[:3, 3] - target[:3, 3])))
        trace.force[side].append(float(np.linalg.norm(record.forces.get(side, np.zeros(3)))))
        trace.true_force[side].append(truth.hand_contact_force(side))
    trace.platform_distance.append(record.platform_distance)
    for name, start in run.start_heights.items():
        T = truth.T_kitchen_object(name)
        trace.object_height.setdefault(name, []).append(float(T[2, 3] - start))
        trace.object_tilt.setdefault(name, []).append(float(np.arccos(np.clip(T[2, 2], -1.0, 1.0))))
    juice = truth.juice()
    if juice is not None:
        trace.juice.append(juice)
    trace.safety.append(record.safety.state if record.safety is not None else "off")
    trace.tick_seconds.append(record.seconds)
    trace.perception_seconds.append(record.percept.seconds if record.percept is not None else 0.0)


def with_seed(settings: Settings, seed: int) -> Settings:
    return dataclasses.replace(settings, seed=seed)
