"""The wok, located by its two handles and the table normal (paper II-A, Fig. 2a).

A large wok rarely fits one view, so it is decomposed into its handles, which
are easy to track. Each handle blob gives an image line (its major axis) and
its outer tip (``handle.py``). With both handles the wok pose (x, y, z, yaw) is fitted to all
lines and tips in both images: the handles' separation, known from the model,
pins the distance, and their common axis the yaw. With one handle, the handle's
position is still returned; the pose follows only from a prior yaw.

Handle blobs lie along the stereo baseline, so their centroids alone
triangulate poorly along the handle; the fit therefore leans on the tips
(along the handle) and the lines (across it).
"""

from __future__ import annotations

import numpy as np

from dualservo.geometry import yaw
from dualservo.objects import WokModel
from dualservo.perception.camera import PinholeCamera, StereoPair
from dualservo.perception.objects.base import (
    ObjectLocalizer,
    ObjectObservation,
    least_squares,
    pose_from_parameters,
    quality,
)
from dualservo.perception.objects.handle import HandleFeatures
from dualservo.perception.regions import Extent
from dualservo.perception.segmentation import Segmentation
from dualservo.perception.settings import PerceptionSettings
from dualservo.robot.profile import SIDES, Side

HANDLES = ("handle_left", "handle_right")  # +y and -y of the wok frame


