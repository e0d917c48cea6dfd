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


def _load(settings_path: Path | None, seed: int | None, gap: str | None) -> Settings:
    overrides: dict[str, Any] = {}
    if seed is not None:
        overrides["seed"] = seed
    if gap is not None:
        overrides["sim.gap.preset"] = gap
    return load_settings(settings_path, overrides)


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
