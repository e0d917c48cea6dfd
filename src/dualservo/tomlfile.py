"""A settings-like dataclass kept in a TOML file of its own (calibrations, taught poses)."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar, Self

from dualservo import config


class TomlFile:
    """``load`` and ``save`` for a frozen dataclass (``config.build`` and ``config.dumps``); ``HEADER`` opens the
    file as comments."""

    __slots__ = ()
    HEADER: ClassVar[str] = ""

    @classmethod
    def load(cls, path: Path | str) -> Self:
        return config.build(cls, config.load_toml(Path(path)), source=str(path))

    def save(self, path: Path | str) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(config.dumps(self, self.HEADER))
        return path
