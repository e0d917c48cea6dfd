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
    handle_length: float = 0.09  # [m] beyond the rim
    handle_inset: float = 0.01  # [m] the handle's capsule starts this far inside the rim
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
    def handle_span(self) -> tuple[float, float]:
        """(inner, outer) distance of a handle's ends from the wok's axis [m], round ends included."""
        return (self.rim_radius - self.handle_inset - self.handle_radius, self.rim_radius + self.handle_length)

    @property
    def handle_centres_O(self) -> np.ndarray:
        """(2, 3) centres of the left (+y) and right (-y) handles in O [m]."""
        y = self.rim_radius + self.handle_length / 2
        return np.array([[0.0, y, self.handle_height], [0.0, -y, self.handle_height]])


@dataclass(frozen=True, slots=True)
class CupModel:
    """An upright cylindrical cup, open at the top."""

    radius: float = 0.04  # [m] outside
    height: float = 0.10  # [m]
    wall: float = 0.004  # [m] wall and bottom thickness
    mass: float = 0.15  # [kg]
    rgb: tuple[float, float, float] = (0.10, 0.30, 0.90)

    def __post_init__(self) -> None:
        if min(self.radius, self.height, self.mass, self.wall) <= 0:
            raise ValueError("cup dimensions and mass must be positive")
        if 2 * self.wall >= self.radius:
            raise ValueError("the cup's wall must be thinner than half its radius")
        _check_rgb(self.rgb, "rgb")

    @property
    def inner_radius(self) -> float:
        return self.radius - self.wall


@dataclass(frozen=True, slots=True)
class CartonModel:
    """A juice carton: a box with a square base and a gable top, printed in one colour.

    Inside, it is a hollow box closed by a lid at the foot of the gable; the lid
    leaves a gap of ``opening`` along all four walls, so that the carton pours from
    whichever edge or corner is lowest (its shape tells its sides apart only modulo
    a quarter turn).
    """

    width: float = 0.07  # [m]
    height: float = 0.20  # [m]
    wall: float = 0.003  # [m]
    opening: float = 0.02  # [m] the gap round the lid
    mass: float = 0.35  # [kg] empty
    rgb: tuple[float, float, float] = (1.00, 0.50, 0.05)

    def __post_init__(self) -> None:
        if min(self.width, self.height, self.mass, self.wall) <= 0 or self.height <= self.width:
            raise ValueError("carton dimensions and mass must be positive, and it must be taller than wide")
        if not 0 < self.opening < self.width / 2 - self.wall:
            raise ValueError("opening must be positive and leave a lid")
        _check_rgb(self.rgb, "rgb")

    @property
    def body_height(self) -> float:
        """Height of the box below its right-angled gable top [m]; the ridge runs along x at ``height``."""
        return self.height - self.width / 2


@dataclass(frozen=True, slots=True)
class CalibrationBoard:
    """A planar checkerboard for head-eye calibration (paper II-C).

    Board frame B: origin at the board's centre, x along the ``columns``
    squares, y along the ``rows``, z out of the printed face. The square at the
    -x, -y corner is dark. With an odd and an even count the pattern has no
    half-turn symmetry, so its corners can be numbered without ambiguity.
    """

    columns: int = 9  # squares along x
    rows: int = 6  # squares along y
    square: float = 0.03  # [m]
    margin: float = 0.025  # [m] white border round the squares

    def __post_init__(self) -> None:
        if self.columns < 3 or self.rows < 3 or (self.columns + self.rows) % 2 == 0:
            raise ValueError("need at least 3 x 3 squares, one count odd and the other even")
        if self.square <= 0 or self.margin < 0:
            raise ValueError("square must be positive and margin not negative")

    @property
    def pattern(self) -> tuple[int, int]:
        """Inner corners (per row, rows), as OpenCV's chessboard functions count them."""
        return (self.columns - 1, self.rows - 1)

    @property
    def corners_B(self) -> np.ndarray:
        """(N, 3) inner corners in B, row by row from the -x, -y end [m]."""
        nx, ny = self.pattern
        x = (np.arange(nx) + 1 - self.columns / 2) * self.square
        y = (np.arange(ny) + 1 - self.rows / 2) * self.square
        return np.array([[xi, yj, 0.0] for yj in y for xi in x])

    @property
    def size(self) -> tuple[float, float]:
        """Printed size with margins (x, y) [m]."""
        return (self.columns * self.square + 2 * self.margin, self.rows * self.square + 2 * self.margin)


@dataclass(frozen=True, slots=True)
class ObjectCatalog:
    """Every object model, by name."""

    wok: WokModel = field(default_factory=WokModel)
    cup: CupModel = field(default_factory=CupModel)
    carton: CartonModel = field(default_factory=CartonModel)
    board: CalibrationBoard = field(default_factory=CalibrationBoard)

    @staticmethod
    def names() -> tuple[str, ...]:
        return ("wok", "cup", "carton")
