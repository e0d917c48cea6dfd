"""Small pose helpers, written once (SI units: m, rad).

Poses are (4, 4) homogeneous matrices ``T_a_b``: frame b in frame a. A planar
pose is upright on a level floor or table: x, y, z and a yaw about a's z axis.
Controller code: imports numpy, scipy and pinocchio only, never the simulator.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation


def transform(rotation: np.ndarray, translation: np.ndarray | Sequence[float]) -> np.ndarray:
    """(4, 4) pose from a (3, 3) rotation and a (3,) translation [m]."""
    T = np.eye(4)
    T[:3, :3] = rotation
    T[:3, 3] = translation
    return T


def rotation_z(angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` [rad] about z."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def planar_pose(x: float, y: float, yaw: float, z: float = 0.0) -> np.ndarray:
    """(4, 4) upright pose at (x, y, z) [m], turned by ``yaw`` [rad] about z."""
    return transform(rotation_z(yaw), (x, y, z))


def yaw(T: np.ndarray) -> float:
    """Heading of a pose's x axis about z [rad], in [-pi, pi]; exact for planar poses."""
    return float(np.arctan2(T[1, 0], T[0, 0]))


def wrap_angle(angle: float, period: float = 2 * np.pi) -> float:
    """``angle`` [rad] shifted by whole periods into [-period/2, period/2).

    With the default, an angle difference the short way round. A symmetric
    object's yaw is defined up to its symmetry: pass its period (pi/2 for a
    carton). Exactly +period/2 maps to -period/2. Within rounding of the cut
    either end can come out: an ulp below +pi gives -pi, an ulp below -pi
    gives +pi (it is plain ``(a + p/2) % p - p/2``, as the callers wrote it).
    """
    return float((angle + period / 2) % period - period / 2)


def rotation_angle(R_a: np.ndarray, R_b: np.ndarray) -> float:
    """Angle [rad] of the rotation between two (3, 3) rotations, in [0, pi].

    arccos of the trace (the controller's tolerances are compared with it):
    exact to about 1e-13 rad above a few mrad, to about 2e-8 rad near zero.
    """
    cosine = (float((R_a * R_b).sum()) - 1.0) / 2.0  # trace(R_a^T R_b) = 1 + 2 cos(angle)
    return math.acos(min(1.0, max(-1.0, cosine)))


def distance(a: np.ndarray, b: np.ndarray) -> float:
    """|a - b| of two vectors; what np.linalg.norm gives (sqrt of the dot product), without its overhead."""
    d = a - b
    return math.sqrt(d @ d)


def pose_distance(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    """(position [m], rotation angle [rad]) between two (4, 4) poses."""
    position = distance(T_a[:3, 3], T_b[:3, 3])
    return position, rotation_angle(T_a[:3, :3], T_b[:3, :3])


def rotation_error(R_a_frame: np.ndarray, R_a_target: np.ndarray) -> np.ndarray:
    """(3,) rotation vector [rad] that turns the frame onto the target, in a's axes: log(R_target R_frame^T)."""
    return np.asarray(pin.log3(R_a_target @ R_a_frame.T))


def pose_error(T_a_frame: np.ndarray, T_a_target: np.ndarray) -> np.ndarray:
    """(6,) position [m] then rotation-vector [rad] error from frame to target, in a's axes."""
    return np.concatenate([T_a_target[:3, 3] - T_a_frame[:3, 3], rotation_error(T_a_frame[:3, :3], T_a_target[:3, :3])])


def pose_vector(T: np.ndarray) -> np.ndarray:
    """(6,) rotation vector [rad] then translation [m] of a (4, 4) pose (OpenCV's rvec, tvec order)."""
    return np.r_[Rotation.from_matrix(T[:3, :3]).as_rotvec(), T[:3, 3]]


def pose_from_vector(vector: np.ndarray | Sequence[float]) -> np.ndarray:
    """(4, 4) pose from a (6,) rotation vector [rad] then translation [m]; inverse of :func:`pose_vector`."""
    v = np.asarray(vector, dtype=float)
    return transform(Rotation.from_rotvec(v[:3]).as_matrix(), v[3:6])
