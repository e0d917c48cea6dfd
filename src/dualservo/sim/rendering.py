"""Offscreen rendering of the eye cameras and of an overview camera.

One :class:`mujoco.Renderer` per image size; both eyes share one. The eye
images are what the controller gets; the overview is for people (videos).
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import cv2
import mujoco
import numpy as np

from dualservo.errors import DualservoError
from dualservo.sim.gl import has_display
from dualservo.sim.lens import Lens

EYE_HIDDEN_GROUP = 2  # geoms the eye cameras do not draw (the juice: people see it in the overview)


class Renderer:
    """Renders named MuJoCo cameras at one image size; ``eyes``: as the robot's cameras (``EYE_HIDDEN_GROUP``
    left out); ``cull``: geoms wholly outside the camera's view are left out of the drawing (the same pixels);
    ``lenses``: per camera, the true lens its pinhole image is bent through (drawn larger by their margin)."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int, eyes: bool = False,
                 cull: bool = True, lenses: Mapping[str, Lens] | None = None) -> None:
        _ensure_offscreen_platform()
        self._model = model
        self._cull = cull
        self._lenses = dict(lenses or {})
        margin = max((lens.margin for lens in self._lenses.values()), default=0)
        self.width = width
        self.height = height
        width, height = width + 2 * margin, height + 2 * margin  # the drawing buffer's size from here on
        self._drawn_size = (width, height)
        self.geoms = self.left_out = 0  # of the last image: the scene's geoms, and those left out (``cull``)
        self._option = mujoco.MjvOption()
        if eyes:
            self._option.geomgroup[EYE_HIDDEN_GROUP] = 0
        # The offscreen buffer the size of the image, not the model's largest (fewer pixels cleared and read back;
        # the image is the same): the context takes its size from the model when it is made.
        global_ = model.vis.global_
        largest = (global_.offwidth, global_.offheight)
        global_.offwidth, global_.offheight = width, height
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as e:
            raise DualservoError(
                f"cannot render offscreen ({e}); without a display MUJOCO_GL must be 'egl' "
                "(export MUJOCO_GL=egl) and Mesa's EGL must be installed "
                "(Debian: libegl1 libegl-mesa0 libgl1-mesa-dri)"
            ) from None
        finally:
            global_.offwidth, global_.offheight = largest
        # Haze blends a band at the horizon of a skybox; the kitchen has none, so it drew the same pixels at a cost
        # (4-12 % of an eye image of the wok scene, timed interleaved; tests/test_backend.py: the same pixels)
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_HAZE] = 0

    def render(self, data: mujoco.MjData, camera: str, hidden: frozenset[int] = frozenset()) -> np.ndarray:
        """(H, W, 3) uint8 RGB image of ``camera``; ``hidden``: geom ids not drawn (an injected occlusion)."""
        self._renderer.update_scene(data, camera=camera, scene_option=self._option)
        self.geoms = self._renderer.scene.ngeom
        if self._cull:
            self._leave_out_unseen(data)
        if hidden:
            geom, none = int(mujoco.mjtObj.mjOBJ_GEOM), int(mujoco.mjtGeom.mjGEOM_NONE)
            scene = self._renderer.scene
            for drawn in scene.geoms[: scene.ngeom]:
                if drawn.objtype == geom and drawn.objid in hidden:
                    drawn.type = none
        image = self._renderer.render()
        lens = self._lenses.get(camera)
        return lens.apply(image) if lens is not None else image

    def _leave_out_unseen(self, data: mujoco.MjData) -> None:
        """Marks as drawing nothing each geom whose bounding sphere is wholly outside the view's frustum.

        The CPU rasterizer transforms and clips every triangle it is given; in an eye's view during a wok run
        about a third of the scene's geoms (the robot's own body, the room behind it) are outside, and leaving
        them out draws the same pixels in less time (``benchmarks/bench_eye_images.py``). Planes (bounding
        radius 0, unbounded) and decorations that are not geoms are always drawn.
        """
        scene = self._renderer.scene
        view, other = scene.camera[0], scene.camera[1]  # a mono image is drawn from between the two (MuJoCo's ipd)
        (fx, fy, fz), (ux, uy, uz) = view.forward, view.up
        rx, ry, rz = fy * uz - fz * uy, fz * ux - fx * uz, fx * uy - fy * ux  # right = forward x up
        near, bottom, top = view.frustum_near, view.frustum_bottom, view.frustum_top
        centre = (view.frustum_center + other.frustum_center) / 2
        width, height = self._drawn_size
        half = view.frustum_width or 0.5 * (top - bottom) * width / height  # 0: from the image's aspect
        left, right = centre - half, centre + half
        normals = np.array([  # inward: the four sides, and in front of the eye (scalars: a tenth of NumPy's cost)
            [near * rx - left * fx, near * ry - left * fy, near * rz - left * fz],
            [right * fx - near * rx, right * fy - near * ry, right * fz - near * rz],
            [near * ux - bottom * fx, near * uy - bottom * fy, near * uz - bottom * fz],
            [top * fx - near * ux, top * fy - near * uy, top * fz - near * uz],
            [fx, fy, fz]])
        normals /= np.sqrt(np.einsum("ij,ij->i", normals, normals))[:, None]
        eye = (np.array(view.pos) + np.array(other.pos)) / 2
        radius = self._model.geom_rbound
        margin = (data.geom_xpos - eye) @ normals.T + radius[:, None]  # > 0: some of the sphere is on the inside
        inside = ((margin.min(axis=1) >= 0) | (radius <= 0)).tolist()
        self.left_out = 0
        geom, none = int(mujoco.mjtObj.mjOBJ_GEOM), int(mujoco.mjtGeom.mjGEOM_NONE)  # ints: an enum compares slowly
        for drawn in scene.geoms[: scene.ngeom]:
            if drawn.objtype == geom and not inside[drawn.objid]:
                drawn.type = none
                self.left_out += 1

    def close(self) -> None:
        self._renderer.close()


