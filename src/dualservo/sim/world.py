"""The kitchen world: robot description + counter + objects, compiled with MjSpec.

The robot comes from its description file unchanged; the kitchen is added
around it from the scene settings. Object and robot start placements are drawn
here, once, from the seeded generator.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from dualservo.errors import SettingsError
from dualservo.geometry import planar_pose
from dualservo.robot.profile import RobotProfile
from dualservo.sim.description import robot_spec
from dualservo.sim.objects import (
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    add_board,
    add_carton,
    add_cup,
    add_juice,
    add_wok,
)

OVERVIEW_CAMERA = "overview"
COUNTER_CAMERA = "counter"  # close on the counter before the robot's chest, from the front right (the pour)
CAMERAS = {OVERVIEW_CAMERA: ((-0.75, -1.55, 2.05), (0.4, 0.0, 1.12)),  # cameras for people: position, target
           COUNTER_CAMERA: ((0.95, -0.55, 1.35), (0.47, -0.02, 1.07))}
OFFSCREEN_SIZE = (1280, 960)  # largest offscreen image [px]

if TYPE_CHECKING:  # the simulator is built from the full settings (dualservo.settings holds its own)
    from dualservo.settings import Settings


@dataclass(frozen=True, slots=True)
class World:
    """The compiled model and the placements drawn for it."""

    model: mujoco.MjModel
    object_poses: dict[str, tuple[np.ndarray, float]]  # name -> ((3,) base position [m], yaw [rad])
    robot_start: np.ndarray  # (3,) x, y [m], yaw [rad]
    T_kitchen_board: np.ndarray | None = None  # (4, 4) the calibration board in K, when the scene has one


def build_world(settings: Settings, profile: RobotProfile, rng: np.random.Generator) -> World:
    """Compile the robot in its kitchen; draws placements from ``rng`` in a fixed order."""
    spec = robot_spec(profile)
    _configure(spec, settings)
    _add_kitchen(spec, settings)
    start = np.array(settings.scene.robot.pose, dtype=float)
    start[2] = np.radians(start[2])
    jitter = np.array(settings.scene.robot.pose_jitter, dtype=float)
    jitter[2] = np.radians(jitter[2])
    start += rng.uniform(-1.0, 1.0, 3) * jitter
    object_poses = _add_objects(spec, settings, rng)
    juice = settings.scene.juice
    if juice is not None:
        position, yaw = object_poses["carton"]
        T_kitchen_carton = planar_pose(position[0], position[1], yaw, position[2])
        try:
            add_juice(spec, settings.objects.carton, T_kitchen_carton, juice.particles, juice.radius, juice.density,
                      juice.rgb, juice.mutual)
        except ValueError as e:
            raise SettingsError(f"scene.juice: {e}") from None
    if settings.scene.probes:
        # Self-lit, so that shading does not pull a probe's image centroid off its centre.
        spec.add_material(name="probe", emission=1.0, specular=0.0, shininess=0.0, rgba=[1, 1, 0, 1])
    for k, point in enumerate(settings.scene.probes):
        spec.worldbody.add_geom(name=f"probe{k}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.004, 0, 0],
                                pos=list(point), material="probe", rgba=[1, 1, 0, 1], contype=0, conaffinity=0)
    T_kitchen_board = None
    if settings.scene.board is not None:
        placement = settings.scene.board
        T_kitchen_board = add_board(spec, settings.objects.board, np.array(placement.centre),
                                    np.array(placement.facing))
    try:
        model = spec.compile()
    except Exception as e:
        raise SettingsError(f"the kitchen scene does not compile: {e}") from None
    return World(model, object_poses, start, T_kitchen_board)


def _configure(spec: mujoco.MjSpec, settings: Settings) -> None:
    spec.option.timestep = 1.0 / settings.sim.physics_rate_hz
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.option.solver = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG,
                          "pgs": mujoco.mjtSolver.mjSOL_PGS}[settings.sim.solver]
    spec.option.iterations = settings.sim.solver_iterations
    spec.visual.quality.shadowsize = 0  # shadows and multisampling cost far more than they show
    spec.visual.quality.offsamples = 0
    # MuJoCo's own round geoms (the robot's capsules and spheres, the wok's handles, the juice): 24 slices draw an
    # eye image in less time than 48 (benchmarks/bench_eye_images.py); the cup and the wok, whose silhouettes
    # perception models, are meshes of their own (objects.ROUND_SEGMENTS).
    spec.visual.quality.numslices = settings.sim.slices
    spec.visual.quality.numstacks = max(4, settings.sim.slices // 3)
    spec.visual.quality.numquads = 1
    spec.visual.global_.offwidth, spec.visual.global_.offheight = OFFSCREEN_SIZE
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.35, 0.35, 0.35]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]
    spec.visual.map.znear = 0.005


def _box(spec: mujoco.MjSpec, name: str, centre: list[float], half: list[float], rgba: list[float],
         collide: bool = True, material: str = "") -> None:
    geom = spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=centre, size=half,
                                   rgba=rgba)
    geom.contype, geom.conaffinity = (WORLD_CONTYPE, WORLD_CONAFFINITY) if collide else (0, 0)
    if material:
        geom.material = material


def _add_kitchen(spec: mujoco.MjSpec, settings: Settings) -> None:
    counter = settings.scene.counter
    # A plain floor: a texture costs more render time (CPU rasterizer) than it is worth here.
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.5],
                            rgba=[0.56, 0.56, 0.55, 1], contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY)
    top_thickness = 0.04
    x0, x1 = counter.front_x, counter.front_x + counter.depth
    xc, hx = (x0 + x1) / 2, counter.depth / 2
    hy = counter.width / 2
    _box(spec, "counter_top", [xc, 0, counter.height - top_thickness / 2], [hx, hy, top_thickness / 2],
         [0.80, 0.76, 0.68, 1])
    cabinet_h = counter.height - top_thickness
    _box(spec, "counter_cabinet", [xc + 0.03, 0, cabinet_h / 2], [hx - 0.03, hy - 0.01, cabinet_h / 2],
         [0.93, 0.93, 0.92, 1])
    for k, y in enumerate(np.linspace(-hy + 0.28, hy - 0.28, 4)):  # door gaps and handles
        _box(spec, f"door_gap{k}", [x0 + 0.0, y + 0.27, cabinet_h / 2 + 0.03], [0.001, 0.004, cabinet_h / 2 - 0.06],
             [0.6, 0.6, 0.6, 1], collide=False)
        _box(spec, f"door_handle{k}", [x0 + 0.01, y, cabinet_h - 0.1], [0.01, 0.06, 0.008],
             [0.45, 0.45, 0.47, 1], collide=False)
    wall_rgba = [0.90, 0.89, 0.84, 1]
    _box(spec, "back_wall", [x1 + 0.02, 0, 1.4], [0.02, 4.0, 1.4], wall_rgba, collide=False)
    _box(spec, "wall_right", [x1 - 2.0, -4.0, 1.4], [2.0, 0.02, 1.4], wall_rgba, collide=False)
    _box(spec, "wall_left", [x1 - 2.0, 4.0, 1.4], [2.0, 0.02, 1.4], wall_rgba, collide=False)
    _box(spec, "wall_behind", [x1 - 4.0, 0, 1.4], [0.02, 4.0, 1.4], wall_rgba, collide=False)
    _box(spec, "splashback", [x1 - 0.005, 0, counter.height + 0.3], [0.005, hy, 0.3], [0.84, 0.86, 0.87, 1],
         collide=False)
    _box(spec, "upper_cabinets", [x1 - 0.17, 0, 1.95], [0.17, hy, 0.35], [0.93, 0.93, 0.92, 1], collide=False)
    _box(spec, "sink", [xc + 0.05, hy - 0.45, counter.height + 0.001], [0.2, 0.25, 0.002],
         [0.55, 0.56, 0.58, 1], collide=False)
    _box(spec, "hob", [xc + 0.05, -hy + 0.45, counter.height + 0.001], [0.22, 0.28, 0.002],
         [0.08, 0.08, 0.09, 1], collide=False)
    _box(spec, "fridge", [xc, hy + 0.4, 0.95], [hx, 0.38, 0.95], [0.88, 0.89, 0.90, 1])
    spec.worldbody.add_light(name="ceiling", type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                             pos=[0.3, 0.4, 3.0], dir=[0.25, -0.1, -1.0], diffuse=[0.55, 0.55, 0.55],
                             specular=[0.05, 0.05, 0.05], castshadow=False)
    for name, (position, target) in CAMERAS.items():
        _add_camera(spec, name, np.array(position), np.array(target))


def _add_camera(spec: mujoco.MjSpec, name: str, position: np.ndarray, target: np.ndarray) -> None:
    """A camera for people at ``position`` looking at ``target`` (kitchen frame), its image upright."""
    camera = spec.worldbody.add_camera(name=name, pos=position.tolist(), fovy=45)
    forward = (target - position) / np.linalg.norm(target - position)
    right = np.cross(forward, [0, 0, 1])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    camera.alt.xyaxes = [*right, *up]


def _add_objects(spec: mujoco.MjSpec, settings: Settings,
                 rng: np.random.Generator) -> dict[str, tuple[np.ndarray, float]]:
    builders: dict[str, Callable[..., None]] = {"wok": add_wok, "cup": add_cup, "carton": add_carton}
    poses: dict[str, tuple[np.ndarray, float]] = {}
    for name in sorted(settings.scene.objects):
        placement = settings.scene.objects[name]
        xy = np.array(placement.position) + rng.uniform(-1, 1, 2) * np.array(placement.position_jitter)
        yaw = np.radians(placement.yaw_deg + rng.uniform(-1, 1) * placement.yaw_jitter_deg)
        position = np.array([xy[0], xy[1], settings.scene.counter.height])
        body = spec.worldbody.add_body(name=name, pos=position.tolist(),
                                       quat=[np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])
        body.add_freejoint(name=f"{name}_free")
        builders[name](spec, body, getattr(settings.objects, name), name)
        poses[name] = (position, float(yaw))
    return poses
