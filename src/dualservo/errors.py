"""The one error family dualservo raises on purpose.

Every message is meant for a person: it names the file, field or frame at
fault and, where there is a fixed set of valid choices, lists them.
"""

from collections.abc import Iterable


class DualservoError(Exception):
    """Base class of every error dualservo raises on purpose."""


class SettingsError(DualservoError):
    """A settings, profile or catalog file is malformed or names something unknown."""


class ModelError(DualservoError):
    """The robot description or the profile does not fit together (unknown frame, joint)."""


class CommandError(DualservoError):
    """A command that must not reach the robot (wrong shape, not finite)."""


def unknown_choice(kind: str, name: str, choices: Iterable[object]) -> str:
    """A message for an unknown name that lists the valid ones."""
    listed = ", ".join(sorted(str(c) for c in choices))
    return f"unknown {kind} {name!r}; valid choices: {listed}"


class HelperStoppedError(DualservoError):
    """A helper process (perception's, the eye-drawing one) died, or did not answer in time."""
