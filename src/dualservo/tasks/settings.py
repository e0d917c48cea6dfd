"""Settings of the tasks: switching thresholds and timing (paper IV-D, IV-E)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, slots=True)
class RecoverySettings:
    """When a hand counts as stuck, and how often the grasp backs off and tries again."""

    stall_s: float = 4.0  # [s] without getting stall_progress closer to its target
    stall_progress: float = 0.002  # [m]
    contact_force: float = 3.0  # [N] pushing back against the hand's way to its target ...
    contact_s: float = 1.5  # [s] ... for this long
    # [s] a hand on its way to its pre-pose, in free space where nothing should touch it, that meets contact_force
    # or more (from any side) this long is in something's way: it backs off sooner (a finger had pressed on the
    # carton's top edge for 1.5 s, its chattering contact up to 10.8 N)
    free_contact_s: float = 0.3
    stale_object_s: float = 3.0  # [s] a hand touches something while its object has not been seen this long
    target_jump: float = 0.005  # [m] a target that moves this far at once is a new target (watched afresh)
    retreat_timeout_s: float = 5.0  # [s] to get back to the pre-poses
    contradictions: int = 2  # frames that saw an object away from its track: it moved, look again
    empty_closure: float = 0.9  # a hand whose fingers closed this far (0 open, 1 closed) holds nothing
    relook_s: float = 8.0  # [s] to see the objects again after backing off: first where they were, then around
    look_around: float = 0.15  # [m] how far around the last place the gaze looks for them
    # [m] objects not seen again from where the hands backed off to (a hand in front of a handle hides part of it in
    # both eyes): the hands move this much further from the objects' centre, sideways, and the look starts over
    withdraw: float = 0.08
    # a hand pushed by more than sidestep_force aims its next attempt this much further along the push (away from
    # the obstacle: the counter under a thumb pushes it up), up to max_sidestep in all
    sidestep: float = 0.004  # [m]
    sidestep_force: float = 1.0  # [N]
    max_sidestep: float = 0.012  # [m]
    attempts: int = 3  # grasps tried before a safe stop

    def __post_init__(self) -> None:
        for name in ("stall_s", "stall_progress", "contact_force", "contact_s", "free_contact_s", "stale_object_s",
                     "target_jump",
                     "retreat_timeout_s", "relook_s", "look_around", "withdraw"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")
        if self.attempts < 1:
            raise ValueError("attempts must be at least 1")


@dataclass(frozen=True, slots=True)
class GraspSettings:
    init_view_s: float = 0.8  # [s] looking at the whole object before servoing (IV-D1)
    init_wait_s: float = 4.0  # [s] longer than init_view_s without seeing the objects: give up
    object_fresh_s: float = 0.3  # [s] the objects must have been seen this recently to start
    pre_tolerance: float = 0.012  # [m] pre-pose reached
    pre_rotation_deg: float = 4.0
    grasp_tolerance: float = 0.0025  # [m] grasp pose reached: close the fingers
    grasp_rotation_deg: float = 3.0
    grasp_settled: float = 0.001  # [m] at the grasp poses, close at once when both hands are this close ...
    settle_s: float = 0.5  # [s] ... or once both have been within grasp_tolerance this long
    fresh_fix_travel: float = 0.01  # [m] the last visual fix must be this recent (kinematic travel) to close
    close_s: float = 1.0  # [s] fingers closing
    timeout_s: float = 30.0  # [s] for one attempt
    # a hand that starts an attempt in front of the counter and lower than its top + clear_height (or beneath the
    # top) first rises to that height, clear_front in front of the edge, before it heads for its pre-pose: its
    # way there would sweep the fingers into the counter's edge [m]; 0: straight to the pre-pose
    clear_height: float = 0.10
    clear_front: float = 0.03
    recovery: RecoverySettings = field(default_factory=RecoverySettings)

    def __post_init__(self) -> None:
        for name in ("init_view_s", "init_wait_s", "object_fresh_s", "pre_tolerance", "grasp_tolerance", "close_s",
                     "timeout_s", "grasp_settled", "settle_s"):
            if getattr(self, name) <= 0:
                raise ValueError(f"{name} must be positive")
        if min(self.clear_height, self.clear_front) < 0:
            raise ValueError("clear_height and clear_front must not be negative")


@dataclass(frozen=True, slots=True)
class LiftSettings:
    height: float = 0.10  # [m] raise the virtual object frame by this much (IV-E)
    duration_s: float = 2.5  # [s] of the raising motion
    hold_s: float = 3.0  # [s] held up afterwards

    def __post_init__(self) -> None:
        if min(self.duration_s, self.hold_s) <= 0:
            raise ValueError("duration_s and hold_s must be positive")


@dataclass(frozen=True, slots=True)
class ReachSettings:
    joint_margin_deg: float = 6.0  # every joint this far inside its limits at the pre- and grasp poses
    tolerance: float = 0.002  # [m] IK residual that still counts as reached
    # [m] when no candidate reaches within tolerance, the best is taken unless it leaves a hand this far short (the
    # margin and the servo's own limits leave room; an estimate from afar is rough): then the grasp is out of reach
    give_up: float = 0.03
    rotation_tolerance_deg: float = 1.0
    # [m] between the platform's footprint and the counter's front edge; negative: the footprint may pass under
    # the top's overhang (ARMAR-III's base is 0.67 m high, the counter 0.90 m; its cabinet stands 6 cm back)
    edge_clearance: float = -0.04
    headings_deg: tuple[float, ...] = (0.0, 4.0, -4.0, 8.0, -8.0, 12.0, -12.0)  # turned from the taught relation
    distances: tuple[float, ...] = (0.0, 0.02, -0.02, 0.04, -0.04, 0.06)  # [m] behind (+) the taught distance

    def __post_init__(self) -> None:
        if self.joint_margin_deg < 0 or self.tolerance <= 0 or self.rotation_tolerance_deg <= 0:
            raise ValueError("joint_margin_deg must not be negative; tolerances must be positive")
        if not self.headings_deg or not self.distances:
            raise ValueError("headings_deg and distances need at least one value each")


@dataclass(frozen=True, slots=True)
class ApproachSettings:
    search_dwell_s: float = 0.9  # [s] looking at each search point
    timeout_s: float = 60.0  # [s]
    fresh_s: float = 0.3  # [s] an object counts as found when seen this recently
    lost_after_frames: int = 20  # looked for in this many frames in a row while driving and not seen: search again
    replan_distance: float = 0.02  # [m] the objects moved this far since the platform's goal was chosen: again
    replan_yaw_deg: float = 2.0
    # [m] the counter's edge seen again within this of where it was (and replan_yaw_deg) keeps the goal; 0: every
    # new sighting of the edge chooses it again (evaluations before 2026-12-14: about 45 plans a run, 3 with 1 cm)
    replan_edge_distance: float = 0.01
    # [m] a plan that finds no pose while the objects are farther than this from the platform is provisional (an
    # estimate from afar is rough): the platform drives to the candidate that came closest and plans again there
    confirm_distance: float = 1.0
    reach: ReachSettings = field(default_factory=ReachSettings)  # where the platform may stand

    def __post_init__(self) -> None:
        if self.replan_edge_distance < 0:
            raise ValueError("replan_edge_distance must not be negative")
        if min(self.search_dwell_s, self.timeout_s, self.fresh_s) <= 0 or self.lost_after_frames < 1:
            raise ValueError("search_dwell_s, timeout_s and fresh_s must be positive, lost_after_frames at least 1")


@dataclass(frozen=True, slots=True)
class PourSettings:
    """Decoupled manipulation of two held objects: the pour (IV-E, eq. 6-7; experiment V-B)."""

    raise_height: float = 0.05  # [m] both objects first lifted straight up by this much ...
    raise_s: float = 1.5  # [s] ... in this long
    bring_s: float = 3.0  # [s] to the taught poses beside the cup
    tip_s: float = 2.0  # [s] tipping the carton, its spout over the cup (and back upright afterwards)
    tilt_s: float = 5.0  # [s] tilting the carton about its spout to the pouring pose
    pour_s: float = 3.0  # [s] held there
    untilt_s: float = 2.0  # [s] tilted back about the spout
    hold_s: float = 1.0  # [s] held afterwards
    settle_tolerance: float = 0.01  # [m] an object within this of its motion's end may go on to the next phase
    settle_timeout_s: float = 3.0  # [s] longer than this after a motion's end without settling: go on anyway
    cup_tolerance: float = 0.02  # [m] the cup farther than this from where it should be: tilt back, stop pouring
    # [m] vision sees a held object this much further out of where its hand holds it than when the bring began
    # (the grip as it settled after lifting): it slipped ...
    slip_tolerance: float = 0.012
    slip_frames: int = 3  # ... in this many new views in a row
    slip_reference_views: int = 5  # the views at the start of the bring that set how the object sits in the grip

    def __post_init__(self) -> None:
        for name in ("raise_s", "bring_s", "tip_s", "tilt_s", "pour_s", "untilt_s", "hold_s", "settle_tolerance",
                     "settle_timeout_s", "cup_tolerance", "slip_tolerance"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive")
        if self.raise_height < 0 or self.slip_frames < 1 or self.slip_reference_views < 1:
            raise ValueError("raise_height must not be negative, slip_frames and slip_reference_views must be at "
                             "least 1")


@dataclass(frozen=True, slots=True)
class TaskSettings:
    grasp: GraspSettings = field(default_factory=GraspSettings)
    lift: LiftSettings = field(default_factory=LiftSettings)
    pour: PourSettings = field(default_factory=PourSettings)
    approach: ApproachSettings = field(default_factory=ApproachSettings)
