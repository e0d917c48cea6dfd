"""The ``dualservo`` command."""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import click

from dualservo.errors import DualservoError
from dualservo.settings import Settings, load_settings


def _settings_options(command: Callable[..., Any]) -> Callable[..., Any]:
    """--settings, --seed and --gap, shared by every command that builds a run."""
    command = click.option("--gap", type=click.Choice(["off", "default", "large"]), default=None,
                           help="Reality gap preset (overrides the settings file).")(command)
    command = click.option("--seed", type=click.IntRange(min=0), default=None,
                           help="Seed of every random draw (overrides the settings file).")(command)
    command = click.option("--settings", "settings_path", type=click.Path(dir_okay=False, path_type=Path),
                           default=None, help="A TOML settings file; defaults apply where it is silent.")(command)
    return command


def _overrides(seed: int | None, gap: str | None) -> dict[str, Any]:
    overrides: dict[str, Any] = {}
    if seed is not None:
        overrides["seed"] = seed
    if gap is not None:
        overrides["sim.gap.preset"] = gap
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
    from dualservo.model import NominalModel
    from dualservo.perception import Perception, load_head_eye
    from dualservo.perception.debug import debug_image
    from dualservo.sim import SimBackend
    from dualservo.sim.snapshot import write_png

    settings = _load(settings_path, seed, gap)
    with SimBackend(settings) as backend:
        nominal = NominalModel(backend.profile)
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
    click.echo(f"perception took {percept.seconds * 1e3:.1f} ms")
    click.echo(f"wrote {write_png(out / 'debug.png', debug_image(frame, percept, settings.objects))}")


@cli.group()
def calibrate() -> None:
    """Calibrate the robot (head-eye model)."""


@calibrate.command("head")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Calibration file to write (TOML); point perception.calibration at it.")
@click.option("--views", type=click.IntRange(min=6), default=24, show_default=True,
              help="Head configurations to look at the board from.")
@_settings_options
def calibrate_head_command(out: Path, views: int, settings_path: Path | None, seed: int | None,
                           gap: str | None) -> None:
    """Head-eye calibration (paper II-C): look at a board from many gazes, fit the eyes' mountings."""
    import numpy as np

    from dualservo.calibration.run import calibrate_head
    from dualservo.model import NominalModel
    from dualservo.perception import HeadEyeModel
    from dualservo.sim import SimBackend, SimTruth

    settings = _load(settings_path, seed, gap)
    if settings.scene.board is None:  # the calibration scene: a board in view, nothing else on the counter
        overrides: dict[str, Any] = {"scene.board": {}, "scene.objects": {}}
        settings = load_settings(settings_path, {**overrides, **_overrides(seed, gap)})
    with SimBackend(settings) as backend:
        nominal = NominalModel(backend.profile)
        run = calibrate_head(backend, nominal, settings.objects.board, views, np.random.default_rng(settings.seed))
        truth = SimTruth(backend)
        report = _mounting_errors(truth, backend, HeadEyeModel(nominal), HeadEyeModel(nominal, run.result.calibration))
    result = run.result
    result.calibration.save(out)
    click.echo(f"{result.views} views in {run.seconds_simulated:.1f} s of robot time")
    click.echo(f"reprojection RMS: nominal model {result.rms_before_px:.3f} px, "
               f"calibrated {result.rms_after_px:.3f} px")
    click.echo(report)
    click.echo(f"wrote {out}")