class WokLocalizer(ObjectLocalizer):
    name = "wok"

    def __init__(self, settings: PerceptionSettings, model: WokModel) -> None:
        super().__init__(settings)
        self.model = model
        sign = {"handle_left": 1.0, "handle_right": -1.0}
        h = model.handle_height
        inner, outer = model.handle_span  # the handle's round ends; the inner one shows above the rim
        r = model.handle_radius
        self.inner_O = {k: np.array([0.0, sign[k] * inner, h]) for k in HANDLES}
        self.tip_O = {k: np.array([0.0, sign[k] * outer, h]) for k in HANDLES}
        self.end_O = {k: np.array([0.0, sign[k] * (outer - r), h]) for k in HANDLES}  # the round end's centre
        self.axis_O = {k: np.array([0.0, sign[k], 0.0]) for k in HANDLES}  # outwards along the handle
        self.centre_O = {k: c for k, c in zip(HANDLES, model.handle_centres_O, strict=True)}

    def extent(self) -> Extent:
        ends = [v for k in HANDLES for v in (self.inner_O[k], self.tip_O[k])]
        return Extent(self.settings.wok_handle, np.array(ends))

    def _handles(self, segmentation: Segmentation | None) -> list[HandleFeatures]:
        if segmentation is None:
            return []
        blobs = segmentation.blobs(self.settings.wok_handle, self.settings.min_blob_area_px * 4)
        # A handle is long and thin; a blob cut by the image border has no tip to trust.
        handles = []
        for blob in blobs[:4]:
            _, major, minor = blob.axis()
            if not blob.touches_border and major > 2.5 * max(minor, 1e-9):
                handles.append(HandleFeatures(blob))
        return handles[:2]

    def localize(self, segmentations: dict[Side, Segmentation | None], stereo: StereoPair,
                 prior: np.ndarray | None = None) -> ObjectObservation | None:
        features = {side: self._handles(segmentations[side]) for side in SIDES}
        labelled = self._label(features, stereo, prior)
        if labelled is None:
            return None
        observed, parts = labelled
        seen_images = frozenset(side for side in SIDES if observed[side])
        both_handles = all(any(k in observed[s] for s in SIDES) for k in HANDLES)
        if both_handles:
            x0 = self._initial_from_parts(parts)
            fit_yaw = True
        elif prior is not None:
            x0 = np.r_[prior[:3, 3], yaw(prior)]
            fit_yaw = False
        else:
            return ObjectObservation(self.name, None, parts, seen_images, 0.0, 0.25 * len(seen_images) / 2)

        handle_features = self._features(observed, stereo, pose_from_parameters(x0))

        def residuals(p: np.ndarray) -> np.ndarray:
            return self._residuals(p if fit_yaw else np.r_[p, x0[3]], handle_features, stereo)

        steps = np.array([1e-4, 1e-4, 1e-4, 1e-3])
        x, r = least_squares(residuals, x0 if fit_yaw else x0[:3], steps if fit_yaw else steps[:3])
        rms = float(np.sqrt(np.mean(r**2)))
        T = pose_from_parameters(x if fit_yaw else np.r_[x, x0[3]])
        if not self._whole_handles(T, observed, stereo):
            return None  # something (a hand) hides part of a handle: its tip or length cannot be trusted
        if not self.fit_accepted(rms):  # after the occlusion check: only a whole view's residual tells of the eyes
            return None
        fitted_parts = {k: T[:3, :3] @ self.centre_O[k] + T[:3, 3] for k in parts}
        scale = 1.0 if both_handles else 0.5
        return ObjectObservation(self.name, T, fitted_parts, seen_images, rms, scale * quality(len(seen_images), rms,
                                                                                 self.settings.stereo_error_px))

    def _whole_handles(self, T: np.ndarray, observed: dict[Side, dict[str, HandleFeatures]],
                       stereo: StereoPair) -> bool:
        """Every handle blob as long as the fitted model's visible handle, within the tolerance."""
        for side in SIDES:
            camera = stereo.camera(side)
            names = list(observed[side])
            if not names:
                continue
            inner, tip = self._image_ends(T, self._model(names), camera)
            for name, i, t in zip(names, inner, tip, strict=True):
                handle = observed[side][name]
                predicted = float(np.linalg.norm(t - i))
                measured = float(np.linalg.norm(handle.ends[1] - handle.ends[0]))
                if abs(measured / max(predicted, 1e-9) - 1.0) > self.settings.handle_length_tolerance:
                    return False
        return True

    def _label(self, features: dict[Side, list[HandleFeatures]], stereo: StereoPair,
               prior: np.ndarray | None) -> tuple[dict[Side, dict[str, HandleFeatures]], dict[str, np.ndarray]] | None:
        """Which blob is which handle, in each image, and the triangulated handle centroids."""
        left, right = features["left"], features["right"]
        observed: dict[Side, dict[str, HandleFeatures]] = {"left": {}, "right": {}}
        parts: dict[str, np.ndarray] = {}
        if not left or not right:
            return None
        # Pair blobs across the images in order along the image rows (the eyes share roughly one horizon).
        n = min(len(left), len(right))
        if len(left) != len(right):
            pairs = self._closest_pairs(left, right, stereo)
        else:
            pairs = list(zip(sorted(left, key=lambda f: f.centroid[0]), sorted(right, key=lambda f: f.centroid[0]),
                             strict=True))[:n]
        points = []
        epipolar_limit = 4 * self.settings.epipolar_tolerance_px + self.settings.stereo_error_px
        for fl, fr in pairs:
            if stereo.epipolar_distance(fl.centroid, fr.centroid)[0] > epipolar_limit:
                continue
            point = stereo.triangulate(fl.centroid, fr.centroid)[0]
            if not 0 < stereo.left.to_camera(point)[0, 2] < self.settings.max_range_m:
                continue
            points.append((point, fl, fr))
        if not points:
            return None
        if len(points) == 2 and prior is not None:
            # With a prior, the labelling nearest to it: the wok looks the same turned by half a turn.
            predicted = {k: prior[:3, :3] @ self.centre_O[k] + prior[:3, 3] for k in HANDLES}
            straight = sum(np.linalg.norm(predicted[k] - p[0]) for k, p in zip(HANDLES, points, strict=True))
            crossed = sum(np.linalg.norm(predicted[k] - p[0]) for k, p in zip(HANDLES, points[::-1], strict=True))
            if crossed < straight:
                points = points[::-1]
            names = list(HANDLES)
        elif len(points) == 2:
            # Left handle: larger y in the world (the wok faces the robot within +-90 degrees).
            points.sort(key=lambda item: -item[0][1])
            names = list(HANDLES)
        elif prior is not None:
            predicted = {k: prior[:3, :3] @ self.centre_O[k] + prior[:3, 3] for k in HANDLES}
            names = [min(HANDLES, key=lambda k: np.linalg.norm(predicted[k] - points[0][0]))]
        else:
            return observed, {"handle": points[0][0]}
        for name, (point, fl, fr) in zip(names, points, strict=False):
            observed["left"][name] = fl
            observed["right"][name] = fr
            parts[name] = point
        return observed, parts

    @staticmethod
    def _closest_pairs(left: list[HandleFeatures], right: list[HandleFeatures],
                       stereo: StereoPair) -> list[tuple[HandleFeatures, HandleFeatures]]:
        options = sorted(((float(stereo.epipolar_distance(fl.centroid, fr.centroid)[0]), i, j)
                          for i, fl in enumerate(left) for j, fr in enumerate(right)))
        pairs, used_l, used_r = [], set(), set()
        for _, i, j in options:
            if i not in used_l and j not in used_r:
                pairs.append((left[i], right[j]))
                used_l.add(i)
                used_r.add(j)
        return pairs

    def _initial_from_parts(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        left, right = parts["handle_left"], parts["handle_right"]
        y_axis = left - right
        heading = float(np.arctan2(-y_axis[0], y_axis[1]))  # the wok's x axis is its handle axis turned -90 deg
        centre = (left + right) / 2 - np.array([0.0, 0.0, self.model.handle_height])
        return np.r_[centre, heading]

    def _model(self, names: list[str]) -> np.ndarray:
        """(3, N, 3) per handle in O: the inner end, the round outer end's centre, the outward axis."""
        return np.array([[self.inner_O[k] for k in names], [self.end_O[k] for k in names],
                         [self.axis_O[k] for k in names]])

    def _image_ends(self, T: np.ndarray, model: np.ndarray, camera: PinholeCamera) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) each handle's inner end and outer tip in the image at pose ``T`` [px].

        The tip a blob shows is its round end's outline, where a ray from the eye grazes the end's sphere in the
        plane of the ray and the handle; seen obliquely, the axis's end lies inside it (by about half a pixel at
        the wok's usual view, at both handles at once: a wok read a millimetre nearer the eyes).
        """
        R, t = T[:3, :3], T[:3, 3]
        inner, centre, axis = model[0] @ R.T + t, model[1] @ R.T + t, model[2] @ R.T
        ray = centre - camera.T_world_camera[:3, 3]
        distance = np.sqrt(np.sum(ray * ray, axis=1, keepdims=True))
        ray /= distance
        across = axis - np.sum(axis * ray, axis=1, keepdims=True) * ray
        across /= np.sqrt(np.sum(across * across, axis=1, keepdims=True)) + 1e-12
        sine = self.model.handle_radius / distance
        tip = centre + self.model.handle_radius * (np.sqrt(1.0 - sine**2) * across - sine * ray)
        uv = camera.project(np.concatenate([inner, tip]))
        return uv[: len(inner)], uv[len(inner):]

    def _features(self, observed: dict[Side, dict[str, HandleFeatures]], stereo: StereoPair,
                  T: np.ndarray) -> dict[Side, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per image: the model (``_model``), observed centroids and tips.

        Which blob end is the tip is decided once, at the initial pose: the one
        farther from where the handle meets the rim.
        """
        features = {}
        for side in SIDES:
            names = list(observed[side])
            if not names:
                continue
            model, camera = self._model(names), stereo.camera(side)
            inner, _ = self._image_ends(T, model, camera)
            depth = camera.to_camera(model[1] @ T[:3, :3].T + T[:3, 3])[:, 2]
            radii = camera.K[0, 0] * self.model.handle_radius / np.maximum(depth, 1e-6)  # the round ends [px]
            centroids = np.array([observed[side][k].centroid for k in names])
            tips = np.array([observed[side][k].tip(i, r) for k, i, r in zip(names, inner, radii, strict=True)])
            features[side] = (model, centroids, tips)
        return features

    def _residuals(self, p: np.ndarray, features: dict[Side, tuple[np.ndarray, np.ndarray, np.ndarray]],
                   stereo: StereoPair) -> np.ndarray:
        """Per image and handle: centroid and tip across the predicted handle line, tip along it [px]."""
        T = pose_from_parameters(p)
        out = []
        for side, (model, centroids, tips) in features.items():
            inner, tip = self._image_ends(T, model, stereo.camera(side))
            along = tip - inner
            along /= np.sqrt(np.sum(along * along, axis=1, keepdims=True)) + 1e-12
            d_centroid, d_tip = centroids - tip, tips - tip
            across_c = d_centroid[:, 1] * along[:, 0] - d_centroid[:, 0] * along[:, 1]
            across_t = d_tip[:, 1] * along[:, 0] - d_tip[:, 0] * along[:, 1]
            out.append(np.stack([across_c, across_t, np.sum(along * d_tip, axis=1)], axis=1).ravel())
        return np.concatenate(out)
