"""The ``dualservo`` command."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from dualservo.errors import DualservoError
from dualservo.settings import Settings, load_settings
from dualservo.sim.settings import GAP_PRESETS


def _remember_robot(context: click.Context, _parameter: click.Parameter, value: str | None) -> str | None:
    if value is not None:
        context.meta["dualservo.robot"] = value
    return value


def _settings_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """--settings, --seed, --gap and --robot, shared by every command that builds a run."""
    command = click.option("--robot", default=None, metavar="NAME|PATH", expose_value=False, callback=_remember_robot,
                           help="A robot: its name (`dualservo robots`) or a profile.toml (overrides the settings "
                                "file).")(command)
    command = click.option("--gap", type=click.Choice(GAP_PRESETS), default=None,
                           help="Reality gap preset (overrides the settings file).")(command)
    command = click.option("--seed", type=click.IntRange(min=0), default=None,
                           help="Seed of every random draw (overrides the settings file).")(command)
    command = click.option("--settings", "settings_path", type=click.Path(dir_okay=False, path_type=Path),
                           default=None, help="A TOML settings file; defaults apply where it is silent.")(command)
    return command


def _without_modes(words: list[str]) -> list[str]:
    """A command line without ``--modes M``: the evaluation it belongs to, whichever modes this part ran."""
    kept: list[str] = []
    skip = False
    for word in words:
        if skip:
            skip = False
        elif word == "--modes":
            skip = True
        elif not word.startswith("--modes="):
            kept.append(word)
    return kept


def _overrides(seed: int | None, gap: str | None) -> dict[str, Any]:
    overrides: dict[str, Any] = {}
    if seed is not None:
        overrides["seed"] = seed
    if gap is not None:
        overrides["sim.gap.preset"] = gap
    context = click.get_current_context(silent=True)
    if context is not None and "dualservo.robot" in context.meta:
        overrides["robot"] = context.meta["dualservo.robot"]
    return overrides


def _load(settings_path: Path | None, seed: int | None, gap: str | None) -> Settings:
    return load_settings(settings_path, _overrides(seed, gap))


@click.group()
@click.version_option(package_name="dualservo")
def cli() -> None:
    """Dual-arm visual servoing for a humanoid robot, with a simulated ARMAR-III-like robot."""


@cli.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for left.png, right.png and overview.png.")
@_settings_options
def scene(out: Path, settings_path: Path | None, seed: int | None, gap: str | None) -> None:
    """Render the start of the scene: both eye views and an overview."""
    from dualservo.sim.snapshot import write_snapshot

    settings = _load(settings_path, seed, gap)
    for path in write_snapshot(settings, out):
        click.echo(f"wrote {path}")


@cli.command()
@_settings_options
def view(settings_path: Path | None, seed: int | None, gap: str | None) -> None:
    """Open MuJoCo's interactive viewer on the scene (needs a display)."""
    from dualservo.sim.gl import has_display

    if not has_display():
        raise DualservoError(
            "no display found (DISPLAY and WAYLAND_DISPLAY are unset), so the interactive viewer "
            "cannot open; use `dualservo scene --out DIR` to render images instead"
        )
    from dualservo.sim.snapshot import open_viewer

    open_viewer(_load(settings_path, seed, gap))


