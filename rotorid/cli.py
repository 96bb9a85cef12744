"""The ``rotorid`` command line (Typer). Thin: parse, load the config, call one stage."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer
import yaml
from rich.markup import escape
from rich.table import Table

from rotorid import __version__
from rotorid.artefacts import ArtefactError
from rotorid.config import Config, ConfigError, load_config, to_problem
from rotorid.measurements import MeasurementError
from rotorid.progress import console
from rotorid.stages.base import StageContext

app = typer.Typer(
    name="rotorid",
    help="Kalman-based identification of states and distributed aerodynamic loads on a "
    "rotating helicopter blade (reproducing Cumbo et al.).",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
config_app = typer.Typer(help="Show, validate and describe configuration files.", no_args_is_help=True)
app.add_typer(config_app, name="config")
measurements_app = typer.Typer(help="Measurement files (CSV) for `rotorid estimate --measurements`.",
                               no_args_is_help=True)
app.add_typer(measurements_app, name="measurements")

DEFAULT_CONFIG = Path("configs/paper.yaml")

ConfigOpt = Annotated[
    Path, typer.Option("--config", "-c", help="YAML config file.", show_default=True)
]
WorkdirOpt = Annotated[
    Path | None,
    typer.Option("--workdir", "-w", help="Work directory (default data/runs/<config stem>/)."),
]
ForceOpt = Annotated[bool, typer.Option("--force", "-f", help="Rerun even if up to date.")]
QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bars or status lines.")]


def _version(value: bool) -> None:
    if value:
        typer.echo(f"rotorid {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Print the version."),
    ] = False,
) -> None:
    """rotorid: simulate, estimate, reconstruct, report."""


# ----------------------------------------------------------------------------- errors


def render_config_error(err: ConfigError) -> None:
    """Print a short table of offending fields."""
    table = Table(title=f"invalid config: {err.path}", title_justify="left", show_lines=False)
    table.add_column("field", style="bold red")
    table.add_column("given")
    table.add_column("reason")
    for loc, value, reason in err.problems:
        table.add_row(loc, value, reason)
    console.print(table)


def render_measurement_error(err: MeasurementError) -> None:
    """Print a short table of the problems of a measurement file."""
    table = Table(title=f"invalid measurements: {err.path}", title_justify="left")
    table.add_column("where", style="bold red")
    table.add_column("given")
    table.add_column("reason")
    for where, value, reason in err.problems:
        table.add_row(escape(where), escape(value), escape(reason))
    console.print(table)


def _load(path: Path) -> Config:
    try:
        return load_config(path)
    except ConfigError as err:
        render_config_error(err)
        raise typer.Exit(2) from None


def _context(config: Path, workdir: Path | None, force: bool, quiet: bool) -> StageContext:
    cfg = _load(config)
    try:
        to_problem(cfg)  # resolves referenced files (polar) before anything runs
    except ConfigError as err:
        render_config_error(err)
        raise typer.Exit(2) from None
    wd = workdir if workdir is not None else Path("data/runs") / config.stem
    return StageContext(config=cfg, config_path=config, workdir=wd, force=force, quiet=quiet)


def _guard(fn: Callable[[], Any], ctx: StageContext | None = None) -> Any:
    """Run a stage, turning expected failures into one clear line and a non-zero exit."""
    try:
        return fn()
    except ArtefactError as err:
        where = (
            f" (with --config {ctx.config_path} --workdir {ctx.workdir})" if ctx is not None else ""
        )
        console.print(f"[bold red]error:[/] {escape(str(err))}{where}", soft_wrap=True)
        raise typer.Exit(1) from None
    except ImportError as err:  # the reference engine (exudyn) or another dependency
        console.print(f"[bold red]error:[/] {escape(str(err))}", soft_wrap=True)
        raise typer.Exit(1) from None
    except ConfigError as err:
        render_config_error(err)
        raise typer.Exit(2) from None
    except MeasurementError as err:
        render_measurement_error(err)
        raise typer.Exit(2) from None
    except KeyError as err:  # unknown layout names
        console.print(f"[bold red]error:[/] {escape(str(err.args[0]))}", soft_wrap=True)
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        console.print("[bold red]interrupted[/]: no artefact was written by the interrupted stage")
        raise typer.Exit(130) from None
    except OSError as err:  # e.g. an output path in a missing directory
        console.print(f"[bold red]error:[/] {escape(str(err))}", soft_wrap=True)
        raise typer.Exit(1) from None
    except (RuntimeError, ValueError) as err:  # diverging filter, Newton failure, metrics
        console.print(f"[bold red]error:[/] {escape(str(err))}", soft_wrap=True)
        raise typer.Exit(1) from None


# ----------------------------------------------------------------------------- config


@config_app.command("show")
def config_show(config: ConfigOpt = DEFAULT_CONFIG) -> None:
    """Print the validated config with every default filled in."""
    cfg = _load(config)
    typer.echo(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False), nl=False)


@config_app.command("validate")
def config_validate(
    config: Annotated[Path, typer.Argument(help="YAML config file to validate.")],
) -> None:
    """Validate a config file (exit status 2 and a list of problems if invalid)."""
    cfg = _load(config)
    try:
        to_problem(cfg)
    except ConfigError as err:
        render_config_error(err)
        raise typer.Exit(2) from None
    console.print(f"[green]✓[/] {config} is valid")


@config_app.command("schema")
def config_schema() -> None:
    """Print the JSON Schema of the config file."""
    typer.echo(json.dumps(Config.model_json_schema(), indent=2))


# ----------------------------------------------------------------------------- stages


@app.command("simulate-reference")
def simulate_reference_cmd(
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Simulate the Exudyn reference model (both load cases) and sample the sensors."""
    from rotorid.stages.reference import simulate_reference_stage

    ctx = _context(config, workdir, force, quiet)
    _guard(lambda: simulate_reference_stage(ctx), ctx)


