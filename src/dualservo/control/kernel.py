"""The compiled copy of one arm's servo step: gain schedule, damped least squares, speed and joint limits.

The same maths as :class:`~dualservo.control.gain.GainSchedule`,
:func:`~dualservo.control.limits.velocity_bounds` over the joint position and
velocity limits, and :func:`~dualservo.control.law.solve`, written in one
Numba function because small NumPy calls cost microseconds each and this runs
for each arm at every control tick. ``tests/test_control.py`` holds it equal to
the readable reference on random problems, free, at limits and near singularities.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dualservo.control.law import BOUND_TOLERANCE, RESOLVE_ROUNDS

# the scalars the kernel takes, in order
GAIN, MAX_SPEED, MAX_ANGULAR_SPEED, TASK_WEIGHT, HORIZON = range(5)
LOG3_TAYLOR = float(np.finfo(float).eps) ** (1.0 / 3.0)  # Pinocchio's small-angle switch (precision<3>)


@numba.njit(cache=True)
def singular_values(J: np.ndarray) -> np.ndarray:
    """(6,) singular values of ``J`` (6, n), largest first: the square roots of J J^T's eigenvalues."""
    A = np.empty((6, 6))
    for i in range(6):
        for j in range(i, 6):
            s = 0.0
            for c in range(J.shape[1]):
                s += J[i, c] * J[j, c]
            A[i, j] = s
            A[j, i] = s
    return np.sqrt(np.maximum(np.linalg.eigvalsh(A), 0.0))[::-1].copy()


@numba.njit(cache=True)
def log3(R: np.ndarray, out: np.ndarray, start: int) -> None:
    """Pinocchio's ``log3`` (same branches and thresholds): the rotation vector of ``R`` into ``out[start:start+3]``."""
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    if trace >= 3.0:
        trace, theta = 3.0, 0.0
    elif trace <= -1.0:
        trace, theta = -1.0, math.pi
    else:
        theta = math.acos((trace - 1.0) / 2.0)
    if theta >= math.pi - 1e-2:  # near a half turn: the axis from the diagonal
        cphi = -(trace - 1.0) / 2.0
        beta = theta * theta / (1.0 + cphi)
        signs = (R[2, 1] > R[1, 2], R[0, 2] > R[2, 0], R[1, 0] > R[0, 1])
        for i in range(3):
            t = (R[i, i] + cphi) * beta
            out[start + i] = (1.0 if signs[i] else -1.0) * (math.sqrt(t) if t > 0.0 else 0.0)
    else:
        t = (theta / math.sin(theta) if theta > LOG3_TAYLOR else 1.0) / 2.0
        out[start] = t * (R[2, 1] - R[1, 2])
        out[start + 1] = t * (R[0, 2] - R[2, 0])
        out[start + 2] = t * (R[1, 0] - R[0, 1])


@numba.njit(cache=True)
def pose_error(T_world_target: np.ndarray, T_world_estimate: np.ndarray) -> np.ndarray:
    """(6,) position difference [m] and rotation vector log(R_target R_estimate^T) [rad], world axes."""
    e = np.empty(6)
    R = np.empty((3, 3))
    for i in range(3):
        e[i] = T_world_target[i, 3] - T_world_estimate[i, 3]
        for j in range(3):
            R[i, j] = (T_world_target[i, 0] * T_world_estimate[j, 0] + T_world_target[i, 1] * T_world_estimate[j, 1]
                       + T_world_target[i, 2] * T_world_estimate[j, 2])
    log3(R, e, 3)
    return e


@numba.njit(cache=True)
def _saturate_into(e: np.ndarray, start: int, gain: float, limit: float, dx: np.ndarray) -> None:
    norm = math.sqrt(e[start] ** 2 + e[start + 1] ** 2 + e[start + 2] ** 2)
    factor = 0.0 if norm < 1e-12 else limit * math.tanh(gain * norm / limit) / norm
    for i in range(start, start + 3):
        dx[i] = e[i] * factor