@cli.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for debug.png.")
@_settings_options
def perceive(out: Path, settings_path: Path | None, seed: int | None, gap: str | None) -> None:
    """Perceive the first stereo frame and draw what was seen (markers, objects, epipolar lines)."""
    from dualservo.model import load_nominal
    from dualservo.perception import Perception, load_head_eye
    from dualservo.perception.debug import debug_image
    from dualservo.sim import SimBackend
    from dualservo.sim.snapshot import write_png

    settings = _load(settings_path, seed, gap)
    with SimBackend(settings) as backend:
        nominal = load_nominal(backend.profile, settings.arm_calibration)
        perception = Perception(nominal, settings.perception, settings.objects,
                                load_head_eye(nominal, settings.perception.calibration))
        while backend.read().stereo is None:
            backend.step()
        frame = backend.read().stereo
        assert frame is not None
        percept = perception.perceive(frame)
    for k, marker in enumerate(percept.markers):
        x, y, z = marker.position
        click.echo(f"marker {k}: ({x:.3f}, {y:.3f}, {z:.3f}) m, reprojection {marker.reprojection_px:.2f} px")
    for name, observation in percept.objects.items():
        where = observation.T_world_object[:3, 3] if observation.T_world_object is not None else None
        at = f"({where[0]:.3f}, {where[1]:.3f}, {where[2]:.3f}) m" if where is not None else "pose unknown"
        images = "+".join(sorted(observation.images))
        click.echo(f"{name}: {at}, seen in {images}, residual {observation.residual_px:.2f} px, "
                   f"quality {observation.quality:.2f}")
    if percept.unmatched_epipolar_px is not None:
        click.echo(f"a marker seen in both images matched nothing: {percept.unmatched_epipolar_px:.1f} px from its "
                   f"epipolar line (tolerance {settings.perception.epipolar_tolerance_px:.1f} px); if this persists, "
                   f"the eyes' poses are off: calibrate the head (dualservo calibrate head)")
    click.echo(f"perception took {percept.seconds * 1e3:.1f} ms")
    click.echo(f"wrote {write_png(out / 'debug.png', debug_image(frame, percept, settings.objects))}")


@cli.command()
def robots() -> None:
    """The robots dualservo knows: each one's description, joints, head and cameras."""
    from dualservo.robot.profile import available_robots, load_profile

    for name in available_robots():
        try:
            profile = load_profile(name)
        except DualservoError as e:
            click.echo(f"{name}: not available: {e}")
            continue
        arms = "/".join(str(len(profile.arms[side].joints)) for side in ("left", "right"))
        hands = "/".join(str(len(profile.arms[side].hand_joints)) for side in ("left", "right"))
        camera = profile.cameras["left"]
        click.echo(f"{name}: {profile.nq} joints (arms {arms}, hands {hands}), head fixating with "
                   f"{', '.join(profile.head.fixation)}"
                   f"{' helped by ' + ', '.join(profile.head.support) if profile.head.support else ''}; "
                   f"cameras {camera.width}x{camera.height}, f {camera.fx:.0f} px")
        click.echo(f"  {profile.description_path}")


@cli.group()
def calibrate() -> None:
    """Calibrate the robot (head-eye model, arms)."""


@calibrate.command("head")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Calibration file to write (TOML); point perception.calibration at it.")
@click.option("--views", type=click.IntRange(min=6), default=24, show_default=True,
              help="Head configurations to look at the board from.")
@click.option("--head-only", is_flag=True,
              help="Only the eyes' mountings: keep the profile's lenses and trust the head's encoders.")
@_settings_options
def calibrate_head_command(out: Path, views: int, head_only: bool, settings_path: Path | None, seed: int | None,
                           gap: str | None) -> None:
    """Head-eye calibration (paper II-C): the lenses from a board held in several places, then the eyes'
    mountings and the head's encoder offsets from many gazes at it (--head-only: the mountings alone)."""
    import contextlib

    import numpy as np

    from dualservo.calibration.run import calibrate_head
    from dualservo.evaluation.trial import held_backends
    from dualservo.model import NominalModel
    from dualservo.perception import HeadEyeModel
    from dualservo.sim import SimBackend, SimTruth

    settings = _load(settings_path, seed, gap)
    if settings.scene.board is None:  # the calibration scene: a board in view, nothing else on the counter
        overrides: dict[str, Any] = {"scene.board": {}, "scene.objects": {}}
        settings = load_settings(settings_path, {**overrides, **_overrides(seed, gap)})
    with SimBackend(settings) as backend, contextlib.ExitStack() as stack:
        held = [] if head_only else held_backends(stack, settings, backend.profile)
        nominal = NominalModel(backend.profile)
        run = calibrate_head(backend, nominal, settings.objects.board, views, np.random.default_rng(settings.seed),
                             held)
        truth = SimTruth(backend)
        report = _mounting_errors(truth, backend, HeadEyeModel(nominal), HeadEyeModel(nominal, run.result.calibration))
        report += "\n" + _lens_errors(backend, run.result.calibration)
    result = run.result
    result.calibration.save(out)
    click.echo(f"{result.views} views of the head's board and {run.lens_views} of the board held elsewhere, "
               f"in {run.seconds_simulated:.1f} s of robot time")
    click.echo(f"reprojection RMS: nominal model {result.rms_before_px:.3f} px, "
               f"calibrated {result.rms_after_px:.3f} px")
    click.echo(report)
    click.echo(f"wrote {out}")


