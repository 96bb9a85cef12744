"""The ``rotorid`` command line (Typer). Thin: parse, load the config, call one stage."""

from __future__ import annotations

import dataclasses
import json
import os
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
import yaml
from rich.table import Table
from rich.text import Text

from rotorid import __version__
from rotorid.artefacts import ArtefactError
from rotorid.config import (
    Config,
    ConfigError,
    load_config,
    packaged_configs,
    resolve_config,
    run_memory_bytes,
    to_problem,
)
from rotorid.measurements import MeasurementError
from rotorid.progress import console, markup, results
from rotorid.stages.base import StageContext

app = typer.Typer(
    name="rotorid",
    help="Kalman-based identification of states and distributed aerodynamic loads on a "
    "rotating helicopter blade (reproducing Cumbo et al.).",
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
)
def _flags_shown_as_flags() -> None:
    """Help output: an on/off flag takes no value, so show no ``<bool>`` after it.

    typer (0.2x) prints the value type after every option, flags included (``--help
    <bool>``); this keeps the type column for options that take a value.
    """
    option = getattr(typer.core, "TyperOption", None)
    shown = getattr(option, "display_type_rich", None)
    if option is None or shown is None:  # another typer: leave its help as it is
        return

    def display_type_rich(self: Any, ctx: Any) -> Any:
        if getattr(self, "is_bool_flag", False):
            return None
        return shown(self, ctx)

    option.display_type_rich = display_type_rich


_flags_shown_as_flags()

config_app = typer.Typer(help="Show, validate and describe configuration files.", no_args_is_help=True)
app.add_typer(config_app, name="config")
measurements_app = typer.Typer(help="Measurement files (CSV) for `rotorid estimate --measurements`.",
                               no_args_is_help=True)
app.add_typer(measurements_app, name="measurements")

#: A bare name (no folder, no suffix) is a config shipped with rotorid: ``paper``,
#: ``smoke``, ``paper_corotating`` (:func:`rotorid.config.resolve_config`).
DEFAULT_CONFIG = Path("paper")

ConfigOpt = Annotated[
    Path,
    typer.Option("--config", "-c", show_default=True,
                 help="YAML config file, or the name of a shipped config "
                      f"({', '.join(packaged_configs())})."),
]
WorkdirOpt = Annotated[
    Path | None,
    typer.Option("--workdir", "-w", help="Work directory (default data/runs/<config stem>/)."),
]
ForceOpt = Annotated[
    bool, typer.Option("--force", "-f", help="Rerun even if up to date.")
]
QuietOpt = Annotated[
    bool, typer.Option("--quiet", "-q",
                       help="Only results (stdout) and errors: no progress bars or status.")
]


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


def _problem_table(title: str, first: str, problems: list[tuple[str, str, str]]) -> Table:
    """A ``first / given / reason`` table; every cell is plain text (never rich markup:
    a config key or a path may contain ``[...]``)."""
    table = Table(title=Text(title), title_justify="left", show_lines=False)
    table.add_column(first, style="bold red", overflow="fold")
    table.add_column("given", overflow="fold")
    table.add_column("reason")
    for loc, value, reason in problems:
        table.add_row(Text(str(loc)), Text(str(value)), Text(str(reason)))
    return table


def render_config_error(err: ConfigError) -> None:
    """Print a short table of offending fields (stderr)."""
    from rotorid.study.design import DesignError
    from rotorid.study.spec import StudyError

    kind = ("design" if isinstance(err, DesignError) else "study"
            if isinstance(err, StudyError) else "config")
    console.print(_problem_table(f"invalid {kind}: {err.path}", "field", err.problems))


def render_measurement_error(err: MeasurementError) -> None:
    """Print a short table of the problems of a measurement file (stderr)."""
    console.print(_problem_table(f"invalid measurements: {err.path}", "where", err.problems))


def _error(message: str, code: int) -> typer.Exit:
    """Print ``error: <message>`` (plain text) on stderr; the Exit to raise."""
    console.print(Text.assemble(("error:", "bold red"), " ", message), soft_wrap=True)
    return typer.Exit(code)


def _load(path: Path) -> Config:
    try:
        return load_config(resolve_config(path))
    except ConfigError as err:
        render_config_error(err)
        raise typer.Exit(2) from None


