"""Settings of the simulated robot and kitchen (read by the simulator only).

The scene settings say where things truly are; the controller never reads
them. Rates are settings, not constants in code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, get_args

from dualservo.config import InvalidFieldError
from dualservo.errors import unknown_choice
from dualservo.objects import ObjectCatalog

GapPreset = Literal["off", "default", "large", "imperfect-eyes"]
GAP_PRESETS: tuple[str, ...] = get_args(GapPreset)


@dataclass(frozen=True, slots=True)
class GapSettings:
    """The reality gap: a preset, and optionally single values that override it.

    Standard deviations of seeded random draws unless said otherwise.
    """

    preset: GapPreset = "default"
    arm_joint_offset_deg: float | None = None  # encoder vs true arm angle
    link_length_mm: float | None = None  # per axis, arm link offsets
    marker_offset_mm: float | None = None  # per axis, hand marker mounting
    stiffness_scale: float | None = None  # multiplies the arm servo stiffness (not random)
    arm_gravity_compensation: float | None = None  # 0..1 of the arms' weight the servos cancel
    encoder_noise_deg: float | None = None  # per reading
    image_noise: float | None = None  # [grey levels] per pixel and channel
    camera_latency_s: float | None = None  # capture to delivery (not random)
    platform_slip: float | None = None  # relative error of platform motion against odometry
    eye_offset_mm: float | None = None  # per axis, true camera centre vs description
    eye_rotation_deg: float | None = None  # per axis, true camera orientation vs description
    ft_noise_n: float | None = None  # wrist force noise [N] (torque: x 0.05 m)
    head_joint_offset_deg: float | None = None  # encoder vs true head angle
    focal_error_pct: float | None = None  # per eye, relative focal-length error [%]
    principal_point_px: float | None = None  # per eye and axis, principal point error [px]
    radial_distortion: float | None = None  # per eye, the lens's k1 (OpenCV's radial distortion)


FAULT_KINDS = {  # kind: what it does (for `dualservo faults` and error messages)
    "occlude_marker": "the marker of hand `target` (left, right) is hidden from the eyes",
    "drop_frames": "stereo frames captured in the window never arrive",
    "freeze_frames": "frames captured in the window bring the images of the last frame before it",
    "latency_spike": "frames captured in the window arrive `magnitude` s late (and the ones after them wait)",
    "encoder_jump": "joint `target` reads `magnitude` deg off",
    "encoder_nan": "joint `target` reads NaN",
    "joint_stuck": "the motor of joint `target` does not move, whatever it is told",
    "wrench_spike": "wrist sensor `target` reads `magnitude` N more along `direction`",
    "wrench_nan": "wrist sensor `target` reads NaN",
    "move_object": "object `target` is moved `magnitude` m along `direction` at the start",
    "remove_object": "object `target` is taken away at the start",
    "push": "`target` (an object, platform) is pushed with `magnitude` N along `direction`; a hand (left, right) "
            "by a person's hand that moves at `speed` m/s along `direction` through a spring of `stiffness` N/m, "
            "at most `magnitude` N",
    "slow_period": "each control period in the window lasts `magnitude` s longer (the controller is late)",
    # the controller's own processes, dealt by the experiment from outside, as the operating system would (the
    # simulator does not reach them); they need perception.worker = "process"
    "perception_crash": "the controller's perceiving process is killed at the start",
    "perception_hang": "the controller's perceiving process is suspended in the window (hung), then resumed",
}
PROCESS_FAULTS = frozenset({"perception_crash", "perception_hang"})
_TARGETED = {"occlude_marker", "encoder_jump", "encoder_nan", "joint_stuck", "wrench_spike", "wrench_nan",
             "move_object", "remove_object", "push"}


@dataclass(frozen=True, slots=True)
class FaultSettings:
    kind: str
    start_s: float  # [s] robot time; with ``after``, after that phase began
    duration_s: float = 0.0  # [s]; moves and removals happen once, at the start
    target: str = ""
    magnitude: float = 0.0  # [deg], [N], [m] or [s], by kind
    direction: tuple[float, float, float] = (1.0, 0.0, 0.0)  # kitchen axes
    jitter_s: float = 0.0  # [s] the start is drawn from [start_s, start_s + jitter_s] with the run's seed
    speed: float = 0.1  # [m/s] a person's hand pushing a robot's hand moves on at this speed
    stiffness: float = 1000.0  # [N/m] between the person's hand and the robot's
    # a task phase ("approach", "tilt", ...): the window starts start_s after the robot first enters it, as a person
    # beside the robot would start a disturbance when they see it grasp; "": start_s is robot time. The experiment
    # tells the simulator the phases (the controller is not told of the fault either way).
    after: str = ""

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise InvalidFieldError("kind", unknown_choice("fault kind", self.kind, FAULT_KINDS))
        for name in ("start_s", "duration_s", "magnitude", "jitter_s", "speed", "stiffness"):
            value = getattr(self, name)
            if not math.isfinite(value) or (name != "magnitude" and value < 0):
                raise InvalidFieldError(name, f"must be a finite number, not negative, not {value!r}")
        if self.kind in _TARGETED and not self.target:
            raise InvalidFieldError("target", f"a {self.kind} fault needs a target ({FAULT_KINDS[self.kind]})")
        if not all(math.isfinite(v) for v in self.direction) or sum(v * v for v in self.direction) < 1e-12:
            raise InvalidFieldError("direction", "must be a finite, non-zero vector")

    @property
    def end_s(self) -> float:
        return self.start_s + self.jitter_s + self.duration_s


@dataclass(frozen=True, slots=True)
class SimSettings:
    physics_rate_hz: float = 500.0
    control_rate_hz: float = 100.0
    camera_rate_hz: float = 30.0
    settle_s: float = 0.5  # physics run at reset so that sag and objects settle [s]
    # the drives' command watchdog: a velocity command is followed this long after it came, then the motors hold
    # still until the next (a real drive stops when its controller falls silent); at most the controller's
    # safety.limit_horizon_s, so that a joint its guard let approach a limit never passes it [s]
    command_timeout_s: float = 0.05
    # "on_demand": a captured pair is drawn when someone first looks at its images, as the cameras saw it at capture
    # (identical images); "every": each pair is drawn at capture (the serial path, for comparison); "ahead": each
    # pair is drawn at capture in a second process, while physics and control go on (for a single run on a machine
    # with a core to spare)
    frames: str = "on_demand"
    # geoms wholly outside an eye's view are left out of its drawing (the same pixels, less time);
    # False: every geom is drawn, as before 2026-12-17 (the benchmark's serial path)
    cull: bool = True
    # slices of MuJoCo's own round geoms in images (the cup and the wok are meshes of 48 regardless); 48 before
    # 2026-12-17 (the benchmark's serial path)
    slices: int = 24
    # MuJoCo's constraint solver: "newton" (few, exact iterations; the default, the pour's juice included), "cg"
    # or "pgs" (cheaper iterations; with CG at 20 iterations the fingers' grip on the cup and carton blew up)
    solver: str = "newton"
    solver_iterations: int = 100
    gap: GapSettings = field(default_factory=GapSettings)
    faults: tuple[FaultSettings, ...] = ()  # injected faults (sim/faults.py), [[sim.faults]] in a file

    def __post_init__(self) -> None:
        if min(self.physics_rate_hz, self.control_rate_hz, self.camera_rate_hz) <= 0:
            raise ValueError("rates must be positive")
        ratio = self.physics_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise InvalidFieldError("physics_rate_hz", "must be a whole multiple of control_rate_hz")
        if self.settle_s < 0:
            raise InvalidFieldError("settle_s", "must not be negative")
        if not self.command_timeout_s >= 1.0 / self.control_rate_hz:
            raise InvalidFieldError("command_timeout_s", "must be at least one control period")
        if self.frames not in ("on_demand", "every", "ahead"):
            raise InvalidFieldError("frames", f"must be 'on_demand', 'every' or 'ahead', not {self.frames!r}")
        if self.solver not in SOLVERS:
            raise InvalidFieldError("solver", f"must be one of {', '.join(SOLVERS)}, not {self.solver!r}")
        if not isinstance(self.slices, int) or self.slices < 8:
            raise InvalidFieldError("slices", f"must be a whole number, at least 8, not {self.slices!r}")
        if self.solver_iterations < 1:
            raise InvalidFieldError("solver_iterations", "must be at least 1")


SOLVERS = ("newton", "cg", "pgs")


@dataclass(frozen=True, slots=True)
class JuiceSettings:
    """A liquid of frictionless spheres that fills the carton (the pour experiment); the simulator counts where
    they are at every tick. They touch the containers, the counter and the floor, not the robot; ``mutual``:
    each other too. Without that they all sink into one point and leave the carton at once, as one drop."""

    particles: int = 80
    mutual: bool = True
    radius: float = 0.005  # [m]
    density: float = 1000.0  # [kg/m^3]
    rgb: tuple[float, float, float] = (0.92, 0.90, 0.25)  # a hue no colour class of perception takes

    def __post_init__(self) -> None:
        if self.particles < 1:
            raise InvalidFieldError("particles", "must be at least 1")
        if not 0.0 < self.radius < 0.02:
            raise InvalidFieldError("radius", "must lie in (0, 0.02) m")
        if not self.density > 0:
            raise InvalidFieldError("density", "must be positive")


@dataclass(frozen=True, slots=True)
class Placement:
    """Where an object stands on the counter, with a seeded uniform jitter."""

    position: tuple[float, float]  # (x, y) in the kitchen frame [m]
    yaw_deg: float = 0.0
    position_jitter: tuple[float, float] = (0.0, 0.0)  # +- [m]
    yaw_jitter_deg: float = 0.0  # +- [deg]

    def __post_init__(self) -> None:
        if min(self.position_jitter) < 0 or self.yaw_jitter_deg < 0:
            raise ValueError("jitter ranges must not be negative")


@dataclass(frozen=True, slots=True)
class RobotStart:
    """The robot's true starting pose in the kitchen and its starting posture."""

    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)  # x, y [m], yaw [deg]
    pose_jitter: tuple[float, float, float] = (0.0, 0.0, 0.0)  # +- x, y [m], yaw [deg]
    posture: str = "ready"
    joints_deg: dict[str, float] = field(default_factory=dict)  # angles that replace the posture's (a hard start)


