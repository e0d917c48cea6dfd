"""Hand markers: red balls on the wrists, found in both images and triangulated (paper II, IV-B); with the
hands' orientation from vision, their cyan and magenta balls the same way, each labelled with its colour.

Detection returns every 3D candidate that passes the checks; assigning
candidates to hands is estimation's business (marker allocation, IV-B).

Checks, in order: colour blob of disc-like shape in each image; stereo
correspondence by epipolar distance (the eyes may be verged, so correspondence
uses the fundamental matrix, not rows); triangulation in front of both
cameras and within range; reprojection error; and the apparent radius in each
image against the one a ball of the known size has at that depth, which
rejects partly hidden balls whose centroids are off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualservo.perception.camera import StereoPair
from dualservo.perception.segmentation import Blob, Segmentation
from dualservo.perception.settings import ColourClass, PerceptionSettings
from dualservo.robot.profile import Side


@dataclass(frozen=True, slots=True)
class MarkerCandidate:
    """One ball seen in both images."""

    position: np.ndarray  # (3,) centre in the world W [m]
    pixels: dict[Side, np.ndarray]  # (2,) image centroids [px]
    radius_px: dict[Side, float]
    reprojection_px: float
    epipolar_px: float
    colour: int = 0  # 0: the wrist marker's colour; k: the k-th pose marker's (perception.pose_markers)


def expected_radius_px(focal: float, radius: float, depth: float) -> float:
    """Apparent radius [px] of a ball of ``radius`` whose centre is ``depth`` in front of a camera."""
    return focal * radius / np.sqrt(max(depth**2 - radius**2, 1e-12))


class MarkerDetector:
    def __init__(self, settings: PerceptionSettings, marker_radius: float) -> None:
        self.settings = settings
        self.marker_radius = marker_radius
        # Of the last frame: the epipolar distance [px] of the best pairing open to a ball seen in both images
        # that matched nothing, if the epipolar check was what failed it (None otherwise). Consistently a few
        # pixels above the tolerance, it says the eyes' model is off: calibrate the head.
        self.unmatched_epipolar_px: float | None = None

    def colours(self) -> tuple[ColourClass, ...]:
        """The marker colours looked for: the wrist marker's, then the pose markers' if the hands' orientation
        comes from vision."""
        s = self.settings
        return (s.marker, *s.pose_markers) if s.orientation_from_vision else (s.marker,)

    def blobs(self, segmentation: Segmentation, colour: ColourClass | None = None) -> list[Blob]:
        s = self.settings
        return [b for b in segmentation.blobs(colour or s.marker, s.min_blob_area_px)
                if b.circularity >= s.min_marker_circularity and not b.touches_border]

    def detect_all(self, left: Segmentation, right: Segmentation, stereo: StereoPair) -> list[MarkerCandidate]:
        """Balls of every marker colour looked for (:meth:`colours`), each labelled with its colour's index."""
        found = self.detect(left, right, stereo)
        mismatch = self.unmatched_epipolar_px  # the diagnosis is the wrist marker's
        for k, colour in enumerate(self.colours()[1:], start=1):
            found += self.detect(left, right, stereo, colour, k)
        self.unmatched_epipolar_px = mismatch
        return found

    def detect(self, left: Segmentation, right: Segmentation, stereo: StereoPair, colour: ColourClass | None = None,
               label: int = 0) -> list[MarkerCandidate]:
        s = self.settings
        self.unmatched_epipolar_px = None
        blobs_left, blobs_right = self.blobs(left, colour), self.blobs(right, colour)
        if not blobs_left or not blobs_right:
            return []
        pairs = []
        nearest = np.full(len(blobs_left), np.inf)  # smallest epipolar distance of each left ball
        epipolar_limit, reprojection_limit = s.epipolar_limit_px, s.max_reprojection_px + s.stereo_error_px
        for i, bl in enumerate(blobs_left):
            for j, br in enumerate(blobs_right):
                epipolar = float(stereo.epipolar_distance(bl.centroid, br.centroid)[0])
                nearest[i] = min(nearest[i], epipolar)
                if epipolar > epipolar_limit:
                    continue
                point = stereo.triangulate(bl.centroid, br.centroid)[0]
                depths = [stereo.left.to_camera(point)[0, 2], stereo.right.to_camera(point)[0, 2]]
                if min(depths) <= self.marker_radius * 2 or max(depths) > s.max_range_m:
                    continue
                reprojection = float(stereo.reprojection_error(point, bl.centroid, br.centroid)[0])
                if reprojection > reprojection_limit:
                    continue
                sizes_ok = all(
                    abs(blob.radius / expected_radius_px(camera.K[0, 0], self.marker_radius, depth) - 1.0)
                    <= s.marker_size_tolerance
                    for blob, camera, depth in ((bl, stereo.left, depths[0]), (br, stereo.right, depths[1]))
                )
                if sizes_ok:
                    pairs.append((epipolar + reprojection, i, j, point, epipolar, reprojection))
        candidates, used_left, used_right = [], set(), set()
        for _, i, j, point, epipolar, reprojection in sorted(pairs, key=lambda p: p[0]):
            if i in used_left or j in used_right:
                continue
            used_left.add(i)
            used_right.add(j)
            bl, br = blobs_left[i], blobs_right[j]
            candidates.append(MarkerCandidate(point, {"left": bl.centroid, "right": br.centroid},
                                              {"left": bl.radius, "right": br.radius}, reprojection, epipolar,
                                              label))
        unmatched = [nearest[i] for i in range(len(blobs_left))
                     if i not in used_left and nearest[i] > epipolar_limit]
        if unmatched:
            self.unmatched_epipolar_px = float(min(unmatched))
        return candidates
