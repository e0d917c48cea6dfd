"""Settings of the servo controllers: gains, limits, thresholds (paper III, IV-D, IV-E)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class ArmServoSettings:
    """The per-arm PBVS law of eq. (5) and what bounds it."""

    gain: float = 2.0  # [1/s] k of eq. (5) near the target
    max_speed: float = 0.12  # [m/s] Cartesian speed of the TCP
    max_angular_speed: float = 0.6  # [rad/s]
    damping: float = 0.02  # [m] least-squares damping far from singularities
    singular_damping: float = 0.08  # [m] damping reached at a singularity
    singular_threshold: float = 0.04  # smallest singular value [m/rad] below which damping grows
    limit_margin_deg: float = 1.0  # joints stay this far inside their limits
    limit_horizon_s: float = 0.15  # a joint slows down so it would reach its margin in this time

    def __post_init__(self) -> None:
        for name in ("gain", "max_speed", "max_angular_speed", "damping", "singular_damping",
                     "singular_threshold", "limit_horizon_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")
        if self.limit_margin_deg < 0:
            raise ValueError("limit_margin_deg must not be negative")


@dataclass(frozen=True, slots=True)
class ForceSettings:
    """Force safety (IV-D) and internal-force reduction in closed chains (IV-E)."""

    safety_threshold: float = 8.0  # [N] external force on a hand at which the task gives way entirely
    onset: float = 0.6  # the hand starts giving way at this fraction of the threshold
    compliance: float = 0.03  # [m/s per N] speed of giving way per newton beyond the onset
    internal_threshold: float = 6.0  # [N] internal force in a two-handed grasp beyond which hands adjust
    internal_compliance: float = 0.004  # [m/N]
    filter_s: float = 0.03  # [s] time constant of the force low-pass
    # A hand backing off from a stuck grasp (force mode "release") gives way to any contact from release_onset,
    # and its pull back fades to nothing at release_threshold: a hand caught under a handle drops free instead
    # of dragging the object along (seen on a wok lifted 1 cm by both hands and dragged 8 cm back)
    release_onset: float = 1.5  # [N]
    release_threshold: float = 4.0  # [N]

    def __post_init__(self) -> None:
        for name in ("safety_threshold", "compliance", "internal_threshold", "internal_compliance", "filter_s",
                     "release_onset"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive")
        if not 0.0 <= self.onset < 1.0:
            raise ValueError("onset must lie in [0, 1)")
        if not self.release_onset < self.release_threshold <= self.safety_threshold:
            raise ValueError("release_threshold must lie above release_onset and at most at safety_threshold")


@dataclass(frozen=True, slots=True)
class PlatformServoSettings:
    """Visual servoing of the platform (III-C)."""

    gain: float = 0.8  # [1/s]
    angular_gain: float = 1.0  # [1/s]
    position_tolerance: float = 0.01  # [m] arrived when closer than this
    yaw_tolerance_deg: float = 1.0

    def __post_init__(self) -> None:
        if min(self.gain, self.angular_gain, self.position_tolerance, self.yaw_tolerance_deg) <= 0:
            raise ValueError("platform gains and tolerances must be positive")


@dataclass(frozen=True, slots=True)
class ControlSettings:
    arm: ArmServoSettings = field(default_factory=ArmServoSettings)
    force: ForceSettings = field(default_factory=ForceSettings)
    platform: PlatformServoSettings = field(default_factory=PlatformServoSettings)
