"""The counter's front edge: the direction the platform lines up with (paper III-C).

The work top has a colour of its own; the lower boundary of its region in the
image is the front edge. Each eye's edge points are fitted with a robust line,
whose ends are cast onto the table plane (the height of the objects' bases);
the two eyes' directions are averaged. A horizontal line projected through the
camera centre onto any horizontal plane keeps its direction, so the height need
not be exact.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from dualservo.perception.camera import PinholeCamera, StereoPair
from dualservo.perception.segmentation import Segmentation
from dualservo.perception.settings import PerceptionSettings
from dualservo.robot.profile import SIDES, Side


@dataclass(frozen=True, slots=True)
class TableEstimate:
    """The counter the objects stand on: its front edge's direction and a point on it, in W."""

    yaw: float  # [rad] direction of the front edge
    point: np.ndarray  # (3,) [m]

    def in_front(self, point: np.ndarray, on_counter: np.ndarray) -> float:
        """[m] from the front edge's line to ``point``, in the plane: positive in front of the counter (on the
        side away from ``on_counter``, a point on the counter), negative behind the edge."""
        return float((point[:2] - self.point[:2]) @ self.towards_front(on_counter))

    def towards_front(self, on_counter: np.ndarray) -> np.ndarray:
        """(2,) the unit normal of the front edge pointing away from the counter (``on_counter`` is on it)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        normal = np.array([s, -c])
        cx, cy = on_counter[0] - self.point[0], on_counter[1] - self.point[1]
        return -normal if cx * s - cy * c > 0 else normal


def _on_plane(camera: PinholeCamera, uv: np.ndarray, height: float) -> np.ndarray | None:
    ray = camera.T_world_camera[:3, :3] @ np.linalg.solve(camera.K, np.r_[uv, 1.0])
    origin = camera.T_world_camera[:3, 3]
    if abs(ray[2]) < 1e-9:
        return None
    s = (height - origin[2]) / ray[2]
    return origin + s * ray if s > 0 else None


class TableEdgeDetector:
    def __init__(self, settings: PerceptionSettings, min_points: int = 25) -> None:
        self.settings = settings
        self.min_points = min_points

    def edge_pixels(self, segmentation: Segmentation) -> np.ndarray | None:
        """(N, 2) pixels of the work top's lower boundary in one segmented image, or None."""
        mask = segmentation.mask(self.settings.counter)
        mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
        count, labels, stats, _ = cv2.connectedComponentsWithStats(mask)
        if count < 2:
            return None
        largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[largest, cv2.CC_STAT_AREA] < 2000:
            return None
        height, width = labels.shape
        columns = np.arange(4, width - 4, 4)
        # the lowest pixel of the region in every fourth column, inside the region's bounding box
        x, y, w, h = (int(stats[largest, k]) for k in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH,
                                                       cv2.CC_STAT_HEIGHT))
        columns = columns[(columns >= x) & (columns < x + w)]
        region = labels[y : y + h, columns] == largest  # (h, columns)
        seen = region.any(axis=0)
        lowest = y + h - 1 - np.argmax(region[::-1], axis=0)
        keep = seen & (lowest < height - 3)
        if np.count_nonzero(keep) < self.min_points:
            return None
        return np.column_stack((columns[keep], lowest[keep] + 0.5)).astype(float)

    def detect(self, segmentations: Mapping[Side, Segmentation | None], stereo: StereoPair,
               height: float) -> TableEstimate | None:
        """The counter's edge from the frame's segmented images, on the plane at ``height`` [m]."""
        directions: list[np.ndarray] = []
        anchors: list[np.ndarray] = []
        for side in SIDES:
            segmentation = segmentations.get(side)
            pixels = self.edge_pixels(segmentation) if segmentation is not None else None
            if pixels is None or segmentation is None:
                continue
            pixels = segmentation.ideal(pixels)
            line = _edge_line(pixels, self.min_points)
            if line is None:
                continue
            (vx, vy), (x0, y0) = line
            along = (pixels - [x0, y0]) @ [vx, vy]
            ends = [np.array([x0, y0]) + t * np.array([vx, vy]) for t in (along.min(), along.max())]
            points = [_on_plane(stereo.camera(side), end, height) for end in ends]
            if any(p is None for p in points):
                continue
            a, b = points
            assert a is not None and b is not None
            direction = (b - a)[:2]
            if np.linalg.norm(direction) < 0.2:
                continue
            direction /= np.linalg.norm(direction)
            if directions and direction @ directions[0] < 0:
                direction = -direction
            directions.append(direction)
            anchors.append((a + b) / 2)
        if not directions:
            return None
        mean = np.mean(directions, axis=0)
        return TableEstimate(float(np.arctan2(mean[1], mean[0])), np.mean(anchors, axis=0))


INLIER_PX = 2.0  # [px] an edge point this near the line is on it
OCCLUDED_SHARE = 0.1  # more of the points than this off the first line: something stands before the edge


def _edge_line(pixels: np.ndarray, min_points: int) -> tuple[np.ndarray, np.ndarray] | None:
    """(direction, point) of the edge through ``pixels`` (N, 2); None if too few of them lie on one line.

    A Huber fit first. Where a hand or an arm stands before the counter, the region's lowest pixels in those
    columns lie on the hand, far off the edge, and pull even a robust fit round; then the line that the most
    points lie on (pairs half the points apart, deterministic) is refitted on its inliers alone.
    """
    line = _fit(pixels)
    if np.mean(_off(pixels, line) > 3 * INLIER_PX) <= OCCLUDED_SHARE:
        return line
    n = len(pixels)
    best: np.ndarray | None = None
    for i in range(0, n - n // 2, max(1, n // 40)):
        a, b = pixels[i], pixels[i + n // 2]
        if np.linalg.norm(b - a) < 1e-6:
            continue
        inliers = _off(pixels, ((b - a) / np.linalg.norm(b - a), a)) < INLIER_PX
        if best is None or np.count_nonzero(inliers) > np.count_nonzero(best):
            best = inliers
    if best is None or np.count_nonzero(best) < min_points:
        return None
    return _fit(pixels[best])


def _fit(pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vx, vy, x0, y0 = cv2.fitLine(pixels.astype(np.float32), cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
    return np.array([vx, vy]), np.array([x0, y0])


def _off(pixels: np.ndarray, line: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """(N,) [px] each pixel's distance from the line."""
    (vx, vy), origin = line
    d = pixels - origin
    return np.abs(d[:, 0] * vy - d[:, 1] * vx)
