"""MuJoCo bodies for the object models (wok, cup, carton), built with MjSpec.

Each object is a free body whose frame is the model's frame O (base centre,
z up). Geom names are ``<object>_<part>`` so that tests and metrics can find
the parts (for example the wok's handles) in contacts.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.geometry import transform
from dualservo.objects import CalibrationBoard, CartonModel, CupModel, WokModel
from dualservo.sim.rendering import EYE_HIDDEN_GROUP

WORLD_CONTYPE = 1
WORLD_CONAFFINITY = 3  # world geoms touch the world and the robot
ROUND_SEGMENTS = 48  # the cup's and the wok's meshes for the eyes: the silhouettes perception models (the robot's
# own round parts are MuJoCo's, at sim.slices)


def _rgba(rgb: tuple[float, float, float]) -> list[float]:
    return [*rgb, 1.0]


def _quat(rotation: Rotation) -> np.ndarray:
    return rotation.as_quat(scalar_first=True)


def _add_geom(body: mujoco.MjsBody, name: str, **attributes: object) -> mujoco.MjsGeom:
    geom = body.add_geom(name=name, contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY)
    for key, value in attributes.items():
        setattr(geom, key, value)
    return geom


def wok_mesh(wok: WokModel, segments: int = ROUND_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and faces (M, 3) of a closed bowl shell of ``wok.wall`` with a flat bottom.

    Rings, from the outside bottom round the rim to the inside bottom; faces wind
    counter-clockwise seen from outside the shell.
    """
    profile = [  # (radius, height) along the shell's cross-section
        (wok.bottom_radius, 0.0),
        (wok.rim_radius, wok.depth),
        (wok.rim_radius - wok.wall, wok.depth),
        (wok.bottom_radius - wok.wall, wok.wall),
    ]
    phi = 2 * np.pi * np.arange(segments) / segments
    rings = [np.c_[r * np.cos(phi), r * np.sin(phi), np.full(segments, z)] for r, z in profile]
    centre_out, centre_in = np.array([[0.0, 0.0, 0.0]]), np.array([[0.0, 0.0, wok.wall]])
    vertices = np.vstack([*rings, centre_out, centre_in])
    c_out, c_in = 4 * segments, 4 * segments + 1
    faces = []
    for k in range(segments):
        k1 = (k + 1) % segments
        for ring in range(3):
            a, b = ring * segments, (ring + 1) * segments
            faces += [(a + k, a + k1, b + k1), (a + k, b + k1, b + k)]
        faces.append((c_out, k1, k))  # outside bottom, seen from below
        inner = 3 * segments
        faces.append((c_in, inner + k, inner + k1))  # inside bottom, seen from above
    return vertices, np.array(faces)


def add_wok(spec: mujoco.MjSpec, body: mujoco.MjsBody, wok: WokModel, name: str = "wok") -> None:
    """A bowl (one mesh; it collides as its convex hull) and two handles along y."""
    vertices, faces = wok_mesh(wok)
    spec.add_mesh(name=f"{name}_bowl", uservert=vertices.ravel().tolist(), userface=faces.ravel().tolist())
    _add_geom(body, f"{name}_bowl", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_bowl",
              rgba=_rgba(wok.body_rgb), mass=wok.mass * 0.85)
    # A thin steel lining, for looks only: without it the dark bowl reads as a dome from above.
    lining = dataclasses.replace(wok, rim_radius=wok.rim_radius - 1.2 * wok.wall,
                                 bottom_radius=wok.bottom_radius - 1.2 * wok.wall,
                                 depth=wok.depth - 1.1 * wok.wall, wall=0.001)
    vertices, faces = wok_mesh(lining)
    vertices[:, 2] += 1.1 * wok.wall
    spec.add_mesh(name=f"{name}_lining", uservert=vertices.ravel().tolist(), userface=faces.ravel().tolist())
    body.add_geom(name=f"{name}_lining", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_lining",
                  rgba=[0.42, 0.42, 0.44, 1], contype=0, conaffinity=0, mass=0)
    # The handles: capsules for physics, and for the eyes a capsule mesh of ROUND_SEGMENTS slices (MuJoCo's own
    # capsule at sim.slices has caps of a few stacks, whose outline perception read as ends a quarter of a pixel
    # short: the wok a millimetre nearer the eyes).
    handle_mass = wok.mass * 0.15 / 2
    inner, outer = wok.handle_span
    half = (outer - inner) / 2 - wok.handle_radius  # half the capsule's axis
    vertices, faces = capsule_mesh(wok.handle_radius, half)
    spec.add_mesh(name=f"{name}_handle", uservert=vertices.ravel().tolist(), userface=faces.ravel().tolist())
    along_y = _quat(Rotation.from_euler("x", -90, degrees=True))  # the mesh's z axis along the handle
    for part, sign in (("left", 1.0), ("right", -1.0)):
        y0, y1 = sign * (inner + wok.handle_radius), sign * (outer - wok.handle_radius)  # capsule axis ends
        _add_geom(body, f"{name}_handle_{part}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                  fromto=[0, y0, wok.handle_height, 0, y1, wok.handle_height],
                  size=[wok.handle_radius, 0, 0], rgba=[0, 0, 0, 0], group=3, mass=handle_mass,
                  friction=[1.0, 0.01, 0.0001], condim=4)
        body.add_geom(name=f"{name}_handle_{part}_look", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_handle",
                      pos=[0, (y0 + y1) / 2, wok.handle_height], quat=along_y, rgba=_rgba(wok.handle_rgb),
                      mass=0, contype=0, conaffinity=0)