#: The compiled kernels whose on-disk cache tells a first run from a later one.
_KERNEL_MARKERS = ("estimation/_rotor_kernels.filter_steps", "multibody/aero_stepper.")


def _kernels_cached() -> bool:
    """Whether numba's on-disk cache holds the filter and user-model kernels.

    numba caches next to the source (``__pycache__``), or, where that folder is not
    writable (a system-wide install), in ``NUMBA_CACHE_DIR`` or the user's cache folder.
    """
    pkg = Path(__file__).resolve().parent
    elsewhere: list[Path] = []
    if os.environ.get("NUMBA_CACHE_DIR"):
        elsewhere.append(Path(os.environ["NUMBA_CACHE_DIR"]))
    elif not os.access(pkg, os.W_OK):
        elsewhere.append(Path.home() / ".cache" / "numba")
    for marker in _KERNEL_MARKERS:
        folder, _, stem = marker.rpartition("/")
        if any((pkg / folder / "__pycache__").glob(f"{stem}*.nbi")):
            continue
        if not any(any(d.rglob(f"{stem}*.nbi")) for d in elsewhere if d.is_dir()):
            return False
    return True


def _context(config: Path, workdir: Path | None, force: bool, quiet: bool,
             compiles: bool = True) -> StageContext:
    path = resolve_config(config)
    cfg = _load(path)
    try:
        to_problem(cfg)  # resolves referenced files (polar) before anything runs
    except ConfigError as err:
        render_config_error(err)
        raise typer.Exit(2) from None
    if compiles and not quiet and not _kernels_cached():
        console.print(
            "[bold]first run[/]: compiling the numerical kernels (numba) once; they are "
            "cached next to the code, so later runs start in seconds", soft_wrap=True,
        )
    wd = workdir if workdir is not None else Path("data/runs") / path.stem
    # jobs=None: the command line may use every usable core (rotorid.parallel)
    return StageContext(config=cfg, config_path=path, workdir=wd, force=force, quiet=quiet,
                        jobs=None)


#: How long a command waits for another rotorid holding the work directory, s.
LOCK_WAIT_SECONDS = 10.0


def _locked(fn: Callable[[], Any], ctx: StageContext) -> Any:
    """Run ``fn`` holding the work directory's lock (see :func:`rotorid.artefacts.workdir_lock`)."""
    from rotorid.artefacts import workdir_lock

    wd = ctx.workdir
    with workdir_lock(
        ctx.workdir,
        wait_seconds=LOCK_WAIT_SECONDS,
        on_wait=lambda holder: console.print(
            markup("[yellow]waiting[/]: {} is in use by {} (up to {:.0f} s)",
                   wd, holder, LOCK_WAIT_SECONDS), soft_wrap=True),
        on_cleaned=lambda p: console.print(
            markup("[yellow]removed[/] stale temporary {} (its writer is gone)", p),
            soft_wrap=True),
        on_no_lock=lambda why: console.print(markup("[bold yellow]warning[/]: {}", why),
                                             soft_wrap=True),
    ):
        return fn()


def _guard(fn: Callable[[], Any], ctx: StageContext | None = None, *, lock: bool = True) -> Any:
    """Run a stage, turning expected failures into one clear line and a non-zero exit.

    With ``ctx`` (and ``lock``) the stage runs holding the work directory's lock: a second
    rotorid on the same work directory waits briefly, then exits 1 naming the holder's PID.
    """
    try:
        if ctx is not None and lock:
            return _locked(fn, ctx)
        return fn()
    except ArtefactError as err:
        where = (
            f" (with --config {ctx.config_path} --workdir {ctx.workdir})" if ctx is not None else ""
        )
        raise _error(f"{err}{where}", 1) from None
    except ImportError as err:  # the reference engine (exudyn) or another dependency
        raise _error(str(err), 1) from None
    except ConfigError as err:
        render_config_error(err)
        raise typer.Exit(2) from None
    except MeasurementError as err:
        render_measurement_error(err)
        raise typer.Exit(2) from None
    except KeyError as err:  # unknown layout names
        raise _error(str(err.args[0]), 2) from None
    except KeyboardInterrupt:
        console.print("[bold red]interrupted[/]: no artefact was written by the interrupted stage")
        raise typer.Exit(130) from None
    except OSError as err:  # e.g. an output path in a missing directory
        raise _error(str(err), 1) from None
    except (RuntimeError, ValueError) as err:  # diverging filter, Newton failure, metrics
        raise _error(str(err), 1) from None


