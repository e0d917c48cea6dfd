"""The plain values that cross the robot boundary (ARCHITECTURE.md).

Sensors flow from the backend to the controller; commands flow back. Every
value is immutable: arrays are copied and made read-only on construction.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from dualservo.errors import CommandError
from dualservo.robot.profile import SIDES, RobotProfile, Side

_FLOAT = np.dtype(float)


def frozen_array(values: object, shape: tuple[int, ...] | None = None, name: str = "array") -> np.ndarray:
    """A read-only float copy of ``values``, optionally checked against ``shape``.

    An array that is already frozen (float, read-only, owning its memory) is taken as it is: no one can
    write to it, so a copy would only cost time.
    """
    frozen = isinstance(values, np.ndarray) and type(values) is np.ndarray and values.base is None and \
        values.dtype == _FLOAT and not values.flags.writeable
    array: np.ndarray = values if frozen else np.array(values, dtype=float)  # type: ignore[assignment]
    if shape is not None and array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not frozen:
        array.flags.writeable = False
    return array


def freeze(array: np.ndarray) -> np.ndarray:
    """Mark an array that its maker has just built read-only, without copying it; returns it."""
    array.flags.writeable = False
    return array


@dataclass(frozen=True, slots=True)
class Wrench:
    """A wrist force/torque reading in the sensor's frame."""

    force: np.ndarray  # (3,) [N]
    torque: np.ndarray  # (3,) [N m]

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", frozen_array(self.force, (3,), "force"))
        object.__setattr__(self, "torque", frozen_array(self.torque, (3,), "torque"))

    @property
    def vector(self) -> np.ndarray:
        """(6,) force then torque."""
        return np.concatenate([self.force, self.torque])


