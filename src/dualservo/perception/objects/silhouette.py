"""Convex objects on the table located by fitting their silhouette's moments in both images.

The cup (a cylinder) and the carton (a box) are convex, so their image is the
convex hull of their projected outline points. The fit moves the object
(x, y, z and, for the carton, yaw) until the moments of that hull match the
pixel moments of the colour blob in every usable image. Moments average
thousands of boundary pixels, which gives sub-pixel agreement under noise.
"""

from __future__ import annotations

import cv2
import numpy as np

from dualservo.geometry import wrap_angle, yaw
from dualservo.objects import CartonModel, CupModel
from dualservo.perception.camera import PinholeCamera, StereoPair
from dualservo.perception.objects.base import (
    HeldView,
    ObjectLocalizer,
    ObjectObservation,
    blob_features,
    least_squares,
    pose_from_parameters,
    quality,
    silhouette_features,
)
from dualservo.perception.regions import Extent
from dualservo.perception.segmentation import Blob, Segmentation
from dualservo.perception.settings import ColourClass, PerceptionSettings
from dualservo.robot.profile import SIDES, Side


def silhouette_overlap(camera: PinholeCamera, points_world: np.ndarray, blob: Blob) -> float:
    """Intersection over union of the model's silhouette and the blob (holes filled), in pixels.

    Moments can be matched by a wrong pose when part of the object is hidden;
    the silhouette's outline cannot, so this catches partial occlusion.
    """
    uv = camera.project(points_world)
    hull = cv2.convexHull(np.rint(uv * 16).astype(np.int32))  # 4 fractional bits: sub-pixel outline
    outline = np.rint(blob.contour).astype(np.int32)  # whole pixels (an undistorted outline is not)
    x0, y0, w, h = cv2.boundingRect(np.vstack([np.floor(uv).astype(np.int32), outline]))
    w, h = w + 2, h + 2
    predicted = np.zeros((h, w), np.uint8)
    observed = np.zeros((h, w), np.uint8)
    cv2.fillConvexPoly(predicted, hull - (x0 * 16, y0 * 16), 1, lineType=cv2.LINE_8, shift=4)
    cv2.drawContours(observed, [outline.reshape(-1, 1, 2) - (x0, y0)], -1, 1, thickness=cv2.FILLED)
    union = cv2.countNonZero(predicted | observed)
    return cv2.countNonZero(predicted & observed) / max(union, 1)