@numba.njit(cache=True)
def _cholesky_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x with A x = b for a symmetric positive definite (6, 6) ``A`` (damped: never singular)."""
    L = np.zeros((6, 6))
    for j in range(6):
        s = A[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        L[j, j] = math.sqrt(s)
        for i in range(j + 1, 6):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / L[j, j]
    y = np.empty(6)
    for i in range(6):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * y[k]
        y[i] = s / L[i, i]
    x = np.empty(6)
    for i in range(5, -1, -1):
        s = y[i]
        for k in range(i + 1, 6):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x


@numba.njit(cache=True)
def _damped_inverse(J: np.ndarray, columns: np.ndarray, dx: np.ndarray, damping2: float, qd: np.ndarray) -> None:
    """qd[columns] = Jc^T (Jc Jc^T + damping2 I)^-1 dx, Jc = J[:, columns]."""
    A = np.empty((6, 6))
    for i in range(6):
        for j in range(i, 6):
            s = 0.0
            for c in columns:
                s += J[i, c] * J[j, c]
            A[i, j] = s
            A[j, i] = s
        A[i, i] += damping2
    y = _cholesky_solve(A, dx)
    for c in columns:
        s = 0.0
        for i in range(6):
            s += J[i, c] * y[i]
        qd[c] = s


@numba.njit(cache=True)
def _scale(qd: np.ndarray, max_velocity: np.ndarray) -> None:
    excess = 0.0
    for k in range(qd.size):
        excess = max(excess, abs(qd[k]) / max_velocity[k])
    if excess > 1.0:
        for k in range(qd.size):
            qd[k] /= excess


@numba.njit(cache=True)
def _outside(qd: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:
    for k in range(qd.size):  # noqa: SIM110 (a generator is not compiled as tightly)
        if qd[k] < low[k] - BOUND_TOLERANCE or qd[k] > high[k] + BOUND_TOLERANCE:
            return True
    return False


@numba.njit(cache=True)
def servo_step(J: np.ndarray, e: np.ndarray, scalars: np.ndarray, feedforward: np.ndarray, q: np.ndarray,
               limits: np.ndarray, damping2: float, qd: np.ndarray, dx: np.ndarray, held: np.ndarray) -> bool:
    """Fill ``dx`` (6,), ``qd`` (n,) and ``held`` (n,); return whether a bound shaped ``qd``.

    ``scalars`` holds gain, max speed, max angular speed, task weight and limit horizon (indices above);
    ``limits`` (3, n) the lower and upper angles (margins included) and the speed limits.
    """
    n = q.size
    _saturate_into(e, 0, scalars[GAIN], scalars[MAX_SPEED], dx)
    _saturate_into(e, 3, scalars[GAIN], scalars[MAX_ANGULAR_SPEED], dx)
    for i in range(6):
        dx[i] *= scalars[TASK_WEIGHT]
    for i in range(feedforward.size):  # (3,): a velocity; (6,): a twist (velocity, angular velocity)
        dx[i] += feedforward[i]
    low, high, max_velocity = np.empty(n), np.empty(n), limits[2]
    for k in range(n):
        low[k] = max(-max_velocity[k], min((limits[0, k] - q[k]) / scalars[HORIZON], 0.0))
        high[k] = min(max_velocity[k], max((limits[1, k] - q[k]) / scalars[HORIZON], 0.0))
        held[k] = False
    _damped_inverse(J, np.arange(n), dx, damping2, qd)
    _scale(qd, max_velocity)
    if not _outside(qd, low, high):
        return False
    remaining = np.empty(6)
    for _ in range(RESOLVE_ROUNDS):
        for k in range(n):
            held[k] = held[k] or qd[k] < low[k] - BOUND_TOLERANCE or qd[k] > high[k] + BOUND_TOLERANCE
            qd[k] = min(max(qd[k], low[k]), high[k])
        free = np.flatnonzero(~held)
        if free.size == 0:
            return True
        for i in range(6):
            remaining[i] = dx[i]
            for k in range(n):
                if held[k]:
                    remaining[i] -= J[i, k] * qd[k]
        _damped_inverse(J, free, remaining, damping2, qd)
        _scale(qd, max_velocity)
        if not _outside(qd, low, high):
            return True
    for k in range(n):
        qd[k] = min(max(qd[k], low[k]), high[k])
    return True


@numba.njit(cache=True)
def reach_step(J: np.ndarray, columns: np.ndarray, error: np.ndarray, max_step: float, max_turn: float,
               damping2: float, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> None:
    """One damped least-squares IK step of :class:`~dualservo.tasks.reach.ArmReach`, in place on ``q``: the pose
    ``error`` (6,) shortened to ``max_step`` [m] and ``max_turn`` [rad], the joints ``columns`` of ``J`` (6, nq)
    moved by Jc^T (Jc Jc^T + damping2 I)^-1 of it and kept within [``lower``, ``upper``] (per column)."""
    step = np.empty(6)
    for start, limit in ((0, max_step), (3, max_turn)):
        norm = math.sqrt(error[start] ** 2 + error[start + 1] ** 2 + error[start + 2] ** 2)
        factor = limit / norm if norm > limit else 1.0
        for i in range(start, start + 3):
            step[i] = error[i] * factor
    dq = np.zeros(q.size)
    _damped_inverse(J, columns, step, damping2, dq)
    for k in range(columns.size):
        c = columns[k]
        q[c] = min(max(q[c] + dq[c], lower[k]), upper[k])
