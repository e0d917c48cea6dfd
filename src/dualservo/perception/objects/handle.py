"""A handle blob (the wok's, paper II-A): its centroid, major axis, ends, and its round end's tip measured to a
fraction of a pixel."""

from __future__ import annotations

import cv2
import numpy as np

from dualservo.perception.segmentation import Blob

ROUND_END_PX = (0.5, 1.0)  # how far inside and beyond its outermost pixel a round end's measured tip may lie [px]


class HandleFeatures:
    """A handle blob reduced to its centroid, major axis and two ends [px]."""

    def __init__(self, blob: Blob) -> None:
        self.blob = blob
        self.centroid = blob.centroid
        self.axis, _, _ = blob.axis()
        along = (blob.contour - blob.centroid) @ self.axis
        self.ends = (self.centroid + along.min() * self.axis, self.centroid + along.max() * self.axis)

    def tip(self, away_from: np.ndarray, radius_px: float) -> np.ndarray:
        """The end farther from ``away_from`` (the wok's centre in the image), to a fraction of a pixel.

        The outermost pixel of a round end lies inside its outline by a random part of a pixel (a third of one
        on average at the wok's usual view), so the end is measured by area instead: the handle's round end
        shows as a disc of ``radius_px`` (the end's apparent radius), and beyond the chord through its centre
        the blob holds half that disc's area. The pixels are counted past a chord moved along the axis (each
        pixel as a unit of length along it, so the count changes smoothly) until they hold that half; the tip
        is one radius beyond. Pixel counts are unbiased for an area, whichever way the pixel grid falls. An end
        that does not look round (a finger across it, a sliver where part of it is hidden) puts that tip further
        from the outermost pixel (``ROUND_END_PX``) than a round end can (-0.3 to +0.9 px in the perception
        tests' views of both robots); such an end keeps its outermost pixel.
        """
        d0, d1 = (np.linalg.norm(end - away_from) for end in self.ends)
        end = self.ends[0] if d0 > d1 else self.ends[1]
        outwards = self.axis if (end - self.centroid) @ self.axis > 0 else -self.axis
        along = self._pixels_along(end, outwards, radius_px)
        if along.size == 0:
            return end
        chord = _chord_holding(np.sort(along), 0.5 * np.pi * radius_px**2)
        beyond = chord + radius_px - (end - self.centroid) @ outwards  # the tip past the outermost pixel [px]
        return self.centroid + (chord + radius_px) * outwards if -ROUND_END_PX[0] <= beyond <= ROUND_END_PX[1] else end

    def _pixels_along(self, end: np.ndarray, outwards: np.ndarray, radius_px: float) -> np.ndarray:
        """The blob's pixel centres within 1.5 radii of ``end``, as distances from the centroid along ``outwards``."""
        half = int(np.ceil(1.5 * radius_px)) + 2
        x0, y0 = int(round(end[0])) - half, int(round(end[1])) - half
        mask = np.zeros((2 * half + 1, 2 * half + 1), np.uint8)
        contour = np.round(self.blob.contour).astype(np.int32).reshape(-1, 1, 2)
        cv2.drawContours(mask, [contour], -1, 1, thickness=cv2.FILLED, offset=(-x0, -y0))
        ys, xs = np.nonzero(mask)
        return (xs + (x0 - self.centroid[0])) * outwards[0] + (ys + (y0 - self.centroid[1])) * outwards[1]


def _chord_holding(along: np.ndarray, area: float) -> float:
    """The chord position c beyond which pixels at ``along`` (sorted, each a unit of length along the axis,
    from along - 0.5 to along + 0.5) hold ``area``: sum(clip(along + 0.5 - c, 0, 1)) = area. That sum is
    piecewise linear in c, so it is found exactly at its breakpoints and interpolated between them."""
    n, upper, lower = along.size, along + 0.5, along - 0.5
    breaks = np.sort(np.concatenate([lower, upper]))
    top_sums = np.concatenate([[0.0], np.cumsum(upper[::-1])])  # the sum of the k largest ``upper``
    covered = n - np.searchsorted(upper, breaks, side="right")  # pixels reaching past a break
    whole = n - np.searchsorted(lower, breaks, side="left")  # pixels wholly past it
    held = whole + (top_sums[covered] - top_sums[whole]) - breaks * (covered - whole)
    return float(np.interp(area, held[::-1], breaks[::-1]))