@calibrate.command("arms")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Calibration file to write (TOML); point arm_calibration at it.")
@click.option("--poses", type=click.IntRange(min=8), default=30, show_default=True,
              help="Configurations of each arm to look at its hand in.")
@_settings_options
def calibrate_arms_command(out: Path, poses: int, settings_path: Path | None, seed: int | None,
                           gap: str | None) -> None:
    """The arms' kinematics (beyond the paper): each joint's encoder offset, each joint's origin and each hand
    ball's place, from the balls seen with the robot's own eyes in many configurations of each arm. Uses the
    head calibration of the settings (perception.calibration) if there is one; nothing stands on the counter."""
    import numpy as np

    from dualservo.calibration.arms import calibrate_arms
    from dualservo.model import NominalModel
    from dualservo.perception import load_head_eye
    from dualservo.robot import SIDES
    from dualservo.sim import SimBackend, SimTruth

    settings = load_settings(settings_path, {"scene.objects": {}, **_overrides(seed, gap)})
    rng = np.random.default_rng(settings.seed)
    with SimBackend(settings) as backend:
        nominal = NominalModel(backend.profile)
        head_eye = load_head_eye(nominal, settings.perception.calibration)
        start = backend.read().time
        calibration = calibrate_arms(backend, nominal, head_eye, settings.perception, poses, rng,
                                     settings.controller.control.force)
        seconds = backend.read().time - start
        report = _arm_errors(backend, SimTruth(backend), nominal, NominalModel(backend.profile, calibration), rng,
                             settings.controller.control.force)
    calibration.save(out)
    for side in SIDES:
        arm = calibration.arm(side)
        click.echo(f"{side} arm: {arm.poses} of {poses} configurations used; the balls' RMS "
                   f"{arm.rms_before_mm:.2f} mm with the description, {arm.rms_mm:.2f} mm calibrated")
    click.echo(f"in {seconds:.1f} s of robot time")
    click.echo(report)
    click.echo(f"wrote {out}")


def _arm_errors(backend: Any, truth: Any, nominal: Any, calibrated: Any, rng: Any, force: Any, poses: int = 10) -> str:
    """Simulator truth (evaluation only): the TCP against each model's forward kinematics, relative to the
    platform, in configurations the calibration did not see (those the hand could not reach untouched left out,
    as the calibration leaves them out)."""
    import numpy as np

    from dualservo.calibration.arms import near_configuration
    from dualservo.calibration.collect import move_arm
    from dualservo.geometry import rotation_angle
    from dualservo.robot import SIDES

    profile = backend.profile
    lines = ["true TCP against forward kinematics, in new configurations: median / max [mm], median / max [deg]"]
    for side in SIDES:
        arm, columns = profile.arms[side], profile.index(profile.arms[side].joints)
        start = np.array(backend.read().q)[columns]
        errors: dict[str, list[tuple[float, float]]] = {"description": [], "calibrated": []}
        for _ in range(poses):
            if not move_arm(backend, side, near_configuration(nominal, side, start, rng), watch=(nominal, force)):
                continue
            q, true_tcp = backend.read().q, truth.T_platform(arm.tcp_frame)
            for name, model in (("description", nominal), ("calibrated", calibrated)):
                tcp = model.state(q).T(profile.base_frame, arm.tcp_frame)
                errors[name].append((float(np.linalg.norm(tcp[:3, 3] - true_tcp[:3, 3])) * 1e3,
                                     float(np.degrees(rotation_angle(tcp[:3, :3], true_tcp[:3, :3])))))
        move_arm(backend, side, start)
        figures = ", ".join(f"{name} {np.median(e[:, 0]):.2f} / {e[:, 0].max():.2f} mm, {np.median(e[:, 1]):.2f} / "
                            f"{e[:, 1].max():.2f} deg" for name, e in ((n, np.array(v)) for n, v in errors.items())
                            if e.size)
        lines.append(f"  {side:>5} arm ({len(errors['calibrated'])} of {poses} reached untouched): {figures or '-'}")
    return "\n".join(lines)


