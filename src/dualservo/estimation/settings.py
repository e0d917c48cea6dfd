"""Settings of state estimation: allocation, uncertainty growth, object tracking."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class EstimationSettings:
    allocation_radius: float = 0.05  # [m] a marker farther than this from every hand's estimate is rejected
    # [m] the same for a hand never seen yet, predicted by its kinematics alone (a large reality gap puts its marker
    # farther); 0: allocation_radius (evaluations before 2026-12-14). A hand that travels unseen has its radius grow
    # with its uncertainty (sigma, below) from allocation_radius up to this
    first_fix_radius: float = 0.10
    average_radius: float = 0.003  # [m] fixes taken within this of each other are averaged
    average_fixes: int = 10  # at most this many
    visual_sigma: float = 0.002  # [m] uncertainty of a fresh visual hand estimate
    travel_sigma: float = 0.06  # [m per m] growth of the hand uncertainty with kinematic travel since the fix
    object_window_s: float = 1.0  # [s] observations kept for an object's velocity
    object_min_quality: float = 0.3  # observations of lower quality do not update a track
    max_prediction_s: float = 2.0  # [s] beyond this age a track is stale and stops extrapolating
    velocity_deadband: float = 0.015  # [m/s] slower than this an object is taken to stand still
    velocity_min_observations: int = 6  # fewer observations in the window give no velocity
    velocity_min_span_s: float = 0.3  # [s] nor do observations over a shorter stretch than this
    outlier_distance: float = 0.04  # [m] an observation this far from the prediction is an outlier
    outlier_yaw_deg: float = 15.0
    outlier_run: int = 15  # this many agreeing outliers in a row restart the track
    # [m] a free hand this near one of an object's parts (every part its track has seen, or its position) may hide
    # them: a view then fits well and wrongly (a jaw over a wok handle's tip moved PR2's wok 18 mm), so it does not
    # move the track; a view far off still counts as a contradiction (it may have been pushed). 0: off
    occlusion_radius: float = 0.08
    # the orientation from vision (perception.hand_orientation = "vision", estimation/hand.py): a pose marker
    # farther than this from where the marker just seen and the hand's orientation estimate put it is not the hand's
    pose_marker_radius: float = 0.02  # [m]
    pose_fit_rms: float = 0.002  # [m] the balls fitted as a rigid body with a larger RMS residual give no orientation
    # [s] a frame's capture configuration is a line fitted to the encoder readings within this of its capture
    # (estimation/readings.py); 0, the default: the one reading the frame carries. 0.05 cuts a still frame's marker
    # error by half, but where the head slows at the end of a gaze shift the line misses the knee (one frame's
    # marker 12 mm off), and in the closed loop it gave nothing measurable (README, Estimation)
    capture_window_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("allocation_radius", "visual_sigma", "object_window_s", "max_prediction_s", "pose_marker_radius",
                     "pose_fit_rms"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")
        if self.velocity_min_observations < 3 or self.velocity_min_span_s <= 0:
            raise ValueError("velocity_min_observations must be at least 3 and velocity_min_span_s positive")
        if self.first_fix_radius < 0 or self.occlusion_radius < 0:
            raise ValueError("first_fix_radius and occlusion_radius must not be negative")
        if self.capture_window_s < 0:
            raise ValueError("capture_window_s must not be negative")
        if self.average_radius < 0 or self.average_fixes < 1:
            raise ValueError("average_radius must not be negative and average_fixes at least 1")
        if self.travel_sigma < 0 or self.velocity_deadband < 0 or not 0 <= self.object_min_quality <= 1:
            raise ValueError("travel_sigma and velocity_deadband must not be negative; quality lies in [0, 1]")
