"""The reality gap: how the simulated robot differs from its description.

A wire-driven arm is not the arm of its CAD model (paper III). The simulator
therefore builds the true robot from the description and then, seeded,

* offsets each arm joint's true angle from its encoder reading,
* moves each arm link's origin (link-length and mounting errors),
* moves each hand marker on its hand,
* moves and turns each eye camera on its eye (head-eye calibration, II-C),
* offsets each head joint's true angle from its encoder reading,
* gives each eye its own focal length, principal point and radial lens
  distortion (:class:`~dualservo.sim.lens.Lens`: the pinhole image is drawn
  and then bent through the true lens),
* softens the arm servos (gravity sag the encoders do not see),
* and adds encoder, image and force noise, camera latency and platform slip.

With the preset ``off`` every one of these is zero (and the arms' weight is
cancelled), so nominal forward kinematics equals simulator truth.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.robot.profile import SIDES, RobotProfile
from dualservo.sim.lens import Lens, make_lenses
from dualservo.sim.settings import GapSettings


@dataclass(frozen=True, slots=True)
class GapParameters:
    """Magnitudes of the gap; standard deviations unless said otherwise."""

    arm_joint_offset_deg: float
    link_length_mm: float
    marker_offset_mm: float
    stiffness_scale: float
    arm_gravity_compensation: float
    encoder_noise_deg: float
    image_noise: float
    camera_latency_s: float
    platform_slip: float
    eye_offset_mm: float
    eye_rotation_deg: float
    ft_noise_n: float
    head_joint_offset_deg: float = 0.0  # encoder vs true head angle
    focal_error_pct: float = 0.0  # per eye, relative focal-length error (fx and fy alike) [%]
    principal_point_px: float = 0.0  # per eye and axis, principal point vs the profile's [px]
    radial_distortion: float = 0.0  # per eye, the lens's k1 (Brown-Conrady, OpenCV's convention)

    @property
    def ideal_lenses(self) -> bool:
        """The eyes' lenses are the profile's pinholes (no focal, principal point or distortion error)."""
        return self.focal_error_pct == self.principal_point_px == self.radial_distortion == 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if getattr(self, f.name) < 0:
                raise ValueError(f"{f.name} must not be negative")
        if self.stiffness_scale <= 0:
            raise ValueError("stiffness_scale must be positive")
        if self.arm_gravity_compensation > 1:
            raise ValueError("arm_gravity_compensation must lie in [0, 1]")


PRESETS: dict[str, GapParameters] = {
    "off": GapParameters(
        arm_joint_offset_deg=0.0,
        link_length_mm=0.0,
        marker_offset_mm=0.0,
        stiffness_scale=1.0,
        arm_gravity_compensation=1.0,
        encoder_noise_deg=0.0,
        image_noise=0.0,
        camera_latency_s=0.0,
        platform_slip=0.0,
        eye_offset_mm=0.0,
        eye_rotation_deg=0.0,
        ft_noise_n=0.0,
    ),
    "default": GapParameters(
        arm_joint_offset_deg=1.0,
        link_length_mm=3.0,
        marker_offset_mm=1.0,
        stiffness_scale=1.0,
        arm_gravity_compensation=0.0,
        encoder_noise_deg=0.02,
        image_noise=2.0,
        camera_latency_s=0.033,
        platform_slip=0.02,
        eye_offset_mm=0.0,
        eye_rotation_deg=0.0,
        ft_noise_n=0.2,
    ),
    "large": GapParameters(
        arm_joint_offset_deg=2.0,
        link_length_mm=5.0,
        marker_offset_mm=2.0,
        stiffness_scale=0.5,
        arm_gravity_compensation=0.0,
        encoder_noise_deg=0.05,
        image_noise=4.0,
        camera_latency_s=0.066,
        platform_slip=0.05,
        eye_offset_mm=1.0,
        eye_rotation_deg=0.3,
        ft_noise_n=0.5,
    ),
}
# The default robot with eyes as imperfect as its arms: the camera mountings, the head's encoders, each lens's
# focal length, principal point and radial distortion. A head-eye calibration (`dualservo calibrate head`,
# `--calibrate`) measures them all; without one the eyes' errors are the robot's.
PRESETS["imperfect-eyes"] = dataclasses.replace(PRESETS["default"], eye_offset_mm=1.0, eye_rotation_deg=0.3,
                                                head_joint_offset_deg=0.3, focal_error_pct=1.0,
                                                principal_point_px=3.0, radial_distortion=0.02)


def gap_parameters(settings: GapSettings) -> GapParameters:
    """The preset with every value the settings give in its place."""
    overrides = {
        f.name: getattr(settings, f.name)
        for f in dataclasses.fields(GapParameters)
        if getattr(settings, f.name) is not None
    }
    return dataclasses.replace(PRESETS[settings.preset], **overrides)


@dataclass(frozen=True, slots=True)
class GapSample:
    """One drawn robot: the values by which it differs from its description."""

    parameters: GapParameters
    joint_offsets: dict[str, float]  # encoder - true angle, per arm and head joint [rad]
    body_offsets: dict[str, np.ndarray]  # per arm body, added to its origin (3,) [m]
    marker_offsets: dict[str, np.ndarray]  # per marker frame (3,) [m], in the hand frame
    eye_offsets: dict[str, tuple[np.ndarray, np.ndarray]]  # per camera: (3,) [m], (3,) rotation vector [rad]
    platform_slip: np.ndarray  # (3,) relative scale errors of vx, vy, wz
    lenses: dict[str, Lens] = dataclasses.field(default_factory=dict)  # per camera; none: the profile's pinholes


def draw_gap(parameters: GapParameters, model: mujoco.MjModel, profile: RobotProfile,
             rng: np.random.Generator) -> GapSample:
    """Draw one true robot. Draws come in a fixed order so that a seed names a robot."""
    p = parameters
    joint_offsets: dict[str, float] = {}
    body_offsets: dict[str, np.ndarray] = {}
    marker_offsets: dict[str, np.ndarray] = {}
    eye_offsets: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for side in SIDES:
        arm = profile.arms[side]
        for joint in arm.joints:
            joint_offsets[joint] = float(rng.normal(0.0, np.radians(p.arm_joint_offset_deg)))
        for joint in arm.joints:
            body = model.body(model.joint(joint).bodyid[0]).name
            # Links whose origin sits on the parent's joint axis keep it; the others move.
            if np.linalg.norm(model.body(body).pos) > 1e-9:
                body_offsets[body] = rng.normal(0.0, p.link_length_mm * 1e-3, 3)
        marker_offsets[arm.marker_frame] = rng.normal(0.0, p.marker_offset_mm * 1e-3, 3)
    for side in SIDES:
        camera = profile.cameras[side]
        eye_offsets[camera.device] = (
            rng.normal(0.0, p.eye_offset_mm * 1e-3, 3),
            rng.normal(0.0, np.radians(p.eye_rotation_deg), 3),
        )
    slip = rng.normal(0.0, p.platform_slip, 3)
    for side in SIDES:  # drawn last, so that a seed names the same robot as before the hands had them
        for frame in profile.arms[side].pose_marker_frames:
            marker_offsets[frame] = rng.normal(0.0, p.marker_offset_mm * 1e-3, 3)
    # The head's and the lenses' errors after those, for the same reason.
    for joint in profile.head.joints:
        joint_offsets[joint] = float(rng.normal(0.0, np.radians(p.head_joint_offset_deg)))
    scale, principal, k1 = {}, {}, {}
    for side in SIDES:
        device = profile.cameras[side].device
        scale[device] = 1.0 + rng.normal(0.0, p.focal_error_pct / 100)
        principal[device] = rng.normal(0.0, p.principal_point_px, 2)
        k1[device] = float(rng.normal(0.0, p.radial_distortion))
    lenses = {} if p.ideal_lenses else make_lenses(dict(profile.cameras), scale, principal, k1)
    return GapSample(p, joint_offsets, body_offsets, marker_offsets, eye_offsets, slip, lenses)


def apply_gap(sample: GapSample, model: mujoco.MjModel, profile: RobotProfile) -> None:
    """Turn the description's model into the true robot, in place."""
    for body, offset in sample.body_offsets.items():
        model.body(body).pos += offset
    for side in SIDES:
        arm = profile.arms[side]
        for frame in arm.marker_frames:  # a marker frame is a site; the visible ball is the geom of its name
            offset = sample.marker_offsets[frame]
            model.site(frame).pos += offset
            model.geom(frame).pos += offset
        for joint in arm.joints:
            body = model.joint(joint).bodyid[0]
            model.body_gravcomp[body] = _compensated(model.body_gravcomp[body], sample.parameters)
            actuator = model.actuator(joint)
            actuator.gainprm[0] *= sample.parameters.stiffness_scale
            actuator.biasprm[1] *= sample.parameters.stiffness_scale
            actuator.biasprm[2] *= np.sqrt(sample.parameters.stiffness_scale)
        for joint in arm.hand_joints:
            body = model.joint(joint).bodyid[0]
            model.body_gravcomp[body] = _compensated(model.body_gravcomp[body], sample.parameters)
    for joint, encoder_offset in sample.joint_offsets.items():  # the arms' and the head's joints
        # A joint's stops are where its encoder reads the description's limits, as a robot's limits are set in its
        # encoders' terms: the true range moves with the offset. Else a joint whose encoder reads short of its true
        # angle meets its stop while the encoder still reads inside the limits, and its drive, which follows the
        # encoder, presses the link on against the stop: a deflection the encoders cannot see (the arms' until
        # 2026-12-25: 0.5-0.9 deg in most wok runs, 1.5-1.9 deg in the out-of-view test; tests/test_gap.py).
        model.joint(joint).range -= encoder_offset
    for side in SIDES:
        camera = profile.cameras[side]
        d_pos, d_rot = sample.eye_offsets[camera.device]
        turn = Rotation.from_rotvec(d_rot)
        for element in (model.camera(camera.device), model.site(camera.frame)):
            element.pos += d_pos
            quat_wxyz = element.quat
            turned = turn * Rotation.from_quat(quat_wxyz, scalar_first=True)
            element.quat[:] = turned.as_quat(scalar_first=True)
        if camera.device in sample.lenses:  # drawn into the lens's larger buffer, with the profile's focal length
            model.camera(camera.device).fovy[0] = sample.lenses[camera.device].fovy_deg


def _compensated(mechanical: float, parameters: GapParameters) -> float:
    """The share of a link's weight that does not load its drives: what the mechanism carries (a counterbalance,
    the description's gravcomp; none on ARMAR-III's arms), and of the rest what the drives' own compensation
    takes (``arm_gravity_compensation``)."""
    return float(mechanical + (1.0 - mechanical) * parameters.arm_gravity_compensation)
