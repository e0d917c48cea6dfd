"""Where to look in a frame: image regions around the predicted markers and objects (``perception.focus``).

When every object the task needs was seen moments ago, and the hands' markers
are predicted by the fused hand estimates, there is no need to segment the
whole image: each colour class is searched only in boxes around where its
owner should appear (the object's model points at its predicted pose, the
marker's ball widened to the allocation radius, beyond which a marker would
not be taken anyway), widened by the prediction's uncertainty. Blobs found in
a box are the same as in the whole image; a blob that reaches a box's edge
makes its colour be searched in the whole image after all. Anything outside
every box is not seen: that is what the boxes are for, so they are used only
while the predictions are fresh (the controller decides).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from dualservo.perception.camera import PinholeCamera, StereoPair
from dualservo.perception.settings import ColourClass
from dualservo.robot.profile import SIDES, Side

Box = tuple[int, int, int, int]  # x0, y0, x1, y1 [px], end exclusive


@dataclass(frozen=True, slots=True)
class Focus:
    """The predictions a frame is searched around."""

    markers: tuple[np.ndarray, ...]  # (3,) predicted marker centres in W [m]
    marker_radius: float  # [m] searched around each
    objects: Mapping[str, tuple[np.ndarray, float]]  # name -> (T_world_object predicted, margin [m])


@dataclass(frozen=True, slots=True)
class Extent:
    """What of an object the images show, for its search box: its colour and model points in its frame."""

    colour: ColourClass
    points_O: np.ndarray  # (N, 3) [m]


def box_of(camera: PinholeCamera, points_world: np.ndarray, margin_m: float, pad_px: int) -> Box | None:
    """The image box around ``points_world`` (N, 3) widened by ``margin_m`` at their depth and ``pad_px``; None
    when it misses the image or a point is behind the camera."""
    depth = camera.to_camera(points_world)[:, 2]
    if np.any(depth <= 0.01):
        return None
    uv = camera.distort(camera.project(points_world))  # the box is in the image, lens and all
    widen = margin_m * camera.K[0, 0] / float(depth.min()) + pad_px
    x0, y0 = np.floor(uv.min(axis=0) - widen)
    x1, y1 = np.ceil(uv.max(axis=0) + widen)
    x0, y0 = max(int(x0), 0), max(int(y0), 0)
    x1, y1 = min(int(x1), camera.width), min(int(y1), camera.height)
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None


def search_regions(focus: Focus, stereo: StereoPair, marker: ColourClass, extents: Mapping[str, Extent],
                   pad_px: int = 8, pose_markers: Sequence[ColourClass] = (), pose_reach: float = 0.0,
                   ) -> dict[Side, dict[ColourClass, list[Box]]]:
    """Per image, the boxes to search for each colour class (a class not listed: the whole image).

    ``pose_markers``: colours of a hand's further balls, searched ``pose_reach`` [m] farther round its marker."""
    out: dict[Side, dict[ColourClass, list[Box]]] = {}
    for side in SIDES:
        camera = stereo.camera(side)
        regions: dict[ColourClass, list[Box]] = {colour: [] for colour in (marker, *pose_markers)}
        for centre in focus.markers:
            box = box_of(camera, np.atleast_2d(centre), focus.marker_radius, pad_px)
            if box is not None:
                regions[marker].append(box)
            wider = box_of(camera, np.atleast_2d(centre), focus.marker_radius + pose_reach, pad_px) \
                if pose_markers else None
            if wider is not None:
                for colour in pose_markers:
                    regions[colour].append(wider)
        for name, (T, margin) in focus.objects.items():
            extent = extents[name]
            points = extent.points_O @ T[:3, :3].T + T[:3, 3]
            box = box_of(camera, points, margin, pad_px)
            regions.setdefault(extent.colour, [])
            if box is not None:
                regions[extent.colour].append(box)
        out[side] = regions
    return out


def within(boxes: Sequence[Box], shape: tuple[int, int], scale: int) -> list[Box]:
    """The boxes aligned outwards to multiples of ``scale`` (so that a box's half-resolution image is the same
    pixels as the whole image's), inside the image of ``shape`` (H, W)."""
    height, width = shape
    aligned = []
    for x0, y0, x1, y1 in boxes:
        x0, y0 = x0 // scale * scale, y0 // scale * scale
        x1 = min(-(-x1 // scale) * scale, width // scale * scale)
        y1 = min(-(-y1 // scale) * scale, height // scale * scale)
        if x1 > x0 and y1 > y0:
            aligned.append((x0, y0, x1, y1))
    return aligned
