"""A loaded profile checked against its description: every joint and frame it names exists, no joint is in two
groups. Each problem is one line that names the file and the field."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from dualservo.errors import SettingsError, unknown_choice
from dualservo.robot.description import Adapter, description_frames, is_urdf

if TYPE_CHECKING:
    from dualservo.robot.profile import RobotProfile


def check_names(profile: RobotProfile, path: Path) -> None:
    """Every joint the profile names exists in the description."""
    groups: list[tuple[str, tuple[str, ...]]] = [
        ("platform.joints", profile.platform.joints),
        ("hip.joints", profile.hip.joints),
        ("head.joints", profile.head.joints),
    ]
    for side in sorted(profile.arms):
        groups.append((f"arms.{side}.joints", profile.arms[side].joints))
        groups.append((f"arms.{side}.hand_joints", profile.arms[side].hand_joints))
    for posture, angles in profile.postures.items():
        groups.append((f"postures.{posture}", tuple(angles)))
    known = set(profile.joint_names)
    owner: dict[str, str] = {}
    for where, joints in groups:
        for joint in joints:
            if joint not in known:
                raise SettingsError(f"{path}: {where}: {unknown_choice('joint', joint, known)}")
            if not where.startswith("postures.") and owner.setdefault(joint, where) != where:
                raise SettingsError(f"{path}: {where}: joint {joint!r} is in {owner[joint]} too")
    frames = description_frames(profile.description_path, profile.adapter)
    named = [("base_frame", profile.base_frame)]
    for side in sorted(profile.arms):
        arm = profile.arms[side]
        named += [(f"arms.{side}.tcp_frame", arm.tcp_frame), (f"arms.{side}.marker_frame", arm.marker_frame),
                  (f"arms.{side}.ft_frame", arm.ft_frame), (f"cameras.{side}.frame", profile.cameras[side].frame)]
        named += [(f"arms.{side}.pose_marker_frames", frame) for frame in arm.pose_marker_frames]
        named += [(f"arms.{side}.jaw_links", link) for jaw in arm.jaw_links for link in jaw]
    for where, frame in named:
        if frame not in frames:
            raise SettingsError(f"{path}: {where}: {unknown_choice('frame', frame, frames)}")
    for side in sorted(profile.arms):
        arm = profile.arms[side]
        if not all(arm.jaw_links):
            raise SettingsError(f"{path}: arms.{side}.jaw_links: needs the links on both sides of a grip")
        if is_urdf(profile.description_path) and arm.ft_frame not in profile.adapter.force_torque_frames:
            raise SettingsError(f"{path}: arms.{side}.ft_frame: {arm.ft_frame!r} carries no sensor; name it in the "
                                f"adapter's force_torque_frames")
    sliding = [joint for joint in profile.hip.joints if joint in profile.prismatic]
    if sliding and profile.hip.max_speed <= 0:
        raise SettingsError(f"{path}: hip.max_speed: {sliding[0]!r} slides; give its speed limit in m/s")
    if not is_urdf(profile.description_path) and profile.adapter != Adapter():
        raise SettingsError(f"{path}: an adapter is for a URDF description; {profile.description} is MJCF, which "
                            f"holds its sites, drives and sensors itself")
