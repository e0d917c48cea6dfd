"""Settings of the tasks: switching thresholds and timing (paper IV-D, IV-E)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class GraspSettings:
    init_view_s: float = 0.8  # [s] looking at the whole object before servoing (IV-D1)
    init_wait_s: float = 4.0  # [s] longer than init_view_s without seeing the objects: give up
    object_fresh_s: float = 0.3  # [s] the objects must have been seen this recently to start
    pre_tolerance: float = 0.012  # [m] pre-pose reached
    pre_rotation_deg: float = 4.0
    grasp_tolerance: float = 0.0025  # [m] grasp pose reached: close the fingers
    grasp_rotation_deg: float = 3.0
    fresh_fix_travel: float = 0.01  # [m] the last visual fix must be this recent (kinematic travel) to close
    close_s: float = 1.0  # [s] fingers closing
    timeout_s: float = 40.0  # [s] for the whole grasp

    def __post_init__(self) -> None:
        for name in ("init_view_s", "init_wait_s", "object_fresh_s", "pre_tolerance", "grasp_tolerance", "close_s",
                     "timeout_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")


@dataclass(frozen=True, slots=True)
class LiftSettings:
    height: float = 0.10  # [m] raise the virtual object frame by this much (IV-E)
    duration_s: float = 2.5  # [s] of the raising motion
    hold_s: float = 3.0  # [s] held up afterwards

    def __post_init__(self) -> None:
        if min(self.duration_s, self.hold_s) <= 0:
            raise ValueError("duration_s and hold_s must be positive")


@dataclass(frozen=True, slots=True)
class ApproachSettings:
    search_dwell_s: float = 0.9  # [s] looking at each search point
    timeout_s: float = 60.0  # [s]
    # square to the counter only if its normal is this close to the direction of the object
    counter_normal_tolerance_deg: float = 60.0
    fresh_s: float = 0.3  # [s] an object counts as found when seen this recently
    lost_after_frames: int = 20  # looked for in this many frames in a row while driving and not seen: search again

    def __post_init__(self) -> None:
        if min(self.search_dwell_s, self.timeout_s, self.fresh_s) <= 0 or self.lost_after_frames < 1:
            raise ValueError("search_dwell_s, timeout_s and fresh_s must be positive, lost_after_frames at least 1")


@dataclass(frozen=True, slots=True)
class TaskSettings:
    grasp: GraspSettings = field(default_factory=GraspSettings)
    lift: LiftSettings = field(default_factory=LiftSettings)
    approach: ApproachSettings = field(default_factory=ApproachSettings)