class SilhouetteLocalizer(ObjectLocalizer):
    """Base of the convex objects: one colour, one blob per image, a moment fit."""

    colour: ColourClass
    outline_O: np.ndarray  # (N, 3) outline points in the object frame [m]
    centre_height: float  # [m] height of the outline's centre above the base
    fit_yaw: bool
    yaw_period: float = 2 * np.pi  # [rad] symmetry of the shape about z

    def extent(self) -> Extent:
        return Extent(self.colour, self.outline_O)

    def _blob(self, segmentation: Segmentation | None) -> Blob | None:
        if segmentation is None:
            return None
        blobs = segmentation.blobs(self.colour, self.settings.min_blob_area_px * 10)
        if not blobs or blobs[0].touches_border:
            return None
        return blobs[0]

    def localize(self, segmentations: dict[Side, Segmentation | None], stereo: StereoPair,
                 prior: np.ndarray | None = None) -> ObjectObservation | None:
        blobs = {side: self._blob(segmentations[side]) for side in SIDES}
        seen = [side for side in SIDES if blobs[side] is not None]
        if not seen:
            return None
        x0 = self._initial(blobs, stereo, prior)
        if x0 is None:
            return None
        n_features = 5  # centroid, size and shape: an occluded blob cannot match them all
        observed = {side: blob_features(blobs[side])[:n_features] for side in seen}  # type: ignore[arg-type]

        def residuals(p: np.ndarray) -> np.ndarray:
            points = self._outline_world(p)
            return np.concatenate([silhouette_features(stereo.camera(side), points)[:n_features] - observed[side]
                                   for side in seen])

        steps = np.array([1e-4, 1e-4, 1e-4, 1e-3])[: x0.size]
        x, r = least_squares(residuals, x0, steps)
        rms = float(np.sqrt(np.mean(r**2)))
        points = self._outline_world(x)
        overlap = min(silhouette_overlap(stereo.camera(side), points, blobs[side]) for side in seen)  # type: ignore[arg-type]
        if overlap < self.settings.min_silhouette_overlap:
            return None  # the blob is not the whole object: something hides part of it
        if not self.fit_accepted(rms):  # after the occlusion check: only a whole view's residual tells of the eyes
            return None
        parameters = np.r_[x, 0.0] if x.size == 3 else x
        if self.fit_yaw:
            parameters[3] = wrap_angle(parameters[3], self.yaw_period)
        T = pose_from_parameters(parameters)
        return ObjectObservation(self.name, T, {"body": T[:3, 3] + T[:3, 2] * self.centre_height},
                                 frozenset(seen), rms, quality(len(seen), rms, self.settings.stereo_error_px))

    HELD_POINTS = 120  # blob outline points checked against the predicted silhouette, at most
    HELD_QUANTILE = 0.9  # of their distances outside it: a few noisy edge pixels do not count

    def held_view(self, segmentations: dict[Side, Segmentation | None], stereo: StereoPair,
                  T_world_object: np.ndarray, capture_time: float) -> HeldView | None:
        """How far the object's blob reaches beyond its silhouette at the held pose, in each image; the larger.

        The fingers and whatever else is in front only take pixels away from the blob, which keeps it inside
        the silhouette; an object that slipped in the hand sticks out of it. The distance in pixels is taken to
        metres at the object's depth.
        """
        T = np.asarray(T_world_object)
        points = self.outline_O @ T[:3, :3].T + T[:3, 3]
        worst, seen = 0.0, []
        for side in SIDES:
            blob = self._blob(segmentations[side])
            if blob is None:
                continue
            camera = stereo.camera(side)
            hull = cv2.convexHull(camera.project(points).astype(np.float32))
            outline = blob.contour[:: max(1, len(blob.contour) // self.HELD_POINTS)]
            inside = np.array([cv2.pointPolygonTest(hull, (float(u), float(v)), True) for u, v in outline])
            outside_px = float(np.quantile(np.maximum(-inside, 0.0), self.HELD_QUANTILE))
            depth = float(camera.to_camera(T[:3, 3] + T[:3, 2] * self.centre_height)[0, 2])
            if depth <= 0:
                continue
            worst = max(worst, outside_px * depth / float(camera.K[0, 0]))
            seen.append(side)
        if not seen:
            return None
        return HeldView(self.name, capture_time, worst, frozenset(seen))

    def _outline_world(self, p: np.ndarray) -> np.ndarray:
        T = pose_from_parameters(np.r_[p, 0.0] if p.size == 3 else p)
        return self.outline_O @ T[:3, :3].T + T[:3, 3]

    def _initial(self, blobs: dict[Side, Blob | None], stereo: StereoPair,
                 prior: np.ndarray | None) -> np.ndarray | None:
        """Start from the triangulated blob centroids; with one image, from its ray and apparent size."""
        heading = yaw(prior) if prior is not None else 0.0
        left, right = blobs["left"], blobs["right"]
        if left is not None and right is not None:
            centre = stereo.triangulate(left.centroid, right.centroid)[0]
            depths = [stereo.camera(s).to_camera(centre)[0, 2] for s in SIDES]
            if min(depths) <= 0 or max(depths) > self.settings.max_range_m:
                return None
        else:
            side: Side = "left" if left is not None else "right"
            blob = left if left is not None else right
            assert blob is not None
            centre = self._from_one_view(stereo.camera(side), blob, heading)
            if centre is None:
                return None
        base = centre - np.array([0.0, 0.0, self.centre_height])
        return np.r_[base, heading] if self.fit_yaw else base

    def _from_one_view(self, camera: PinholeCamera, blob: Blob, heading: float) -> np.ndarray | None:
        """The centre on the blob's viewing ray, at the depth where the model shows the blob's size."""
        ray = np.linalg.solve(camera.K, np.r_[blob.centroid, 1.0])  # camera coordinates at depth 1
        R, t = camera.T_world_camera[:3, :3], camera.T_world_camera[:3, 3]
        depth = 1.0
        for _ in range(3):  # the apparent area falls with the square of the depth
            centre = R @ (ray * depth) + t
            p = np.r_[centre - np.array([0.0, 0.0, self.centre_height]), heading]
            area = silhouette_features(camera, self._outline_world(p if self.fit_yaw else p[:3]))[2] ** 2
            depth *= np.sqrt(area / blob.area)
            if not 0 < depth < self.settings.max_range_m:
                return None
        return R @ (ray * depth) + t


class CupLocalizer(SilhouetteLocalizer):
    """Cup: position of the base centre; upright by assumption (it stands on the table)."""

    name = "cup"
    fit_yaw = False

    def __init__(self, settings: PerceptionSettings, model: CupModel, segments: int = 24) -> None:
        super().__init__(settings)
        self.colour = settings.cup
        phi = 2 * np.pi * np.arange(segments) / segments
        # Polygon vertices outside the circle by the right amount keep the hull's area equal to the disc's.
        r = model.radius * np.sqrt((2 * np.pi / segments) / np.sin(2 * np.pi / segments))
        ring = np.c_[r * np.cos(phi), r * np.sin(phi)]
        self.outline_O = np.vstack([np.c_[ring, np.zeros(segments)], np.c_[ring, np.full(segments, model.height)]])
        self.centre_height = model.height / 2


class CartonLocalizer(SilhouetteLocalizer):
    """Carton: position of the base centre and yaw (a square base: yaw modulo 90 degrees)."""

    name = "carton"
    fit_yaw = True
    yaw_period = np.pi / 2

    def __init__(self, settings: PerceptionSettings, model: CartonModel) -> None:
        super().__init__(settings)
        self.colour = settings.carton
        h = model.width / 2
        corners = np.array([[x, y] for x in (-h, h) for y in (-h, h)])
        box = np.vstack([np.c_[corners, np.zeros(4)], np.c_[corners, np.full(4, model.body_height)]])
        ridge = np.array([[-h, 0.0, model.height], [h, 0.0, model.height]])
        self.outline_O = np.vstack([box, ridge])
        self.centre_height = model.height / 2
