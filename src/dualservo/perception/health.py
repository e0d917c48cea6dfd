"""Do the two eyes agree? A tally over a run's frames, and what to tell the user when they do not.

An uncalibrated head shows itself in two ways: a marker seen by both eyes whose
pairing fails only the epipolar check, and an object seen whole by both eyes
whose fit leaves a residual of pixels, where a calibrated head leaves a fraction
of one. Either, frame after frame, means the eyes' poses are off.
"""

from __future__ import annotations

import statistics

from dualservo.perception.perceiver import Percept
from dualservo.perception.settings import PerceptionSettings


class StereoHealth:
    def __init__(self, settings: PerceptionSettings) -> None:
        self.settings = settings
        self.frames = 0
        self.marker_mismatch = 0  # frames with a ball in both images that failed only the epipolar check
        self.located = 0  # frames in which some object was located
        self.rejected: list[float] = []  # per frame with one: the smallest residual of a rejected whole-view fit [px]

    def add(self, percept: Percept) -> None:
        self.frames += 1
        self.marker_mismatch += percept.unmatched_epipolar_px is not None
        self.located += any(o.T_world_object is not None for o in percept.objects.values())
        if percept.rejected_fits:
            self.rejected.append(min(percept.rejected_fits.values()))

    def hint(self) -> str | None:
        """Why things were not found, if the eyes disagree; None if they seem to agree."""
        s = self.settings
        found = []
        if self.marker_mismatch > 0.5 * max(self.frames, 1):
            found.append(f"in {self.marker_mismatch} of {self.frames} frames a marker failed only the epipolar "
                         f"check ({s.epipolar_limit_px:.1f} px allowed)")
        if len(self.rejected) >= 5 and len(self.rejected) > self.located:
            found.append(f"in {len(self.rejected)} frames an object seen by both eyes fitted them only to "
                         f"{statistics.median(self.rejected):.1f} px ({s.fit_limit_px:.1f} px allowed; it was located "
                         f"in {self.located})")
        if not found:
            return None
        if s.calibration:  # seen after calibrating too (large gap): a calibration that is off, or a lasting occlusion
            return "; ".join(found) + (f": the eyes' poses may be off although the head was calibrated "
                                       f"({s.calibration}; calibrate it again), or something keeps hiding part of "
                                       "the object")
        return ("; ".join(found) + ": the two eyes disagree, so the head needs calibrating (`dualservo calibrate "
                "head`, or `run --calibrate`); perception.stereo_error_px widens the stereo checks for an "
                "uncalibrated head")
