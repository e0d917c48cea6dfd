"""The compiled copy of one eye's rows of the fixation IK's image Jacobian (:meth:`FixationIK.image_jacobian`).

Small NumPy calls cost microseconds each, and a fixation solve takes several Gauss-Newton steps, each with both
eyes; the maths is the docstring's of ``image_jacobian``, written out. ``tests/test_gaze.py`` holds the errors
equal to the cameras' own projection and the rows equal to finite differences.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, error_model="numpy")  # x / 0 gives inf, as NumPy does
def eye_rows(R_link: np.ndarray, origin: np.ndarray, R_mount: np.ndarray, t_mount: np.ndarray, J: np.ndarray,
             target: np.ndarray, fx: float, fy: float, offset_x: float, offset_y: float, errors: np.ndarray,
             rows: np.ndarray, k: int) -> None:
    """Eye ``k``'s image error of ``target`` (into ``errors[2k:2k+2]``) and its Jacobian (into ``rows[2k:2k+2]``).

    ``R_link``, ``origin``: the eye link's pose in W; ``R_mount``, ``t_mount``: the camera in the link; ``J``
    (6, n): the link's Jacobian (linear, then angular velocity; world axes, at its origin) for the joints.
    """
    lever = np.empty(3)
    mounted = np.empty(3)
    for i in range(3):
        lever[i] = target[i] - origin[i]
        mounted[i] = lever[i] - (R_link[i, 0] * t_mount[0] + R_link[i, 1] * t_mount[1] + R_link[i, 2] * t_mount[2])
    R = np.empty((3, 3))  # the camera's axes in W
    for i in range(3):
        for j in range(3):
            R[i, j] = R_link[i, 0] * R_mount[0, j] + R_link[i, 1] * R_mount[1, j] + R_link[i, 2] * R_mount[2, j]
    point = np.empty(3)  # the target in the camera's frame
    for j in range(3):
        point[j] = R[0, j] * mounted[0] + R[1, j] * mounted[1] + R[2, j] * mounted[2]
    z = point[2]
    x, y = point[0] / z, point[1] / z
    errors[2 * k] = fx * x - offset_x
    errors[2 * k + 1] = fy * y - offset_y
    lx, ly, lz = lever[0], lever[1], lever[2]
    for c in range(J.shape[1]):
        # d(point in camera)/dq = -R^T (w x lever + v) = R^T (lever x w - v)
        ax = ly * J[5, c] - lz * J[4, c] - J[0, c]
        ay = lz * J[3, c] - lx * J[5, c] - J[1, c]
        az = lx * J[4, c] - ly * J[3, c] - J[2, c]
        m0 = R[0, 0] * ax + R[1, 0] * ay + R[2, 0] * az
        m1 = R[0, 1] * ax + R[1, 1] * ay + R[2, 1] * az
        m2 = R[0, 2] * ax + R[1, 2] * ay + R[2, 2] * az
        rows[2 * k, c] = (fx / z) * (m0 - x * m2)
        rows[2 * k + 1, c] = (fy / z) * (m1 - y * m2)