@dataclass(frozen=True, slots=True)
class CounterSettings:
    """The sideboard the objects stand on (kitchen frame K, floor at z = 0)."""

    height: float = 0.90  # [m] top surface
    front_x: float = 0.40  # [m] front edge of the top
    depth: float = 0.62  # [m]
    width: float = 2.2  # [m]

    def __post_init__(self) -> None:
        if min(self.height, self.depth, self.width) <= 0:
            raise ValueError("counter dimensions must be positive")


@dataclass(frozen=True, slots=True)
class BoardPlacement:
    """Where the calibration board stands: its centre and the direction its face looks."""

    centre: tuple[float, float, float] = (0.58, 0.0, 0.98)  # kitchen frame [m], in view of the ready gaze
    facing: tuple[float, float, float] = (-0.42, 0.0, 0.9)  # face normal, towards the head

    def __post_init__(self) -> None:
        if sum(v * v for v in self.facing) < 1e-12:
            raise InvalidFieldError("facing", "must not be the zero vector")


def _default_objects() -> dict[str, Placement]:
    return {
        "wok": Placement(position=(0.62, 0.0)),
        "cup": Placement(position=(0.83, 0.15)),
        "carton": Placement(position=(0.83, -0.14)),
    }


@dataclass(frozen=True, slots=True)
class SceneSettings:
    counter: CounterSettings = field(default_factory=CounterSettings)
    robot: RobotStart = field(default_factory=RobotStart)
    objects: dict[str, Placement] = field(default_factory=_default_objects)
    # Small self-lit yellow spheres at fixed kitchen points [m] (camera tests).
    probes: tuple[tuple[float, float, float], ...] = ()
    board: BoardPlacement | None = None  # a calibration board, for `dualservo calibrate head`
    juice: JuiceSettings | None = None  # juice in the carton (the pour)

    def __post_init__(self) -> None:
        known = ObjectCatalog.names()
        for name in self.objects:
            if name not in known:
                raise InvalidFieldError(f"objects.{name}", f"unknown object; valid choices: {', '.join(known)}")
        if self.juice is not None and "carton" not in self.objects:
            raise InvalidFieldError("juice", "needs a carton in the scene to fill")
        c = self.counter
        x_range, y_range = (c.front_x, c.front_x + c.depth), (-c.width / 2, c.width / 2)
        for name, place in self.objects.items():
            (x, y), (jx, jy) = place.position, place.position_jitter
            if not (x_range[0] <= x - jx and x + jx <= x_range[1] and y_range[0] <= y - jy and y + jy <= y_range[1]):
                raise InvalidFieldError(f"objects.{name}.position",
                                        f"({x:.2f}, {y:.2f}) +- ({jx:.2f}, {jy:.2f}) m is not on the counter, "
                                        f"whose top spans x {x_range[0]:.2f} to {x_range[1]:.2f} m and y "
                                        f"{y_range[0]:.2f} to {y_range[1]:.2f} m")