def _true_frame(truth: Any, nominal: Any, frame: str) -> Any:
    """The simulator's pose of a frame of the nominal model: its link's body (a URDF's fixed joint frame has none
    of its own), then the description's fixed offset from there (the gap moves cameras, not fixed links)."""
    import pinocchio as pin

    model = nominal.model
    body = nominal.frame_id(frame)
    while model.frames[body].type != pin.FrameType.BODY and body > 0:
        body = model.frames[body].parentFrame
    link = model.frames[body].name
    return truth.T_kitchen_body(link) @ nominal.state().T(link, frame)


def _mounting_errors(truth: Any, backend: Any, nominal_model: Any, calibrated: Any) -> str:
    """Simulator truth (evaluation only): how far each model puts each camera on its eye link."""
    import numpy as np

    from dualservo.experiments.runner import pose_distance_mm_deg

    lines = ["camera mounting error against simulator truth (position mm, rotation deg):"]
    for side in ("left", "right"):
        link = nominal_model.eyes[side].link_frame
        T_true = np.linalg.inv(_true_frame(truth, nominal_model.nominal, link)) @ truth.T_kitchen_camera(side)
        cells = []
        for label, model in (("nominal", nominal_model), ("calibrated", calibrated)):
            T = model.eyes[side].T_link_camera
            position, rotation = pose_distance_mm_deg(T, T_true)
            cells.append(f"{label} {position:.2f} / {rotation:.3f}")
        lines.append(f"  {side}: " + ", ".join(cells))
    # With the head's encoder offsets calibrated, a mounting also holds its eye joint's offset: the camera's pose
    # where the head stands now is the fair comparison (in the platform's frame, the head's root offset and all).
    lines.append("camera pose now, from the encoders, against simulator truth (position mm, rotation deg):")
    state = nominal_model.nominal.state(backend.read().q)
    T_platform_kitchen = np.linalg.inv(truth.T_kitchen_platform())
    for side in ("left", "right"):
        T_true = T_platform_kitchen @ truth.T_kitchen_camera(side)
        cells = []
        for label, model in (("nominal", nominal_model), ("calibrated", calibrated)):
            position, rotation = pose_distance_mm_deg(model.camera(state, side).T_world_camera, T_true)
            cells.append(f"{label} {position:.2f} / {rotation:.3f}")
        lines.append(f"  {side}: " + ", ".join(cells))
    return "\n".join(lines)


def _lens_errors(backend: Any, calibration: Any) -> str:
    """Simulator truth (evaluation only): the calibrated lenses against the true ones."""
    lines = ["lens against simulator truth (focal length px, principal point px, k1):"]
    for side in ("left", "right"):
        eye, lens = calibration.eye(side), backend.gap.lenses.get(backend.profile.cameras[side].device)
        K = lens.K if lens is not None else backend.profile.cameras[side].K
        k1 = lens.k1 if lens is not None else 0.0
        lines.append(f"  {side}: fx {eye.fx:.1f} (true {K[0, 0]:.1f}), c ({eye.cx:.1f}, {eye.cy:.1f}) "
                     f"(true ({K[0, 2]:.1f}, {K[1, 2]:.1f})), k1 {eye.k1:.4f} (true {k1:.4f})")
    return "\n".join(lines)


def _scenario(name: str) -> Any:
    from dualservo.errors import unknown_choice
    from dualservo.experiments import scenarios

    if name not in scenarios.SCENARIOS:
        raise DualservoError(unknown_choice("experiment", name, scenarios.SCENARIOS))
    return scenarios.SCENARIOS[name]


