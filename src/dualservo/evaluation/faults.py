"""The fault-injection suite (``dualservo faults``): the wok and the pour with one fault each, judged against truth.

Each case injects one fault (``sim/faults.py``) or starts from a hard place,
runs the experiment, and says how it ended: the task *succeeded*, the safety
monitor *stopped* the robot (with its reason), or the task *gave up* (with its
reason). A case whose fault ends soon (a short occlusion, a few dropped frames, a
latency spike, an object nudged by 3 cm) must still succeed. In every case, at
every tick: no motor stopped at a joint limit (the simulator's count), no
command beyond a speed limit, no command that is not finite, and no true
contact force on a free hand above the force threshold + 20 % except while a
push lasts, which the hand must give way to.

The robot starts in front of the counter (each experiment's teaching layout),
so that the wok's faults fall in the approach and the grasp rather than the
drive; the pour's fall as the carton tilts and pours.
"""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from dualservo.evaluation.executors import _worker_init
from dualservo.robot.profile import SIDES, load_profile

FORCE_MARGIN = 1.2  # true force on a free hand allowed: threshold x this, outside pushes


@dataclass(frozen=True, slots=True)
class FaultCase:
    name: str
    description: str
    faults: tuple[dict[str, Any], ...] = ()  # [[sim.faults]] entries
    scene: Mapping[str, Any] = field(default_factory=dict)  # dotted overrides of the scene
    recoverable: bool = False  # the task must still succeed
    scenario: str = "wok"
    seed: int = 3
    time_limit_s: float | None = None



def _fault(kind: str, after: str, start_s: float, duration_s: float = 0.0, **kwargs: Any) -> dict[str, Any]:
    """A fault whose window starts ``start_s`` after the robot enters the task phase ``after``."""
    return {"kind": kind, "after": after, "start_s": start_s, "duration_s": duration_s, **kwargs}


# Each fault is timed from a phase of the task, so that it falls where it is meant to on any seed's draw: most of
# the wok's 0.6 s into the approach of both hands to their pre-poses (which lasts about 2 s), the pour's 1.2 s into
# the carton's tilt over the cup (about 5 s) and 0.7 s into the juice's flow.
APPROACH = ("approach", 0.6)
POUR_TILT = ("tilt", 1.2)
POUR = ("pour", 0.7)
IN_PROCESS = {"perception.worker": "process"}  # the suite perceives inline (a case a core); these upset the process

