"""Colour segmentation: binary masks per colour class and the blobs in them.

Each image is converted to HSV once; every colour class thresholds that. A
blob is an outer contour with its holes filled (a cup's dark opening belongs
to the cup), described by pixel-count moments, so its centroid is sub-pixel.
A colour class may be searched only inside given boxes (``perception/regions.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from dualservo.perception.regions import Box, within
from dualservo.perception.settings import ColourClass


@dataclass(frozen=True, slots=True)
class Blob:
    """One connected region of a colour class."""

    centroid: np.ndarray  # (2,) [px], pixel centres at integers
    area: float  # [px^2]
    covariance: np.ndarray  # (2, 2) second central moments / area [px^2]
    contour: np.ndarray  # (N, 2) outer boundary [px]: whole pixels, or ideal (float) ones behind a lens
    bbox: tuple[int, int, int, int]  # x, y, width, height [px]
    perimeter: float  # [px]
    touches_border: bool

    @property
    def radius(self) -> float:
        """Radius of the disc of the same area [px]."""
        return float(np.sqrt(self.area / np.pi))

    @property
    def circularity(self) -> float:
        """4 pi area / perimeter^2: 1 for a disc, less for anything else."""
        return float(4 * np.pi * self.area / max(self.perimeter, 1e-9) ** 2)

    def axis(self) -> tuple[np.ndarray, float, float]:
        """Unit major axis (2,), and standard deviations along major and minor axes [px]."""
        eigenvalues, eigenvectors = np.linalg.eigh(self.covariance)
        return eigenvectors[:, 1], float(np.sqrt(max(eigenvalues[1], 0))), float(np.sqrt(max(eigenvalues[0], 0)))


def valid_image(image: object, shape: tuple[int, int]) -> np.ndarray | None:
    """The image as contiguous uint8 RGB of ``shape`` (H, W), or None if it cannot be one.

    Empty, wrong-size or non-finite images are not an error: they are "not seen".
    """
    if not isinstance(image, np.ndarray) or image.shape != (*shape, 3):
        return None
    if image.dtype != np.uint8:
        if not np.issubdtype(image.dtype, np.number) or not np.all(np.isfinite(image)):
            return None
        image = np.clip(image, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(image)


class Segmentation:
    """Masks and blobs of one RGB image, computed on demand and kept.

    Blobs are found at half resolution first; each is then measured at full
    resolution inside its bounding box only, so a frame costs a fraction of
    thresholding every full image for every colour.
    """

    def __init__(self, rgb: np.ndarray, scale: int = 2, regions: Mapping[ColourClass, Sequence[Box]] | None = None,
                 undistort: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        """``undistort``: the lens's map from image pixels to ideal pinhole pixels (blobs are given in those)."""
        self.shape = rgb.shape[:2]
        self._undistort = undistort
        self._rgb = rgb
        self._scale = scale
        self._regions = {colour: within(boxes, self.shape, scale) for colour, boxes in (regions or {}).items()}
        self._small: np.ndarray | None = None  # the whole image at half resolution, in HSV, once needed
        self._blobs: dict[tuple[ColourClass, float], list[Blob]] = {}

    def _hsv_small(self) -> np.ndarray:
        if self._small is None:
            k, rgb = self._scale, self._rgb
            small = cv2.resize(rgb, (rgb.shape[1] // k, rgb.shape[0] // k), interpolation=cv2.INTER_NEAREST)
            self._small = cv2.cvtColor(small, cv2.COLOR_RGB2HSV)
        return self._small

    def _coarse(self, colour: ColourClass) -> Sequence[np.ndarray]:
        """Outer contours of ``colour`` at half resolution: in its boxes if it has any and every contour lies
        inside them, else in the whole image."""
        boxes = self._regions.get(colour)
        found = self._in_boxes(colour, boxes) if boxes is not None else None
        if found is not None:
            return found
        contours, _ = cv2.findContours(self._threshold(self._hsv_small(), colour), cv2.RETR_EXTERNAL,
                                       cv2.CHAIN_APPROX_SIMPLE)
        return contours

    def _in_boxes(self, colour: ColourClass, boxes: Sequence[Box]) -> list[np.ndarray] | None:
        """Half-resolution outer contours of ``colour`` inside ``boxes`` (image coordinates at half resolution);
        None when one reaches a box's edge inside the image (it may go on outside: search the whole image)."""
        k = self._scale
        right, bottom = self.shape[1] // k * k, self.shape[0] // k * k
        found: list[np.ndarray] = []
        for x0, y0, x1, y1 in boxes:
            w, h = (x1 - x0) // k, (y1 - y0) // k
            small = cv2.resize(np.ascontiguousarray(self._rgb[y0:y1, x0:x1]), (w, h), interpolation=cv2.INTER_NEAREST)
            contours, _ = cv2.findContours(self._threshold(cv2.cvtColor(small, cv2.COLOR_RGB2HSV), colour),
                                           cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            for contour in contours:
                bx, by, bw, bh = cv2.boundingRect(contour)
                if (bx == 0 and x0 > 0) or (by == 0 and y0 > 0) or (bx + bw == w and x1 < right) or \
                        (by + bh == h and y1 < bottom):
                    return None
                found.append(contour + (x0 // k, y0 // k))
        return found

    @staticmethod
    def _threshold(hsv: np.ndarray, colour: ColourClass) -> np.ndarray:
        low_sv = (colour.min_saturation, colour.min_value)
        high_sv = (colour.max_saturation, colour.max_value)
        mask: np.ndarray | None = None
        for lo, hi in colour.hue:
            part = cv2.inRange(hsv, (lo, *low_sv), (hi, *high_sv))
            mask = part if mask is None else cv2.bitwise_or(mask, part)
        assert mask is not None
        return mask

    def ideal(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) ideal pinhole pixels of this image's pixels ``uv`` (the same without lens distortion)."""
        return np.asarray(uv, float) if self._undistort is None else self._undistort(uv)

    def mask(self, colour: ColourClass) -> np.ndarray:
        """Full-resolution mask of ``colour`` (for pictures and tests; blobs do not need it)."""
        return self._threshold(cv2.cvtColor(self._rgb, cv2.COLOR_RGB2HSV), colour)

    def blobs(self, colour: ColourClass, min_area: float) -> list[Blob]:
        """Blobs of ``colour`` of at least ``min_area`` pixels, largest first."""
        key = (colour, min_area)
        if key not in self._blobs:
            self._blobs[key] = self._find(colour, min_area)
        return self._blobs[key]

    def _find(self, colour: ColourClass, min_area: float) -> list[Blob]:
        k = self._scale
        coarse = self._coarse(colour)
        height, width = self.shape
        blobs: list[Blob] = []
        for contour in coarse:
            x, y, w, h = cv2.boundingRect(contour)
            if (w * h) * k * k < min_area:
                continue
            x0, y0 = max(x * k - k, 0), max(y * k - k, 0)
            x1, y1 = min((x + w) * k + k, width), min((y + h) * k + k, height)
            roi = cv2.cvtColor(np.ascontiguousarray(self._rgb[y0:y1, x0:x1]), cv2.COLOR_RGB2HSV)
            fine, _ = cv2.findContours(self._threshold(roi, colour), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
            for part in fine:
                blob = _measure(part + (x0, y0), min_area, width, height, self._undistort)
                if blob is not None and not any(_same_place(blob.centroid, b.centroid) for b in blobs):
                    blobs.append(blob)
        blobs.sort(key=lambda b: -b.area)
        return blobs


def _same_place(a: np.ndarray, b: np.ndarray) -> bool:
    """``np.allclose(a, b)`` for two centroids (its default tolerances), without its cost: the same blob met twice."""
    ax, ay = float(a[0]), float(a[1])
    bx, by = float(b[0]), float(b[1])
    return abs(ax - bx) <= 1e-8 + 1e-5 * abs(bx) and abs(ay - by) <= 1e-8 + 1e-5 * abs(by)


def _measure(contour: np.ndarray, min_area: float, width: int, height: int,
             undistort: Callable[[np.ndarray], np.ndarray] | None = None) -> Blob | None:
    """The blob of an outer contour (image coordinates), holes filled; None if too small. With ``undistort``
    its centroid and contour are ideal pinhole pixels (the contour no longer whole pixels); its area, moments
    and box stay the image's."""
    x, y, w, h = cv2.boundingRect(contour)
    if w * h < min_area:
        return None
    filled = np.zeros((h, w), np.uint8)
    cv2.drawContours(filled, [contour], -1, 1, thickness=cv2.FILLED, offset=(-x, -y))
    m = cv2.moments(filled, binaryImage=True)
    area = m["m00"]
    if area < min_area:
        return None
    centroid = np.array([m["m10"] / area + x, m["m01"] / area + y])
    covariance = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / area
    border = x == 0 or y == 0 or x + w == width or y + h == height
    outline = contour.reshape(-1, 2)
    if undistort is not None:
        ideal = undistort(np.vstack([centroid, outline]))
        centroid, outline = ideal[0], ideal[1:]
    return Blob(centroid, float(area), covariance, outline, (x, y, w, h),
                float(cv2.arcLength(contour, True)), bool(border))
