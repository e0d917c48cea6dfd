"""Settings of active gaze (paper IV-A, IV-D1)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class SearchArea:
    """Where to look for a target that is not in view: a grid of fixation points in W."""

    x: tuple[float, float] = (0.45, 1.0)  # [m] in front of the robot
    y: tuple[float, float] = (-0.5, 0.5)  # [m]
    z: float = 0.95  # [m] height of the search plane
    columns: int = 4
    rows: int = 2

    def __post_init__(self) -> None:
        if self.x[0] > self.x[1] or self.y[0] > self.y[1] or self.columns < 1 or self.rows < 1:
            raise ValueError("search area needs x and y ranges low to high and at least one row and column")


@dataclass(frozen=True, slots=True)
class GazeSettings:
    gain: float = 12.0  # [1/s] of the joint-space P law towards the fixation configuration
    update_speed_limit: float = 0.1  # [rad/s] no visual update while the gaze turns faster (IV-A)
    settle_s: float = 0.05  # [s] the gaze must have been slow this long before a capture counts
    eye_margin_deg: float = 3.0  # eyes closer than this to a limit call for the neck
    fit_margin_px: float = 40.0  # two areas "fit one view" if all their points are this far inside
    dwell_s: float = 0.4  # [s] time to look at an area once arrived, before alternating
    # [s] the longest the gaze stays on one hand's area when it cannot arrive there (the area moves faster than
    # the head may track it and still see, update_speed_limit); 0: until it arrives and dwells, however long
    area_timeout_s: float = 1.5
    arrive_tolerance_deg: float = 0.5  # the gaze has arrived when every gaze joint is this close
    refixate_distance: float = 0.015  # [m] the fixation IK is solved again once the point or platform moves this far
    refixate_yaw_deg: float = 0.5  # ... or the platform turns this far
    # the fixation IK's image Jacobian: "analytic" (ViSP's point feature; about 10x faster) or "numeric" (finite
    # differences, as in evaluations before 2026-12-14; the two agree to 1e-6 rad)
    ik_jacobian: str = "analytic"
    search: SearchArea = field(default_factory=SearchArea)

    def __post_init__(self) -> None:
        for name in ("gain", "update_speed_limit", "dwell_s", "arrive_tolerance_deg", "refixate_distance",
                     "refixate_yaw_deg"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")
        if self.ik_jacobian not in ("analytic", "numeric"):
            raise ValueError(f"ik_jacobian must be 'analytic' or 'numeric', not {self.ik_jacobian!r}")
        if self.settle_s < 0 or self.eye_margin_deg < 0 or self.fit_margin_px < 0 or self.area_timeout_s < 0:
            raise ValueError("settle_s, eye_margin_deg, fit_margin_px and area_timeout_s must not be negative")