def _frozen_image(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.flags.writeable or image.base is not None:
        image = image.copy()
        image.setflags(write=False)
    return image


class StereoFrame:
    """One stereo pair with the joint readings at the moment it was captured.

    The camera poses at capture time follow from ``q_capture`` through the
    nominal head-eye model; the frame itself reaches the controller later
    (camera latency), so the current encoders would place it wrongly.

    A frame may be *deferred* (:meth:`deferred`): its images are drawn the first
    time they are looked at, from what the cameras saw at capture, so that a
    simulator need not draw frames no one looks at. To its reader a deferred
    frame is the same as one made with its images.
    """

    __slots__ = ("capture_time", "q_capture", "sequence", "_images", "_draw", "__weakref__")
    capture_time: float  # [s]
    q_capture: np.ndarray  # (nq,) encoder readings at capture time [rad, m]
    sequence: int  # counts frames from 0
    _images: tuple[np.ndarray, np.ndarray] | None
    _draw: Callable[[], tuple[np.ndarray, np.ndarray]] | None

    def __init__(self, left: np.ndarray, right: np.ndarray, capture_time: float, q_capture: np.ndarray,
                 sequence: int) -> None:
        self._set(capture_time, q_capture, sequence, (_frozen_image(left), _frozen_image(right)), None)

    @classmethod
    def deferred(cls, draw: Callable[[], tuple[np.ndarray, np.ndarray]], capture_time: float, q_capture: np.ndarray,
                 sequence: int) -> StereoFrame:
        """A frame whose (left, right) images ``draw()`` gives when first needed (called at most once)."""
        frame = cls.__new__(cls)
        frame._set(capture_time, q_capture, sequence, None, draw)
        return frame

    def with_readings(self, q_capture: np.ndarray) -> StereoFrame:
        """The same images with another estimate of the capture's readings (several readings fitted round the
        capture, say); a deferred frame's images are drawn once, for both. The same readings: this frame."""
        if q_capture is self.q_capture:
            return self
        frame = type(self).__new__(type(self))
        frame._set(self.capture_time, q_capture, self.sequence, self._images,
                   None if self._images is not None else self._pair)
        return frame

    def _set(self, capture_time: float, q_capture: np.ndarray, sequence: int,
             images: tuple[np.ndarray, np.ndarray] | None, draw: Callable[[], tuple[np.ndarray, np.ndarray]] | None,
             ) -> None:
        object.__setattr__(self, "capture_time", float(capture_time))
        object.__setattr__(self, "q_capture", frozen_array(q_capture, name="q_capture"))
        object.__setattr__(self, "sequence", int(sequence))
        object.__setattr__(self, "_images", images)
        object.__setattr__(self, "_draw", draw)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"StereoFrame is immutable: cannot set {name}")

    @property
    def drawn(self) -> bool:
        """Whether the images exist yet (always, for a frame made with them)."""
        return self._images is not None

    def _pair(self) -> tuple[np.ndarray, np.ndarray]:
        if self._images is None:
            assert self._draw is not None
            left, right = self._draw()
            object.__setattr__(self, "_images", (_frozen_image(left), _frozen_image(right)))
            object.__setattr__(self, "_draw", None)
        assert self._images is not None
        return self._images

    @property
    def left(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB"""
        return self._pair()[0]

    @property
    def right(self) -> np.ndarray:
        """(H, W, 3) uint8 RGB"""
        return self._pair()[1]

    def image(self, side: Side) -> np.ndarray:
        return self.left if side == "left" else self.right

    def __repr__(self) -> str:
        return f"StereoFrame(sequence={self.sequence}, capture_time={self.capture_time:.3f}, drawn={self.drawn})"


@dataclass(frozen=True, slots=True)
class SensorReading:
    """Everything the controller may know at one instant."""

    time: float  # [s]
    q: np.ndarray  # (nq,) encoder readings in the description's joint order [rad, m]
    wrenches: Mapping[Side, Wrench]
    stereo: StereoFrame | None  # the newest delivered frame; None before the first

    def __post_init__(self) -> None:
        object.__setattr__(self, "q", frozen_array(self.q, name="q"))


_SIDE_SET = frozenset(SIDES)
_GROUPS = ("arms.left", "arms.right", "head", "hip", "platform_twist")


@dataclass(frozen=True, slots=True)
class Command:
    """What the controller asks of the robot for the next control period.

    Joint velocities are in each group's joint order from the profile. The
    platform twist is expressed in the platform frame P. Hand closure runs
    from 0 (open) to 1 (closed): the hand closes until its fingers meet an
    object, then squeezes with its limited force.
    """

    arms: Mapping[Side, np.ndarray]  # {side: (n_arm,)} [rad/s]
    head: np.ndarray  # (n_head,) [rad/s]
    hip: np.ndarray  # (n_hip,) [rad/s]
    platform_twist: np.ndarray  # (3,) vx, vy [m/s], wz [rad/s]
    hands: Mapping[Side, float]  # closure in [0, 1]
    # a hint: the controller will look at stereo frames captured in the coming period (its gaze is slow), so a
    # simulator may draw them ahead; frames are delivered either way, and a robot may ignore it
    frames_wanted: bool = True

    def __post_init__(self) -> None:
        if self.arms.keys() != _SIDE_SET or self.hands.keys() != _SIDE_SET:
            raise CommandError("a command needs arm velocities and a hand closure for 'left' and 'right'")
        groups = (frozen_array(self.arms["left"]), frozen_array(self.arms["right"]), frozen_array(self.head),
                  frozen_array(self.hip), frozen_array(self.platform_twist))
        if any(v.ndim != 1 for v in groups) or not np.isfinite(np.concatenate(groups)).all():
            for name, values in zip(_GROUPS, groups, strict=True):  # name the culprit
                if values.ndim != 1 or not np.isfinite(values).all():
                    raise CommandError(f"{name}: velocities must be a finite vector, got {values}")
        object.__setattr__(self, "arms", {"left": groups[0], "right": groups[1]})
        for name, values in zip(_GROUPS[2:], groups[2:], strict=True):
            object.__setattr__(self, name, values)
        hands = {}
        for side in SIDES:
            closure = float(self.hands[side])
            if not 0.0 <= closure <= 1.0:
                raise CommandError(f"hands.{side}: closure must lie in [0, 1], got {closure}")
            hands[side] = closure
        object.__setattr__(self, "hands", hands)
        object.__setattr__(self, "frames_wanted", bool(self.frames_wanted))

    @classmethod
    def zero(cls, profile: RobotProfile, hands: Mapping[Side, float] | None = None) -> Command:
        """Stand still (and keep the hands as given, open by default)."""
        return cls(
            arms={side: np.zeros(len(profile.arms[side].joints)) for side in SIDES},
            head=np.zeros(len(profile.head.joints)),
            hip=np.zeros(len(profile.hip.joints)),
            platform_twist=np.zeros(3),
            hands=dict(hands) if hands is not None else {"left": 0.0, "right": 0.0},
        )

    def check_shapes(self, profile: RobotProfile) -> None:
        """Raise :class:`CommandError` unless every group matches the profile."""
        expected = {
            "head": (self.head, len(profile.head.joints)),
            "hip": (self.hip, len(profile.hip.joints)),
            "platform_twist": (self.platform_twist, 3),
        }
        for side in SIDES:
            expected[f"arms.{side}"] = (self.arms[side], len(profile.arms[side].joints))
        for name, (array, n) in expected.items():
            if array.shape != (n,):
                raise CommandError(f"{name}: expected {n} values, got {array.shape[0]}")
