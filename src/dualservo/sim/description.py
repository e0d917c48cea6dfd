"""The robot as MuJoCo loads it: its description, and for a URDF the adapter's physical parts.

An MJCF description written for this project (ARMAR-III) already holds its
drives, sensors, sites and cameras and is loaded as it is. A URDF is first
given the adapter's kinematics (:func:`dualservo.model.description.urdf_text`,
the tree Pinocchio loads too) and then, here, what only a simulator needs:

* a site on every frame the profile or the adapter names (the simulator's
  truth, its sensors and the reality gap find frames as sites),
* a coloured ball of the frame's name on each marker frame, with its post,
* an eye camera on each camera frame (OpenCV axes, the profile's field of view),
* a position servo named after each joint, with the joint's damping and
  armature and its bodies' gravity compensation (adapter ``drives``),
* a force and a torque sensor on each adapter ``force_torque_frames`` site,
* collision bits: the robot touches the world but never itself.

A joint without a drive is an error that names it: every joint is a motor here.
"""

from __future__ import annotations

import re

import mujoco
import numpy as np

from dualservo.errors import ModelError, SettingsError, unknown_choice
from dualservo.robot.description import Adapter, Drive, is_urdf, urdf_text
from dualservo.robot.profile import SIDES, RobotProfile

ROBOT_CONTYPE = 2  # robot geoms touch world geoms (sim/objects.py: contype 1, conaffinity 3), never each other
ROBOT_CONAFFINITY = 1
COMPILER = ('<mujoco><compiler angle="radian" strippath="false" fusestatic="false" discardvisual="false"'
            ' balanceinertia="true" autolimits="true"/></mujoco>')


def robot_spec(profile: RobotProfile) -> mujoco.MjSpec:
    """The robot's MjSpec, ready for the kitchen to be added around it."""
    path = profile.description_path
    try:
        if not is_urdf(path):
            return mujoco.MjSpec.from_file(str(path))
        text = re.sub(r"(<robot\b[^>]*>)", lambda m: m.group(1) + COMPILER, urdf_text(path, profile.adapter),
                      count=1)
        spec = mujoco.MjSpec.from_string(text)
    except ValueError as e:  # MuJoCo reports parse errors as ValueError with its own text
        raise SettingsError(f"{path}: MuJoCo cannot load the description: {e}") from None
    _adapt(spec, profile, profile.adapter)
    return spec


def _adapt(spec: mujoco.MjSpec, profile: RobotProfile, adapter: Adapter) -> None:
    for geom in spec.geoms:
        collides = geom.group in adapter.collision_groups
        geom.contype, geom.conaffinity = (ROBOT_CONTYPE, ROBOT_CONAFFINITY) if collides else (0, 0)
        if adapter.rgba is not None:
            geom.rgba = list(adapter.rgba)
            geom.material = ""
    frames = {profile.base_frame, *adapter.frames, *adapter.force_torque_frames}
    for side in SIDES:
        arm = profile.arms[side]
        frames |= {arm.tcp_frame, arm.ft_frame, *arm.marker_frames}
        frames.add(profile.cameras[side].frame)
    for frame in sorted(frames):
        _body(spec, frame).add_site(name=frame, size=[0.003, 0, 0])
    for frame, ball in adapter.balls.items():
        body = _body(spec, frame)
        body.add_geom(name=frame, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[ball.radius, 0, 0], rgba=list(ball.rgba),
                      contype=0, conaffinity=0, mass=0)
        if ball.post > 0:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, fromto=[0, 0, -ball.radius - ball.post, 0, 0, 0],
                          size=[0.004, 0, 0], rgba=[0.2, 0.2, 0.2, 1], contype=0, conaffinity=0, mass=0)
    for side in SIDES:
        camera = profile.cameras[side]
        fovy = np.degrees(2 * np.arctan2(camera.height / 2, camera.fy))
        # MuJoCo's camera looks down its -z with y up: the OpenCV frame turned half round its x
        _body(spec, camera.frame).add_camera(name=camera.device, quat=[0, 1, 0, 0], fovy=float(fovy))
    _add_drives(spec, adapter.drives)
    for frame in adapter.force_torque_frames:
        for kind, prefix in ((mujoco.mjtSensor.mjSENS_FORCE, "force"), (mujoco.mjtSensor.mjSENS_TORQUE, "torque")):
            spec.add_sensor(name=f"{prefix}_{frame}", type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname=frame)


def _body(spec: mujoco.MjSpec, name: str) -> mujoco.MjsBody:
    body = spec.body(name)
    if body is None:
        raise ModelError(f"the robot description: {unknown_choice('link', name, [b.name for b in spec.bodies])}")
    return body


def _add_drives(spec: mujoco.MjSpec, drives: dict[str, Drive]) -> None:
    joints = {j.name: j for j in spec.joints}
    driven: dict[str, str] = {}
    for group, drive in drives.items():
        for name in drive.joints:
            if name not in joints:
                raise ModelError(f"adapter drives.{group}: {unknown_choice('joint', name, joints)}")
            if name in driven:
                raise ModelError(f"adapter drives.{group}: joint {name!r} is driven by drives.{driven[name]} too")
            driven[name] = group
            joint = joints[name]
            joint.damping[:] = drive.damping
            joint.armature = drive.armature
            joint.parent.gravcomp = drive.gravity_compensation
            actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            actuator.set_to_position(kp=drive.kp, kv=drive.kv)
            if drive.force_limit > 0:
                actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
                actuator.forcerange = [-drive.force_limit, drive.force_limit]
    missing = sorted(set(joints) - set(driven))
    if missing:
        raise ModelError(f"adapter drives: every joint needs a drive; none for {', '.join(missing)}")
