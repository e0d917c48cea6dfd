"""A robot's description: its makers' file, and adapter data for what that file lacks.

The description is MJCF written for this project (ARMAR-III) or a URDF from an
installed package (PR2 from ``example-robot-data``), named by a path relative
to the profile or by a ``package://NAME/...`` URI. A URDF made for ROS lacks
what this task needs: a holonomic platform, the frames of the TCPs, wrist
force/torque sensors and hand markers, bounded joints where the file has
continuous ones. The robot's *adapter* (``adapter.toml`` beside the profile)
adds them as data. This module applies the kinematic part of it to the URDF
text, so that Pinocchio (here) and MuJoCo (``sim/description.py``) load the very
same tree; the simulator adds the physical part (drives, sensors, balls,
cameras) on top. Nothing in it names a part of a particular robot.
"""

from __future__ import annotations

import math
import os
import site
import sysconfig
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import pinocchio as pin

from dualservo import config
from dualservo.errors import ModelError, SettingsError, unknown_choice

PACKAGE_SCHEME = "package://"


@dataclass(frozen=True, slots=True)
class AddedPlatform:
    """Three joints put between the world and the description's root link: x, y (prismatic) and yaw."""

    joints: tuple[str, str, str]
    root: str = "odom"  # the new root link, the world's frame W at start-up

    def __post_init__(self) -> None:
        if len(set(self.joints)) != 3:
            raise ValueError("platform.joints needs three different names (x, y, yaw)")


@dataclass(frozen=True, slots=True)
class AddedFrame:
    """A frame fixed on a link of the description: its parent link and its pose there."""

    parent: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [m]
    rpy_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)  # [deg], URDF's fixed-axis roll, pitch, yaw


@dataclass(frozen=True, slots=True)
class Drive:
    """Position servos for a group of joints (the simulator's motors), and their joints' dynamics."""

    joints: tuple[str, ...]
    kp: float  # [N m/rad] or [N/m]
    kv: float  # [N m s/rad] or [N s/m]
    force_limit: float = 0.0  # [N m] or [N]; 0: unlimited
    damping: float = 0.0
    armature: float = 0.0
    gravity_compensation: float = 0.0  # of the joints' bodies, 0 to 1 (stiff balanced drives, a counterbalance)

    def __post_init__(self) -> None:
        if self.kp <= 0 or self.kv < 0 or self.force_limit < 0 or self.damping < 0 or self.armature < 0:
            raise ValueError("kp must be positive; kv, force_limit, damping and armature not negative")
        if not 0.0 <= self.gravity_compensation <= 1.0:
            raise config.InvalidFieldError("gravity_compensation", "must lie in [0, 1]")


@dataclass(frozen=True, slots=True)
class Ball:
    """A coloured ball centred on a frame (a hand marker)."""

    radius: float  # [m]
    rgba: tuple[float, float, float, float]
    post: float = 0.0  # [m] length of a dark post from the ball down the frame's -z to what carries it


@dataclass(frozen=True, slots=True)
class Adapter:
    """What a robot's description lacks for this task, as data (``adapter.toml``)."""

    platform: AddedPlatform | None = None
    frames: dict[str, AddedFrame] = field(default_factory=dict)
    joint_limits_deg: dict[str, tuple[float, float]] = field(default_factory=dict)  # for continuous joints
    drives: dict[str, Drive] = field(default_factory=dict)
    balls: dict[str, Ball] = field(default_factory=dict)  # frame -> ball
    force_torque_frames: tuple[str, ...] = ()  # frames whose body's wrench a 6-axis sensor reads
    collision_groups: tuple[int, ...] = (0,)  # MuJoCo geom groups that collide (URDF collision geometry)
    # The colour of every geom of the description: a URDF's colours are a viewer's, and its reds and blues
    # would be taken for markers and objects. None: the description's own.
    rgba: tuple[float, float, float, float] | None = None


def load_adapter(path: Path) -> Adapter:
    """An adapter file; a missing file is the empty adapter."""
    if not path.is_file():
        return Adapter()
    return config.build(Adapter, config.load_toml(path), source=str(path))


def package_roots() -> list[Path]:
    """Folders where ``package://NAME`` may live: installed wheels' shares (cmeel, as example-robot-data
    installs), this Python's share, and ROS's package paths."""
    roots: list[Path] = []
    for packages in [*site.getsitepackages(), sysconfig.get_paths()["purelib"]]:
        roots.append(Path(packages) / "cmeel.prefix" / "share")
    roots.append(Path(sysconfig.get_paths()["data"]) / "share")
    for variable, suffix in (("ROS_PACKAGE_PATH", ""), ("AMENT_PREFIX_PATH", "share")):
        for entry in os.environ.get(variable, "").split(os.pathsep):
            if entry:
                roots.append(Path(entry) / suffix)
    return list(dict.fromkeys(roots))


def resolve_package(uri: str) -> Path:
    """The file a ``package://NAME/rest`` URI names, in the first root that holds package NAME."""
    name, _, rest = uri.removeprefix(PACKAGE_SCHEME).partition("/")
    for root in package_roots():
        if (root / name).is_dir():
            return root / name / rest
    raise SettingsError(f"{uri}: package {name!r} is not installed (looked in {', '.join(map(str, package_roots()))})")


def is_urdf(path: Path) -> bool:
    return path.suffix.lower() == ".urdf"