LayoutOpt = Annotated[str, typer.Option("--layout", "-l", help="Sensor layout name from the config.")]


@app.command("simulate-user-model")
def simulate_user_model_cmd(
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Simulate the finite-segment user model (gravity and aero load cases)."""
    from rotorid.stages.user_model import simulate_user_model_stage

    ctx = _context(config, workdir, force, quiet)
    _guard(lambda: simulate_user_model_stage(ctx), ctx)


@app.command("simulate")
def simulate_cmd(
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Simulate both the reference and the user model."""
    from rotorid.stages.reference import simulate_reference_stage
    from rotorid.stages.user_model import simulate_user_model_stage

    ctx = _context(config, workdir, force, quiet)
    _guard(lambda: (simulate_reference_stage(ctx), simulate_user_model_stage(ctx)), ctx)


MeasurementsOpt = Annotated[
    Path | None,
    typer.Option("--measurements", "-m",
                 help="Measurement CSV to filter instead of reference.h5's channels "
                      "(format: docs/artefacts.md, `rotorid measurements export`)."),
]


@app.command("estimate")
def estimate_cmd(
    layout: LayoutOpt,
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    measurements: MeasurementsOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Run the augmented Kalman filter on one sensor layout (reads reference.h5 or -m CSV)."""
    from rotorid.stages.estimate import estimate_stage

    ctx = _context(config, workdir, force, quiet)
    _guard(lambda: estimate_stage(ctx, layout, measurements), ctx)


@measurements_app.command("export")
def measurements_export(
    output: Annotated[Path, typer.Argument(help="CSV file to write.")],
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    layout: Annotated[
        str | None, typer.Option("--layout", "-l", help="Only this layout's channels.")
    ] = None,
) -> None:
    """Write the reference's noisy sensor channels as a measurement CSV (reads reference.h5).

    The file is the format `rotorid estimate --measurements` reads: a template for your
    own signals, and with it the estimate equals the one from reference.h5.
    """
    from rotorid.measurements import write_measurement_csv
    from rotorid.stages.estimate import read_measurements
    from rotorid.stages.reference import OUTPUT

    ctx = _context(config, workdir, False, True)

    def export() -> None:
        pb = ctx.problem
        src = ctx.path(OUTPUT)
        if layout is None:
            from rotorid import artefacts
            from rotorid.stages.reference import SCHEMA_VERSION

            d = artefacts.read_datasets(src, "simulate-reference", SCHEMA_VERSION,
                                        ["sensors/names"])
            names = [str(n) for n in d["sensors/names"]]
        else:
            lay = pb.layout(layout)
            names = [s.channel_name(b) for b in range(pb.rotor.n_blades) for s in lay.sensors]
        values = read_measurements(src, names)
        units = {s.channel_name(b): s.units for lay in pb.layouts for s in lay.sensors
                 for b in range(pb.rotor.n_blades)}
        write_measurement_csv(
            output, pb.simulation.time, names, values,
            comment=f"rotorid {__version__}: measured channels of {src} (config {config}); "
                    "SI units (m, m/s, strain 1, N m, m/s2), one row per time step, "
                    "empty = dropped sample\nunits: "
                    + ",".join(["s", *(units.get(n, "?") for n in names)]),
        )
        console.print(f"[green]✓[/] wrote {output} ({len(names)} channels, "
                      f"{values.shape[0]} samples)")

    _guard(export, ctx)


@app.command("reconstruct-lift")
def reconstruct_lift_cmd(
    layout: LayoutOpt,
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Reconstruct the distributed lift from an estimate (reads estimate_<layout>.h5)."""
    from rotorid.stages.lift import reconstruct_lift_stage

    ctx = _context(config, workdir, force, quiet)
    _guard(lambda: reconstruct_lift_stage(ctx, layout), ctx)


app.command("reconstruct", help="Alias of reconstruct-lift.")(reconstruct_lift_cmd)


@app.command("report")
def report_cmd(
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Build the report (figures 6-16, metrics.json, index.html) from the artefacts."""
    from rotorid.stages.report import report_stage

    ctx = _context(config, workdir, force, quiet)
    res = _guard(lambda: report_stage(ctx), ctx)
    if not quiet:
        from rotorid.report.build import metrics_table

        console.print(metrics_table(res.metrics))


@app.command("run")
def run_cmd(
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Run every stage, for every sensor layout of the config."""
    ctx = _context(config, workdir, force, quiet)
    _guard(lambda: _run_all(ctx), ctx)


def _run_all(ctx: StageContext) -> None:
    from rotorid.report.build import metrics_table
    from rotorid.stages.estimate import estimate_stage
    from rotorid.stages.lift import reconstruct_lift_stage
    from rotorid.stages.reference import simulate_reference_stage
    from rotorid.stages.report import report_stage
    from rotorid.stages.user_model import simulate_user_model_stage

    simulate_reference_stage(ctx)
    simulate_user_model_stage(ctx)
    layouts = [lay.name for lay in ctx.problem.layouts]
    for name in layouts:
        estimate_stage(ctx, name)
        reconstruct_lift_stage(ctx, name)
    res = report_stage(ctx, layouts)
    console.print(metrics_table(res.metrics))
    console.print(f"report: [bold]{res.index}[/]")


if __name__ == "__main__":  # pragma: no cover
    app()
