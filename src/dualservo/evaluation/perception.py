"""Perception accuracy over seeded random scenes, against simulator truth.

Each trial puts the objects, the arms and the head somewhere new (seeded),
lets the scene settle, perceives one stereo frame and compares with truth:
marker centres, wok pose, cup and carton positions, carton yaw. Detections
with no true counterpart nearby count as false detections. With
``capture_window_s`` the frame is the next one captured after the scene
settled, the encoder readings are taken at every tick meanwhile, and it is
perceived at the capture configuration fitted to those within that window, as
the controller does with ``estimation.capture_window_s`` (``estimation/readings.py``;
0: at the one reading the frame carries); without, the frame delivered when it
settled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from dualservo.estimation import ReadingHistory
from dualservo.geometry import planar_pose, rotation_angle, wrap_angle, yaw
from dualservo.model import NominalModel
from dualservo.perception import HeadEyeModel, Perception, PinholeCamera
from dualservo.robot import SIDES, Command, StereoFrame
from dualservo.settings import Settings
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.operator import SimOperator

MATCH_RADIUS = 0.03  # [m] a detection this close to the truth is that thing


@dataclass(slots=True)
class PerceptionErrors:
    """Errors collected over trials; lengths differ (not everything is seen every time)."""

    marker_mm: list[float] = field(default_factory=list)
    marker_depth_m: list[float] = field(default_factory=list)
    pose_marker_mm: list[float] = field(default_factory=list)  # the hands' further balls (hand_orientation vision)
    # a hand's three balls fitted as a rigid body, against the same fit to their true centres (perception alone)
    hand_orientation_deg: list[float] = field(default_factory=list)
    wok_position_mm: list[float] = field(default_factory=list)
    wok_yaw_deg: list[float] = field(default_factory=list)
    cup_position_mm: list[float] = field(default_factory=list)
    carton_position_mm: list[float] = field(default_factory=list)
    carton_yaw_deg: list[float] = field(default_factory=list)
    false_markers: int = 0
    false_objects: int = 0
    trials: int = 0
    seconds: list[float] = field(default_factory=list)

    def table(self) -> str:
        rows = [("marker position [mm]", self.marker_mm), ("pose marker position [mm]", self.pose_marker_mm),
                ("hand orientation [deg]", self.hand_orientation_deg), ("wok position [mm]", self.wok_position_mm),
                ("wok yaw [deg]", self.wok_yaw_deg), ("cup position [mm]", self.cup_position_mm),
                ("carton position [mm]", self.carton_position_mm), ("carton yaw [deg]", self.carton_yaw_deg),
                ("perception time [ms]", [s * 1e3 for s in self.seconds])]
        lines = [f"{self.trials} trials; false detections: markers {self.false_markers}, objects {self.false_objects}",
                 f"{'quantity':<24}{'n':>5}{'median':>9}{'p90':>9}{'max':>9}"]
        for name, values in rows:
            if values:
                v = np.abs(np.array(values))
                lines.append(f"{name:<24}{v.size:>5}{np.median(v):>9.2f}{np.percentile(v, 90):>9.2f}{v.max():>9.2f}")
            else:
                lines.append(f"{name:<24}{0:>5}")
        return "\n".join(lines)


def _yaw_error_deg(T: np.ndarray, T_true: np.ndarray, period: float) -> float:
    """Yaw error [deg] of a pose, for an object whose yaw is defined up to ``period`` [rad]."""
    return float(np.degrees(wrap_angle(yaw(T) - yaw(T_true), period)))


def random_scene(backend: SimBackend, nominal: NominalModel, rng: np.random.Generator) -> None:
    """Objects, arms and head somewhere new; then let the scene settle."""
    operator = SimOperator(backend)
    profile = backend.profile
    height = backend.settings.scene.counter.height
    layout = {"wok": ((0.62, 0.0), (0.04, 0.05), 20.0), "cup": ((0.84, 0.16), (0.03, 0.03), 180.0),
              "carton": ((0.84, -0.15), (0.03, 0.03), 45.0)}
    for name in backend.settings.scene.objects:
        (x, y), (dx, dy), dyaw = layout[name]
        heading = np.radians(rng.uniform(-dyaw, dyaw))
        operator.place_object(name, planar_pose(x + rng.uniform(-dx, dx), y + rng.uniform(-dy, dy), heading,
                                                height + 0.001))
    q = profile.posture(backend.settings.scene.robot.posture)
    for side in SIDES:
        index = profile.index(profile.arms[side].joints)
        q[index] = np.clip(q[index] + np.radians(rng.uniform(-20, 20, index.size)), nominal.lower[index],
                           nominal.upper[index])
    head = profile.head
    if len(head.support) == 2 and len(head.fixation) == 3:  # a neck (pitch, yaw) and verging eyes (ARMAR-III)
        pitch, yaw_, tilt, pan_l, pan_r = profile.index(head.gaze_joints)
        q[pitch] = np.radians(rng.uniform(-32, -18))
        q[yaw_] = np.radians(rng.uniform(-12, 12))
        q[tilt] = np.radians(rng.uniform(32, 45))
        common, vergence = np.radians(rng.uniform(-1, 1) * 8), np.radians(rng.uniform(0, 10))
        q[pan_l] = common + vergence / 2 - q[yaw_]
        q[pan_r] = common - vergence / 2 - q[yaw_]
    else:  # any other head (PR2's pan-tilt): fixating a random point over the counter before the robot
        from dualservo.gaze import FixationIK

        point = np.array([rng.uniform(0.55, 0.75), rng.uniform(-0.15, 0.15), height + rng.uniform(0.0, 0.1)])
        q = FixationIK(nominal, HeadEyeModel(nominal)).solve(nominal.clip(q), point).q
    operator.place_robot(nominal.clip(q))
    for _ in range(40):
        backend.send(Command.zero(profile))
        backend.step()


def _in_view(camera: PinholeCamera, point: np.ndarray, margin: float = 15.0) -> bool:
    return bool(camera.in_view(point[None], margin)[0])


def _next_frame(backend: SimBackend, window_s: float) -> StereoFrame:
    """Hold still, reading the encoders at every tick, until a frame captured from now on has come; that frame at
    the capture configuration fitted to the readings (as the controller does with a capture window)."""
    history, start = ReadingHistory(window_s), backend.time
    while True:
        backend.send(Command.zero(backend.profile))
        backend.step()
        reading = backend.read()
        history.add(reading.time, reading.q)
        frame = reading.stereo
        if frame is not None and frame.capture_time > start:
            return frame.with_readings(history.at(frame.capture_time, frame.q_capture))


def evaluate(settings: Settings, trials_per_seed: int, seeds: range, head_eye: dict[int, HeadEyeModel] | None = None,
             errors: PerceptionErrors | None = None, capture_window_s: float | None = None) -> PerceptionErrors:
    """Run ``trials_per_seed`` random scenes for each seed; ``head_eye`` may give a calibration per seed;
    ``capture_window_s``: perceive the next frame at the capture configuration fitted to the readings within
    it (0: at the frame's own reading; module docstring)."""
    import dataclasses

    errors = errors if errors is not None else PerceptionErrors()
    for seed in seeds:
        backend = SimBackend(dataclasses.replace(settings, seed=seed))
        truth = SimTruth(backend)
        nominal = NominalModel(backend.profile)
        model = head_eye[seed] if head_eye is not None else HeadEyeModel(nominal)
        perception = Perception(nominal, settings.perception, settings.objects, model)
        rng = np.random.default_rng(seed)
        for _ in range(trials_per_seed):
            random_scene(backend, nominal, rng)
            frame = _next_frame(backend, capture_window_s) if capture_window_s is not None else backend.read().stereo
            assert frame is not None
            percept = perception.perceive(frame)
            errors.trials += 1
            errors.seconds.append(percept.seconds)
            _score(percept, truth, backend, errors)
            if perception.settings.orientation_from_vision:
                _score_hands(percept, truth, nominal, errors)
        backend.close()
    return errors


def _score_hands(percept: object, truth: SimTruth, nominal: NominalModel, errors: PerceptionErrors) -> None:
    """The pose markers (colours 1, 2, ...): their positions, and each hand's orientation from all its balls."""
    from dualservo.estimation.hand import fit_rigid
    from dualservo.perception import Percept

    assert isinstance(percept, Percept) and percept.stereo is not None
    rest = nominal.state()
    balls = {(side, k): truth.T_platform(frame)[:3, 3]  # every ball's true centre in W (the platform has not moved)
             for side in SIDES for k, frame in enumerate(nominal.profile.arms[side].marker_frames)}
    seen: dict[tuple[str, int], np.ndarray] = {}
    for candidate in percept.markers:
        distance, owner = min((float(np.linalg.norm(candidate.position - p)), key) for key, p in balls.items()
                              if key[1] == candidate.colour)
        if distance > MATCH_RADIUS:
            errors.false_markers += int(candidate.colour > 0)  # the red ones are counted by _score
            continue
        seen[owner] = candidate.position
        if candidate.colour and 0.4 <= float(percept.stereo.left.to_camera(balls[owner])[0, 2]) <= 1.0:
            errors.pose_marker_mm.append(distance * 1e3)
    for side in SIDES:
        arm = nominal.profile.arms[side]
        keys = [(side, k) for k in range(len(arm.marker_frames))]
        if all(key in seen for key in keys):
            balls_tcp = np.array([rest.T(arm.tcp_frame, frame)[:3, 3] for frame in arm.marker_frames])
            R_seen = fit_rigid(balls_tcp, np.array([seen[key] for key in keys]))[0]
            R_true = fit_rigid(balls_tcp, np.array([balls[key] for key in keys]))[0]
            errors.hand_orientation_deg.append(float(np.degrees(rotation_angle(R_seen, R_true))))


def _score(percept: object, truth: SimTruth, backend: SimBackend, errors: PerceptionErrors) -> None:
    from dualservo.perception import Percept

    assert isinstance(percept, Percept) and percept.stereo is not None
    T_K_W = truth.T_kitchen_platform()  # the platform has not moved: W is the platform frame
    stereo = percept.stereo
    true_markers = [truth.marker_position(side) for side in SIDES]
    true_markers_W = [np.linalg.solve(T_K_W, np.r_[p, 1])[:3] for p in true_markers]
    for candidate in (m for m in percept.markers if m.colour == 0):
        distances = [np.linalg.norm(candidate.position - p) for p in true_markers_W]
        k = int(np.argmin(distances))
        if distances[k] > MATCH_RADIUS:
            errors.false_markers += 1
            continue
        depth = float(stereo.left.to_camera(true_markers_W[k])[0, 2])
        if 0.4 <= depth <= 1.0:
            errors.marker_mm.append(float(distances[k]) * 1e3)
            errors.marker_depth_m.append(depth)
    for name, observation in percept.objects.items():
        T_true = np.linalg.inv(T_K_W) @ truth.T_kitchen_object(name)
        if observation.T_world_object is None:
            continue
        T = observation.T_world_object
        position_error = float(np.linalg.norm(T[:3, 3] - T_true[:3, 3]))
        if position_error > 3 * MATCH_RADIUS:
            errors.false_objects += 1
            continue
        if observation.images != frozenset(SIDES):
            continue  # seen in one image only: not part of the stereo accuracy figures
        if name == "wok":
            errors.wok_position_mm.append(position_error * 1e3)
            errors.wok_yaw_deg.append(_yaw_error_deg(T, T_true, 2 * np.pi))
        elif name == "cup":
            errors.cup_position_mm.append(position_error * 1e3)
        elif name == "carton":
            errors.carton_position_mm.append(position_error * 1e3)
            errors.carton_yaw_deg.append(_yaw_error_deg(T, T_true, np.pi / 2))
    del backend
