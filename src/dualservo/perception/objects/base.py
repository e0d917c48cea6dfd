"""What object localization returns, and the small least-squares fit it shares.

Objects stand on a level table, so a pose has four parameters: position
(x, y, z) of the base centre and yaw about the table normal, which is the
world's z axis (the controller's world W is level with the floor).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np

from dualservo.geometry import planar_pose
from dualservo.perception.camera import PinholeCamera, StereoPair
from dualservo.perception.regions import Extent
from dualservo.perception.segmentation import Blob, Segmentation
from dualservo.perception.settings import PerceptionSettings
from dualservo.robot.profile import Side


@dataclass(frozen=True, slots=True)
class ObjectObservation:
    """One object as seen in one stereo frame.

    ``T_world_object`` is None when what was seen does not fix the pose (for
    example one wok handle without a prior); ``parts`` still holds the 3D
    positions of the parts that were seen.
    """

    name: str
    T_world_object: np.ndarray | None  # (4, 4) frame O in W
    parts: dict[str, np.ndarray] = field(default_factory=dict)  # part -> (3,) position in W [m]
    images: frozenset[Side] = frozenset()  # images that contributed
    residual_px: float = 0.0  # RMS of the fit
    quality: float = 0.0  # 0 (barely) .. 1 (both images, tight fit)

    @property
    def complete(self) -> bool:
        return self.T_world_object is not None


@dataclass(frozen=True, slots=True)
class HeldView:
    """A held object seen against where its hand holds it (beyond the paper: a slip is seen).

    Fingers hide part of a held object, and it need not stand upright, so it is not fitted as an object on the
    table is. Instead its silhouette at the pose its hand predicts (eq. 6) is drawn in each image, and the
    colour blob must lie inside it: what sticks out is where the object is and the hand says it is not.
    """

    name: str
    capture_time: float  # [s]
    outside_m: float  # [m] how far the blob reaches beyond the predicted silhouette (robust largest), at the
    # object's depth; 0 when it lies wholly inside
    images: frozenset[Side]  # the images that saw it


def pose_from_parameters(p: np.ndarray) -> np.ndarray:
    """(4, 4) pose from the fit's parameters (x, y, z [m], yaw [rad]): upright on a level table."""
    return planar_pose(p[0], p[1], p[3], p[2])


def least_squares(residuals: Callable[[np.ndarray], np.ndarray], x0: np.ndarray, steps: np.ndarray,
                  iterations: int = 12, damping: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """Levenberg-Marquardt with Broyden-updated Jacobians; returns (x, residuals at x).

    A fit here has 3-4 unknowns and a dozen residuals and starts close to its
    answer, so one forward-difference Jacobian, kept current by Broyden's rank-one
    updates, costs a fraction of re-differencing every iteration (or of scipy's
    general solver's overhead). The Jacobian is re-differenced when a step fails.
    """
    x = np.array(x0, dtype=float)
    r = residuals(x)
    cost = float(r @ r)

    def jacobian(x: np.ndarray, r: np.ndarray) -> np.ndarray:
        J = np.empty((r.size, x.size))
        for k in range(x.size):
            dx = np.zeros_like(x)
            dx[k] = steps[k]
            J[:, k] = (residuals(x + dx) - r) / steps[k]
        return J

    J = jacobian(x, r)
    lam = damping
    for _ in range(iterations):
        H = J.T @ J
        delta = np.linalg.solve(H + lam * np.diag(np.diag(H) + 1e-12), -(J.T @ r))
        r_new = residuals(x + delta)
        cost_new = float(r_new @ r_new)
        if cost_new < cost:
            J += np.outer(r_new - r - J @ delta, delta) / float(delta @ delta)
            x, r, cost = x + delta, r_new, cost_new
            lam = max(lam / 3, 1e-8)
            if np.all(np.abs(delta) < steps * 0.1):
                break
        else:
            lam *= 10
            J = jacobian(x, r)
    return x, r


def region_features(area: float, cx: float, cy: float, mu20: float, mu11: float, mu02: float) -> np.ndarray:
    """(5,) smooth features of a region [px]: centroid, sqrt(area), and the shape of its spread.

    ``mu`` are central second moments divided by the area [px^2].
    """
    spread = np.sqrt(max(mu20 + mu02, 1e-9))
    return np.array([cx, cy, np.sqrt(area), (mu20 - mu02) / spread, 2 * mu11 / spread])


def blob_features(blob: Blob) -> np.ndarray:
    c = blob.covariance
    return region_features(blob.area, blob.centroid[0], blob.centroid[1], c[0, 0], c[0, 1], c[1, 1])


def silhouette_features(camera: PinholeCamera, points_world: np.ndarray) -> np.ndarray:
    """Features of the convex silhouette of a convex body given by ``points_world`` (N, 3)."""
    hull = cv2.convexHull(camera.project(points_world).astype(np.float32))
    m = cv2.moments(hull)
    area = max(m["m00"], 1e-9)
    return region_features(area, m["m10"] / area, m["m01"] / area, m["mu20"] / area, m["mu11"] / area,
                           m["mu02"] / area)


class ObjectLocalizer(ABC):
    """Finds one object in a stereo frame."""

    name: str

    def __init__(self, settings: PerceptionSettings) -> None:
        self.settings = settings
        # [px] of the last localize call: the residual of a whole (unoccluded) view's fit rejected for its
        # residual alone, else None.
        # Whole views that fit no better than this, frame after frame, mean the eyes disagree (see Perception).
        self.rejected_fit_px: float | None = None

    def fit_accepted(self, rms: float) -> bool:
        """A fit within the residual limit (widened by the head's expected stereo error); a rejected one is kept."""
        if rms > self.settings.fit_limit_px:
            self.rejected_fit_px = rms
            return False
        return True

    def extent(self) -> Extent | None:
        """Its colour and the model points its image spans (for search boxes); None: search the whole image."""
        return None

    def held_view(self, segmentations: dict[Side, Segmentation | None], stereo: StereoPair,
                  T_world_object: np.ndarray, capture_time: float) -> HeldView | None:
        """The object as seen against the pose its hand predicts; None: not seen, or this object cannot say."""
        return None

    @abstractmethod
    def localize(self, segmentations: dict[Side, Segmentation | None], stereo: StereoPair,
                 prior: np.ndarray | None = None) -> ObjectObservation | None:
        """The observation, or None when the object is not seen in any usable image."""


def quality(images: int, residual_px: float, stereo_error_px: float = 0.0) -> float:
    """Both images and a sub-pixel fit give 1; one image or a loose fit less (looser for a head whose eyes
    are expected to disagree by ``stereo_error_px``)."""
    return float(images / 2 * np.exp(-residual_px / (1.0 + stereo_error_px)))