# ----------------------------------------------------------------------------- config


@config_app.command("show")
def config_show(config: ConfigOpt = DEFAULT_CONFIG) -> None:
    """Print the validated config with every default filled in (stdout)."""
    cfg = _load(config)
    typer.echo(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False), nl=False)


@config_app.command("validate")
def config_validate(
    config: Annotated[Path, typer.Argument(
        help="YAML config file (or a shipped config's name) to validate.")],
) -> None:
    """Validate a config file (exit status 2 and a list of problems if invalid)."""
    path = resolve_config(config)
    cfg = _load(path)
    try:
        to_problem(cfg)
    except ConfigError as err:
        render_config_error(err)
        raise typer.Exit(2) from None
    steps = round(cfg.simulation.duration / cfg.simulation.dt)
    results.print(markup("[green]✓[/] {} is valid ({} time steps, about {:.2g} GiB of results "
                         "in memory)", path, steps, run_memory_bytes(cfg) / 2**30))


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
    json_out: Annotated[bool, typer.Option(
        "--json", help="Print the flight summary as JSON (stdout) instead of a table.")] = False,
) -> None:
    """Simulate both the reference and the user model; print their flight summary.

    The summary (stdout, also with --quiet): steady thrust, flapping harmonics of the flap
    hinge (last revolution, deg), applied controls and hub coefficients of each model
    (docs/forward_flight.md), the way to read them where the report does not run (forward
    flight).
    """
    from rotorid.spec import forward_flight_features
    from rotorid.stages import user_model
    from rotorid.stages.reference import simulate_reference_stage

    ctx = _context(config, workdir, force, quiet)
    pb = ctx.problem
    both = user_model.FORWARD_FLIGHT or not forward_flight_features(pb.rotor, pb.aero)
    if both:
        _guard(lambda: (simulate_reference_stage(ctx),
                        user_model.simulate_user_model_stage(ctx)), ctx)
    else:
        _guard(lambda: simulate_reference_stage(ctx), ctx)
        ctx.say("[yellow]user model skipped[/]: it does not model forward flight yet "
                "(issue 13, user-model part)")
    _guard(lambda: _print_flight_summary(ctx, json_out, both), ctx, lock=False)


def _print_flight_summary(ctx: StageContext, as_json: bool, user_model: bool) -> None:
    """The summary of the artefacts this command has just made or found up to date."""
    import json

    from rotorid import artefacts
    from rotorid.artefacts import read_datasets
    from rotorid.report.build import metrics_table
    from rotorid.report.inputs import present_datasets
    from rotorid.report.metrics import flight_summary
    from rotorid.stages.reference import OUTPUT as REF
    from rotorid.stages.reference import SCHEMA_VERSION as REF_SCHEMA
    from rotorid.stages.user_model import OUTPUT as UM
    from rotorid.stages.user_model import SCHEMA_VERSION as UM_SCHEMA

    def read(name: str, stage: str, schema: int, wanted: list[str]) -> dict | None:
        path = ctx.path(name)
        if not path.exists():
            return None
        return read_datasets(path, stage, schema, ["time", *present_datasets(path, wanted)])

    wanted = ["aero/thrust", "aero/hinge_angles", "aero/hinge_names", "aero/controls",
              "aero/hub_coefficients"]
    summary = flight_summary(read(REF, "simulate-reference", REF_SCHEMA, wanted),
                             read(UM, "simulate-user-model", UM_SCHEMA, wanted)
                             if user_model else None,
                             ctx.problem.rotor.omega)
    for model, name, stage, schema, wanted_here in (
            ("reference", REF, "simulate-reference", REF_SCHEMA, True),
            ("user_model", UM, "simulate-user-model", UM_SCHEMA, user_model)):
        path = ctx.path(name)
        if not (wanted_here and path.exists()):
            continue
        trim = artefacts.read_provenance(path, stage, schema).extra.get("trim")
        if trim:  # the trim result: controls, residual flapping, converged (1) or not (0)
            summary.setdefault("trim", {})[model] = {k: float(v) for k, v in trim.items()}
    if as_json:
        typer.echo(json.dumps(summary, indent=2, sort_keys=False))
    else:
        table = metrics_table(summary)
        table.title = "rotorid simulate: flight summary (last revolution)"
        results.print(table)