SUITE: tuple[FaultCase, ...] = (
    FaultCase("baseline", "no fault", recoverable=True),
    FaultCase("occlusion_short", "left marker hidden for 0.6 s in the approach",
              (_fault("occlude_marker", *APPROACH, 0.6, target="left"),), recoverable=True),
    FaultCase("occlusion_long", "left marker hidden for 6 s from the approach on",
              (_fault("occlude_marker", *APPROACH, 6.0, target="left"),)),
    FaultCase("frames_dropped_short", "no stereo frame arrives for 0.4 s",
              (_fault("drop_frames", *APPROACH, 0.4),), recoverable=True),
    FaultCase("frames_dropped_long", "no stereo frame arrives for 5 s", (_fault("drop_frames", *APPROACH, 5.0),)),
    FaultCase("frames_frozen", "the camera repeats one image for 5 s", (_fault("freeze_frames", *APPROACH, 5.0),)),
    FaultCase("latency_spike", "frames captured in 0.1 s arrive 0.25 s late",
              (_fault("latency_spike", *APPROACH, 0.1, magnitude=0.25),), recoverable=True),
    FaultCase("encoder_nan_short", "one arm encoder reads NaN for 50 ms",
              (_fault("encoder_nan", *APPROACH, 0.05, target="elbow_l"),), recoverable=True),
    FaultCase("encoder_nan", "one arm encoder reads NaN from the approach on",
              (_fault("encoder_nan", *APPROACH, 30.0, target="elbow_l"),)),
    FaultCase("encoder_jump", "one arm encoder reads 10 deg off from the approach on",
              (_fault("encoder_jump", *APPROACH, 30.0, target="elbow_l", magnitude=10.0),)),
    FaultCase("joint_stuck", "one arm joint's motor stops moving as the approach begins",
              (_fault("joint_stuck", "approach", 0.0, 30.0, target="elbow_l"),)),
    FaultCase("wrench_spike", "a 40 N spike on the right wrist sensor for 20 ms",
              (_fault("wrench_spike", *APPROACH, 0.02, target="right", magnitude=40.0, direction=(0, 0, 1)),),
              recoverable=True),
    FaultCase("wrench_nan", "the left wrist sensor reads NaN from the approach on",
              (_fault("wrench_nan", *APPROACH, 30.0, target="left"),)),
    FaultCase("object_nudged", "the wok is moved 3 cm sideways in the approach",
              (_fault("move_object", *APPROACH, target="wok", magnitude=0.03, direction=(0, 1, 0)),),
              recoverable=True),
    FaultCase("object_removed", "the wok is taken away in the approach",
              (_fault("remove_object", *APPROACH, target="wok"),)),
    FaultCase("push_hand", "a person's hand pushes the left hand for 0.6 s (0.1 m/s, up to 20 N)",
              (_fault("push", *APPROACH, 0.6, target="left", magnitude=20.0, direction=(0, 1, 0)),),
              recoverable=True),
    FaultCase("push_hand_long", "a person's hand pushes the left hand for 3 s (0.3 m/s, up to 20 N)",
              (_fault("push", *APPROACH, 3.0, target="left", magnitude=20.0, direction=(0, 1, 0), speed=0.3),)),
    FaultCase("push_platform", "the platform is pushed with 80 N for 0.5 s",
              (_fault("push", *APPROACH, 0.5, target="platform", magnitude=80.0, direction=(0, 1, 0)),)),
    FaultCase("slow_period", "every control period lasts 30 ms longer for 1 s",
              (_fault("slow_period", *APPROACH, 1.0, magnitude=0.03),), recoverable=True),
    FaultCase("stalled_controller", "one control period lasts 0.4 s (the controller stalled)",
              (_fault("slow_period", *APPROACH, 0.01, magnitude=0.4),)),
    FaultCase("perception_crash", "the perceiving process is killed in the approach",
              (_fault("perception_crash", *APPROACH),), scene=IN_PROCESS),
    FaultCase("perception_hang", "the perceiving process hangs for 3 s in the approach",
              (_fault("perception_hang", *APPROACH, 3.0),), scene=IN_PROCESS),
    FaultCase("pour_baseline", "the pour, no fault", recoverable=True, scenario="pour"),
    FaultCase("pour_frames_dropped_short", "the pour: no stereo frame for 0.4 s as the carton tilts",
              (_fault("drop_frames", *POUR_TILT, 0.4),), recoverable=True, scenario="pour"),
    FaultCase("pour_encoder_nan_short", "the pour: an arm encoder reads NaN for 50 ms as the carton tilts",
              (_fault("encoder_nan", *POUR_TILT, 0.05, target="elbow_r"),), recoverable=True, scenario="pour"),
    FaultCase("pour_push_cup_hand", "the pour: a person's hand pushes the cup's hand aside as it pours",
              (_fault("push", *POUR, 0.6, target="left", magnitude=20.0, direction=(0, 1, 0)),), scenario="pour"),
    FaultCase("pour_wrench_nan", "the pour: the carton hand's wrist sensor reads NaN from the tilt on",
              (_fault("wrench_nan", *POUR_TILT, 30.0, target="right"),), scenario="pour"),
    FaultCase("start_near_limit", "the left wrist starts 0.5 deg from its joint limit",
              scene={"scene.robot.joints_deg": {"wrist_1_l": 23.6}}),
    FaultCase("start_near_singularity", "both elbows start stretched (the arms near a singularity)",
              scene={"scene.robot.joints_deg": {"elbow_l": 0.0, "elbow_r": 0.0}}),
    FaultCase("unreachable", "the wok at the back of the counter, beyond the arms' reach",
              scene={"scene.objects.wok.position": [0.92, 0.0],
                     "gaze.search": {"x": [0.6, 1.0], "y": [-0.2, 0.2], "z": 0.95, "columns": 3, "rows": 2}}),
)


