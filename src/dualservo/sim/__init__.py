"""The MuJoCo simulation: an ARMAR-III-like humanoid in a kitchen.

This is the only package that imports ``mujoco``. It implements the robot
boundary (:class:`SimBackend`) and, apart from it, ground truth for
evaluation (:class:`SimTruth`), which the control loop never sees.

Importing the package only picks the OpenGL platform; ``mujoco`` itself is
loaded when :class:`SimBackend` or :class:`SimTruth` is first used, so that
reading settings never pulls in the simulator.
"""

from typing import Any

from dualservo.sim.gl import choose_gl_backend

choose_gl_backend()

__all__ = ["SimBackend", "SimTruth"]


def __getattr__(name: str) -> Any:
    if name == "SimBackend":
        from dualservo.sim.backend import SimBackend

        return SimBackend
    if name == "SimTruth":
        from dualservo.sim.truth import SimTruth

        return SimTruth
    raise AttributeError(name)
