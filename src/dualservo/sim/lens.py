"""An eye's true lens: its own focal length, principal point and radial distortion.

MuJoCo draws ideal pinhole images with square pixels and the principal point
at the image centre. A real eye differs from its data sheet: the focal length
by a percent or so, the principal point by a few pixels, and a wide-angle lens
bends straight lines (radial distortion). The simulator therefore draws each
eye image through a pinhole with the profile's focal length into a buffer a
little larger than the image, and then bends it through the true lens:

    image(u, v) = drawn(K_drawn · undistort((u, v); K, k1))

with OpenCV's distortion model (``cv2.undistortPoints``, iterated to convergence), so that a point
at normalized camera coordinates x appears where ``cv2.projectPoints`` with
the true K and (k1, 0, 0, 0, 0) puts it. The margin is the least that keeps
every source pixel inside the drawn buffer.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from dualservo.robot.profile import CameraProfile

_UNDISTORT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-12)


@dataclass(frozen=True)
class Lens:
    """One eye's true intrinsics and distortion, and how its image is drawn (see the module docstring)."""

    K: np.ndarray  # (3, 3) true intrinsics [px]
    k1: float  # true radial distortion (OpenCV's k1)
    width: int  # [px] of the image
    height: int  # [px]
    focal_drawn: float  # [px] the pinhole focal length the scene is drawn with (the profile's fy)
    margin: int = 0  # [px] the drawn buffer's extra border on every side

    @property
    def distortion(self) -> np.ndarray:
        """(5,) OpenCV distortion coefficients (k1, k2, p1, p2, k3)."""
        return np.array([self.k1, 0.0, 0.0, 0.0, 0.0])

    @property
    def drawn_size(self) -> tuple[int, int]:
        """(width, height) [px] of the buffer the pinhole image is drawn into."""
        return self.width + 2 * self.margin, self.height + 2 * self.margin

    @property
    def K_drawn(self) -> np.ndarray:
        w, h = self.drawn_size
        return np.array([[self.focal_drawn, 0.0, (w - 1) / 2], [0.0, self.focal_drawn, (h - 1) / 2], [0, 0, 1.0]])

    @property
    def fovy_deg(self) -> float:
        """MuJoCo's vertical field of view that draws the buffer with ``focal_drawn``."""
        return math.degrees(2 * math.atan(self.drawn_size[1] / 2 / self.focal_drawn))

    def sources(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) where in the drawn buffer the image's pixels ``uv`` (N, 2) look."""
        return cv2.undistortPoints(np.asarray(uv, np.float64).reshape(-1, 1, 2), self.K, self.distortion,
                                   R=None, P=self.K_drawn, criteria=_UNDISTORT).reshape(-1, 2)

    def needed_margin(self) -> int:
        """The least margin [px] that keeps the sources of the image's border inside the drawn buffer."""
        w, h = self.width, self.height
        u, v = np.arange(w, dtype=float), np.arange(h, dtype=float)
        border = np.r_[np.c_[u, np.zeros(w)], np.c_[u, np.full(w, h - 1.0)],
                       np.c_[np.zeros(h), v], np.c_[np.full(h, w - 1.0), v]]
        s = Lens(self.K, self.k1, w, h, self.focal_drawn, 0).sources(border)
        excess = max(-s[:, 0].min(), -s[:, 1].min(), s[:, 0].max() - (w - 1), s[:, 1].max() - (h - 1), 0.0)
        return int(math.ceil(excess)) + 2  # and room for bilinear interpolation

    @cached_property
    def _maps(self) -> tuple[np.ndarray, np.ndarray]:
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.height, dtype=float))
        s = self.sources(np.c_[u.ravel(), v.ravel()])
        return (s[:, 0].reshape(self.height, self.width).astype(np.float32),
                s[:, 1].reshape(self.height, self.width).astype(np.float32))

    def apply(self, drawn: np.ndarray) -> np.ndarray:
        """The image the eye sees, from the pinhole image drawn into the buffer (``drawn_size``)."""
        map_x, map_y = self._maps
        return cv2.remap(drawn, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def project(self, points_camera: np.ndarray) -> np.ndarray:
        """(N, 2) true pixels of points (N, 3) in OpenCV camera coordinates (an oracle for tests)."""
        uv, _ = cv2.projectPoints(np.asarray(points_camera, np.float64).reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                  self.K, self.distortion)
        return uv.reshape(-1, 2)


def make_lenses(cameras: dict[str, CameraProfile], focal_scale: dict[str, float],
                principal_offset: dict[str, np.ndarray], k1: dict[str, float]) -> dict[str, Lens]:
    """Each eye's lens (keyed by camera device), all drawn with one margin: the eyes share one drawing buffer."""
    lenses = {}
    for camera in cameras.values():
        d = camera.device
        K = camera.K.astype(float).copy()
        K[0, 0] *= focal_scale[d]
        K[1, 1] *= focal_scale[d]
        K[:2, 2] += principal_offset[d]
        lenses[d] = Lens(K, k1[d], camera.width, camera.height, float(camera.K[1, 1]))
    margin = max(lens.needed_margin() for lens in lenses.values())
    return {d: Lens(lens.K, lens.k1, lens.width, lens.height, lens.focal_drawn, margin) for d, lens in lenses.items()}
