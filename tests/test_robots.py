"""Every robot the project ships, from its description and profile: the same tests for each (issue 15).

ARMAR-III is MJCF written here; PR2 is the URDF that example-robot-data installs, with adapter data for what
it lacks. Pinocchio's nominal model and MuJoCo's truth must agree wherever the controller looks, and the
cameras must render what the nominal camera model projects.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pinocchio as pin
import pytest

from dualservo.errors import DualservoError, ModelError
from dualservo.model import NominalModel
from dualservo.perception import stereo_from_state
from dualservo.robot import SIDES, RobotProfile, load_profile
from dualservo.robot.profile import available_robots
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.operator import SimOperator
from tests.conftest import OPEN_FLOOR, next_frame, random_configuration, settings

ROBOTS = available_robots()


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request: pytest.FixtureRequest) -> tuple[RobotProfile, NominalModel]:
    profile = load_profile(request.param)
    return profile, NominalModel(profile)


def _frames(profile: RobotProfile) -> list[str]:
    """Every frame the controller reads a pose of (in the base frame: the base's own is the reference)."""
    frames: list[str] = []
    for side in SIDES:
        arm = profile.arms[side]
        frames += [arm.tcp_frame, arm.ft_frame, *arm.marker_frames, profile.cameras[side].frame]
    return frames


def test_the_shipped_robots_are_armar3_and_pr2() -> None:
    assert {"armar3", "pr2"} <= set(ROBOTS)


def test_pinocchio_and_mujoco_see_the_same_joints(robot: tuple[RobotProfile, NominalModel]) -> None:
    profile, nominal = robot
    backend = SimBackend(settings(**{"sim.gap.preset": "off", **OPEN_FLOOR, "robot": profile.name}), profile)
    model = backend.model
    names = {model.joint(j).name for j in range(model.njnt)} - {n for n in _object_joints(model)}
    assert names == set(profile.joint_names)
    assert nominal.model.nq == nominal.model.nv == profile.nq  # (Pinocchio's MJCF reader merges a body's joints)
    backend.close()


def _object_joints(model: object) -> set[str]:
    return {model.joint(j).name for j in range(model.njnt) if model.joint(j).name.endswith("_free")}  # type: ignore[attr-defined]


def test_gap_off_nominal_fk_equals_truth_at_every_frame_the_controller_uses(
        robot: tuple[RobotProfile, NominalModel]) -> None:
    """Over 20 configurations drawn within the limits (seed 20261218), to 1e-9 m and 1e-9 rad."""
    profile, nominal = robot
    rng = np.random.default_rng(20261218)
    backend = SimBackend(settings(**{"sim.gap.preset": "off", **OPEN_FLOOR, "robot": profile.name}), profile)
    truth, operator = SimTruth(backend), SimOperator(backend)
    worst_position = worst_rotation = 0.0
    for _ in range(20):
        operator.place_robot(random_configuration(profile, nominal, rng))
        state = nominal.state(backend.read().q)
        T_kitchen_base = truth.T_kitchen_platform()
        for frame in _frames(profile):
            T_nominal = state.T(profile.base_frame, frame)
            T_true = np.linalg.solve(T_kitchen_base, truth.T_kitchen_site(frame))
            worst_position = max(worst_position, float(np.linalg.norm(T_nominal[:3, 3] - T_true[:3, 3])))
            worst_rotation = max(worst_rotation, float(np.linalg.norm(pin.log3(T_nominal[:3, :3].T @ T_true[:3, :3]))))
    backend.close()
    print(f"\n{profile.name}, gap off, 20 configurations x {len(_frames(profile))} frames: worst "
          f"{worst_position:.1e} m, {worst_rotation:.1e} rad")
    assert worst_position < 1e-9
    assert worst_rotation < 1e-9


def test_the_eyes_render_what_the_nominal_cameras_project(robot: tuple[RobotProfile, NominalModel]) -> None:
    """Self-lit probes 0.6-1.0 m before the eyes (gap off): rendered centroids within 1 px of the projection
    (test_camera's bound; a probe blob is 2-4 px across). A probe a gripper hides is not matched, so at least
    four in five must be."""
    profile, nominal = robot
    base = {"sim.gap.preset": "off", **OPEN_FLOOR, "robot": profile.name, "seed": 3}
    backend = SimBackend(settings(**base), profile)
    T_kitchen_camera = SimTruth(backend).T_kitchen_site(profile.cameras["left"].frame)
    backend.close()
    offsets = [(x, y, z) for x in (-0.15, 0.0, 0.12) for y in (-0.1, 0.08) for z in (0.6, 1.0)]
    probes = [tuple(T_kitchen_camera[:3, :3] @ np.array(o) + T_kitchen_camera[:3, 3]) for o in offsets]
    backend = SimBackend(settings(**base, **{"scene.probes": probes}), profile)
    frame = next_frame(backend)
    stereo = stereo_from_state(nominal.state(frame.q_capture), profile.cameras)
    T_world_kitchen = np.linalg.inv(SimTruth(backend).T_kitchen_platform())  # W is the platform at the start
    points = (T_world_kitchen[:3, :3] @ np.array(probes).T).T + T_world_kitchen[:3, 3]
    worst, seen, matched = 0.0, 0, 0
    for side, camera in (("left", stereo.left), ("right", stereo.right)):
        found = _probe_centroids(frame.image(side))
        assert len(found), f"{profile.name}: no probe in the {side} image"
        for uv in camera.project(points):
            if not (10 < uv[0] < camera.width - 10 and 10 < uv[1] < camera.height - 10):
                continue
            seen += 1
            distance = float(np.min(np.linalg.norm(found - uv, axis=1)))
            if distance < 5.0:
                matched += 1
                worst = max(worst, distance)
    backend.close()
    print(f"\n{profile.name}: {matched} of {seen} projected probes rendered, worst {worst:.2f} px from the projection")
    assert seen >= 12
    assert matched >= 0.8 * seen
    assert worst <= 1.0


def _probe_centroids(image: np.ndarray) -> np.ndarray:
    r, g, b = (image[..., k].astype(int) for k in range(3))
    mask = ((r > 150) & (g > 150) & (b < 90)).astype(np.uint8)  # the self-lit yellow probes
    count, _, stats, centroids = cv2.connectedComponentsWithStats(mask)
    return centroids[[k for k in range(1, count) if stats[k, cv2.CC_STAT_AREA] >= 4]]


def _copy_robot(tmp_path: Path, name: str, edit: dict[str, tuple[str, str]]) -> Path:
    """The shipped robot's folder copied, with ``edit`` {file: (old, new)} applied; the profile's path."""
    source = Path(load_profile(name).root)
    for path in source.iterdir():
        text = path.read_text()
        if path.name in edit:
            old, new = edit[path.name]
            assert old in text
            text = text.replace(old, new)
        (tmp_path / path.name).write_text(text)
    return tmp_path / "profile.toml"


@pytest.mark.parametrize(("name", "edit", "message"), [
    ("pr2", {"profile.toml": ('fixation = ["head_pan_joint"', 'fixation = ["head_roll_joint"')},
     "head.fixation: joint 'head_roll_joint' is not one of the head joints"),
    ("armar3", {"profile.toml": ('support = ["neck_pitch", "neck_yaw"]', 'support = ["neck_pitch", "eye_tilt"]')},
     "head.support: joint 'eye_tilt' is in fixation too"),
    ("pr2", {"adapter.toml": ('parent = "l_gripper_palm_link"\nxyz = [0.075', 'parent = "l_palm"\nxyz = [0.075')},
     "adapter frame 'marker_l': unknown link 'l_palm'"),
    ("pr2", {"adapter.toml": ('l_wrist_roll_joint = [-270.0, 270.0]\n', '')},
     "bound it in the adapter's joint_limits_deg"),
    ("pr2", {"adapter.toml": ('joints = ["base_x", "base_y", "base_yaw"]\nkp', 'joints = ["base_x", "base_y"]\nkp')},
     "every joint needs a drive; none for base_yaw"),
    ("pr2", {"profile.toml": ('tcp_frame = "tcp_l"', 'tcp_frame = "l_gripper_tool"')},
     "arms.left.tcp_frame: unknown frame 'l_gripper_tool'"),
    ("armar3", {"profile.toml": ('joints = ["hip_pitch", "hip_roll", "hip_yaw"]',
                                 'joints = ["hip_pitch", "neck_roll"]')},
     "head.joints: joint 'neck_roll' is in hip.joints too"),
    ("pr2", {"profile.toml": ('max_speed = 0.013  # [m/s]', 'max_velocity_deg = 0.7')},
     "hip.max_speed: 'torso_lift_joint' slides; give its speed limit in m/s"),
    ("pr2", {"profile.toml": ('handle_pitch_deg = 35.0', 'handle_pitch_deg = 95.0')},
     "handle_pitch_deg: must lie in [0, 90)"),
    ("pr2", {"profile.toml": ('hand_orientation = "vision"', 'hand_orientation = "balls"')},
     "hand_orientation must be 'kinematics' or 'vision', got 'balls'"),
    ("pr2", {"profile.toml": ('pose_marker_frames = ["marker_b_l", "marker_c_l"]\n', '')},
     "hand_orientation = 'vision' needs pose_marker_frames on both arms"),
])
def test_a_bad_profile_or_adapter_names_what_is_wrong(tmp_path: Path, name: str, edit: dict[str, tuple[str, str]],
                                                      message: str) -> None:
    with pytest.raises(DualservoError) as caught:
        profile = load_profile(_copy_robot(tmp_path, name, edit))
        SimBackend(settings(**{"robot": str(tmp_path / "profile.toml")}), profile).close()
    assert message in str(caught.value)


def test_an_unknown_robot_lists_the_known_ones() -> None:
    with pytest.raises(DualservoError, match="unknown robot 'nao'; valid choices: armar3, pr2"):
        load_profile("nao")


def test_a_model_error_is_a_dualservo_error() -> None:
    assert issubclass(ModelError, DualservoError)


def test_the_calibration_report_finds_each_eye_link_in_the_simulation(robot: tuple[RobotProfile,
                                                                                   NominalModel]) -> None:
    """The eye link of the head-eye model (on PR2 a URDF fixed joint's frame, with no body of its own) placed
    from simulator truth, times its nominal mounting: the true camera, gap off (it made `calibrate head` fail)."""
    from dualservo.cli import _true_frame
    from dualservo.perception import HeadEyeModel

    profile, nominal = robot
    with SimBackend(settings(robot=profile.name, **{"sim.gap.preset": "off", **OPEN_FLOOR}), profile) as backend:
        truth, model = SimTruth(backend), HeadEyeModel(nominal)
        for side in SIDES:
            eye = model.eyes[side]
            T = _true_frame(truth, nominal, eye.link_frame) @ eye.T_link_camera
            np.testing.assert_allclose(T, truth.T_kitchen_camera(side), atol=1e-9)
