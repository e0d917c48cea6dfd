"""Hand pose estimation: fusing the visually located marker with forward kinematics (paper II-B, IV-B).

The position of a hand's TCP is the triangulated marker plus the fixed
marker-to-TCP offset, expressed in the hand frame; its orientation comes from
the nominal forward kinematics, which the paper's one marker does not measure
(III-B; the hand's further balls do, below).

When the marker is seen in the frame captured at time t, with joint readings
q(t), the offset between kinematic and visual TCP is stored (eq. 1):

    dp_kin(t) = p_kin(q(t)) - p_vis(t)

While the marker is not seen, the estimate follows the kinematics corrected by
the last offset. Eq. (2) is printed as p_est(t+1) = p_visual(t+1) + dp_kin(t),
which cannot be meant literally (there is no visual pose while the marker is
unseen, and with eq. 1's sign the offset would have to be subtracted). The
evident intent, and what this module does, is

    p_est(t+1) = p_kin(q(t+1)) - dp_kin(t)

so that at t itself p_est = p_vis, and for small motions the kinematic error,
which changes slowly with the configuration, is cancelled. The kinematics of
the capture time are used with a frame, because frames arrive late.

Every fix carries the noise of one frame's head encoder readings, which at arm's
length is a millimetre or more in depth. While the hand stays where it was
(its kinematic TCP within ``average_radius``), the offset is therefore the mean
of the recent fixes; once it moves on, the old fixes no longer apply.

The orientation from vision (the paper's future work, VI). A hand whose further
balls (``pose_marker_frames``) are seen with its marker is fitted as a rigid
body: the rotation and translation that carry the balls' nominal centres in the
TCP frame onto the triangulated ones (Kabsch, SciPy's ``align_vectors``) give
the visual TCP pose T_vis(t). Eq. (1)-(2) then hold on SE(3): the offset is the
rigid motion that takes the kinematic pose at the fix onto the visual one, and
it is applied to the kinematic pose of the readings now,

    dT(t) = T_vis(t) T_kin(q(t))^-1,        T_est = dT(t) T_kin(q)

that is R_est = dR R_kin(q) with dR = R_vis R_kin(q(t))^T, and
p_est = p_vis(t) + dR (p_kin(q) - p_kin(q(t))): the kinematic motion since the
fix is turned by the rotation offset too, which removes the part of the arm's
error that turns everything beyond a joint (an offset in the shoulder turns the
hand and its path alike). Both dR and that motion are taken in the platform's
base frame (``base_frame``): the error is the arm's, and the platform's drive,
which moves the TCP a metre in the world, is not the arm's motion (turned in
world axes, 3 deg of dR put PR2's estimate 80 mm off after the drive, where its
marker was no longer recognised). Recent fixes are averaged as above, their rotations
with ``Rotation.mean``. A fix of the marker alone, once the orientation was
seen, turns the marker-to-TCP offset by R_est rather than by FK's R_kin. Until
the balls are seen, and with ``perception.hand_orientation = "kinematics"``,
dR = I and this is the paper's eq. (1)-(2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.estimation.settings import EstimationSettings
from dualservo.geometry import distance
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.robot.profile import Side
from dualservo.robot.types import freeze, frozen_array


@dataclass(frozen=True, slots=True)
class HandEstimate:
    """One hand at one instant."""

    T_world_tcp: np.ndarray  # (4, 4) position fused with vision, orientation from FK (or fused too: oriented)
    T_world_tcp_kinematic: np.ndarray  # (4, 4) nominal FK alone
    offset: np.ndarray  # (3,) dp_kin of eq. (1) [m], world axes; zero before the first fix
    fix_time: float | None  # capture time of the last visual fix [s]; None if never seen
    travel: float  # [m] kinematic TCP motion since the last fix
    sigma: float  # [m] position uncertainty (grows with travel)
    seen_now: bool  # the fix came from the frame of this update
    oriented: bool = False  # the orientation is corrected by vision (else FK's)

    def __post_init__(self) -> None:
        object.__setattr__(self, "T_world_tcp", frozen_array(self.T_world_tcp, (4, 4)))
        object.__setattr__(self, "T_world_tcp_kinematic", frozen_array(self.T_world_tcp_kinematic, (4, 4)))
        object.__setattr__(self, "offset", frozen_array(self.offset, (3,)))

    @property
    def position(self) -> np.ndarray:
        return self.T_world_tcp[:3, 3]


class HandEstimator:
    """Eq. (1)-(2) for one hand."""

    def __init__(self, nominal: NominalModel, side: Side, settings: EstimationSettings) -> None:
        self.side = side
        self.settings = settings
        arm = nominal.profile.arms[side]
        self.tcp_frame = arm.tcp_frame
        self.marker_frame = arm.marker_frame
        self.base_frame = nominal.profile.base_frame  # the rotation offset turns the arm, not the platform's drive
        rest = nominal.state()
        # The marker-to-TCP offset in the hand (TCP) frame: TCP = marker + R_tcp @ marker_to_tcp.
        self.marker_to_tcp = -rest.T(self.tcp_frame, self.marker_frame)[:3, 3]
        # (k, 3) the centres of the marker and then of the pose markers in the TCP frame [m]
        self.markers_tcp = np.array([rest.T(self.tcp_frame, frame)[:3, 3] for frame in arm.marker_frames])
        self.offset = freeze(np.zeros(3))  # replaced, never changed in place: estimates share it
        self.rotation: np.ndarray | None = None  # (3, 3) dR, the base frame's axes; None: the orientation is FK's
        self.fix_time: float | None = None
        self.fit_rms: float | None = None  # [m] of the last rigid fit of the balls
        self.pose_fixes = 0  # fixes that measured the orientation too
        self._p_kin_at_fix = np.zeros(3)
        self._p_kin_fixed = np.zeros(3)  # the mean kinematic TCP of the averaged fixes, in the base frame
        # (p_kin, its base-frame coordinates, offset, rotation offset or None) of the fixes at this place
        self._recent: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None]] = []
        # the compiled eq. (2) loaded now, with the argument types of the ticks' calls, not in the first tick
        _turned_pose(freeze(rest.T_world(self.tcp_frame)), rest.T_world(self.base_frame), freeze(np.eye(3)),
                     self.offset, self._p_kin_fixed, np.empty((4, 4)))

    def predicted_marker(self, state: KinematicState) -> np.ndarray:
        """(3,) where the marker should be for the readings of ``state``, with the current offsets."""
        if self.rotation is None:
            return state.T_world(self.marker_frame)[:3, 3] - self.offset
        T = self.estimate(state).T_world_tcp
        return T[:3, :3] @ self.markers_tcp[0] + T[:3, 3]

    def predicted_pose_markers(self, capture: KinematicState, marker_world: np.ndarray) -> np.ndarray:
        """(k - 1, 3) where the pose markers should be, given the marker seen at ``marker_world`` and the hand's
        orientation estimate at ``capture``."""
        R = self._orientation(capture, capture.T_world(self.tcp_frame)[:3, :3])
        return marker_world + (self.markers_tcp[1:] - self.markers_tcp[0]) @ R.T

    def _orientation(self, state: KinematicState, R_kin: np.ndarray) -> np.ndarray:
        """The hand's orientation (world axes) for FK's ``R_kin`` at ``state``: dR applied in the base frame."""
        if self.rotation is None:
            return R_kin
        R_base = state.T_world(self.base_frame)[:3, :3]
        return R_base @ self.rotation @ R_base.T @ R_kin

    def fix(self, capture: KinematicState, capture_time: float, marker_world: np.ndarray,
            pose_markers: np.ndarray | None = None) -> None:
        """Eq. (1): store dp_kin from a marker seen in the frame whose capture readings ``capture`` holds; with
        the hand's pose markers (k - 1, 3) seen too, dR as well (on SE(3), module docstring)."""
        T_tcp = capture.T_world(self.tcp_frame)
        T_base = capture.T_world(self.base_frame)
        p_kin = T_tcp[:3, 3].copy()
        p_kin_base = T_base[:3, :3].T @ (p_kin - T_base[:3, 3])
        turn = None
        if pose_markers is not None:
            R_visual, p_fit, rms = fit_rigid(self.markers_tcp, np.vstack([marker_world, pose_markers]))
            self.fit_rms = rms
            if rms <= self.settings.pose_fit_rms:  # dR in the base frame's axes
                turn, p_visual = T_base[:3, :3].T @ R_visual @ T_tcp[:3, :3].T @ T_base[:3, :3], p_fit
                self.pose_fixes += 1
        if turn is None:
            p_visual = marker_world + self._orientation(capture, T_tcp[:3, :3]) @ self.marker_to_tcp
        here = [f for f in self._recent if np.linalg.norm(f[0] - p_kin) <= self.settings.average_radius]
        self._recent = (here + [(p_kin, p_kin_base, p_kin - p_visual, turn)])[-self.settings.average_fixes :]
        self.offset = freeze(np.mean([o for _, _, o, _ in self._recent], axis=0))
        turns = [r for _, _, _, r in self._recent if r is not None]
        if turns:
            self.rotation = freeze(Rotation.from_matrix(np.array(turns)).mean().as_matrix())
        if self.rotation is not None:  # where the offset was taken: the arm's motion since is turned by dR
            self._p_kin_fixed = np.mean([p for _, p, _, _ in self._recent], axis=0)
        self.fix_time = capture_time
        self._p_kin_at_fix = p_kin

    def estimate(self, now: KinematicState, seen_now: bool = False) -> HandEstimate:
        """Eq. (2), as intended: the kinematic pose at the readings ``now``, corrected by the last offset."""
        T_kin = freeze(now.T_world(self.tcp_frame))
        if self.rotation is None:  # p_est = p_kin - dp_kin
            T = T_kin.copy()
            T[:3, 3] -= self.offset
        else:  # dT T_kin on SE(3), in the base frame (module docstring)
            T = np.empty((4, 4))
            _turned_pose(T_kin, now.T_world(self.base_frame), self.rotation, self.offset, self._p_kin_fixed, T)
        travel = distance(T_kin[:3, 3], self._p_kin_at_fix) if self.fix_time is not None else np.inf
        sigma = self.settings.visual_sigma + self.settings.travel_sigma * travel
        return HandEstimate(freeze(T), T_kin, self.offset, self.fix_time, travel, sigma, seen_now,
                            self.rotation is not None)