def _ensure_offscreen_platform() -> None:
    """Use EGL when there is no display, even if mujoco was imported before dualservo.sim.

    mujoco picks its GL platform at import; a script that imports it first on a
    machine without a display gets GLFW, which cannot open a context there.
    """
    if has_display():
        return
    try:
        from mujoco.rendering.classic import renderer as classic
    except ImportError:  # another mujoco layout: leave its choice alone
        return
    if "glfw" in getattr(classic.gl_context.GLContext, "__module__", ""):
        os.environ["MUJOCO_GL"] = "egl"
        os.environ["PYOPENGL_PLATFORM"] = "egl"
        from mujoco.egl import GLContext

        classic.gl_context.GLContext = GLContext


class ImageNoise:
    """Seeded additive Gaussian pixel noise, cheap enough for every frame.

    One noise field of twice the image size is drawn once; each frame adds a
    window of it at a random offset, with saturating uint8 arithmetic.
    """

    def __init__(self, sigma: float, shape: tuple[int, int, int], rng: np.random.Generator) -> None:
        self.sigma = sigma
        self._rng = rng
        self._plus: np.ndarray | None = None
        self._minus: np.ndarray | None = None
        if sigma > 0:
            h, w, c = shape
            noise = np.rint(rng.normal(0.0, sigma, (2 * h, 2 * w, c))).clip(-255, 255)
            self._plus = np.maximum(noise, 0).astype(np.uint8)
            self._minus = np.maximum(-noise, 0).astype(np.uint8)

    @property
    def fields(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(plus, minus): the noise field's positive and negative parts (None without noise)."""
        return None if self._plus is None or self._minus is None else (self._plus, self._minus)

    def draw(self, shape: tuple[int, ...]) -> tuple[int, int]:
        """The window's offset for the next frame of ``shape`` (H, W, ...): drawn at capture, applied later."""
        if self._plus is None:
            return (0, 0)
        dy, dx = (int(v) for v in self._rng.integers(0, shape[:2]))
        return dy, dx

    def apply(self, image: np.ndarray, offset: tuple[int, int]) -> np.ndarray:
        """``image`` with the noise window at ``offset`` (from :meth:`draw`) added."""
        if self._plus is None or self._minus is None:
            return image
        h, w = image.shape[:2]
        dy, dx = offset
        out = cv2.subtract(image, self._minus[dy : dy + h, dx : dx + w])
        return cv2.add(out, self._plus[dy : dy + h, dx : dx + w])