def description_frames(path: Path, adapter: Adapter) -> set[str]:
    """The names of the frames a profile may name: a URDF's links and the adapter's frames; an MJCF's bodies
    and sites."""
    if is_urdf(path):
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as e:
            raise ModelError(f"{path}: cannot read the robot description: {e}") from None
        return {str(link.get("name")) for link in root.findall("link")} | set(adapter.frames)
    root = ET.parse(path).getroot()
    return {str(e.get("name")) for tag in ("body", "site") for e in root.iter(tag) if e.get("name")}


def description_joints(path: Path, adapter: Adapter) -> dict[str, bool]:
    """Every joint of the description, in the order of every joint vector (Pinocchio's, for a URDF), and
    whether it is prismatic."""
    if is_urdf(path):
        try:
            model = pin.buildModelFromXML(urdf_text(path, adapter))
        except (RuntimeError, ValueError) as e:  # Pinocchio raises plain RuntimeErrors
            raise ModelError(f"{path}: Pinocchio cannot load the description: {e}") from None
        if model.nq != model.nv:
            raise ModelError(f"{path}: a joint has more coordinates than velocities (a continuous joint?); "
                             "bound it in the adapter's joint_limits_deg")
        return {name: joint.shortname().startswith("JointModelP") for name, joint in
                zip(model.names[1:], model.joints[1:], strict=True)}
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise ModelError(f"{path}: cannot read the robot description: {e}") from None
    worldbody = root.find("worldbody")
    if worldbody is None:
        raise ModelError(f"{path}: the robot description has no <worldbody>")
    names = {}
    for joint in worldbody.iter("joint"):
        name = joint.get("name")
        if not name:
            raise ModelError(f"{path}: every joint of the robot description needs a name")
        names[name] = joint.get("type") == "slide"
    return names


def urdf_text(path: Path, adapter: Adapter) -> str:
    """The URDF at ``path`` with the adapter's kinematics applied and every package URI made a file path.

    The platform's three joints become the root of the tree, the added frames fixed links, and the
    continuous joints named in ``joint_limits_deg`` revolute ones with those limits.
    """
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as e:
        raise ModelError(f"{path}: cannot read the robot description: {e}") from None
    links = {link.get("name") for link in root.findall("link")}
    joints = {joint.get("name"): joint for joint in root.findall("joint")}  # not a transmission's <joint>
    for name, (lower, upper) in adapter.joint_limits_deg.items():
        _bound(joints, name, math.radians(lower), math.radians(upper), path)
    for name, frame in adapter.frames.items():
        if frame.parent not in links:
            raise ModelError(f"{path}: adapter frame {name!r}: {unknown_choice('link', frame.parent, links)}")
        _add_fixed(root, name, frame)
    if adapter.platform is not None:
        _add_platform(root, adapter.platform, _root_link(root, path))
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        if filename.startswith(PACKAGE_SCHEME):
            mesh.set("filename", str(resolve_package(filename)))
        elif filename and not Path(filename).is_absolute():
            mesh.set("filename", str(path.parent / filename))
    return ET.tostring(root, encoding="unicode")


def _bound(joints: dict[str | None, ET.Element], name: str, lower: float, upper: float, path: Path) -> None:
    joint = joints.get(name)
    if joint is None:
        raise ModelError(f"{path}: adapter joint_limits_deg: {unknown_choice('joint', name, joints)}")
    joint.set("type", "revolute")
    limit = joint.find("limit")
    if limit is None:
        limit = ET.SubElement(joint, "limit", effort="100", velocity="1")
    limit.set("lower", repr(lower))
    limit.set("upper", repr(upper))


def _add_fixed(root: ET.Element, name: str, frame: AddedFrame) -> None:
    ET.SubElement(root, "link", name=name)
    joint = ET.SubElement(root, "joint", name=f"{name}_fixed", type="fixed")
    rpy = " ".join(repr(math.radians(a)) for a in frame.rpy_deg)
    ET.SubElement(joint, "origin", xyz=" ".join(map(repr, frame.xyz)), rpy=rpy)
    ET.SubElement(joint, "parent", link=frame.parent)
    ET.SubElement(joint, "child", link=name)


def _root_link(root: ET.Element, path: Path) -> str:
    children = {child.get("link") for child in root.findall("joint/child")}
    roots = [link.get("name") for link in root.findall("link") if link.get("name") not in children]
    if len(roots) != 1:
        raise ModelError(f"{path}: the description needs exactly one root link, found {roots}")
    return str(roots[0])


def _add_platform(root: ET.Element, platform: AddedPlatform, base: str) -> None:
    """x and y slide and yaw turns between the new root and the old one (massless links between)."""
    x, y, yaw = platform.joints
    parents = [platform.root, f"{x}_link", f"{y}_link"]
    ET.SubElement(root, "link", name=platform.root)
    for joint_name, axis, kind, parent, child in ((x, "1 0 0", "prismatic", parents[0], parents[1]),
                                                  (y, "0 1 0", "prismatic", parents[1], parents[2]),
                                                  (yaw, "0 0 1", "revolute", parents[2], base)):
        if child != base:  # MuJoCo wants mass on a body that moves; kinematics do not care
            link = ET.SubElement(ET.SubElement(root, "link", name=child), "inertial")
            ET.SubElement(link, "mass", value="0.01")
            ET.SubElement(link, "inertia", ixx="1e-5", iyy="1e-5", izz="1e-5", ixy="0", ixz="0", iyz="0")
        joint = ET.SubElement(root, "joint", name=joint_name, type=kind)
        ET.SubElement(joint, "parent", link=parent)
        ET.SubElement(joint, "child", link=child)
        ET.SubElement(joint, "axis", xyz=axis)
        ET.SubElement(joint, "limit", lower="-1e3", upper="1e3", effort="1e4", velocity="1")
