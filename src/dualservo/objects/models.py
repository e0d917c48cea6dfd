"""The objects the robot handles: geometry and appearance, as both sides know them.

An object model is what a real robot's object database holds (shape, size,
colours). The simulator builds its bodies from it; perception recognizes by
it. Where an object *is* belongs to the scene settings, which only the
simulator reads.

Object frames O: origin at the centre of the object's base, z up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _check_rgb(rgb: tuple[float, float, float], name: str) -> None:
    if not all(0.0 <= c <= 1.0 for c in rgb):
        raise ValueError(f"{name} components must lie in [0, 1]")


@dataclass(frozen=True, slots=True)
class WokModel:
    """A wok with two handles along its y axis (paper II-A, Fig. 2a)."""

    rim_radius: float = 0.16  # [m]
    bottom_radius: float = 0.09  # [m]
    depth: float = 0.075  # [m]
    wall: float = 0.005  # [m]
    handle_radius: float = 0.0125  # [m]
    handle_length: float = 0.09  # [m]
    handle_height: float = 0.07  # [m] height of the handle axes above the base
    mass: float = 1.2  # [kg]
    body_rgb: tuple[float, float, float] = (0.16, 0.16, 0.17)
    handle_rgb: tuple[float, float, float] = (0.10, 0.72, 0.22)

    def __post_init__(self) -> None:
        if not 0 < self.bottom_radius < self.rim_radius:
            raise ValueError("need 0 < bottom_radius < rim_radius")
        if min(self.depth, self.wall, self.handle_radius, self.handle_length, self.mass) <= 0:
            raise ValueError("wok dimensions and mass must be positive")
        _check_rgb(self.body_rgb, "body_rgb")
        _check_rgb(self.handle_rgb, "handle_rgb")

    @property
    def handle_centres_O(self) -> np.ndarray:
        """(2, 3) centres of the left (+y) and right (-y) handles in O [m]."""
        y = self.rim_radius + self.handle_length / 2
        return np.array([[0.0, y, self.handle_height], [0.0, -y, self.handle_height]])


@dataclass(frozen=True, slots=True)
class CupModel:
    """An upright cylindrical cup."""

    radius: float = 0.04  # [m]
    height: float = 0.10  # [m]
    mass: float = 0.15  # [kg]
    rgb: tuple[float, float, float] = (0.10, 0.30, 0.90)

    def __post_init__(self) -> None:
        if min(self.radius, self.height, self.mass) <= 0:
            raise ValueError("cup dimensions and mass must be positive")
        _check_rgb(self.rgb, "rgb")


@dataclass(frozen=True, slots=True)
class CartonModel:
    """A juice carton: a box with a square base."""

    width: float = 0.07  # [m]
    height: float = 0.20  # [m]
    mass: float = 0.35  # [kg]
    rgb: tuple[float, float, float] = (1.00, 0.50, 0.05)
    top_rgb: tuple[float, float, float] = (0.92, 0.92, 0.90)

    def __post_init__(self) -> None:
        if min(self.width, self.height, self.mass) <= 0:
            raise ValueError("carton dimensions and mass must be positive")
        _check_rgb(self.rgb, "rgb")
        _check_rgb(self.top_rgb, "top_rgb")


@dataclass(frozen=True, slots=True)
class ObjectCatalog:
    """Every object model, by name."""

    wok: WokModel = field(default_factory=WokModel)
    cup: CupModel = field(default_factory=CupModel)
    carton: CartonModel = field(default_factory=CartonModel)

    @staticmethod
    def names() -> tuple[str, ...]:
        return ("wok", "cup", "carton")
