"""Settings of perception: colour classes of the tracked parts and acceptance thresholds."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class ColourClass:
    """Pixels of one colour in HSV (OpenCV scales: hue 0..180, saturation and value 0..255)."""

    hue: tuple[tuple[int, int], ...]  # one or more inclusive hue ranges (red wraps round 0)
    min_saturation: int = 110
    min_value: int = 50
    max_saturation: int = 255
    max_value: int = 255

    def __post_init__(self) -> None:
        if not self.hue or any(not 0 <= lo <= hi <= 180 for lo, hi in self.hue):
            raise ValueError("hue ranges must satisfy 0 <= lo <= hi <= 180")
        saturation_ok = 0 <= self.min_saturation <= self.max_saturation <= 255
        if not saturation_ok or not 0 <= self.min_value <= self.max_value <= 255:
            raise ValueError("saturation and value bounds must satisfy 0 <= min <= max <= 255")


def _red() -> ColourClass:
    return ColourClass(hue=((0, 7), (173, 180)))


def _green() -> ColourClass:
    return ColourClass(hue=((45, 80),))


def _blue() -> ColourClass:
    return ColourClass(hue=((100, 128),))


def _counter() -> ColourClass:
    return ColourClass(hue=((8, 30),), min_saturation=22, max_saturation=90, min_value=110)


def _orange() -> ColourClass:
    return ColourClass(hue=((9, 24),), min_saturation=150)


def _cyan() -> ColourClass:
    return ColourClass(hue=((82, 97),))


def _magenta() -> ColourClass:
    return ColourClass(hue=((140, 162),))


def _pose_markers() -> tuple[ColourClass, ...]:
    return (_cyan(), _magenta())


PERCEPTION_WORKERS = ("process", "inline")  # where frames are perceived (perception/pipeline.py)
# where a hand's orientation comes from: as the robot's profile says (its hand_orientation), its kinematics (the
# paper, III-B), or also its balls seen in the images
HAND_ORIENTATIONS = ("robot", "kinematics", "vision")


@dataclass(frozen=True, slots=True)
class PerceptionSettings:
    """What the tracked parts look like, and how strict the checks are."""

    marker: ColourClass = field(default_factory=_red)
    wok_handle: ColourClass = field(default_factory=_green)
    cup: ColourClass = field(default_factory=_blue)
    carton: ColourClass = field(default_factory=_orange)
    counter: ColourClass = field(default_factory=_counter)  # the work top, for its front edge
    # the colours of the balls of a hand's pose_marker_frames (robot profile), in that order
    pose_markers: tuple[ColourClass, ...] = field(default_factory=_pose_markers)
    # "vision": the pose markers are found too and the hands' orientations fused with what they show
    # (estimation/hand.py); "kinematics": the red marker only, the orientation from forward kinematics (the paper);
    # "robot": as the robot's profile says (ARMAR-III kinematics, PR2 vision)
    hand_orientation: str = "robot"
    min_blob_area_px: int = 12  # smaller blobs are noise
    min_marker_circularity: float = 0.65  # 4 pi area / perimeter^2 (1 for a disc)
    epipolar_tolerance_px: float = 3.0  # stereo correspondence of markers
    max_reprojection_px: float = 1.5  # triangulated point against both images
    marker_size_tolerance: float = 0.3  # relative: apparent radius against the one expected at that depth
    max_range_m: float = 2.5  # nothing farther is believed
    max_fit_residual_px: float = 0.5  # object fits with a larger RMS residual are rejected (occlusion)
    min_silhouette_overlap: float = 0.96  # fitted silhouette against blob, intersection over union
    handle_length_tolerance: float = 0.12  # relative: a handle blob shorter or longer than the model is hidden
    calibration: str = ""  # head-eye calibration file; empty: the nominal head-eye model
    # [px] how far the head's two eyes are expected to disagree: 0 for a calibrated (or perfect) head. Every stereo
    # check (epipolar distance, reprojection, object fit residual) is widened by it, so that an uncalibrated head
    # still finds things, less precisely; `dualservo calibrate head` is the better cure.
    stereo_error_px: float = 0.0
    # search each colour only in boxes around the predicted markers and objects while every object was seen within
    # focus_fresh_s (perception/regions.py); off: the whole of every image (evaluations before 2026-12-14)
    focus: bool = True
    focus_fresh_s: float = 0.5  # [s]
    focus_margin_m: float = 0.03  # [m] around an object's predicted model points, beyond its track's uncertainty
    # control ticks from a frame's delivery to the use of its percept: perception's own latency, as on a robot whose
    # vision runs beside its control loop (perception/pipeline.py); 0: used in the delivering tick (evaluations
    # before 2026-12-14). The worker perceives in a process of its own meanwhile ("process") or at once in the
    # delivering tick ("inline"): the same run, at a different speed.
    delay_ticks: int = 4
    worker: str = "process"
    # [s] of wall time the perceiving process has to give a percept when it is due; past that, or once the process
    # died, the safety monitor stops the robot (it answers in milliseconds: a process that does not is hung)
    reply_timeout_s: float = 1.0

    def __post_init__(self) -> None:
        if self.hand_orientation not in HAND_ORIENTATIONS:
            raise ValueError(f"hand_orientation must be 'robot', 'kinematics' or 'vision', got "
                             f"{self.hand_orientation!r}")
        if self.worker not in PERCEPTION_WORKERS:
            raise ValueError(f"worker must be 'process' or 'inline', got {self.worker!r}")
        if not isinstance(self.delay_ticks, int) or self.delay_ticks < 0:
            raise ValueError(f"delay_ticks must be a whole number of ticks, at least 0, got {self.delay_ticks!r}")
        if self.min_blob_area_px < 1:
            raise ValueError("min_blob_area_px must be at least 1")
        positive = ("epipolar_tolerance_px", "max_reprojection_px", "marker_size_tolerance", "max_range_m",
                    "max_fit_residual_px", "focus_fresh_s", "focus_margin_m", "reply_timeout_s")
        for name in positive:
            if not getattr(self, name) > 0:  # NaN too
                raise ValueError(f"{name} must be positive")
        if not 0.0 <= self.stereo_error_px < 50.0:
            raise ValueError("stereo_error_px must be in [0, 50) px")

    @property
    def orientation_from_vision(self) -> bool:
        return self.hand_orientation == "vision"

    def for_robot(self, orientation: str) -> PerceptionSettings:
        """These settings with ``hand_orientation = "robot"`` resolved to the profile's ``orientation``."""
        if self.hand_orientation != "robot":
            return self
        return dataclasses.replace(self, hand_orientation=orientation)

    @property
    def epipolar_limit_px(self) -> float:
        """A marker pair's epipolar distance allowed, widened by the head's expected stereo error."""
        return self.epipolar_tolerance_px + self.stereo_error_px

    @property
    def fit_limit_px(self) -> float:
        """An object fit's RMS residual allowed, widened by the head's expected stereo error."""
        return self.max_fit_residual_px + self.stereo_error_px