MeasurementsOpt = Annotated[
    Path | None,
    typer.Option("--measurements", "-m",
                 help="Measurement record (CSV or HDF5, its own time base) to filter "
                      "instead of reference.h5's channels (format: docs/artefacts.md, "
                      "`rotorid measurements export`)."),
]


SmoothOpt = Annotated[
    bool,
    typer.Option("--smooth",
                 help="Also run the fixed-interval RTS smoother (offline identification on "
                      "the whole record; as filter.smoother: true, docs/filter.md)."),
]


@app.command("estimate")
def estimate_cmd(
    layout: LayoutOpt,
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    measurements: MeasurementsOpt = None,
    smooth: SmoothOpt = False,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Run the augmented Kalman filter on one sensor layout (reads reference.h5 or -m CSV)."""
    from rotorid.stages.estimate import estimate_stage

    ctx = _context(config, workdir, force, quiet)
    if smooth and ctx.config.filter.input_model == "harmonic":
        from rotorid.config import HARMONIC_SMOOTHER_REASON, ConfigError

        _guard(lambda: _raise(ConfigError(ctx.config_path, [
            ("filter.smoother", "true (--smooth)", HARMONIC_SMOOTHER_REASON)])))
    if smooth and not ctx.config.filter.smoother:
        # the switch enters the config (and so the estimate's cache key and provenance)
        cfg = ctx.config.model_copy(
            update={"filter": ctx.config.filter.model_copy(update={"smoother": True})})
        ctx = dataclasses.replace(ctx, config=cfg, _problem=[])
    if measurements is not None:
        _check_input_file(measurements)
    _guard(lambda: estimate_stage(ctx, layout, measurements), ctx)


def _raise(err: Exception) -> None:
    """Raise ``err`` (inside :func:`_guard`, which renders it)."""
    raise err


def _check_input_file(path: Path) -> None:
    """Refuse (exit 2) a ``--measurements`` path that is not a readable regular file."""
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        reason = "no such file"
    except OSError as exc:
        reason = f"cannot read: {exc.strerror}"
    else:
        if stat.S_ISDIR(mode):
            reason = "is a directory: give the measurement file inside it"
        elif not stat.S_ISREG(mode):
            reason = "not a regular file (a device, FIFO or socket): give a measurement file"
        elif not os.access(path, os.R_OK):
            reason = "cannot read: permission denied"
        else:
            return
    render_measurement_error(MeasurementError(path, [("file", str(path), reason)]))
    raise typer.Exit(2)


def _check_output_file(path: Path) -> None:
    """Refuse (exit 2) an output path whose folder is missing or that is a directory."""
    problem = None
    if path.is_dir():
        problem = "is a directory: give a file name"
    elif not path.parent.is_dir():
        problem = f"the folder {path.parent} does not exist"
    if problem is not None:
        raise _error(f"{path}: {problem}", 2)


@measurements_app.command("export")
def measurements_export(
    output: Annotated[Path, typer.Argument(
        help="File to write: CSV, or the HDF5 record layout if it ends in .h5/.hdf5.")],
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    layout: Annotated[
        str | None, typer.Option("--layout", "-l", help="Only this layout's channels.")
    ] = None,
    quiet: QuietOpt = False,
) -> None:
    """Write the reference's noisy sensor channels as a measurement CSV (reads reference.h5).

    The file is the format `rotorid estimate --measurements` reads: a template for your
    own signals, and with it the estimate equals the one from reference.h5.
    """
    from rotorid.measurements import write_measurement_csv
    from rotorid.spec import rotor_out_of_hover
    from rotorid.stages.estimate import read_measurements
    from rotorid.stages.reference import OUTPUT

    ctx = _context(config, workdir, False, quiet, compiles=False)
    _check_output_file(output)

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
        # forward flight: the recorded pitch controls go with the channels (known inputs)
        ctrl = None
        if rotor_out_of_hover(pb.rotor):
            from rotorid.measurements import CONTROL_SIGNALS
            from rotorid.stages.estimate import read_controls

            ctrl = dict(zip(CONTROL_SIGNALS, read_controls(src).T, strict=True))
        if output.suffix.lower() in (".h5", ".hdf5"):
            from rotorid.measurements import write_measurement_h5

            write_measurement_h5(output, pb.simulation.time, names, values, hub=ctrl)
        else:
            units = {s.channel_name(b): s.units for lay in pb.layouts for s in lay.sensors
                     for b in range(pb.rotor.n_blades)}
            if ctrl is not None:
                units.update(dict.fromkeys(ctrl, "rad"))
                values = np.hstack([values, np.stack(list(ctrl.values()), axis=1)])
                names = [*names, *ctrl]
            write_measurement_csv(
                output, pb.simulation.time, names, values,
                comment=f"rotorid {__version__}: measured channels of {src.name} (config "
                        f"{config.name}); SI units (m, m/s, strain 1, N m, m/s2), one row per "
                        "time step, empty = dropped sample\nunits: "
                        + ",".join(["s", *(units.get(n, "?") for n in names)]),
            )
        ctx.say(markup("[green]✓[/] wrote {} ({} channels{}, {} samples)", output,
                       len(names) - (0 if ctrl is None or output.suffix.lower() in
                                     (".h5", ".hdf5") else len(ctrl)),
                       "" if ctrl is None else " and the pitch controls", values.shape[0]))

    _guard(export, ctx, lock=False)  # writes outside the work directory only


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


RpmRangeOpt = Annotated[
    str | None,
    typer.Option("--rpm-range", help="Rotor speeds START:STOP:COUNT, rpm (default: the "
                 "config's modes section, 0 to twice the rotor speed, 13 speeds)."),
]


@app.command("modes")
def modes_cmd(
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    rpm_range: RpmRangeOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Modal analysis of both models against rotor speed (fan diagram data, modes.h5)."""
    from rotorid.stages.modes import (
        converged_column,
        modes_stage,
        operating_table,
        parse_rpm_range,
        read_operating,
    )

    try:
        rng = parse_rpm_range(rpm_range) if rpm_range is not None else None
    except ValueError as err:
        raise _error(str(err), 2) from None
    ctx = _context(config, workdir, force, quiet)
    out = _guard(lambda: modes_stage(ctx, rng), ctx)
    op = _guard(lambda: read_operating(out.path), lock=False)
    rows = operating_table(op)
    conv = converged_column(op, rows)
    converged = ("" if conv is None else
                 f", converged reference {ctx.config.modes.reference_nodes} nodes")
    table = Table(title=f"Modes at {ctx.config.flight.rotor_speed_rpm:g} rpm "
                        f"(reference {ctx.problem.reference.nodes_per_blade} nodes, user model "
                        f"{ctx.problem.user_model.bodies_per_blade} bodies{converged})")
    cols = ["mode", "reference Hz", "per rev", "reference damping", "user model Hz",
            "user-model damping", "difference %"]
    if conv is not None:
        # the configured reference's discretisation error, against the converged beam
        cols += ["converged Hz", "reference error %"]
    for col in cols:
        table.add_column(col, justify="left" if col == "mode" else "right")
    for i, (lab, f, pr, fu, zu, d, zr) in enumerate(rows):
        extra = [] if conv is None else [f"{conv[i][0]:.4g}", f"{conv[i][1]:+.2f}"]
        table.add_row(lab, f"{f:.4g}", f"{pr:.3g}", f"{zr:.3g}", f"{fu:.4g}", f"{zu:.3g}",
                      f"{d:+.2f}", *extra)
    results.print(table)
    results.print(Text.assemble("modes: ", (str(out.path), "bold")))


@app.command("report")
def report_cmd(
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
) -> None:
    """Build the report (figures 6-16, metrics.json, index.html) from the artefacts."""
    from rotorid.stages.report import report_stage

    ctx = _context(config, workdir, force, quiet, compiles=False)
    res = _guard(lambda: report_stage(ctx), ctx)
    _print_results(res)


def _print_results(res: Any) -> None:
    """The metrics table and the report's path: the results, on stdout even with --quiet."""
    from rotorid.report.build import metrics_table

    results.print(metrics_table(res.metrics))
    results.print(Text.assemble("report: ", (str(res.index), "bold")))


PolarFormat = Annotated[
    str, typer.Option("--format", help="csv (alpha_deg,cl,cd) or c81 (lift, drag and moment "
                      "tables, rotorcraft exchange format).", case_sensitive=False),
]


@app.command("polar")
def polar_cmd(
    config: Annotated[
        Path | None,
        typer.Option("--config", "-c", help="Take the Reynolds and Mach numbers of this "
                     "config's rotor at 0.75 R (hover; flight.air_viscosity, "
                     "flight.speed_of_sound)."),
    ] = None,
    reynolds: Annotated[
        float | None, typer.Option("--reynolds", help="Chord Reynolds number (instead of "
                                   "--config's).")] = None,
    mach: Annotated[
        list[float] | None,
        typer.Option("--mach", help="Mach number for the Prandtl-Glauert factor on C_L "
                     "(instead of --config's); repeat it for a C81 table with several Mach "
                     "columns (at the same Reynolds number)."),
    ] = None,
    out: Annotated[
        Path | None, typer.Option("--out", "-o", help="File to write (default "
                                  "data/airfoils/naca0012_neuralfoil.<format>).")] = None,
    fmt: PolarFormat = "csv",
    model_size: Annotated[
        str, typer.Option("--model-size", help="NeuralFoil network: xxsmall, xsmall, small, "
                          "medium, large, xlarge, xxlarge, xxxlarge.")] = "xlarge",
    n_crit: Annotated[
        float, typer.Option("--n-crit", help="e^N transition criterion (9: clean tunnel).")
    ] = 9.0,
    quiet: QuietOpt = False,
) -> None:
    """Generate a NACA 0012 polar over -180..180 deg with NeuralFoil (docs/aero.md).

    NeuralFoil in attached flow and through stall at the rotor's Reynolds number,
    Prandtl-Glauert on C_L at its Mach number, a confidence-weighted blend to flat-plate
    values past stall; written atomically with a provenance line, for aero.polar_file.
    """
    import datetime
    import math

    from rotorid.config import polar_conditions

    fmt = fmt.lower()
    if fmt not in ("csv", "c81"):
        raise _error(f"--format {fmt!r}: must be csv or c81", 2)
    machs = list(mach or [])
    if config is not None:
        cfg = _load(config)
        cond = polar_conditions(cfg)
        reynolds = cond.reynolds if reynolds is None else reynolds
        machs = machs or [cond.mach]
    if reynolds is None or not machs:
        raise _error("give --config, or both --reynolds and --mach", 2)
    if not (math.isfinite(reynolds) and 1e2 <= reynolds <= 1e10):
        raise _error(f"--reynolds {reynolds:g}: must lie in [1e2, 1e10] (NeuralFoil's range)", 2)
    for m in machs:
        if not (math.isfinite(m) and 0.0 <= m < 0.9):
            raise _error(f"--mach {m:g}: must lie in [0, 0.9) (Prandtl-Glauert, subsonic)", 2)
    if len(machs) > 1 and fmt == "csv":
        raise _error(f"{len(machs)} --mach values: a CSV polar has one Mach number (use "
                     "--format c81)", 2)
    if sorted(set(machs)) != machs:
        raise _error(f"--mach {machs}: give distinct values in increasing order", 2)
    sizes = ("xxsmall", "xsmall", "small", "medium", "large", "xlarge", "xxlarge", "xxxlarge")
    if model_size not in sizes:
        raise _error(f"--model-size {model_size!r}: one of {', '.join(sizes)}", 2)
    if not (math.isfinite(n_crit) and 0.0 < n_crit <= 20.0):
        raise _error(f"--n-crit {n_crit:g}: must lie in (0, 20]", 2)
    if out is None:  # relative to the working directory, as the default work directory
        out = Path("data") / "airfoils" / f"naca0012_neuralfoil.{fmt}"
    _check_output_file(out)

    def generate() -> None:
        from rotorid.aero.neuralfoil_polar import neuralfoil_polar
        from rotorid.aero.polar import C81Block, C81Table, write_c81, write_polar_csv

        polars = [neuralfoil_polar(reynolds, m, model_size=model_size, n_crit=n_crit)
                  for m in machs]
        p = polars[0]
        made = (f"generated {datetime.date.today().isoformat()} by rotorid {__version__} "
                f"`rotorid polar{' --config ' + str(config) if config is not None else ''}`")
        if fmt == "csv":
            write_polar_csv(out, p.alpha_deg, p.cl, p.cd, (p.provenance(), made))
        else:
            m = np.array(machs)
            lift, drag, moment = (
                C81Block(m, p.alpha_deg, np.column_stack([getattr(q, name) for q in polars]))
                for name in ("cl", "cd", "cm"))
            source = (p.provenance().replace(f"at Mach {p.mach:.4g}", "at each Mach column"),
                      made)
            write_c81(out, C81Table(f"NACA0012 NeuralFoil Re{reynolds:.3g}"[:30], lift, drag,
                                    moment, source=source))
        i0 = int(np.argmin(np.abs(p.alpha_deg)))
        slope = (p.cl[i0 + 1] - p.cl[i0 - 1]) / math.radians(p.alpha_deg[i0 + 1]
                                                              - p.alpha_deg[i0 - 1])
        results.print(markup("[green]✓[/] wrote {} ({} angles, Re = {:.4g}, Mach {}): C_L "
                             "slope at 0 deg {:.3f} /rad, C_D(0) {:.5f}, C_L max {:.3f}",
                             out, p.alpha_deg.size, reynolds,
                             ", ".join(f"{x:.4g}" for x in machs), slope, p.cd[i0],
                             float(p.cl.max())))

    _guard(generate)


@app.command("run")
def run_cmd(
    config: ConfigOpt = DEFAULT_CONFIG,
    workdir: WorkdirOpt = None,
    force: ForceOpt = False,
    quiet: QuietOpt = False,
    jobs: Annotated[int | None, typer.Option(
        "--jobs", "-j", min=1, max=256, show_default="the usable cores",
        help="Worker processes for the independent parts: the reference's two load cases, "
             "the layouts' estimate and reconstruct-lift (1: all in this process).",
    )] = None,
) -> None:
    """Run every stage, for every sensor layout of the config."""
    ctx = dataclasses.replace(_context(config, workdir, force, quiet), jobs=jobs)
    _guard(lambda: _run_all(ctx), ctx)


def _run_all(ctx: StageContext) -> None:
    from rotorid.api import run_stages

    _print_results(run_stages(ctx)["report"])


# ----------------------------------------------------------------------------- studies


@app.command("study")
def study_cmd(
    study: Annotated[Path, typer.Option("--study", "-s", help="Study YAML file (docs/studies.md).")],
    workdir: Annotated[Path | None, typer.Option(
        "--workdir", "-w", help="Study folder (default data/studies/<study file stem>/).")] = None,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Address of a running Dask scheduler, e.g. tcp://host:8786 "
                            "(default: a LocalCluster on this machine's cores).")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-n", min=0, help="LocalCluster worker processes (default: the cores); "
                                       "0 runs the variants one after the other here.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Run many variants of a config (Monte Carlo, sweeps) on Dask; gather study.csv/h5.

    Exit status 0 when every variant finished, 1 when some failed (each is recorded with
    its error in study.csv), 2 for an invalid study file or variant (nothing runs).
    """
    from rotorid.study import load_study, run_study

    if scheduler is not None and workers is not None:
        raise _error("give --scheduler or --workers, not both (the cluster has its own "
                     "workers)", 2)
    try:
        spec = load_study(study)
    except ConfigError as err:  # StudyError too: the study file or a variant's config
        render_config_error(err)
        raise typer.Exit(2) from None
    folder = workdir if workdir is not None else Path("data/studies") / study.stem
    if not quiet:
        console.print(markup("[bold]study[/] {}: {} variants of {} ({} layouts), in {}",
                             study, len(spec.variants), spec.base_path.name,
                             len(spec.layouts), folder), soft_wrap=True)
    rep, paths = _guard(lambda: run_study(spec, folder, scheduler=scheduler, workers=workers,
                                          quiet=quiet))
    _print_study(spec, rep, paths)
    failed = [r for r in rep.records if r["status"] != "ok"]
    for r in failed[:5]:
        console.print(markup("[red]failed[/] {}: {}", r.get("values"), r.get("error")),
                      soft_wrap=True)
    if failed:
        raise typer.Exit(1)


def _print_study(spec: Any, rep: Any, paths: dict[str, Any]) -> None:
    from rotorid.report.study_figures import HEADLINE, layout_ranking

    n_ok = sum(r["status"] == "ok" for r in rep.records)
    table = Table(title="rotorid study", title_justify="left")
    table.add_column("")
    table.add_column("value", overflow="fold")
    table.add_row("variants", f"{len(rep.records)} ({n_ok} ok, {len(rep.records) - n_ok} failed, "
                              f"{rep.skipped} already finished)")
    table.add_row("engine", Text(f"{rep.engine}, {rep.n_workers} worker{'s' * (rep.n_workers != 1)}"))
    table.add_row("wall time", f"{rep.wall_seconds:.1f} s")
    table.add_row("table", Text(str(paths["csv"])))
    table.add_row("results", Text(str(paths["h5"])))
    if paths["figures"]:
        table.add_row("figures", Text(str(Path(paths["figures"][0]).parent)))
    for i, (lay, med, q25, q75) in enumerate(layout_ranking(spec, rep.records)):
        table.add_row(f"layout #{i + 1}", Text(f"{lay}: median {HEADLINE[0]} {med:.4g} "
                                               f"(25-75th percentile {q25:.4g} - {q75:.4g})"))
    results.print(table)


@app.command("design-sensors")
def design_sensors_cmd(
    design: Annotated[Path, typer.Option(
        "--design", "-d", help="Design YAML file: base config, candidates, k (docs/sensors.md).")],
    workdir: Annotated[Path | None, typer.Option(
        "--workdir", "-w", help="Design folder (default data/designs/<design file stem>/).")] = None,
    verify: Annotated[bool, typer.Option(
        "--verify/--no-verify", help="Run the Monte Carlo check on Dask (the design "
                                     "file's verify section).")] = True,
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Dask scheduler address for the check (default: a LocalCluster).")
    ] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-n", min=0, help="LocalCluster workers of the check (default: the "
                                       "cores); 0 runs it serially here.")] = None,
    quiet: QuietOpt = False,
) -> None:
    """Choose K sensors from a candidate set by the steady Riccati covariance of the inputs,
    verify the layouts by Monte Carlo on Dask, write them as sensors.layouts YAML.

    Exit status 0 on success, 1 when a check's variant failed, 2 for an invalid design file
    (nothing runs, nothing is written).
    """
    from rotorid.stages.design import design_sensors
    from rotorid.study.design import load_design

    if scheduler is not None and workers is not None:
        raise _error("give --scheduler or --workers, not both (the cluster has its own "
                     "workers)", 2)
    try:
        load_design(design)
    except ConfigError as err:  # DesignError too
        render_config_error(err)
        raise typer.Exit(2) from None
    folder = workdir if workdir is not None else Path("data/designs") / design.stem
    if not quiet:
        console.print(markup("[bold]design-sensors[/] {}: in {}", design, folder),
                      soft_wrap=True)
    out = _guard(lambda: design_sensors(design, folder, verify=verify, workers=workers,
                                        scheduler=scheduler, quiet=quiet))
    _print_design(out)
    if out.result.get("verify", {}).get("layouts", {}).get("_failed"):
        raise typer.Exit(1)


def _print_design(out: Any) -> None:
    res = out.result
    table = Table(title=f"rotorid design-sensors ({res['criterion']}: smaller is better)",
                  title_justify="left")
    for col in ("layout", "criterion", "input std, N", "sensors", "lift error %, median"):
        table.add_column(col, overflow="fold")
    ver = res.get("verify", {}).get("layouts", {})

    def lift(name: str) -> str:
        m = ver.get(name, {}).get("lift_reconstructed_rel_error_pct")
        return f"{m['median']:.3g} ({m['q25']:.3g} - {m['q75']:.3g})" if m else "-"

    for name, d in res["designs"].items():
        table.add_row(Text(name), f"{d['criterion']:.4g}" + ("" if d["detectable"] else " *"),
                      ", ".join(f"{v:.3g}" for v in d["input_std_N"]),
                      Text("; ".join(d["sensors"])), lift(name))
    for name, c in res.get("compare", {}).items():
        crit = "periodic" if c["criterion"] is None else f"{c['criterion']:.4g}"
        std = ", ".join(f"{v:.3g}" for v in c.get("input_std_N", []))
        table.add_row(Text(name), crit, std, Text("(base config)"), lift(name))
    results.print(table)
    for key, path in out.paths.items():
        results.print(Text(f"{key}: {path}"))


if __name__ == "__main__":  # pragma: no cover
    app()
