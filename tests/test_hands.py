"""Physical grasps: fingers close on objects through contacts and friction, no welds."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from dualservo.model import NominalModel
from dualservo.model.ik import solve_ik
from dualservo.robot import Command, RobotProfile
from dualservo.sim import SimBackend, SimTruth
from dualservo.sim.operator import SimOperator
from tests.conftest import settings

SIDE = "right"


def _hold(backend: SimBackend, command: Command, ticks: int) -> None:
    for _ in range(ticks):
        backend.send(command)
        backend.step()


def _touching(backend: SimBackend, geom: str) -> set[str]:
    """Names of the bodies whose geoms touch ``geom`` now."""
    model, data = backend.model, backend.data
    target = model.geom(geom).id
    bodies = set()
    for k in range(data.ncon):
        g1, g2 = int(data.contact.geom1[k]), int(data.contact.geom2[k])
        if target in (g1, g2):
            other = g2 if g1 == target else g1
            bodies.add(model.body(model.geom_bodyid[other]).name)
    return bodies


def _touching_object(backend: SimBackend, name: str) -> set[str]:
    """Names of the bodies touching any collision geom of the object ``name``."""
    model = backend.model
    body = model.body(name).id
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body and model.geom_contype[g]]
    assert geoms
    return set().union(*(_touching(backend, model.geom(g).name) for g in geoms))


def _reach(backend: SimBackend, nominal: NominalModel, T_world_tcp: np.ndarray) -> None:
    """Put the right arm where nominal IK says the TCP reaches ``T_world_tcp`` (gap off: exactly)."""
    profile = backend.profile
    state = nominal.state(backend.read().q)
    result = solve_ik(state, profile.arms[SIDE].tcp_frame, T_world_tcp, profile.index(profile.arms[SIDE].joints))
    assert result.converged
    SimOperator(backend).place_robot(result.q)


def _lift_command(profile: RobotProfile) -> Command:
    """Raise the right arm with the shoulder while the hand stays closed."""
    arms = {"left": np.zeros(7), "right": np.array([-0.25, 0, 0, 0, 0, 0, 0])}
    return Command(arms=arms, head=np.zeros(len(profile.head.joints)), hip=np.zeros(3),
                   platform_twist=np.zeros(3), hands={"left": 0.0, "right": 1.0})


def _rise_command(backend: SimBackend, nominal: NominalModel, speed: float = 0.08) -> Command:
    """The right hand closed, its arm raising the TCP straight up at ``speed`` [m/s] (damped least squares on the
    nominal Jacobian where it stands: any arm, whichever joint lifts it)."""
    profile = backend.profile
    columns = profile.index(profile.arms[SIDE].joints)
    J = nominal.state(backend.read().q).jacobian(profile.arms[SIDE].tcp_frame, columns)
    qd = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), np.array([0.0, 0.0, speed, 0.0, 0.0, 0.0]))
    zero = Command.zero(profile, hands={"left": 0.0, "right": 1.0})
    return Command(arms={"left": zero.arms["left"], "right": qd}, head=zero.head, hip=zero.hip,
                   platform_twist=zero.platform_twist, hands=zero.hands)


def test_a_closed_hand_holds_the_wok_handle_from_both_sides(any_profile: RobotProfile) -> None:
    """Each robot's right hand at the wok's right handle as its designs take it (level, or pitched down by its
    ``handle_pitch_deg``), gap off: open, no jaw touches; closed, both jaws do (the profile's ``jaw_links``);
    the arm raising the TCP lifts that side of the wok by 5 cm or more, still held from both sides."""
    profile = any_profile
    nominal = NominalModel(profile)
    backend = SimBackend(settings(robot=profile.name, **{"sim.gap.preset": "off"}), profile)
    truth, operator = SimTruth(backend), SimOperator(backend)
    upper, lower = (set(links) for links in profile.arms[SIDE].jaw_links)
    T_tcp = np.eye(4)  # pointing forward: the upper jaw (fingers) above the handle, the lower (thumb) below
    T_tcp[:3, :3] = Rotation.from_euler("y", profile.arms[SIDE].handle_pitch_deg, degrees=True).as_matrix()
    T_tcp[:3, 3] = [0.52, -0.2, 0.97]
    _reach(backend, nominal, T_tcp)
    T_wok = np.eye(4)
    T_wok[:3, 3] = truth.T_kitchen_tcp(SIDE)[:3, 3] - backend.settings.objects.wok.handle_centres_O[1]
    operator.place_object("wok", T_wok)
    _hold(backend, Command.zero(profile), 30)
    assert _touching(backend, "wok_handle_right") & (upper | lower) == set()
    _hold(backend, Command.zero(profile, hands={"left": 0.0, "right": 1.0}), 60)
    touching = _touching(backend, "wok_handle_right")
    print(f"\n{profile.name}: wok handle touched by {sorted(touching)}")
    assert touching & upper and touching & lower
    for _ in range(8):  # 0.8 s, the arm's velocities renewed every 0.1 s
        _hold(backend, _rise_command(backend, nominal), 10)
    _hold(backend, Command.zero(profile, hands={"left": 0.0, "right": 1.0}), 50)
    # One hand lifts one side of the wok (the far rim stays on the counter) and still holds the handle.
    handle = truth.T_kitchen_object("wok") @ np.r_[backend.settings.objects.wok.handle_centres_O[1], 1]
    print(f"handle raised by {(handle[2] - T_tcp[2, 3]) * 1e3:.0f} mm")
    assert handle[2] - T_tcp[2, 3] > 0.05
    touching = _touching(backend, "wok_handle_right")
    assert touching & upper and touching & lower
    backend.close()


def test_a_cup_grasped_and_lifted_moves_with_the_hand(profile: RobotProfile, nominal: NominalModel) -> None:
    backend = SimBackend(settings(**{"sim.gap.preset": "off"}), profile)
    truth, operator = SimTruth(backend), SimOperator(backend)
    T_tcp = np.eye(4)
    T_tcp[:3, :3] = Rotation.from_euler("x", -90, degrees=True).as_matrix()  # fingers left, thumb right
    T_tcp[:3, 3] = [0.5, -0.18, 0.95]
    _reach(backend, nominal, T_tcp)
    T_away = np.eye(4)
    T_away[:3, 3] = [0.75, 0.3, 0.9]
    operator.place_object("wok", T_away)
    T_cup = np.eye(4)
    T_tcp_true = truth.T_kitchen_tcp(SIDE)
    T_cup[:3, 3] = T_tcp_true[:3, 3] + 0.02 * T_tcp_true[:3, 0]
    T_cup[2, 3] = backend.settings.scene.counter.height
    operator.place_object("cup", T_cup)
    _hold(backend, Command.zero(profile, hands={"left": 0.0, "right": 1.0}), 60)
    hand_to_cup = np.linalg.inv(truth.T_kitchen_tcp(SIDE)) @ truth.T_kitchen_object("cup")
    start_z = truth.T_kitchen_object("cup")[2, 3]
    _hold(backend, _lift_command(profile), 80)
    _hold(backend, Command.zero(profile, hands={"left": 0.0, "right": 1.0}), 100)
    lifted = truth.T_kitchen_object("cup")[2, 3] - start_z
    moved = np.linalg.inv(truth.T_kitchen_tcp(SIDE)) @ truth.T_kitchen_object("cup")
    slip = float(np.linalg.norm(moved[:3, 3] - hand_to_cup[:3, 3]))
    print(f"\ncup lifted {lifted * 1e3:.0f} mm, slipped {slip * 1e3:.1f} mm in the hand")
    assert lifted > 0.05
    assert slip < 0.005
    touching = _touching_object(backend, "cup")
    assert "world" not in touching  # off the counter, held only by the hand
    assert touching & {"finger_a_r", "finger_a2_r", "finger_b_r", "finger_b2_r"} and touching & {"thumb_r", "thumb_2_r"}
    backend.close()
