"""Position-based visual servoing of one arm (paper III-B, IV-D, eq. 5).

    qd = k * J+(q) * dx

A :class:`~dualservo.control.features.Feature` gives the 6-D error between the
target and the estimated pose of the servoed frame and its Jacobian (for a hand:
position from the visual estimate, eq. 1-2, orientation from forward
kinematics). A :class:`~dualservo.control.gain.GainSchedule` turns the error
into a task velocity (proportional near the target, capped far from it, so the
error falls without overshoot); feedforward adds a moving target's own
velocity or a force response. :class:`~dualservo.control.damping.SingularDamping`
sets the least-squares damping from the Jacobian's singular values; the joint
position and speed limits bound the result (``control/law.py``).

:meth:`ArmServo.problem` builds the step's :class:`~dualservo.control.law.ServoProblem`
for inspection; :meth:`ArmServo.step` solves the same problem with the compiled
kernel (``control/kernel.py``) and returns every intermediate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from dualservo.control import kernel
from dualservo.control.damping import SingularDamping
from dualservo.control.features import Feature, FramePoseFeature
from dualservo.control.gain import GainSchedule
from dualservo.control.law import ServoProblem
from dualservo.control.limits import JointPositionLimit, JointVelocityLimit, velocity_bounds
from dualservo.control.settings import ArmServoSettings
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.robot.profile import Side

_ZERO3 = np.zeros(3)


class ServoStep(NamedTuple):
    """One step of the law with its intermediates (ViSP exposes the same after ``computeControlLaw``).

    Immutable; a named tuple rather than a frozen dataclass because it is made twice per tick
    and a frozen dataclass costs a microsecond to build.
    """

    qd: np.ndarray  # (n,) joint velocities of the arm [rad/s]
    error: np.ndarray  # (6,) target - estimate: position [m], rotation vector [rad], world axes
    dx: np.ndarray  # (6,) task velocity asked of the joints [m/s, rad/s] (gain, weight and feedforward applied)
    damping: float  # [m] the least-squares damping lambda
    singular_values: np.ndarray | None  # (6,) of the Jacobian at the last damping check
    held: np.ndarray  # (n,) bool: joints held at a bound while the others re-solved
    limited: bool  # a joint bound shaped the step

    @property
    def position_error(self) -> float:  # [m]
        return math.sqrt(float(self.error[0] ** 2 + self.error[1] ** 2 + self.error[2] ** 2))

    @property
    def rotation_error(self) -> float:  # [rad]
        return math.sqrt(float(self.error[3] ** 2 + self.error[4] ** 2 + self.error[5] ** 2))


class ArmServo:
    """Eq. (5) for one arm, on the controller's nominal model; the hand's TCP pose is the default feature."""

    def __init__(self, nominal: NominalModel, side: Side, settings: ArmServoSettings,
                 feature: Feature | None = None) -> None:
        profile = nominal.profile
        arm = profile.arms[side]
        self.side = side
        self.settings = settings
        self.columns = profile.index(arm.joints)
        self.feature = feature if feature is not None else FramePoseFeature(nominal, arm.tcp_frame, self.columns)
        self.gains = (GainSchedule(settings.gain, settings.max_speed),
                      GainSchedule(settings.gain, settings.max_angular_speed))
        self.damping = SingularDamping(settings.damping, settings.singular_damping, settings.singular_threshold,
                                       measure=kernel.singular_values)
        self.velocity_limit = JointVelocityLimit(profile.arm_max_velocity(side))
        self.position_limit = JointPositionLimit(nominal.lower[self.columns], nominal.upper[self.columns],
                                                 math.radians(settings.limit_margin_deg), settings.limit_horizon_s)
        self._scalars = np.array([settings.gain, settings.max_speed, settings.max_angular_speed, 1.0,
                                  settings.limit_horizon_s])
        self._limits = np.array([self.position_limit.lower, self.position_limit.upper,
                                 self.velocity_limit.max_velocity])
        self._compile(nominal)

    def _compile(self, nominal: NominalModel) -> None:
        """Load the compiled kernels now, with the argument types of a real step, not in the first control tick
        (a fifth of a second there, from Numba's cache)."""
        state = nominal.state()
        identity = np.eye(4)
        error, J = self.feature.error(state, identity, identity)
        n = self.columns.size
        kernel.singular_values(J)
        kernel.servo_step(J, error, self._scalars.copy(), _ZERO3, state.q[self.columns], self._limits,
                          self.settings.damping ** 2, np.empty(n), np.empty(6), np.empty(n, dtype=np.bool_))

    def task_velocity(self, error: np.ndarray, feedforward: np.ndarray | None, task_weight: float) -> np.ndarray:
        """(6,) dx: the scheduled gain on ``error``, scaled by ``task_weight``, plus ``feedforward``: (3,) [m/s]
        or a twist (6,) [m/s, rad/s]."""
        dx = np.concatenate((self.gains[0](error[:3]), self.gains[1](error[3:]))) * task_weight
        if feedforward is not None:
            dx[: feedforward.size] += feedforward
        return dx

    def problem(self, state: KinematicState, T_world_target: np.ndarray, T_world_estimate: np.ndarray,
                feedforward: np.ndarray | None = None, task_weight: float = 1.0,
                ) -> tuple[ServoProblem, np.ndarray]:
        """(the step's problem, the feature's error), without solving it or advancing the damping schedule."""
        error, J = self.feature.error(state, T_world_target, T_world_estimate)
        q = state.q[self.columns]
        low, high = velocity_bounds((self.velocity_limit, self.position_limit), q)
        damping2 = self.damping.peek(J)
        dx = self.task_velocity(error, feedforward, task_weight)
        return ServoProblem(J, dx, low, high, self.velocity_limit.max_velocity, damping2), error

    def step(self, state: KinematicState, T_world_target: np.ndarray, T_world_estimate: np.ndarray,
             feedforward: np.ndarray | None = None, task_weight: float = 1.0,
             feature: Feature | None = None) -> ServoStep:
        """Joint velocities that move the servoed frame, estimated at ``T_world_estimate``, to ``T_world_target``.

        ``feedforward`` is added to the law's task velocity: (3,) a velocity [m/s], (6,) a twist (velocity of
        the servoed frame's origin [m/s], angular velocity [rad/s], world axes): the target's own motion, so a
        moving (or turning) target is tracked without lag, or a force response. ``task_weight`` scales the pull
        towards the target (force safety lowers it while the hand gives way). ``feature`` replaces the
        servo's own for this step (for example an object carried by the hand).
        """
        error, J = (feature if feature is not None else self.feature).error(state, T_world_target, T_world_estimate)
        damping2 = self.damping.update(J)
        self._scalars[kernel.TASK_WEIGHT] = task_weight
        n = self.columns.size
        qd, dx, held = np.empty(n), np.empty(6), np.empty(n, dtype=np.bool_)
        limited = kernel.servo_step(J, error, self._scalars, _ZERO3 if feedforward is None else feedforward,
                                    state.q[self.columns], self._limits, damping2, qd, dx, held)
        return ServoStep(qd, error, dx, math.sqrt(damping2), self.damping.singular_values, held, limited)
