"""The pose helpers against independent oracles: SciPy rotations, Pinocchio's exp/log, complex numbers."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from dualservo import geometry
from dualservo.geometry import (
    planar_pose,
    pose_distance,
    pose_error,
    pose_from_vector,
    pose_vector,
    rotation_angle,
    rotation_error,
    rotation_z,
    transform,
    wrap_angle,
    yaw,
)

N = 200


def _random_poses(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    rotations = Rotation.random(n, random_state=rng).as_matrix()
    return [transform(R, rng.uniform(-2.0, 2.0, 3)) for R in rotations]


def test_transform_equals_pinocchio_se3_seed_1() -> None:
    rng = np.random.default_rng(1)
    for R in Rotation.random(20, random_state=rng).as_matrix():
        p = rng.uniform(-1, 1, 3)
        np.testing.assert_array_equal(transform(R, p), pin.SE3(R, p).homogeneous)


def test_planar_pose_equals_scipy_rotation_about_z_seed_2() -> None:
    rng = np.random.default_rng(2)
    for x, y, z, angle in rng.uniform(-4, 4, (N, 4)):
        T = planar_pose(x, y, angle, z)
        np.testing.assert_allclose(T[:3, :3], Rotation.from_euler("z", angle).as_matrix(), atol=1e-15)
        np.testing.assert_allclose(rotation_z(angle), T[:3, :3], atol=0)
        np.testing.assert_array_equal(T[:3, 3], [x, y, z])
        np.testing.assert_array_equal(T[3], [0, 0, 0, 1])
    assert planar_pose(1.0, 2.0, 0.3)[2, 3] == 0.0  # z defaults to the floor


def test_yaw_is_scipys_first_zyx_euler_angle_seed_3() -> None:
    """Yaw of any pose (tilted too) is the heading of its x axis: the Z of intrinsic Z-Y-X angles."""
    rng = np.random.default_rng(3)
    for R in Rotation.random(N, random_state=rng):
        expected = R.as_euler("ZYX")[0]
        assert yaw(transform(R.as_matrix(), np.zeros(3))) == pytest.approx(expected, abs=1e-12)


def test_yaw_of_a_planar_pose_returns_its_yaw_seed_4() -> None:
    rng = np.random.default_rng(4)
    for angle in rng.uniform(-np.pi + 1e-9, np.pi - 1e-9, N):
        assert yaw(planar_pose(0.3, -0.2, angle)) == pytest.approx(angle, abs=1e-14)


def test_wrap_angle_matches_the_complex_argument_seed_5() -> None:
    """Away from the cut at +-pi, wrapping equals the argument of e^{ia}, and moves by whole turns."""
    rng = np.random.default_rng(5)
    for a in rng.uniform(-30.0, 30.0, 2000):
        wrapped = wrap_angle(a)
        assert -np.pi <= wrapped <= np.pi
        turns = (a - wrapped) / (2 * np.pi)
        assert turns == pytest.approx(round(turns), abs=1e-12)
        oracle = float(np.angle(np.exp(1j * a)))  # (-pi, pi]
        if abs(abs(oracle) - np.pi) > 1e-9:
            assert wrapped == pytest.approx(oracle, abs=1e-12)


@pytest.mark.parametrize(("angle", "expected"), [
    (0.0, 0.0),
    (np.pi, -np.pi),  # the half-open range [-pi, pi): +pi maps to -pi
    (-np.pi, -np.pi),
    (2 * np.pi, 0.0),
    (-2 * np.pi, 0.0),
    (np.pi / 2, np.pi / 2),
    (-np.pi / 2, -np.pi / 2),
])
def test_wrap_angle_edges_are_exact(angle: float, expected: float) -> None:
    assert wrap_angle(angle) == expected


def test_wrap_angle_near_the_cut() -> None:
    """Within rounding of the cut either end can come out (documented; the callers compare |angle|)."""
    assert wrap_angle(np.nextafter(np.pi, 4.0)) == -np.pi  # just past +pi: the other side
    assert wrap_angle(np.nextafter(np.pi, 0.0)) == -np.pi  # an ulp short of +pi: pi + a rounds to 2 pi
    assert wrap_angle(np.nextafter(-np.pi, 0.0)) == np.nextafter(-np.pi, 0.0)  # just inside -pi stays
    assert wrap_angle(np.nextafter(-np.pi, -4.0)) == np.pi  # an ulp past -pi: +pi
    for a in (3 * np.pi, -3 * np.pi, 101 * np.pi):  # odd multiples round to either end of the range
        assert abs(wrap_angle(a)) == pytest.approx(np.pi, abs=1e-12)


def test_wrap_angle_with_a_symmetry_period() -> None:
    """A carton's yaw (period pi/2) wraps into [-pi/4, pi/4)."""
    quarter = np.pi / 2
    assert wrap_angle(np.pi / 4, quarter) == -np.pi / 4
    assert wrap_angle(-np.pi / 4, quarter) == -np.pi / 4
    assert wrap_angle(quarter + 0.1, quarter) == pytest.approx(0.1, abs=1e-15)
    assert wrap_angle(-3 * quarter - 0.2, quarter) == pytest.approx(-0.2, abs=1e-15)
    rng = np.random.default_rng(6)
    for a in rng.uniform(-10, 10, 500):
        wrapped = wrap_angle(a, quarter)
        assert -np.pi / 4 <= wrapped < np.pi / 4
        turns = (a - wrapped) / quarter
        assert turns == pytest.approx(round(turns), abs=1e-12)