@cli.command()
@click.argument("experiment")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Task file to write (default: the robot's shipped one in src/dualservo/data/tasks/ROBOT/).")
@_settings_options
def teach(experiment: str, out: Path | None, settings_path: Path | None, seed: int | None, gap: str | None) -> None:
    """Teach an experiment's object-relative hand poses (paper IV-C, eq. 4).

    The simulator plays the person who guides the hands to the poses; the
    robot then measures them visually, as it will when servoing.
    """
    from dualservo.experiments.teaching import teach_scenario
    from dualservo.robot import load_profile

    scenario = _scenario(experiment)
    overrides = _overrides(seed, gap)
    robot = load_settings(settings_path, overrides).robot
    settings = load_settings(settings_path, overrides, defaults=scenario.teaching_scene(load_profile(robot)))
    taught, path, report = teach_scenario(scenario, settings, out)
    click.echo(report)
    click.echo(f"wrote {path}")


@cli.command()
@click.argument("experiment")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for metrics.json, the plots and the video.")
@click.option("--mode", type=click.Choice(["servo", "servo-pose", "kinematic-hands", "objects-once"]),
              default="servo", show_default=True,
              help="Visual servoing, with the hands' orientation from vision too (servo-pose), or a baseline: hands "
                   "from kinematics only, or also the objects located only once (the open loop).")
@click.option("--calibrate", is_flag=True, help="Calibrate this robot's head first (as `calibrate head`).")
@click.option("--calibrate-arms", is_flag=True, help="Calibrate this robot's arms first (as `calibrate arms`).")
@click.option("--teach", is_flag=True, help="Teach the poses on this robot first (as `teach`) instead of using "
                                            "the shipped task file.")
@click.option("--no-video", is_flag=True, help="Skip the mp4 (faster; the run is the same).")
@click.option("--record", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Also write a recording for the rerun viewer (FILE.rrd; needs dualservo[viz]).")
@click.option("--time-limit", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Stop after this many seconds of robot time (shortened runs).")
@click.option("--task", "task_file", default=None, help="A taught task file instead of the shipped one.")
@_settings_options
def run(experiment: str, out: Path, mode: str, calibrate: bool, calibrate_arms: bool, teach: bool, no_video: bool,
        record: Path | None,
        time_limit: float | None, task_file: str | None, settings_path: Path | None, seed: int | None,
        gap: str | None) -> None:
    """Run an experiment of the paper (V-A: wok) and write its metrics, plots and video.

    A trial of `dualservo evaluate` is replayed exactly by the command its report lists.
    """
    from dualservo.evaluation.trial import calibrate_arms_robot, calibrate_robot, teach_robot
    from dualservo.experiments.report import run_and_report
    from dualservo.experiments.runner import check_faults
    from dualservo.tasks.poses import load_task

    scenario = _scenario(experiment)
    if teach and task_file is not None:
        raise DualservoError("--teach and --task both say where the taught poses come from: give one")
    overrides, scene = _overrides(seed, gap), scenario.scene()
    settings = load_settings(settings_path, overrides, defaults=scene)
    if task_file is not None:  # a bad task file is named before anything is written
        from dualservo.robot import load_profile

        load_task(task_file, load_profile(settings.robot).name)
    check_faults(settings, scenario.timeout_s if time_limit is None else min(time_limit, scenario.timeout_s))
    if calibrate:
        out.mkdir(parents=True, exist_ok=True)
        path = calibrate_robot(settings.seed, settings.sim.gap.preset, out,
                               str(settings_path) if settings_path else None, robot=settings.robot)
        click.echo(f"calibrated the head: {path}")
        overrides = {**overrides, "perception.calibration": str(path)}
        settings = load_settings(settings_path, overrides, defaults=scene)
    if calibrate_arms:
        out.mkdir(parents=True, exist_ok=True)
        head = settings.perception.calibration
        path = calibrate_arms_robot(settings.seed, settings.sim.gap.preset, out,
                                    str(settings_path) if settings_path else None, Path(head) if head else None,
                                    settings.robot)
        click.echo(f"calibrated the arms: {path}")
        overrides = {**overrides, "arm_calibration": str(path)}
        settings = load_settings(settings_path, overrides, defaults=scene)
    if teach:
        out.mkdir(parents=True, exist_ok=True)
        calibration = settings.perception.calibration
        taught = teach_robot(scenario.name, settings.seed, settings.sim.gap.preset, out,
                             str(settings_path) if settings_path else None, Path(calibration) if calibration else None,
                             mode, settings.robot, Path(settings.arm_calibration) if settings.arm_calibration else None)
        click.echo(f"taught the poses on this robot: {taught}")
        task_file = str(taught)
    metrics, written = run_and_report(scenario, settings, out, mode=mode, video=not no_video, task_file=task_file,
                                      record=record, time_limit_s=time_limit, progress=True)
    verdict = "succeeded" if metrics.get("success") else f"failed ({metrics.get('failure') or 'criteria not met'})"
    click.echo(f"{experiment} ({mode}): {verdict} in {metrics['sim_time_s']:.1f} s of robot time "
               f"({metrics['realtime_factor']:.1f}x real time)")
    for side, errors in (metrics.get("grasp_error") or {}).items():
        click.echo(f"  {side} hand at the grasp: {errors['taught_mm']:.1f} mm, {errors['taught_deg']:.1f} deg from "
                   f"the taught pose (its own FK was off by {errors['fk_mm']:.1f} mm)")
    for path in written:
        click.echo(f"wrote {path}")


@cli.command()
@click.argument("experiment")
@click.option("--trials", type=int, default=20, show_default=True, help="Robot draws (seeds), each run in every mode.")
@click.option("--first-seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--gap", type=click.Choice(GAP_PRESETS), default="default", show_default=True)
@click.option("--calibrate", is_flag=True, help="Calibrate each robot's head first (II-C).")
@click.option("--calibrate-arms", is_flag=True, help="Calibrate each robot's arms first (`calibrate arms`).")
@click.option("--teach", is_flag=True, help="Teach the poses on each robot first (IV-C, the paper's protocol) "
                                            "instead of using the shipped task file.")
@click.option("--baselines", is_flag=True, help="Also run the objects-once baseline (the open loop).")
@click.option("--modes", "mode_list", default=None, metavar="M1,M2",
              help="Run only these modes (e.g. servo now, kinematic-hands later with --resume).")
@click.option("--workers", type=int, default=None, help="Local worker processes [default: the cores].")
@click.option("--ray", "ray_address", default=None, metavar="local|auto|HOST:PORT",
              help="Run the trials on Ray (pip install 'dualservo[ray]'): start it here, or join a cluster.")
@click.option("--time-limit", type=click.FloatRange(min=0, min_open=True), default=None,
              help="Stop every run after this many seconds of robot time (smoke runs).")
@click.option("--settings", "settings_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="A TOML settings file for every trial (under the scenario's scene).")
@click.option("--robot", default=None, metavar="NAME|PATH",
              help="The robot of every trial: its name (`dualservo robots`) or a profile.toml [default: armar3].")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True)
@click.option("--resume", is_flag=True, help="Go on with the evaluation in --out: skip the trials it holds.")
@click.option("--report-only", is_flag=True, help="Run nothing; rebuild the report from the trials stored so far.")
def evaluate(experiment: str, trials: int, first_seed: int, gap: str, calibrate: bool, calibrate_arms: bool,
             teach: bool, baselines: bool, mode_list: str | None, workers: int | None, ray_address: str | None,
             time_limit: float | None, settings_path: Path | None, robot: str | None, out: Path, resume: bool,
             report_only: bool) -> None:
    """Randomized trials: each seed a robot draw, object placement and start, run in every mode.

    Writes one JSON file per trial as it ends (trials/), then report.md with plots and summary.json.
    """
    import os
    import shlex

    from dualservo.evaluation.evaluate import EvaluationPlan
    from dualservo.evaluation.evaluate import evaluate as run_evaluation

    modes: tuple[str, ...] = ("servo", "kinematic-hands", "objects-once") if baselines else ("servo", "kinematic-hands")
    if mode_list is not None:
        if baselines:
            raise DualservoError("--modes and --baselines both choose the modes: give one")
        modes = tuple(m.strip() for m in mode_list.split(",") if m.strip())
    plan = EvaluationPlan(experiment, trials, first_seed, gap, calibrate, modes,
                          str(settings_path) if settings_path else None, time_limit, teach, robot, calibrate_arms)
    if robot is not None and not report_only:  # a bad robot, or no poses taught on it, before any trial runs
        from dualservo.robot import load_profile
        from dualservo.tasks.poses import load_task

        profile = load_profile(robot)
        if not teach:
            load_task(_scenario(experiment).task_file, profile.name)
    if settings_path is not None and not report_only:  # a bad settings file is named before any trial runs
        from dualservo.experiments.runner import check_faults

        scenario = _scenario(experiment)
        check_faults(load_settings(settings_path, defaults=scenario.scene()),
                     scenario.timeout_s if time_limit is None else min(time_limit, scenario.timeout_s))
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise DualservoError(f"--workers must be at least 1, got {workers}")
    kept = _without_modes([a for a in sys.argv[1:] if a not in ("--resume", "--report-only")])
    command = shlex.join(["dualservo", *kept]) \
        if sys.argv[1:2] == ["evaluate"] else \
        f"dualservo evaluate {experiment} --trials {trials} --first-seed {first_seed} --gap {gap}" \
        f"{' --calibrate' if calibrate else ''}{' --calibrate-arms' if calibrate_arms else ''}" \
        f"{' --teach' if teach else ''}" \
        f"{' --robot ' + robot if robot else ''} --out {out}"
    outcome = run_evaluation(plan, out, workers, ray_address, resume, command, report_only=report_only)
    for mode, m in outcome.summary["modes"].items():
        low, high = m["ci95"]
        click.echo(f"{mode}: {m['successes']}/{m['trials']} succeeded ({100 * m['rate']:.1f} %, "
                   f"95 % {100 * low:.1f}-{100 * high:.1f} %)")
    click.echo(f"ran {outcome.ran} trials, kept {outcome.skipped} already done")
    for path in outcome.written:
        click.echo(f"wrote {path}")


@cli.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Folder for faults.md, faults.json and timeline.png (needed unless --list).")
@click.option("--workers", type=int, default=None, help="Local worker processes [default: the cores].")
@click.option("--only", "only", default=None, metavar="CASE1,CASE2", help="Run only these cases of the suite.")
@click.option("--list", "list_cases", is_flag=True, help="List the suite's cases and exit.")
@click.option("--seed", type=click.IntRange(min=0), default=None,
              help="Run every case on this seed's draw (robot, placements) [default: 3, a development seed].")
def faults(out: Path | None, workers: int | None, only: str | None, list_cases: bool, seed: int | None) -> None:
    """The fault-injection suite: the wok and the pour with one fault each (sensors, stream, motors, pushes).

    Each case ends in success, a safe stop or a task that gave up, with its reason; the table says whether it
    kept every limit at every tick (evaluation/faults.py).
    """
    import os
    import shlex

    from tqdm import tqdm

    from dualservo.evaluation import fault_report
    from dualservo.evaluation.faults import SUITE, case_settings, run_suite, select

    if list_cases:
        for case in SUITE:
            click.echo(f"{case.name:26s} {'recoverable ' if case.recoverable else '            '}{case.description}")
        return
    if out is None:
        raise click.UsageError("--out is needed (the folder for the report)")
    cases = select([n.strip() for n in only.split(",") if n.strip()] if only else None)
    if seed is not None:
        import dataclasses

        cases = [dataclasses.replace(case, seed=seed) for case in cases]
    workers = workers if workers is not None else os.cpu_count() or 1
    if workers < 1:
        raise DualservoError(f"--workers must be at least 1, got {workers}")
    for case in cases:  # every case's settings load before any runs: a bad one is named now
        case_settings(case)
    command = shlex.join(["dualservo", *sys.argv[1:]]) if sys.argv[1:2] == ["faults"] else \
        f"dualservo faults --out {out}"
    rows = []
    with tqdm(total=len(cases), unit="case") as bar:
        for row in run_suite(cases, min(workers, len(cases))):
            rows.append(row)
            bar.set_postfix_str(f"{row['case']}: {row['outcome']}")
            bar.update()
    threshold = case_settings(cases[0]).control.force.safety_threshold
    fault_report.write(out, rows, cases, command, threshold)
    passed = sum(1 for r in rows if r["passed"])
    for row in sorted(rows, key=lambda r: [c.name for c in cases].index(r["case"])):
        mark = "ok  " if row["passed"] else "FAIL"
        click.echo(f"{mark} {row['case']:26s} {row['outcome']:9s} {row.get('reason') or ''}")
        for problem in row["problems"]:
            click.echo(f"       {problem}")
    click.echo(f"{passed} of {len(rows)} cases passed; wrote {out / 'faults.md'}")


def main() -> None:
    """Entry point: a :class:`DualservoError` becomes one line on stderr and exit status 2."""
    try:
        cli.main(standalone_mode=False)
    except click.exceptions.Abort:
        sys.exit(130)
    except click.ClickException as e:
        e.show()
        sys.exit(e.exit_code)
    except DualservoError as e:
        click.echo(f"error: {e}", err=True)
        sys.exit(2)


if __name__ == "__main__":
    main()