CUP_SEGMENTS = 20  # the cup's wall, as boxes round its axis


def cylinder_mesh(radius: float, half_height: float, segments: int = ROUND_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and faces (M, 3) of a closed cylinder about z, centred at the origin; faces wind
    counter-clockwise seen from outside (MuJoCo keeps the rim's edges sharp and smooths the side)."""
    phi = 2 * np.pi * np.arange(segments) / segments
    ring = np.c_[radius * np.cos(phi), radius * np.sin(phi)]
    vertices = np.vstack([np.c_[ring, np.full(segments, -half_height)], np.c_[ring, np.full(segments, half_height)],
                          [[0.0, 0.0, -half_height], [0.0, 0.0, half_height]]])
    bottom, top = 2 * segments, 2 * segments + 1
    faces = []
    for k in range(segments):
        k1 = (k + 1) % segments
        faces += [(k, k1, segments + k1), (k, segments + k1, segments + k), (bottom, k1, k),
                  (top, segments + k, segments + k1)]
    return vertices, np.array(faces)


def capsule_mesh(radius: float, half_length: float, segments: int = ROUND_SEGMENTS) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (N, 3) and faces (M, 3) of a capsule about z (its axis from -``half_length`` to +``half_length``),
    ``segments`` slices round it and ``segments // 2`` stacks in each round end; faces wind counter-clockwise seen
    from outside."""
    stacks = segments // 2
    phi = 2 * np.pi * np.arange(segments) / segments
    latitudes = np.linspace(-np.pi / 2, np.pi / 2, 2 * stacks + 1)[1:-1]  # poles apart, the equator once
    rings = []
    for k, theta in enumerate(latitudes):  # the equator twice: once for each end of the straight part
        for z in ((-half_length,) if k < stacks - 1 else (half_length,) if k > stacks - 1
                  else (-half_length, half_length)):
            rings.append(np.c_[radius * np.cos(theta) * np.cos(phi), radius * np.cos(theta) * np.sin(phi),
                               np.full(segments, z + radius * np.sin(theta))])
    n = len(rings)
    vertices = np.vstack([*rings, [[0.0, 0.0, -half_length - radius], [0.0, 0.0, half_length + radius]]])
    bottom, top = n * segments, n * segments + 1
    faces = []
    for k in range(segments):
        k1 = (k + 1) % segments
        faces += [(bottom, k1, k), (top, (n - 1) * segments + k, (n - 1) * segments + k1)]
        for ring in range(n - 1):
            a, b = ring * segments, (ring + 1) * segments
            faces += [(a + k, a + k1, b + k1), (a + k, b + k1, b + k)]
    return vertices, np.array(faces)


def add_cup(spec: mujoco.MjSpec, body: mujoco.MjsBody, cup: CupModel, name: str = "cup") -> None:
    """A cylinder for the eyes, with a dark disc on top that reads as the opening; for physics, an open cup
    (a bottom and a ring of boxes standing on it) that holds what is poured into it. Only the bottom touches
    what the cup stands on: walls down to the counter gave 80 of a wok run's 108 contacts, and the physics
    step took 3.6 times as long."""
    for part, radius, half, z, rgba, mass in (("body", cup.radius, cup.height / 2, cup.height / 2, _rgba(cup.rgb),
                                                cup.mass),
                                               ("opening", cup.radius * 0.85, 0.001, cup.height + 0.0005,
                                                [0.05, 0.05, 0.08, 1], 0.0)):
        vertices, faces = cylinder_mesh(radius, half)
        spec.add_mesh(name=f"{name}_{part}", uservert=vertices.ravel().tolist(), userface=faces.ravel().tolist())
        body.add_geom(name=f"{name}_{part}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"{name}_{part}",
                      pos=[0, 0, z], rgba=rgba, mass=mass, contype=0, conaffinity=0)
    solid = {"rgba": [0, 0, 0, 0], "mass": 0.0, "condim": 4, "group": 3}
    _add_geom(body, f"{name}_bottom", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[cup.radius, cup.wall / 2, 0],
              pos=[0, 0, cup.wall / 2], **solid)
    middle = cup.radius - cup.wall / 2
    half_chord = cup.radius * np.tan(np.pi / CUP_SEGMENTS)  # the boxes' outer faces close the ring
    for k in range(CUP_SEGMENTS):
        angle = 2 * np.pi * k / CUP_SEGMENTS
        _add_geom(body, f"{name}_wall{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[cup.wall / 2, half_chord, (cup.height - cup.wall) / 2],
                  pos=[middle * np.cos(angle), middle * np.sin(angle), (cup.height + cup.wall) / 2],
                  quat=_quat(Rotation.from_euler("z", angle)), **solid)


def add_carton(spec: mujoco.MjSpec, body: mujoco.MjsBody, carton: CartonModel, name: str = "carton") -> None:
    """A square box with a gable top whose ridge runs along x, all in the carton's colour, for the eyes; for
    physics, a hollow box whose lid leaves a gap along every wall (the gable itself does not collide); its walls
    stand on its bottom, which alone touches what the carton stands on (as the cup's)."""
    half = carton.width / 2
    body_height = carton.body_height
    body.add_geom(name=f"{name}_body", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[half, half, body_height / 2], pos=[0, 0, body_height / 2],
                  rgba=_rgba(carton.rgb), mass=carton.mass, contype=0, conaffinity=0)
    # The roof: a square prism turned 45 degrees about x on the body's top edge; its lower half is inside.
    side = half / np.sqrt(2)
    body.add_geom(name=f"{name}_top", type=mujoco.mjtGeom.mjGEOM_BOX, size=[half, side, side],
                  pos=[0, 0, body_height], quat=_quat(Rotation.from_euler("x", 45, degrees=True)),
                  rgba=_rgba(carton.rgb), contype=0, conaffinity=0, mass=0)
    t = carton.wall
    solid = {"rgba": [0, 0, 0, 0], "mass": 0.0, "condim": 4, "group": 3}
    z, h = (body_height + t) / 2, (body_height - t) / 2  # the walls' middle and half height, above the bottom
    boxes = {"bottom": ([0, 0, t / 2], [half, half, t / 2]),
             "wall_px": ([half - t / 2, 0, z], [t / 2, half, h]),
             "wall_nx": ([-half + t / 2, 0, z], [t / 2, half, h]),
             "wall_py": ([0, half - t / 2, z], [half - t, t / 2, h]),
             "wall_ny": ([0, -half + t / 2, z], [half - t, t / 2, h])}
    # The lid: a plate that leaves a gap of ``opening`` along every wall (the carton pours from its lowest corner).
    lid = half - t - carton.opening
    boxes["lid"] = ([0, 0, body_height - t / 2], [lid, lid, t / 2])
    for part, (pos, size) in boxes.items():
        _add_geom(body, f"{name}_{part}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, **solid)


JUICE_GROUP = EYE_HIDDEN_GROUP  # drawn for people, not by the eye cameras: 120 spheres doubled an image's cost
JUICE_CONTYPE = 4  # juice touches the world and the objects, not the robot; itself if it is a liquid (settings)
JUICE_CONAFFINITY = 1


def juice_grid(carton: CartonModel, count: int, radius: float) -> np.ndarray:
    """(count, 3) particle centres filling the carton from its bottom, layer by layer, in O [m]."""
    inner = carton.width / 2 - carton.wall
    if radius >= inner:
        raise ValueError("juice particles larger than the carton")
    pitch = 2.05 * radius
    per_row = int(2 * (inner - radius) / pitch) + 1
    offsets = (np.arange(per_row) - (per_row - 1) / 2) * pitch
    layer = np.array([(x, y) for x in offsets for y in offsets])
    layers = -(-count // len(layer))
    top = carton.wall + radius + (layers - 1) * pitch
    if top + radius > carton.body_height - carton.wall:
        raise ValueError(f"{count} juice particles of {radius * 1e3:.1f} mm do not fit in the carton")
    points = [np.c_[layer, np.full(len(layer), carton.wall + radius + 0.0005 + k * pitch)] for k in range(layers)]
    return np.vstack(points)[:count]


def add_juice(spec: mujoco.MjSpec, carton: CartonModel, T_kitchen_carton: np.ndarray, count: int, radius: float,
              density: float, rgb: tuple[float, float, float], mutual: bool = True) -> None:
    """``count`` spheres of juice, frictionless, filling the carton at ``T_kitchen_carton``; ``mutual``: they
    touch each other (a liquid with a volume and a level), else they pass through each other.

    A frictionless sphere's spin changes nothing, so each particle moves on three slide joints (x, y, z of the
    kitchen), not a free joint: half the degrees of freedom for the solver."""
    mass = density * 4.0 / 3.0 * np.pi * radius**3
    conaffinity = JUICE_CONAFFINITY | (JUICE_CONTYPE if mutual else 0)
    for k, point in enumerate(juice_grid(carton, count, radius)):
        position = T_kitchen_carton[:3, :3] @ point + T_kitchen_carton[:3, 3]
        body = spec.worldbody.add_body(name=f"juice{k}", pos=position.tolist())
        for axis, direction in zip("xyz", np.eye(3), strict=True):
            body.add_joint(name=f"juice{k}_{axis}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=direction.tolist(),
                           limited=mujoco.mjtLimited.mjLIMITED_FALSE)
        body.add_geom(name=f"juice{k}", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], mass=mass,
                      rgba=_rgba(rgb), contype=JUICE_CONTYPE, conaffinity=conaffinity, condim=1,
                      priority=1, solref=[0.004, 1.0], group=JUICE_GROUP)


def board_image(board: CalibrationBoard, pixels_per_square: int = 24) -> np.ndarray:
    """(H, W, 3) uint8 print of the board; row 0 is the board's +y edge, column 0 its -x edge."""
    k = pixels_per_square
    margin = int(round(board.margin / board.square * k))
    height, width = board.rows * k + 2 * margin, board.columns * k + 2 * margin
    image = np.full((height, width, 3), 255, np.uint8)
    for j in range(board.rows):  # j counts squares from -y
        for i in range(board.columns):
            if (i + j) % 2 == 0:  # the -x, -y square is dark
                row = margin + (board.rows - 1 - j) * k
                col = margin + i * k
                image[row : row + k, col : col + k] = 0
    return image


def add_board(spec: mujoco.MjSpec, board: CalibrationBoard, centre: np.ndarray, facing: np.ndarray,
              name: str = "board") -> np.ndarray:
    """A fixed, self-lit calibration board; returns its true pose T_kitchen_board (4, 4)."""
    image = board_image(board)
    texture = spec.add_texture(name=f"{name}_print", type=mujoco.mjtTexture.mjTEXTURE_2D,
                               width=image.shape[1], height=image.shape[0], nchannel=3)
    texture.data = image.tobytes()
    material = spec.add_material(name=f"{name}_print", emission=0.9, specular=0.0, shininess=0.0)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = texture.name
    z = facing / np.linalg.norm(facing)
    x = np.cross([0.0, 0.0, 1.0], z)  # level, to the robot's right as it faces the board
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = transform(np.c_[x, y, z], centre)
    sx, sy = board.size
    body = spec.worldbody.add_body(name=name, pos=centre.tolist(), quat=_quat(Rotation.from_matrix(T[:3, :3])))
    body.add_geom(name=f"{name}_face", type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx / 2, sy / 2, 0.002],
                  pos=[0, 0, -0.002], material=material.name, rgba=[1, 1, 1, 1], contype=0, conaffinity=0)
    body.add_geom(name=f"{name}_back", type=mujoco.mjtGeom.mjGEOM_BOX,
                  size=[sx / 2 + 0.005, sy / 2 + 0.005, 0.003], pos=[0, 0, -0.007], rgba=[0.3, 0.3, 0.32, 1],
                  contype=0, conaffinity=0)
    return T