def test_rotation_angle_matches_scipy_seed_7() -> None:
    rng = np.random.default_rng(7)
    A = Rotation.random(N, random_state=rng)
    B = Rotation.random(N, random_state=rng)
    for a, b in zip(A, B, strict=True):
        expected = (a.inv() * b).magnitude()
        tolerance = 1e-12 if 1e-2 < expected < np.pi - 1e-2 else 3e-8  # arccos near its ends: sqrt(eps)
        assert rotation_angle(a.as_matrix(), b.as_matrix()) == pytest.approx(expected, abs=tolerance)
        assert rotation_angle(b.as_matrix(), a.as_matrix()) == pytest.approx(expected, abs=tolerance)


@pytest.mark.parametrize("angle", [0.0, 1e-6, 1e-3, 0.05, 1.0, 3.0, np.pi])
def test_rotation_angle_of_a_known_turn(angle: float) -> None:
    rng = np.random.default_rng(8)
    R = Rotation.random(random_state=rng)
    axis = rng.normal(size=3)
    turned = Rotation.from_rotvec(angle * axis / np.linalg.norm(axis)) * R
    assert rotation_angle(R.as_matrix(), turned.as_matrix()) == pytest.approx(angle, abs=3e-8)


def test_pose_distance_seed_9() -> None:
    rng = np.random.default_rng(9)
    for T_a, T_b in zip(_random_poses(rng, N), _random_poses(rng, N), strict=True):
        position, rotation = pose_distance(T_a, T_b)
        assert position == pytest.approx(float(np.sqrt(np.sum((T_a[:3, 3] - T_b[:3, 3]) ** 2))), abs=1e-15)
        expected = (Rotation.from_matrix(T_a[:3, :3]).inv() * Rotation.from_matrix(T_b[:3, :3])).magnitude()
        assert rotation == pytest.approx(expected, abs=3e-8)
    assert pose_distance(np.eye(4), np.eye(4)) == (0.0, 0.0)


def test_rotation_error_turns_the_frame_onto_the_target_seed_10() -> None:
    """exp(e) R_frame = R_target (SciPy's exp as oracle), the short way round: |e| is the angle."""
    rng = np.random.default_rng(10)
    for T_frame, T_target in zip(_random_poses(rng, N), _random_poses(rng, N), strict=True):
        R_frame, R_target = T_frame[:3, :3], T_target[:3, :3]
        e = rotation_error(R_frame, R_target)
        assert e.shape == (3,)
        np.testing.assert_allclose(Rotation.from_rotvec(e).as_matrix() @ R_frame, R_target, atol=1e-9)
        assert np.linalg.norm(e) == pytest.approx(rotation_angle(R_frame, R_target), abs=3e-8)
        error = pose_error(T_frame, T_target)
        assert error.shape == (6,)
        np.testing.assert_allclose(error[:3], T_target[:3, 3] - T_frame[:3, 3], atol=0)
        np.testing.assert_array_equal(error[3:], e)


def test_pose_error_is_zero_at_the_target() -> None:
    T = planar_pose(0.5, 0.2, 1.0, 0.9)
    np.testing.assert_allclose(pose_error(T, T), np.zeros(6), atol=1e-15)


def test_pose_vector_round_trip_and_pinocchio_exp_seed_11() -> None:
    rng = np.random.default_rng(11)
    for T in _random_poses(rng, N):
        v = pose_vector(T)
        assert v.shape == (6,)
        np.testing.assert_array_equal(v[3:], T[:3, 3])  # rotation vector first, then translation
        np.testing.assert_allclose(pin.exp3(v[:3]), T[:3, :3], atol=1e-12)
        assert np.linalg.norm(v[:3]) <= np.pi + 1e-12  # the principal rotation vector
        np.testing.assert_allclose(pose_from_vector(v), T, atol=1e-12)
    for v in rng.uniform(-1.0, 1.0, (N, 6)):
        T = pose_from_vector(v)
        np.testing.assert_allclose(T[:3, :3], pin.exp3(v[:3]), atol=1e-12)
        np.testing.assert_allclose(pose_vector(T), v, atol=1e-12)
    np.testing.assert_array_equal(pose_from_vector((0.0, 0.0, 0.0, 1.0, 2.0, 3.0))[:3, 3], [1, 2, 3])


def test_geometry_imports_only_numerical_libraries() -> None:
    """Controller code: math, numpy, scipy and pinocchio only (never the simulator, mujoco or experiments)."""
    tree = ast.parse(Path(geometry.__file__).read_text())
    modules = {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    modules |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
    allowed = ("__future__", "collections", "math", "numpy", "scipy", "pinocchio")
    assert all(m.split(".")[0] in allowed for m in modules), sorted(modules)
