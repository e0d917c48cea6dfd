"""Object-relative hand poses, taught and stored (paper IV-C, eq. 3 and 4).

For each hand a pre-pose and a grasp pose relative to an object. At run time
they become world targets with the object's current pose (eq. 3):

    T_world_pre = T_world_object @ T_object_pre
    T_world_grasp = T_world_object @ T_object_grasp

and they are taught by measuring, visually, where the hand is relative to the
object (eq. 4): T_object_tcp = inv(T_world_object) @ T_world_tcp.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from dualservo.errors import SettingsError, unknown_choice
from dualservo.geometry import pose_from_vector, pose_vector
from dualservo.robot.profile import SIDES, Side
from dualservo.tomlfile import TomlFile

TASKS_DIR = Path(__file__).resolve().parent.parent / "data" / "tasks"


@dataclass(frozen=True, slots=True)
class RelativePose:
    """A pose in an object's frame, as TOML holds it."""

    translation: tuple[float, float, float]  # [m]
    rotation_vector: tuple[float, float, float]  # [rad]
    matrix: np.ndarray = field(init=False, repr=False, compare=False)  # (4, 4), read-only

    def __post_init__(self) -> None:
        T = pose_from_vector(np.r_[self.rotation_vector, self.translation])
        T.setflags(write=False)
        object.__setattr__(self, "matrix", T)

    @classmethod
    def from_matrix(cls, T: np.ndarray) -> RelativePose:
        r0, r1, r2, t0, t1, t2 = (float(v) for v in pose_vector(T))
        return cls((t0, t1, t2), (r0, r1, r2))


@dataclass(frozen=True, slots=True)
class HandPoses:
    object: str  # the object these poses are relative to
    pre: RelativePose
    grasp: RelativePose
    # the TCP in the object's frame once the fingers have closed on it (closing moves the object in the hand);
    # None: not taught, the relation is measured when the fingers close (tasks that carry the object use it)
    held: RelativePose | None = None


@dataclass(frozen=True, slots=True)
class TaughtTask(TomlFile):
    """What a teaching run stores for a two-handed task."""

    HEADER: ClassVar[str] = (
        "Object-relative hand poses (paper IV-C, eq. 3-4), measured visually by `dualservo teach`.\n"
        "Poses: the TCP in the object's frame (translation [m], rotation vector [rad]); approach: the\n"
        "grasp targets' centre in the platform frame after the platform approach [m]."
    )

    task: str
    robot: str
    left: HandPoses
    right: HandPoses
    approach: tuple[float, float] = (0.53, 0.0)  # [m] grasp targets' centre in the platform frame after approach
    approach_yaw_deg: float = 0.0  # the (first) object's yaw in the platform frame when taught
    taught: str = ""  # how and on what it was taught
    # Taught poses of the manipulation after the grasp, by name (the pour: the cup in the platform frame, the
    # carton in the cup's frame); each task says which it needs
    poses: dict[str, RelativePose] = field(default_factory=dict)
    objects: tuple[str, ...] = field(init=False, repr=False, compare=False)  # the hands' objects, each once

    def __post_init__(self) -> None:
        object.__setattr__(self, "objects", tuple(dict.fromkeys(self.hand(s).object for s in SIDES)))

    def hand(self, side: Side) -> HandPoses:
        return self.left if side == "left" else self.right

    def pose(self, name: str) -> np.ndarray:
        """(4, 4) a taught manipulation pose, by name."""
        if name not in self.poses:
            raise SettingsError(f"task {self.task!r}: no taught pose {name!r} (it has: "
                                f"{', '.join(self.poses) or 'none'}); teach the task again")
        return self.poses[name].matrix

    def targets(self, side: Side, T_world_object: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. (3): (T_world_pre, T_world_grasp) of one hand for the object's pose."""
        hand = self.hand(side)
        return T_world_object @ hand.pre.matrix, T_world_object @ hand.grasp.matrix


def shipped_task(name: str, robot: str) -> Path:
    """Where the task taught on a robot ships: ``data/tasks/<robot>/<name>.toml``."""
    return TASKS_DIR / robot / f"{name}.toml"


def load_task(name_or_path: str, robot: str) -> TaughtTask:
    """A task shipped for ``robot`` by name (``wok``, ``pour``) or a task file by path."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = shipped_task(name_or_path, robot)
        if not path.exists():
            known = sorted(p.stem for p in (TASKS_DIR / robot).glob("*.toml"))
            raise SettingsError(unknown_choice(f"task shipped for {robot}", str(name_or_path), known)
                                + "; teach it on the robot (`dualservo teach`, or `run --teach`)")
    if not path.is_file():
        raise SettingsError(f"{path}: no such task file (a shipped task by name: wok, pour; or a taught file)")
    return TaughtTask.load(path)