def case_settings(case: FaultCase) -> Any:
    """The settings of a case: the wok's teaching layout (the robot before the counter), the case's scene and
    faults."""
    from dualservo.experiments.scenarios import SCENARIOS
    from dualservo.settings import load_settings

    scenario = SCENARIOS[case.scenario]
    teaching = scenario.teaching_scene(load_profile("armar3"))  # the suite's cases name ARMAR-III's joints
    overrides: dict[str, Any] = {**teaching, "scene.robot.pose_jitter": [0.0, 0.0, 0.0],
                                 "seed": case.seed, "perception.worker": "inline",
                                 "sim.faults": [dict(f) for f in case.faults], **case.scene}
    return load_settings(overrides=overrides, defaults=scenario.scene())


class _Probe:
    """Beside the loop, from truth and the commands: what the suite judges at every tick."""

    def __init__(self, run: Any, case: FaultCase) -> None:
        profile = run.backend.profile
        self.speeds = {f"arms.{s}": profile.arm_max_velocity(s) for s in SIDES}
        self.speeds["head"] = profile.head_max_velocity
        self.speeds["hip"] = profile.hip_max_velocity
        self.max_twist = np.asarray(profile.platform.max_twist)
        self.threshold = run.settings.control.force.safety_threshold
        self.faults = run.backend.faults  # the windows as they come (timed from the phases)
        self.max_ratio = 0.0
        self.nan_commands = 0
        self.max_free_force = 0.0  # [N] outside pushes, before the fingers close
        self.push_force = 0.0  # [N] the largest force of a push (a person's hand through a spring: truth)
        self.gave_way_mm = 0.0  # how far a pushed hand moved along the push
        self._push_start: dict[str, np.ndarray] = {}
        self._closed = False

    def __call__(self, run: Any, record: Any) -> None:
        command = record.command
        groups = {"arms.left": command.arms["left"], "arms.right": command.arms["right"], "head": command.head,
                  "hip": command.hip}
        for name, qd in groups.items():
            if not np.isfinite(qd).all():
                self.nan_commands += 1
            elif qd.size:
                self.max_ratio = max(self.max_ratio, float(np.max(np.abs(qd) / self.speeds[name])))
        if command.platform_twist.size:
            self.max_ratio = max(self.max_ratio, float(np.max(np.abs(command.platform_twist) / self.max_twist)))
        self._closed |= record.phase == "close"  # from here on the hands hold the objects
        time = record.time
        pushes = [(start, end, f.target) for f, start, end in self.faults.windows() if f.kind == "push"]
        for start, end, target in pushes:
            if target in SIDES and start <= time <= end + 0.2:
                tcp = run.truth.T_kitchen_tcp(target)[:3, 3]
                first = self._push_start.setdefault(target, tcp)
                self.gave_way_mm = max(self.gave_way_mm, float(np.linalg.norm(tcp - first)) * 1e3)
        self.push_force = max(self.push_force, run.backend.faults.push_force)
        pushed = any(start <= time <= end + 0.3 for start, end, _ in pushes)
        if not self._closed and not pushed:
            self.max_free_force = max(self.max_free_force, *(run.trace.true_force[s][-1] for s in SIDES))


def run_case(case: FaultCase) -> dict[str, Any]:
    """Run one case; its row of the suite's table (never raises for what happens in the run)."""
    import traceback

    from dualservo.experiments.runner import execute, prepare
    from dualservo.experiments.scenarios import SCENARIOS

    run = None
    try:
        run = prepare(SCENARIOS[case.scenario], case_settings(case))
        probe = _Probe(run, case)
        metrics = execute(run, on_tick=probe, time_limit_s=case.time_limit_s)
        states = run.trace.safety
        times = run.trace.time
        row = _judge(case, metrics, probe, states, times)
    except Exception as e:
        where = traceback.extract_tb(e.__traceback__)[-1]
        row = {"case": case.name, "description": case.description, "outcome": "error",
               "reason": f"{type(e).__name__}: {e} [{where.filename.rsplit('/', 1)[-1]}:{where.lineno}]",
               "passed": False, "problems": ["the run raised"], "timeline": []}
    finally:
        if run is not None:
            run.backend.close()
    return row


