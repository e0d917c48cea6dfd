"""A picture of what perception saw: both eye views with detections, estimates and epipolar lines."""

from __future__ import annotations

import cv2
import numpy as np

from dualservo.objects import ObjectCatalog
from dualservo.perception.camera import PinholeCamera
from dualservo.perception.perceiver import Percept
from dualservo.robot.profile import SIDES, Side
from dualservo.robot.types import StereoFrame

GREEN, YELLOW, CYAN, MAGENTA, WHITE = (60, 230, 60), (240, 220, 40), (40, 220, 240), (230, 60, 230), (255, 255, 255)


def _model_outlines(name: str, T: np.ndarray, catalog: ObjectCatalog) -> list[np.ndarray]:
    """3D polylines (N, 3) of an object model at pose ``T``, for drawing."""
    phi = np.linspace(0, 2 * np.pi, 40)
    ring = np.c_[np.cos(phi), np.sin(phi), np.zeros_like(phi)]
    lines: list[np.ndarray] = []
    if name == "cup":
        cup = catalog.cup
        lines = [ring * [cup.radius, cup.radius, 0], ring * [cup.radius, cup.radius, 0] + [0, 0, cup.height]]
    elif name == "carton":
        c = catalog.carton
        h = c.width / 2
        square = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]])
        lines = [np.c_[square, np.zeros(5)], np.c_[square, np.full(5, c.body_height)],
                 np.array([[-h, 0, c.height], [h, 0, c.height]])]
    elif name == "wok":
        w = catalog.wok
        lines = [ring * [w.rim_radius, w.rim_radius, 0] + [0, 0, w.depth]]
        for sign in (1, -1):
            lines.append(np.array([[0, sign * w.rim_radius, w.handle_height],
                                   [0, sign * (w.rim_radius + w.handle_length), w.handle_height]]))
    return [points @ T[:3, :3].T + T[:3, 3] for points in lines]


def _polyline(image: np.ndarray, camera: PinholeCamera, points: np.ndarray, colour: tuple[int, int, int]) -> None:
    if np.any(camera.to_camera(points)[:, 2] <= 0.01):
        return
    uv = np.rint(camera.project(points) * 4).astype(np.int32)
    cv2.polylines(image, [uv.reshape(-1, 1, 2)], False, colour, 1, cv2.LINE_AA, shift=2)


def debug_image(frame: StereoFrame, percept: Percept, catalog: ObjectCatalog) -> np.ndarray:
    """(H, 2W, 3) RGB: left and right views with markers, epipolar lines and object estimates."""
    views = {side: np.ascontiguousarray(frame.image(side)).copy() for side in SIDES}
    stereo = percept.stereo
    if stereo is None:
        return np.concatenate([views["left"], views["right"]], axis=1)
    for k, marker in enumerate(percept.markers):
        for side in SIDES:
            other: Side = "right" if side == "left" else "left"
            image, camera = views[side], stereo.camera(side)
            a, b, c = stereo.epipolar_line(marker.pixels[other], side)
            width = image.shape[1]
            if abs(b) > 1e-9:
                cv2.line(image, (0, int(round(-c / b))), (width - 1, int(round(-(a * (width - 1) + c) / b))),
                         YELLOW, 1, cv2.LINE_AA)
            u, v = camera.project(marker.position)[0]
            cv2.circle(image, (int(round(u)), int(round(v))), int(round(marker.radius_px[side])), GREEN, 1, cv2.LINE_AA)
            cv2.drawMarker(image, (int(round(u)), int(round(v))), GREEN, cv2.MARKER_CROSS, 8, 1)
            depth = camera.to_camera(marker.position)[0, 2]
            cv2.putText(image, f"M{k} {depth:.2f} m", (int(u) + 10, int(v) - 10), cv2.FONT_HERSHEY_SIMPLEX, 0.4,
                        GREEN, 1, cv2.LINE_AA)
    for name, observation in percept.objects.items():
        for side in SIDES:
            image, camera = views[side], stereo.camera(side)
            if observation.T_world_object is not None:
                for points in _model_outlines(name, observation.T_world_object, catalog):
                    _polyline(image, camera, points, CYAN)
                anchor = observation.T_world_object[:3, 3]
            else:
                anchor = next(iter(observation.parts.values()))
            for part in observation.parts.values():
                u, v = camera.project(part)[0]
                cv2.drawMarker(image, (int(round(u)), int(round(v))), MAGENTA, cv2.MARKER_TILTED_CROSS, 10, 1)
            u, v = camera.project(anchor)[0]
            label = f"{name} q={observation.quality:.2f} {observation.residual_px:.2f}px"
            cv2.putText(image, label, (int(u) - 40, int(v) + 22), cv2.FONT_HERSHEY_SIMPLEX, 0.4, CYAN, 1, cv2.LINE_AA)
    for side in SIDES:
        cv2.putText(views[side], f"{side}  t={frame.capture_time:.3f} s  markers {len(percept.markers)}",
                    (8, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, WHITE, 1, cv2.LINE_AA)
    return np.concatenate([views["left"], views["right"]], axis=1)
