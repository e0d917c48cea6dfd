"""What the controller knows about a robot besides its description file.

A profile names which joints form the platform, the hip, the head and each
arm, which frames of the description are the TCPs, hand markers, wrist
force/torque sensors and cameras, the camera intrinsics and the velocity
limits. Nothing in the controller names a joint of a particular robot: it asks
the profile. Another dual-arm robot with an active head is described by its
own description (MJCF, or a URDF with adapter data) and profile; the parts it
names are in :mod:`dualservo.robot.parts`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from dualservo import config
from dualservo.errors import ModelError, SettingsError, unknown_choice
from dualservo.robot.description import (
    PACKAGE_SCHEME,
    Adapter,
    description_joints,
    load_adapter,
    resolve_package,
)
from dualservo.robot.parts import ArmProfile, CameraProfile, HeadProfile, HipProfile, PlatformProfile

Side = Literal["left", "right"]
SIDES: tuple[Side, Side] = ("left", "right")

ROBOTS_DIR = Path(__file__).resolve().parent.parent / "model" / "robots"


@dataclass(frozen=True, slots=True)
class RobotProfile:
    name: str
    description: str  # MJCF or URDF file, relative to the profile, or a package://NAME/... URI
    base_frame: str
    platform: PlatformProfile
    hip: HipProfile
    head: HeadProfile
    arms: dict[str, ArmProfile]
    cameras: dict[str, CameraProfile]
    postures: dict[str, dict[str, float]] = field(default_factory=dict)  # [deg]
    # Where visual servoing (mode "servo", and teaching) takes the hands' orientation from: "kinematics", forward
    # kinematics as in the paper, or "vision", the balls of every arm's pose_marker_frames fitted (estimation/hand.py)
    # for hands whose grip leaves no room for the arm's FK orientation error
    hand_orientation: str = "kinematics"
    root: str = ""  # folder of the profile file, set by load_profile
    adapter_file: str = "adapter.toml"  # what the description lacks (robot/description.py), beside the profile
    # All joints of the description, in its order (the order of every joint vector).
    joint_names: tuple[str, ...] = field(init=False, default=())
    prismatic: frozenset[str] = field(init=False, default=frozenset())  # joints that slide [m] rather than turn
    adapter: Adapter = field(init=False, default=Adapter())

    def __post_init__(self) -> None:
        for table in ("arms", "cameras"):
            keys = set(getattr(self, table))
            if keys != set(SIDES):
                raise ValueError(f"{table} needs exactly the tables 'left' and 'right', got {sorted(keys)}")
        if self.hand_orientation not in ("kinematics", "vision"):
            raise ValueError(f"hand_orientation must be 'kinematics' or 'vision', got {self.hand_orientation!r}")
        if self.hand_orientation == "vision" and not all(arm.pose_marker_frames for arm in self.arms.values()):
            raise ValueError("hand_orientation = 'vision' needs pose_marker_frames on both arms (the balls that "
                             "show a hand's orientation)")
        if self.root:
            object.__setattr__(self, "adapter", load_adapter(Path(self.root) / self.adapter_file))
            joints = description_joints(self.description_path, self.adapter)
            object.__setattr__(self, "joint_names", tuple(joints))
            object.__setattr__(self, "prismatic", frozenset(j for j, sliding in joints.items() if sliding))

    @property
    def description_path(self) -> Path:
        if self.description.startswith(PACKAGE_SCHEME):
            return resolve_package(self.description)
        return Path(self.root) / self.description

    @property
    def nq(self) -> int:
        return len(self.joint_names)

    def index(self, joints: tuple[str, ...] | list[str]) -> np.ndarray:
        """Positions of ``joints`` in a joint vector of the description's order."""
        order = {name: i for i, name in enumerate(self.joint_names)}
        try:
            return np.array([order[j] for j in joints], dtype=np.intp)
        except KeyError as e:
            raise ModelError(unknown_choice("joint", str(e.args[0]), order)) from None

    def selector(self, joints: tuple[str, ...] | list[str]) -> slice | np.ndarray:
        """What picks ``joints`` out of a joint vector: a slice when they are consecutive (indexing with it
        makes a view, several times cheaper than with an index array), else :meth:`index`."""
        index = self.index(joints)
        if index.size and np.array_equal(index, np.arange(index[0], index[0] + index.size)):
            return slice(int(index[0]), int(index[0]) + index.size)
        return index

    def posture(self, name: str) -> np.ndarray:
        """A named posture as a joint vector [rad, m] (the profile gives degrees, and metres for a prismatic
        joint); joints it does not name are zero."""
        if name not in self.postures:
            raise SettingsError(unknown_choice("posture", name, self.postures))
        q = np.zeros(self.nq)
        for joint, value in self.postures[name].items():
            q[self.index([joint])[0]] = value if joint in self.prismatic else np.radians(value)
        return q

    def arm_max_velocity(self, side: Side) -> np.ndarray:
        """(n,) joint velocity limits of one arm [rad/s]."""
        arm = self.arms[side]
        return np.full(len(arm.joints), np.radians(arm.max_velocity_deg))

    @property
    def head_max_velocity(self) -> np.ndarray:
        return np.radians(np.asarray(self.head.max_velocity_deg))

    @property
    def hip_max_velocity(self) -> np.ndarray:
        """(n,) [rad/s], or [m/s] for a prismatic joint (``hip.max_speed``)."""
        return np.array([self.hip.max_speed if joint in self.prismatic else np.radians(self.hip.max_velocity_deg)
                         for joint in self.hip.joints], dtype=float)


def available_robots() -> list[str]:
    """The robots shipped with dualservo: the folders under ``model/robots`` that hold a profile."""
    return sorted(p.name for p in ROBOTS_DIR.iterdir() if (p / "profile.toml").is_file())


def load_profile(name_or_path: str | Path) -> RobotProfile:
    """Load a profile by robot name (a folder under ``model/robots``) or by file path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = ROBOTS_DIR / str(name_or_path) / "profile.toml"
        if not path.exists():
            raise SettingsError(unknown_choice("robot", str(name_or_path), available_robots()))
    data = config.load_toml(path)
    data["root"] = str(path.parent)
    named = str(data.get("description", ""))
    description = resolve_package(named) if named.startswith(PACKAGE_SCHEME) else path.parent / named
    if "description" in data and not description.is_file():
        raise SettingsError(f"{path}: description: no such file {description}")
    profile = config.build(RobotProfile, data, source=str(path))
    from dualservo.robot.validation import check_names  # it needs this module's classes

    check_names(profile, path)
    return profile