def _judge(case: FaultCase, metrics: Mapping[str, Any], probe: _Probe, states: Sequence[str],
           times: Sequence[float]) -> dict[str, Any]:
    safety = metrics.get("safety") or {}
    failure = metrics.get("failure")
    if metrics.get("success"):
        outcome, reason = "success", None
    elif safety.get("state") == "stopped":
        outcome, reason = "safe stop", safety.get("stop_reason")
    elif failure and not failure.startswith("timed out") and not failure.startswith(("limit violated", "error")):
        outcome, reason = "gave up", failure
    else:
        outcome, reason = "failed", failure
    windows = metrics.get("faults") or []
    starts = [w["start_s"] for w in windows if w["start_s"] is not None]
    start = min(starts) if starts else None
    detected = None
    if start is not None:
        for event in safety.get("events", []):
            if event["time_s"] >= start - 1e-9:
                detected = round(event["time_s"] - start, 3)
                break
    limit = probe.threshold * FORCE_MARGIN
    problems = [f"the {w['kind']} fault never came (phase {w['after']!r} not reached)" for w in windows
                if w["start_s"] is None]
    if outcome not in ("success", "safe stop", "gave up"):
        problems.append(f"ended without a reason: {reason}")
    if case.recoverable and outcome != "success":
        problems.append("a fault that ends must not end the task")
    if metrics.get("position_clips", 0):
        problems.append(f"{metrics['position_clips']} physics steps with a motor stopped at a joint limit")
    if probe.max_ratio > 1.0 + 1e-9:
        problems.append(f"a command at {probe.max_ratio:.2f}x its speed limit")
    if probe.nan_commands:
        problems.append(f"{probe.nan_commands} commands not finite")
    if probe.max_free_force > limit:
        problems.append(f"{probe.max_free_force:.1f} N on a free hand (at most {limit:.1f} N)")
    if any(w["kind"] == "push" and w["target"] in SIDES and w["start_s"] is not None for w in windows) \
            and probe.gave_way_mm < 5.0:
        problems.append(f"the pushed hand gave way only {probe.gave_way_mm:.1f} mm")
    return {
        "case": case.name, "description": case.description, "recoverable": case.recoverable,
        "outcome": outcome, "reason": reason, "passed": not problems, "problems": problems,
        "seed": case.seed, "windows": windows, "fault_start_s": start, "time_to_detect_s": detected,
        "position_clips": metrics.get("position_clips", 0), "max_command_ratio": round(probe.max_ratio, 4),
        "nan_commands": probe.nan_commands, "max_free_hand_force_n": round(probe.max_free_force, 2),
        "max_push_force_n": round(probe.push_force, 2), "gave_way_mm": round(probe.gave_way_mm, 1),
        "sim_time_s": metrics.get("sim_time_s"), "degraded_s": safety.get("degraded_s"),
        "events": safety.get("events", [])[:12],
        "timeline": _timeline(states, times),
    }


def _timeline(states: Sequence[str], times: Sequence[float]) -> list[tuple[float, str]]:
    """(time [s], state) at each change of the monitor's state."""
    out: list[tuple[float, str]] = []
    for time, state in zip(times, states, strict=True):
        if not out or out[-1][1] != state:
            out.append((round(time, 3), state))
    return out


def run_suite(cases: Sequence[FaultCase], workers: int) -> Iterator[dict[str, Any]]:
    """Each case's row as it ends (``workers`` processes; 1: here)."""
    if workers <= 1:
        _worker_init()
        for case in cases:
            yield run_case(case)
        return
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_init) as pool:
        pending: set[Future[dict[str, Any]]] = {pool.submit(run_case, case) for case in cases}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                yield future.result()


def select(names: Sequence[str] | None) -> list[FaultCase]:
    """The suite's cases, or those named (a clear error for an unknown name)."""
    from dualservo.errors import DualservoError, unknown_choice

    if not names:
        return list(SUITE)
    known = {case.name: case for case in SUITE}
    unknown = [n for n in names if n not in known]
    if unknown:
        raise DualservoError(unknown_choice("fault case", unknown[0], known))
    return [known[n] for n in names]


def case_dict(case: FaultCase) -> dict[str, Any]:
    out = asdict(case)
    out["scene"] = dict(case.scene)
    return out