# Eq. (2) on SE(3) compiled (39 -> 24 us a hand): it runs for both hands at every tick with the orientation from
# vision. ``tests/test_estimation.py`` holds the estimates to oracles computed apart (dT T_kin by hand, the drive).
@numba.njit(cache=True)
def _turned_pose(T_kin: np.ndarray, T_base: np.ndarray, rotation: np.ndarray, offset: np.ndarray,
                 p_kin_fixed: np.ndarray, T: np.ndarray) -> None:
    """T = dT T_kin: R = R_b dR R_b^T R_kin, p = p_kin - dp_kin + R_b (dR - I) (R_b^T (p_kin - p_b) - p_fixed)."""
    R_base = np.ascontiguousarray(T_base[:3, :3])  # (BLAS, as NumPy's products)
    turn = R_base @ rotation @ np.ascontiguousarray(R_base.T)  # dR in world axes
    T[:3, :3] = turn @ np.ascontiguousarray(T_kin[:3, :3])
    p_kin_base = np.ascontiguousarray(R_base.T) @ (T_kin[:3, 3] - T_base[:3, 3])
    moved = R_base @ (rotation - np.eye(3)) @ (p_kin_base - p_kin_fixed)
    for i in range(3):
        T[i, 3] = T_kin[i, 3] - offset[i] + moved[i]
    T[3, :3] = 0.0
    T[3, 3] = 1.0


def fit_rigid(points_body: np.ndarray, points_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """(R (3, 3), p (3,), RMS residual [m]) of the rigid motion that carries ``points_body`` (k, 3) onto
    ``points_world`` (k, 3) in the least-squares sense: points_world = points_body @ R.T + p."""
    centre_body, centre_world = points_body.mean(axis=0), points_world.mean(axis=0)
    rotation, _ = Rotation.align_vectors(points_world - centre_world, points_body - centre_body)
    R = rotation.as_matrix()
    p = centre_world - R @ centre_body
    residual = points_world - (points_body @ R.T + p)
    return R, p, float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))