def _mounting_errors(truth: Any, backend: Any, nominal_model: Any, calibrated: Any) -> str:
    """Simulator truth (evaluation only): how far each model puts each camera on its eye link."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    lines = ["camera mounting error against simulator truth (position mm, rotation deg):"]
    for side in ("left", "right"):
        link = nominal_model.eyes[side].link_frame
        T_true = np.linalg.inv(truth.T_world_body(link)) @ truth.T_world_camera(side)
        cells = []
        for label, model in (("nominal", nominal_model), ("calibrated", calibrated)):
            T = model.eyes[side].T_link_camera
            position = np.linalg.norm(T[:3, 3] - T_true[:3, 3]) * 1e3
            rotation = np.degrees(np.linalg.norm(Rotation.from_matrix(T_true[:3, :3].T @ T[:3, :3]).as_rotvec()))
            cells.append(f"{label} {position:.2f} / {rotation:.3f}")
        lines.append(f"  {side}: " + ", ".join(cells))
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
              help="Task file to write (default: the shipped one in src/dualservo/data/tasks/).")
@_settings_options
def teach(experiment: str, out: Path | None, settings_path: Path | None, seed: int | None, gap: str | None) -> None:
    """Teach an experiment's object-relative hand poses (paper IV-C, eq. 4).

    The simulator plays the person who guides the hands to the poses; the
    robot then measures them visually, as it will when servoing.
    """
    from dualservo.experiments.teaching import teach_scenario

    scenario = _scenario(experiment)
    overrides = {**scenario.teaching_scene(), **_overrides(seed, gap)}
    settings = load_settings(settings_path, overrides)
    taught, path, report = teach_scenario(scenario, settings, out)
    click.echo(report)
    click.echo(f"wrote {path}")


@cli.command()
@click.argument("experiment")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for metrics.json, the plots and the video.")
@click.option("--open-loop", is_flag=True, help="Baseline: locate the objects once, then kinematics only.")
@click.option("--no-video", is_flag=True, help="Skip the mp4 (faster).")
@click.option("--task", "task_file", default=None, help="A taught task file instead of the shipped one.")
@_settings_options
def run(experiment: str, out: Path, open_loop: bool, no_video: bool, task_file: str | None,
        settings_path: Path | None, seed: int | None, gap: str | None) -> None:
    """Run an experiment of the paper (V-A: wok) and write its metrics, plots and video."""
    from dualservo.experiments.report import run_and_report

    scenario = _scenario(experiment)
    overrides = {**scenario.scene(), **_overrides(seed, gap)}
    settings = load_settings(settings_path, overrides)
    metrics, written = run_and_report(scenario, settings, out, open_loop=open_loop, video=not no_video,
                                      task_file=task_file)
    verdict = "succeeded" if metrics.get("success") else f"failed ({metrics.get('failure') or 'criteria not met'})"
    click.echo(f"{experiment}: {verdict} in {metrics['sim_time_s']:.1f} s of robot time "
               f"({metrics['realtime_factor']:.1f}x real time)")
    for side, errors in metrics["tcp_error_mm"].items():
        pre, grasp = errors["pre"], errors["grasp"]
        fmt = lambda v: "-" if v is None else f"{v:.1f} mm"  # noqa: E731
        click.echo(f"  {side} hand true TCP error: pre {fmt(pre)}, grasp {fmt(grasp)}")
    for path in written:
        click.echo(f"wrote {path}")


@cli.command()
@click.argument("experiment")
@click.option("--seeds", type=click.IntRange(min=1), default=10, show_default=True, help="Trials, seeds 0..N-1.")
@click.option("--first-seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--open-loop", is_flag=True, help="Run the kinematics-only baseline instead.")
@click.option("--gap", type=click.Choice(["off", "default", "large"]), default=None)
@click.option("--calibrate", is_flag=True, help="Calibrate each robot's head first (dualservo calibrate head).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True)
def trials(experiment: str, seeds: int, first_seed: int, open_loop: bool, gap: str | None, calibrate: bool,
           out: Path) -> None:
    """Randomized trials: each seed is a different robot (reality gap), scene and start."""
    from dualservo.evaluation.trials import run_trials, write_table

    def progress(metrics: dict[str, Any]) -> None:
        e = metrics["tcp_error_mm"]
        click.echo(f"seed {metrics['seed']}: {'success' if metrics.get('success') else 'failure'}"
                   f" (grasp error left {e['left']['grasp']}, right {e['right']['grasp']} mm)"
                   f"{'; ' + metrics['failure'] if metrics.get('failure') else ''}")

    out.mkdir(parents=True, exist_ok=True)
    table = run_trials(_scenario(experiment), range(first_seed, first_seed + seeds), open_loop, gap, progress,
                       out if calibrate else None)
    click.echo(table.text())
    for path in write_table(table, out):
        click.echo(f"wrote {path}")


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
