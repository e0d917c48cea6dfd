"""dualservo: dual-arm position-based visual servoing for humanoid robots.

After Vahrenkamp et al., "Visual Servoing for Dual Arm Motions on a Humanoid
Robot" (Humanoids 2009). The controller sees only what a real robot gives it
(images, encoders, wrenches, time); the simulator in :mod:`dualservo.sim` is
one backend behind :class:`dualservo.robot.RobotBackend`.
"""

__version__ = "0.1.0"
