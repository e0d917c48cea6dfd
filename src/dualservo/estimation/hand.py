"""Hand pose estimation: fusing the visually located marker with forward kinematics (paper II-B, IV-B).

The position of a hand's TCP is the triangulated marker plus the fixed
marker-to-TCP offset, expressed in the hand frame; its orientation comes from
the nominal forward kinematics, which vision does not measure (III-B).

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
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualservo.estimation.settings import EstimationSettings
from dualservo.geometry import distance
from dualservo.model.nominal import KinematicState, NominalModel
from dualservo.robot.profile import Side
from dualservo.robot.types import freeze, frozen_array


@dataclass(frozen=True, slots=True)
class HandEstimate:
    """One hand at one instant."""

    T_world_tcp: np.ndarray  # (4, 4) position fused with vision, orientation from FK
    T_world_tcp_kinematic: np.ndarray  # (4, 4) nominal FK alone
    offset: np.ndarray  # (3,) dp_kin of eq. (1) [m], world axes; zero before the first fix
    fix_time: float | None  # capture time of the last visual fix [s]; None if never seen
    travel: float  # [m] kinematic TCP motion since the last fix
    sigma: float  # [m] position uncertainty (grows with travel)
    seen_now: bool  # the fix came from the frame of this update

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
        # The marker-to-TCP offset in the hand (TCP) frame: TCP = marker + R_tcp @ marker_to_tcp.
        self.marker_to_tcp = -nominal.state().T(self.tcp_frame, self.marker_frame)[:3, 3]
        self.offset = freeze(np.zeros(3))  # replaced, never changed in place: estimates share it
        self.fix_time: float | None = None
        self._p_kin_at_fix = np.zeros(3)
        self._recent: list[tuple[np.ndarray, np.ndarray]] = []  # (p_kin, offset) of fixes at this place

    def predicted_marker(self, state: KinematicState) -> np.ndarray:
        """(3,) where the marker should be for the readings of ``state``, with the current offset."""
        return state.T_world(self.marker_frame)[:3, 3] - self.offset

    def fix(self, capture: KinematicState, capture_time: float, marker_world: np.ndarray) -> None:
        """Eq. (1): store dp_kin from a marker seen in the frame whose capture readings ``capture`` holds."""
        T_tcp = capture.T_world(self.tcp_frame)
        p_visual = marker_world + T_tcp[:3, :3] @ self.marker_to_tcp
        p_kin = T_tcp[:3, 3].copy()
        here = [(p, o) for p, o in self._recent if np.linalg.norm(p - p_kin) <= self.settings.average_radius]
        self._recent = (here + [(p_kin, p_kin - p_visual)])[-self.settings.average_fixes :]
        self.offset = freeze(np.mean([o for _, o in self._recent], axis=0))
        self.fix_time = capture_time
        self._p_kin_at_fix = p_kin

    def estimate(self, now: KinematicState, seen_now: bool = False) -> HandEstimate:
        """Eq. (2), as intended: the kinematic pose at the readings ``now``, corrected by the last offset."""
        T_kin = freeze(now.T_world(self.tcp_frame))
        T = T_kin.copy()
        T[:3, 3] -= self.offset
        travel = distance(T_kin[:3, 3], self._p_kin_at_fix) if self.fix_time is not None else np.inf
        sigma = self.settings.visual_sigma + self.settings.travel_sigma * travel
        return HandEstimate(freeze(T), T_kin, self.offset, self.fix_time, travel, sigma, seen_now)
