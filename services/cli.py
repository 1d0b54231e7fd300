"""The `blimp` command line: a thin typer layer. Each command parses its options, checks them
(bad input is one `error:` line and exit code 2, before any process or session starts) and
calls one function of the module it runs. User-facing spellings (flight modes, vehicle ids)
come from the schemas. Commands that join a session (`pilot`, `telemetry`, `param`) find a
running `blimp sim` through its session file when given no endpoints (`services.session`).

Flags: `--flight-mode` is always the flight mode, `--zenoh-mode` always the Zenoh session mode;
the old `--mode` is refused with a hint.
"""

from __future__ import annotations

import json
import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

app = typer.Typer(no_args_is_help=True, add_completion=False, pretty_exceptions_enable=False,
                  help="Human-assistive piloting of an indoor blimp: services, sim and tools.")
schemas_app = typer.Typer(no_args_is_help=True, help="Message schemas.")
param_app = typer.Typer(no_args_is_help=True, help="Read and change controller parameters live.")
dashboard_app = typer.Typer(no_args_is_help=True, help="Dashboard tools.")
experiment_app = typer.Typer(no_args_is_help=True, help="Experiments of the paper.")
app.add_typer(schemas_app, name="schemas")
app.add_typer(param_app, name="param")
app.add_typer(dashboard_app, name="dashboard")
app.add_typer(experiment_app, name="experiment")

REPO_ROOT = Path(__file__).resolve().parent.parent
DEPLOY = REPO_ROOT / "deploy"

# --- shared options ---------------------------------------------------------------------------
VehicleOpt = Annotated[str, typer.Option("--vehicle-id", help="Vehicle id: keys are blimp/<id>/...")]
ServiceVehicleOpt = Annotated[str | None, typer.Option("--vehicle-id", help="Vehicle id: keys are blimp/<id>/... (default: the config file's, else blimp1).")]
ZenohModeOpt = Annotated[str | None, typer.Option("--zenoh-mode", help="Zenoh session mode: peer, client or router (default: the --zenoh-config file's, else peer).")]
OldModeOpt = Annotated[str | None, typer.Option("--mode", hidden=True, help="Refused: use --flight-mode or --zenoh-mode.")]
FlightModeOpt = Annotated[str | None, typer.Option("--flight-mode", help="Initial flight mode after arming (see `blimp topics`; default: the controller's).")]
ConnectOpt = Annotated[list[str] | None, typer.Option("--connect", help="Zenoh endpoint to connect to (repeatable), e.g. tcp/127.0.0.1:7447. Default for pilot, telemetry and param: the running blimp sim's (its session file).")]
ListenOpt = Annotated[list[str] | None, typer.Option("--listen", help="Zenoh endpoint to listen on (repeatable).")]
ZenohCfgOpt = Annotated[Path | None, typer.Option("--zenoh-config", help="Zenoh JSON5 config file (deploy/zenoh/).")]
ConfigOpt = Annotated[Path | None, typer.Option("--config", help="Service config file (TOML).")]
SetOpt = Annotated[list[str] | None, typer.Option("--set", help="Override a config key: KEY=VALUE (repeatable).")]
VehicleFileOpt = Annotated[Path | None, typer.Option("--vehicle-file", help="Vehicle TOML (deploy/vehicles/).")]


class CliError(Exception):
    """Raised for a one-line user-facing error."""


def fail(message: str, code: int = 2) -> None:
    typer.echo(f"error: {message}", err=True)
    raise typer.Exit(code)


def _user_errors() -> tuple[type[BaseException], ...]:
    from services.common.config import ConfigError
    from services.common.vehicle import VehicleParamsError
    from services.common.zenoh_config import ZenohConfigError
    from services.session import SessionBusyError

    errors: list[type[BaseException]] = [CliError, ConfigError, ZenohConfigError,
                                         VehicleParamsError, FileNotFoundError, SessionBusyError]
    from dashboards.screenshot import RendererUnavailable, ScreenshotError
    from services.pilot.keyboard import KeyboardUnavailableError
    from services.pilot.script import ManeuverFileError
    from services.secure import SecureSetupError

    errors += [ManeuverFileError, RendererUnavailable, ScreenshotError, KeyboardUnavailableError,
               SecureSetupError]
    return tuple(errors)


def guarded(fn: Callable[[], int | None]) -> None:
    """Run fn; user errors become one line on stderr and exit code 2, never a traceback."""
    try:
        code = fn()
    except _user_errors() as exc:
        fail(str(exc))
    except ModuleNotFoundError as exc:  # a module of an extra not installed here: say which
        from services.common.extras import missing_extra_message

        words = [a for a in sys.argv[1:2] if not a.startswith("-")]  # the subcommand's name
        message = missing_extra_message(exc, words[0] if words else None)
        if message is None:
            raise
        fail(message)
    except OSError as exc:  # a path that cannot be written or read: one line, no traceback
        where = f"{exc.filename}: " if exc.filename else ""
        fail(f"{where}{exc.strerror or exc}")
    except Exception as exc:
        if type(exc).__name__ == "ZError":  # zenoh's error: one line of it is the reason
            fail(f"zenoh: {str(exc).strip().splitlines()[0] if str(exc).strip() else exc}")
        raise
    raise typer.Exit(code or 0)


def _setup_logging(verbose: bool = False) -> None:
    logging.basicConfig(level=logging.DEBUG if verbose else logging.INFO,
                        format="%(levelname).1s %(name)s: %(message)s", stream=sys.stderr)


# --- checks (spellings from the schemas) --------------------------------------------------------
def flight_mode_names() -> tuple[str, ...]:
    """Flight modes a user may choose: the Mode enum without the controller's own states."""
    from schemas.common import Mode

    return tuple(m.value for m in Mode if m not in (Mode.DISARMED, Mode.FAILSAFE))


def check_flight_mode(value: str | None, option: str = "--flight-mode") -> str | None:
    if value is not None and value not in flight_mode_names():
        raise CliError(f"{option} {value!r}: use {', '.join(flight_mode_names())}")
    return value


def refuse_old_mode(value: str | None) -> None:
    """`--mode` meant two things; it is refused with the two new spellings."""
    if value is not None:
        raise CliError(f"--mode {value!r} is ambiguous and no longer accepted: use --flight-mode "
                       f"for the flight mode or --zenoh-mode for the Zenoh session mode")


def check_vehicle_id(vehicle_id: str, option: str = "--vehicle-id") -> str:
    """A vehicle id as the schemas define it: one lower-case key chunk."""
    from pydantic import TypeAdapter, ValidationError

    from schemas.common import VehicleId

    try:
        TypeAdapter(VehicleId).validate_python(vehicle_id)
    except ValidationError:
        raise CliError(f"{option} {vehicle_id!r}: a vehicle id is 1-32 of a-z, 0-9, '_' and '-' "
                       "(starting with a letter or digit)") from None
    return vehicle_id


def zenoh_settings(zenoh_mode: str | None, connect: list[str] | None, listen: list[str] | None,
                   zenoh_config: Path | None, *, attach: tuple[str, ...] | None = None) -> Any:
    """Settings from the flags; with `attach` (vehicle ids, () = any) and no endpoints given,
    connect to the running `blimp sim` session(s) of those vehicles, found by session file."""
    from services.common.zenoh_config import ZenohSettings

    endpoints = tuple(connect or ())
    if attach is not None and not endpoints and not listen and zenoh_config is None:
        from services.session import attach_endpoints

        found: list[str] = []
        for vid in attach or (None,):
            found += [e for e in attach_endpoints(vid) if e not in found]
        endpoints = tuple(found)
    return ZenohSettings(mode=zenoh_mode, connect=endpoints, listen=tuple(listen or ()),
                         config_file=zenoh_config)


def run_service(name: str, vehicle_id: str, settings: Any,
                body: Callable[[Any, Any], int]) -> int:
    """Open the bus, build the runtime, install signal handlers, run `body(bus, runtime)`."""
    from services.common.bus import ZenohBus
    from services.common.runtime import ServiceRuntime
    from services.common.zenoh_config import build_config

    _setup_logging()
    config = build_config(settings)
    if settings.connect:
        logging.getLogger(name).info("zenoh: connecting to %s", " ".join(settings.connect))
    with ZenohBus(config, vehicle_id) as bus:
        runtime = ServiceRuntime(bus, name)
        runtime.install_signal_handlers()
        return body(bus, runtime)


# --- services --------------------------------------------------------------------------------
@app.command()
def driver(
    vehicle_id: ServiceVehicleOpt = None, zenoh_mode: ZenohModeOpt = None, mode: OldModeOpt = None,
    connect: ConnectOpt = None, listen: ListenOpt = None, zenoh_config: ZenohCfgOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None,
    backend: Annotated[str, typer.Option(help="sim or hardware.")] = "sim",
    lockstep: Annotated[bool, typer.Option(help="Advance only when the controller answered.")] = False,
    imu_rate: Annotated[float | None, typer.Option(help="IMU rate, Hz.")] = None,
    motor_latency: Annotated[float | None, typer.Option(help="Sim motor latency, s.")] = None,
    duration: Annotated[float | None, typer.Option(help="Stop after this much vehicle time, s.")] = None,
    seed: Annotated[int | None, typer.Option(help="Noise seed.")] = None,
    vehicle_file: VehicleFileOpt = None,
    wait_for: Annotated[list[str] | None, typer.Option(help="Service whose heartbeat must be seen before the first sample (repeatable).")] = None,
    dry_run: Annotated[bool, typer.Option("--dry-run", help="Hardware: list the I2C devices found and what the driver would do, then exit.")] = False,
) -> None:
    """Sim-or-hardware driver: publishes IMU (and sim truth), applies motor commands."""

    def main() -> int:
        from services.common.config import load_layered, parse_set
        from services.driver import service
        from services.driver.config import DriverConfig

        refuse_old_mode(mode)
        cfg = load_layered(DriverConfig, config, {
            "vehicle_id": vehicle_id, "backend": backend,
            "clock": "lockstep" if lockstep else None, "imu_rate_hz": imu_rate,
            "motor_latency_s": motor_latency, "duration_s": duration, "seed": seed,
            "vehicle_file": vehicle_file, "wait_for": tuple(wait_for) if wait_for else None},
            parse_set(set_))
        if cfg.backend == "hardware":
            from services.driver.hardware.dryrun import check_hardware_options, dry_run_report

            try:
                check_hardware_options(cfg, need_bus=not dry_run)  # one line, before zenoh
            except ValueError as exc:
                raise CliError(str(exc)) from None
            if dry_run:
                report, ok = dry_run_report(cfg)
                typer.echo(report)
                return 0 if ok else 1
        elif dry_run:
            raise CliError("--dry-run checks the hardware: use it with --backend hardware")
        settings = zenoh_settings(zenoh_mode, connect, listen, zenoh_config)
        return run_service("driver", cfg.vehicle_id, settings, lambda b, r: service.run(cfg, b, r))

    guarded(main)


def controller_config(config: Path | None, flags: dict[str, Any], sets: list[str] | None) -> Any:
    """The controller's layered config, its parameters checked (shared with `blimp sim`)."""
    from services.common.config import load_layered, parse_set
    from services.controller import service
    from services.controller.params import ControllerParams, apply_param_update

    cfg = load_layered(service.ControllerConfig, config, flags, parse_set(sets))
    try:
        apply_param_update(ControllerParams(), cfg.params)
    except ValueError as exc:
        raise CliError(f"controller params: {exc}") from exc
    return cfg


@app.command()
def controller(
    vehicle_id: ServiceVehicleOpt = None, zenoh_mode: ZenohModeOpt = None, mode: OldModeOpt = None,
    connect: ConnectOpt = None, listen: ListenOpt = None, zenoh_config: ZenohCfgOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None, flight_mode: FlightModeOpt = None,
    lockstep: Annotated[bool, typer.Option(help="Wait for the pilot's command for each sample.")] = False,
    vehicle_file: VehicleFileOpt = None,
) -> None:
    """Onboard hybrid controller: IMU + pilot command in, motor command and status out."""

    def main() -> int:
        from services.controller import service

        refuse_old_mode(mode)
        cfg = controller_config(config, {
            "vehicle_id": vehicle_id, "initial_mode": check_flight_mode(flight_mode),
            "lockstep": True if lockstep else None, "vehicle_file": vehicle_file}, set_)
        settings = zenoh_settings(zenoh_mode, connect, listen, zenoh_config)
        return run_service("controller", cfg.vehicle_id, settings,
                           lambda b, r: service.run(cfg, b, r))

    guarded(main)


@app.command()
def pilot(
    vehicle_id: ServiceVehicleOpt = None, zenoh_mode: ZenohModeOpt = None, mode: OldModeOpt = None,
    connect: ConnectOpt = None, listen: ListenOpt = None, zenoh_config: ZenohCfgOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None,
    input_: Annotated[str, typer.Option("--input", help="script:FILE, keyboard, joystick[:DEVICE] or synthetic[:PARTICIPANT].")] = "script:default",
    lockstep: Annotated[bool, typer.Option(help="Answer each sim truth sample (sim time).")] = False,
) -> None:
    """Pilot input: publishes PilotCommand at 50 Hz and on change; neutral on exit."""

    def main() -> int:
        from services.common.config import load_layered, parse_set
        from services.pilot import service
        from services.sim import resolve_pilot

        refuse_old_mode(mode)
        cfg = load_layered(service.PilotConfig, config, {
            "vehicle_id": vehicle_id, "input": resolve_pilot(input_, DEPLOY / "maneuvers"),
            "lockstep": True if lockstep else None}, parse_set(set_))
        _setup_logging()
        source = service.make_source(cfg)  # validates the input (file errors) before zenoh
        settings = zenoh_settings(zenoh_mode, connect, listen, zenoh_config,
                                  attach=(cfg.vehicle_id,))
        return run_service("pilot", cfg.vehicle_id, settings,
                           lambda b, r: service.run(cfg, b, r, source))

    guarded(main)


@app.command()
def telemetry(
    vehicle_id: ServiceVehicleOpt = None, zenoh_mode: ZenohModeOpt = None, mode: OldModeOpt = None,
    connect: ConnectOpt = None, listen: ListenOpt = None, zenoh_config: ZenohCfgOpt = None,
    config: ConfigOpt = None, set_: SetOpt = None,
    vehicles: Annotated[list[str] | None, typer.Option("--vehicle", help="Vehicle id to record (repeatable); default: every vehicle.")] = None,
    save: Annotated[Path | None, typer.Option(help="Record to this .rrd file.")] = None,
    web: Annotated[bool, typer.Option(help="Serve the Rerun web viewer and print its URL.")] = False,
    web_port: Annotated[int | None, typer.Option(help="Web viewer port.")] = None,
    grpc_port: Annotated[int | None, typer.Option(help="Rerun gRPC port for the web viewer.")] = None,
    rerun_connect: Annotated[str | None, typer.Option("--rerun-connect", help="Stream to a running viewer at this URL.")] = None,
    spawn: Annotated[bool | None, typer.Option("--spawn/--no-spawn", help="Native viewer (default: when a display exists).")] = None,
    vehicle_file: VehicleFileOpt = None,
) -> None:
    """Telemetry: every topic of the vehicles to Rerun (live viewer, web viewer, .rrd)."""

    def main() -> int:
        from services.common.config import load_layered, parse_set
        from services.telemetry import service
        from services.telemetry.config import TelemetryConfig

        refuse_old_mode(mode)
        for vid in vehicles or []:
            if vid != "*":
                check_vehicle_id(vid, "--vehicle")
        cfg = load_layered(TelemetryConfig, config, {
            "vehicle_id": vehicle_id, "vehicles": tuple(vehicles) if vehicles else None,
            "save_path": save, "web": True if web else None, "web_port": web_port,
            "grpc_port": grpc_port, "connect_url": rerun_connect, "spawn": spawn,
            "vehicle_file": vehicle_file}, parse_set(set_))
        attach = tuple(v for v in cfg.vehicles if v != "*")
        settings = zenoh_settings(zenoh_mode, connect, listen, zenoh_config,
                                  attach=() if "*" in cfg.vehicles else attach)
        return run_service("telemetry", cfg.vehicle_id, settings,
                           lambda b, r: service.run(cfg, b, r,
                                                    announce=lambda m: typer.echo(m, err=True)))

    guarded(main)


@app.command()
def replay(
    rrd: Annotated[Path, typer.Argument(help="A .rrd recording.")],
    web: Annotated[bool | None, typer.Option("--web/--native", help="Default: web when there is no display.")] = None,
    web_port: Annotated[int, typer.Option(help="Web viewer port.")] = 9090,
) -> None:
    """Open a recording in the Rerun viewer."""

    def main() -> int:
        from dashboards.recording import replay as do_replay

        return do_replay(rrd, web=web, web_port=web_port, announce=typer.echo)

    guarded(main)


@app.command()
def export(
    rrd: Annotated[Path, typer.Argument(help="A .rrd recording.")],
    fmt: Annotated[str, typer.Option("--format", help="csv or parquet.")] = "csv",
    out: Annotated[Path | None, typer.Option(help="Output folder (default: next to the file).")] = None,
) -> None:
    """Write a recorded flight as tables (one per entity group), read with Rerun's own reader."""

    def main() -> int:
        from dashboards.export import export_rrd

        if fmt not in ("csv", "parquet"):
            raise CliError(f"--format {fmt!r}: use csv or parquet")
        if not rrd.is_file():
            raise CliError(f"{rrd}: no such recording")
        for path in export_rrd(rrd, out or rrd.with_suffix(""), fmt):
            typer.echo(str(path))
        return 0

    guarded(main)


@dashboard_app.command("screenshot")
def dashboard_screenshot(
    rrd: Annotated[Path, typer.Argument(help="A .rrd recording.")],
    out_png: Annotated[Path, typer.Argument(help="PNG to write.")],
    width: int = 1280, height: int = 720,
) -> None:
    """Render the dashboard of a recording to a PNG with the headless native viewer."""

    def main() -> int:
        from dashboards.screenshot import screenshot

        if not rrd.is_file():
            raise CliError(f"{rrd}: no such recording")
        screenshot(rrd, out_png, size=(width, height))
        typer.echo(str(out_png))
        return 0

    guarded(main)


@app.command()
def router(
    vehicle_id: VehicleOpt = "ground",
    listen: ListenOpt = None, connect: ConnectOpt = None, zenoh_config: ZenohCfgOpt = None,
) -> None:
    """A Zenoh router for multi-machine sessions (default listen tcp/0.0.0.0:7447 without a config file)."""

    def main() -> int:
        from services.router import service

        check_vehicle_id(vehicle_id)
        # The default endpoint only without a config file: a file's (TLS) endpoints must stand.
        default = [] if zenoh_config is not None else ["tcp/0.0.0.0:7447"]
        endpoints = tuple(listen or default)
        settings = zenoh_settings("router", connect, list(endpoints), zenoh_config)
        return run_service("router", vehicle_id, settings,
                           lambda b, r: service.run(b, r, endpoints))

    guarded(main)


def _checked_sets(model: Any, pairs: list[str] | None, vehicle_id: str,
                  flags: dict[str, Any] | None = None) -> tuple[str, ...]:
    """`--x-set K=V` as the child's `--set K=V` arguments, validated against the child's own
    config model here, so a bad value is one line before any child starts."""
    from services.common.config import load_layered, parse_set

    load_layered(model, None, {"vehicle_id": vehicle_id, **(flags or {})}, parse_set(pairs))
    out: list[str] = []
    for pair in pairs or []:
        out += ["--set", pair]
    return tuple(out)


@app.command()
def sim(
    duration: Annotated[float | None, typer.Option(help="Seconds to run (sim seconds with --lockstep); default: until the pilot's task is done (script ended, ring passed) or Ctrl-C.")] = None,
    vehicle_id: VehicleOpt = "blimp1",
    pilot_: Annotated[str, typer.Option("--pilot", help="script:FILE (default: deploy/maneuvers/default.txt), keyboard, joystick, synthetic[:N].")] = "script:default",
    flight_mode: FlightModeOpt = None, mode: OldModeOpt = None,
    lockstep: Annotated[bool, typer.Option(help="Deterministic lockstep sim, as fast as the processes allow.")] = False,
    seed: Annotated[int, typer.Option(help="Noise seed of the sim.")] = 0,
    connect: ConnectOpt = None,
    save: Annotated[Path | None, typer.Option(help="Record the session to this .rrd file (headless default: runs/<vehicle>-<date-time>.rrd).")] = None,
    web: Annotated[bool, typer.Option(help="Serve the Rerun web viewer and print its URL.")] = False,
    viewer: Annotated[str | None, typer.Option("--rerun-connect", help="Stream to a running Rerun viewer at this URL.")] = None,
    no_telemetry: Annotated[bool, typer.Option("--no-telemetry", help="Do not start the telemetry service.")] = False,
    vehicle_file: VehicleFileOpt = None,
    driver_set: Annotated[list[str] | None, typer.Option("--driver-set", help="Pass --set KEY=VALUE to the driver (repeatable).")] = None,
    controller_set: Annotated[list[str] | None, typer.Option("--controller-set", help="Pass --set KEY=VALUE to the controller (repeatable).")] = None,
    pilot_set: Annotated[list[str] | None, typer.Option("--pilot-set", help="Pass --set KEY=VALUE to the pilot (repeatable), e.g. synthetic_seed=7.")] = None,
    telemetry_set: Annotated[list[str] | None, typer.Option("--telemetry-set", help="Pass --set KEY=VALUE to telemetry (repeatable).")] = None,
    secure: Annotated[bool, typer.Option(help="Fly through a local router with mutual TLS and per-role access control (certificates made in runs/secure/).")] = False,
) -> None:
    """Simulated session: driver(sim), controller, pilot and telemetry as child processes."""

    def main() -> int:
        from services.sim import SimConfig, prepare_pilot, recording_target, run_sim

        refuse_old_mode(mode)
        check_vehicle_id(vehicle_id)
        check_flight_mode(flight_mode)
        if duration is not None and duration <= 0:
            raise CliError("--duration must be positive")
        pilot_spec, pilot_extra = prepare_pilot(pilot_, DEPLOY / "maneuvers")
        if vehicle_file is not None:
            from services.common.vehicle import load_vehicle_params

            load_vehicle_params(vehicle_file)  # a bad file is one line, before any child
        from services.driver.config import DriverConfig
        from services.pilot.service import PilotConfig
        from services.telemetry.config import TelemetryConfig

        vf = {"vehicle_file": vehicle_file}
        driver_args = _checked_sets(DriverConfig, driver_set, vehicle_id, vf)
        controller_config(None, {"vehicle_id": vehicle_id, **vf}, controller_set)
        controller_args = tuple(a for p in controller_set or [] for a in ("--set", p))
        pilot_args = _checked_sets(PilotConfig, [*pilot_extra, *(pilot_set or [])], vehicle_id,
                                   {"input": pilot_spec})
        telemetry_args = _checked_sets(TelemetryConfig, telemetry_set, vehicle_id)
        save_path, sinks = (None, ()) if no_telemetry else recording_target(
            vehicle_id, save, web=web, viewer=viewer)
        cfg = SimConfig(vehicle_id=vehicle_id, duration_s=duration, pilot=pilot_spec,
                        flight_mode=flight_mode, lockstep=lockstep, seed=seed,
                        extra_connect=tuple(connect or ()), telemetry=not no_telemetry,
                        telemetry_args=(*sinks, *telemetry_args), recording=save_path,
                        vehicle_file=vehicle_file, driver_args=driver_args,
                        controller_args=controller_args, pilot_args=pilot_args)
        if secure:
            from services.secure import secure_sim

            secure_sim(cfg, Path("runs") / "secure")
        return run_sim(cfg)

    guarded(main)


@app.command("mavlink")
def mavlink_bridge(
    vehicles: Annotated[list[str] | None, typer.Option("--vehicle", help="Vehicle id, or ID=SYSID for its MAVLink system id (repeatable); default blimp1=1.")] = None,
    url: Annotated[str | None, typer.Option("--mavlink", help="MAVLink endpoint: udpout:HOST:PORT (default udpout:127.0.0.1:14550), udpin:, tcp:HOST:PORT or tcpin:HOST:PORT.")] = None,
    identity: Annotated[str | None, typer.Option(help="blimp (ArduPilot airship, Blimp mode numbers) or copter (for QGroundControl's joystick).")] = None,
    attitude_source: Annotated[str | None, typer.Option(help="imu or truth (the sim's ground truth).")] = None,
    zenoh_mode: ZenohModeOpt = None, mode: OldModeOpt = None, connect: ConnectOpt = None,
    listen: ListenOpt = None, zenoh_config: ZenohCfgOpt = None, config: ConfigOpt = None,
    set_: SetOpt = None,
) -> None:
    """MAVLink bridge: QGroundControl, Mission Planner or MAVProxy see and fly the blimp (attaches to a running blimp sim when given no endpoints)."""

    def main() -> int:
        from services.mavlink.cli import BridgeArgumentError, run_bridge

        refuse_old_mode(mode)
        try:
            return run_bridge(vehicles, url, identity, attitude_source,
                              lambda ids: zenoh_settings(zenoh_mode, connect, listen,
                                                         zenoh_config, attach=ids), config, set_)
        except BridgeArgumentError as exc:
            raise CliError(str(exc)) from None

    guarded(main)


# --- experiments -----------------------------------------------------------------------------
def _int_list(text: str, option: str) -> tuple[int, ...]:
    try:
        values = tuple(int(x) for x in text.split(",") if x.strip())
    except ValueError:
        raise CliError(f"{option} {text!r}: use comma-separated numbers, e.g. 1,2,3") from None
    if not values:
        raise CliError(f"{option} {text!r}: give at least one")
    return values


def _param_dict(param: list[str] | None) -> dict[str, object]:
    out: dict[str, object] = {}
    for item in param or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise CliError(f"--param {item!r}: use KEY=VALUE")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            raise CliError(f"--param {item!r}: VALUE must be JSON (a number, true, ...)") from None
    return out


def _name_list(text: str, option: str) -> tuple[str, ...]:
    values = tuple(x.strip().lower() for x in text.split(",") if x.strip())
    if not values:
        raise CliError(f"{option} {text!r}: give at least one")
    return values


@experiment_app.command("crossing")
def experiment_crossing(
    out: Annotated[Path, typer.Option(help="Results folder.")] = Path("results/crossing"),
    seeds: Annotated[int, typer.Option(help="Seeds per participant, pilot kind and mode (0..N-1).")] = 10,
    participants: Annotated[str, typer.Option(help="Synthetic participants, e.g. 1,2,3.")] = "1,2,3",
    modes: Annotated[str, typer.Option(help="Variants to fly (services/experiment/variants.py).")] = "manual,assist,assist-literal,assist_turn,continuous",
    pilots: Annotated[str, typer.Option(help="Pilot kinds: discrete, analog, analog-no-persistence.")] = "discrete,analog,analog-no-persistence",
    transport: Annotated[str, typer.Option(help="inprocess (fast) or zenoh (blimp sim --lockstep per flight).")] = "inprocess",
    rerun: Annotated[bool, typer.Option("--rerun/--no-rerun", help="Write runs/<name>.rrd per flight.")] = False,
    duration_max: Annotated[float, typer.Option(help="Longest flight, s (sim time).")] = 60.0,
    param: Annotated[list[str] | None, typer.Option("--param", help="Controller parameter KEY=VALUE (JSON value), repeatable; default: the defaults.")] = None,
    manoeuvres: Annotated[bool, typer.Option("--manoeuvres/--no-manoeuvres", help="Also fly the turn-authority and stick-sweep scripts.")] = True,
    manoeuvre_seeds: Annotated[int, typer.Option(help="Plant seeds per scripted manoeuvre.")] = 2,
    manoeuvre_modes: Annotated[str | None, typer.Option(help="Variants of the manoeuvres (default: every variant of --modes' defaults and assist_rate).")] = "manual,assist,assist-literal,assist_rate,assist_turn,continuous",
    jobs: Annotated[int, typer.Option(help="Worker processes for in-process flights.")] = 1,
    candidate: Annotated[str | None, typer.Option(help="The variant the targets judge (default: the default assisted mode).")] = None,
    cache: Annotated[Path | None, typer.Option(help="Keep each flight's metrics here as it lands; resume from it (one commit's code only).")] = None,
) -> None:
    """The paper's ring-crossing experiment: synthetic pilots fly every variant through a ring."""

    def main() -> int:
        from pydantic import ValidationError

        from services.experiment.crossing import CrossingConfig
        from services.experiment.runner import CrossingRequest, crossing_command
        from services.experiment.variants import VARIANTS

        if transport not in ("inprocess", "zenoh"):
            raise CliError(f"--transport {transport!r}: use inprocess or zenoh")
        if seeds < 1:
            raise CliError("--seeds must be at least 1")
        if manoeuvre_seeds < 1:
            raise CliError("--manoeuvre-seeds must be at least 1")
        if not 1 <= jobs <= 64:
            raise CliError("--jobs must be in 1..64")
        if not 0 < duration_max <= 600:
            raise CliError("--duration-max must be in (0, 600] s")
        mode_list = _name_list(modes, "--modes")
        bad = [m for m in mode_list if m not in VARIANTS]
        if bad:
            raise CliError(f"--modes {modes!r}: use {', '.join(VARIANTS)}")
        man_list = None if manoeuvre_modes is None else _name_list(manoeuvre_modes,
                                                                   "--manoeuvre-modes")
        if man_list is not None and any(m not in VARIANTS for m in man_list):
            raise CliError(f"--manoeuvre-modes {manoeuvre_modes!r}: use {', '.join(VARIANTS)}")
        if candidate is not None and candidate not in mode_list:
            raise CliError(f"--candidate {candidate!r}: must be one of the --modes flown")
        try:
            cfg = CrossingConfig(participants=_int_list(participants, "--participants"),
                                 modes=mode_list, pilot_kinds=_name_list(pilots, "--pilots"),
                                 seeds=seeds, max_flight_s=duration_max,
                                 controller_params=_param_dict(param))
            for label in cfg.modes:
                cfg.controller_params_obj(label)
        except ValidationError as exc:
            raise CliError(f"experiment: {exc.errors()[0]['msg']}") from None
        except ValueError as exc:
            raise CliError(f"--param: {exc}") from None
        argv = ("--out", str(out), "--seeds", str(seeds), "--participants", participants,
                "--modes", modes, "--pilots", pilots, "--transport", transport,
                "--rerun" if rerun else "--no-rerun", "--duration-max", f"{duration_max:g}",
                *(a for item in param or [] for a in ("--param", item)),
                "--manoeuvres" if manoeuvres else "--no-manoeuvres",
                *(("--manoeuvre-seeds", str(manoeuvre_seeds)) if manoeuvres else ()),
                *(("--manoeuvre-modes", manoeuvre_modes) if manoeuvres and manoeuvre_modes
                  else ()),
                *(("--candidate", candidate) if candidate else ()))
        return crossing_command(CrossingRequest(
            config=cfg, out=out, transport=transport, rerun=rerun, manoeuvres=manoeuvres,
            manoeuvre_seeds=manoeuvre_seeds, manoeuvre_modes=man_list, jobs=jobs,
            candidate=candidate,
            argv=argv, cache_dir=cache), typer.echo)

    guarded(main)


@experiment_app.command("tradeoff")
def experiment_tradeoff(
    out: Annotated[Path, typer.Option(help="Results folder.")] = Path("results/tradeoff"),
    seeds: Annotated[int, typer.Option(help="Seeds per participant and sweep point.")] = 4,
    participants: Annotated[str, typer.Option(help="Synthetic participants, e.g. 1,2,3.")] = "1,2,3",
    pilots: Annotated[str, typer.Option(help="Pilot kinds (discrete, analog, analog-no-persistence).")] = "analog",
    duration_max: Annotated[float, typer.Option(help="Longest flight, s (sim time).")] = 60.0,
    jobs: Annotated[int, typer.Option(help="Worker processes.")] = 1,
    points: Annotated[str | None, typer.Option(help="Only these sweep points (labels), comma-separated.")] = None,
    reuse: Annotated[list[Path] | None, typer.Option("--reuse", help="Results file (metrics.json / tradeoff.json) whose identical flights are reused, repeatable.")] = None,
    cache: Annotated[Path | None, typer.Option(help="Flight cache shared with `crossing --cache` (one commit's code only).")] = None,
) -> None:
    """Automatic action outside the human windows vs damping and ring time, per law and setting."""

    def main() -> int:
        from pydantic import ValidationError

        from services.experiment.crossing import CrossingConfig
        from services.experiment.runner import ReuseError, TradeoffRequest, tradeoff_command

        if seeds < 1:
            raise CliError("--seeds must be at least 1")
        if not 1 <= jobs <= 64:
            raise CliError("--jobs must be in 1..64")
        if not 0 < duration_max <= 600:
            raise CliError("--duration-max must be in (0, 600] s")
        try:
            cfg = CrossingConfig(participants=_int_list(participants, "--participants"),
                                 pilot_kinds=_name_list(pilots, "--pilots"), seeds=seeds,
                                 max_flight_s=duration_max)
        except ValidationError as exc:
            raise CliError(f"experiment: {exc.errors()[0]['msg']}") from None
        from services.experiment.tradeoff import default_sweep

        labels = None if points is None else _name_list(points, "--points")
        known = [p.label for p in default_sweep()]
        if labels is not None and any(x not in known for x in labels):
            raise CliError(f"--points {points!r}: use {', '.join(known)}")
        for path in reuse or []:
            if not path.is_file():
                raise CliError(f"--reuse {path}: no such file")
        argv = ("--out", str(out), "--seeds", str(seeds), "--participants", participants,
                "--pilots", pilots, "--duration-max", f"{duration_max:g}",
                *(("--points", points) if points else ()),
                *(a for p in reuse or [] for a in ("--reuse", str(p))))
        try:
            return tradeoff_command(TradeoffRequest(
                config=cfg, out=out, jobs=jobs, argv=argv, labels=labels,
                reuse=tuple(reuse or ()), cache_dir=cache), typer.echo)
        except ReuseError as exc:
            raise CliError(f"--reuse: {exc}") from None

    guarded(main)

# --- schemas and params -----------------------------------------------------------------------
@schemas_app.command("export")
def schemas_export(out_dir: Annotated[Path, typer.Argument(help="Folder for the JSON Schema files.")]) -> None:
    """Write one JSON Schema per message, so a client in any language can talk to the blimp."""

    def main() -> int:
        from schemas import MESSAGE_MODELS

        out_dir.mkdir(parents=True, exist_ok=True)
        for model in MESSAGE_MODELS:
            path = out_dir / f"{model.__name__}.schema.json"
            path.write_text(json.dumps(model.model_json_schema(), indent=2) + "\n")
            typer.echo(str(path))
        return 0

    guarded(main)


@app.command()
def topics() -> None:
    """Print the key-expression table."""
    from schemas.topics import markdown_table

    typer.echo(markdown_table())


def _param_query(vehicle_id: str, connect: list[str] | None, body: dict[str, Any]) -> int:
    from services.param_client import ParamRefused, query_params

    settings = zenoh_settings("peer", connect, None, None, attach=(vehicle_id,))
    try:
        values = query_params(vehicle_id, settings, body)
    except ParamRefused as exc:
        raise CliError(str(exc)) from None
    typer.echo(json.dumps(values, indent=2, sort_keys=True))
    return 0


@param_app.command("get")
def param_get(vehicle_id: VehicleOpt = "blimp1", connect: ConnectOpt = None) -> None:
    """Print the controller's parameters (of the running blimp sim, unless --connect)."""
    def main() -> int:
        check_vehicle_id(vehicle_id)
        return _param_query(vehicle_id, connect, {"op": "get"})

    guarded(main)


@param_app.command("set")
def param_set(
    assignments: Annotated[list[str], typer.Argument(help="NAME=VALUE pairs.")],
    vehicle_id: VehicleOpt = "blimp1", connect: ConnectOpt = None,
) -> None:
    """Change controller parameters; invalid values are refused with a reason."""

    def main() -> int:
        from services.common.config import parse_set

        check_vehicle_id(vehicle_id)
        return _param_query(vehicle_id, connect, {"op": "set", "source": "ground",
                                                 "values": parse_set(assignments)})

    guarded(main)


@app.command()
def bench(
    group: Annotated[str, typer.Argument(
        help="latency, loop, sim, telemetry, soak or all.")] = "all",
    quick: Annotated[bool, typer.Option(help="Short runs (keeps the command working).")] = False,
    json_file: Annotated[Path | None, typer.Option(
        "--json", help="Write the report (schema: docs/bench/bench.schema.json).")] = None,
    minutes: Annotated[float | None, typer.Option(
        help="Soak length, min (default 10; 0.1 with --quick).")] = None,
) -> None:
    """Measure every speed figure with its target: a table, and JSON with the machine and load."""

    def main() -> int:
        from services.bench import BenchArgumentError
        from services.bench import main as bench_main

        try:
            return bench_main(group, quick, json_file, minutes, echo=typer.echo)
        except BenchArgumentError as exc:
            raise CliError(str(exc)) from exc

    guarded(main)


@app.command("sim-plots")
def sim_plots(out_dir: Annotated[Path, typer.Argument(help="Folder for the PNGs.")] = Path("docs/img")) -> None:
    """Plot a free swing and a forward-thrust step (pitch versus time) of the sim."""

    def main() -> int:
        from services.driver.physics.plots import make_physics_plots

        for path in make_physics_plots(out_dir):
            typer.echo(str(path))
        return 0

    guarded(main)


def main() -> None:
    app()


if __name__ == "__main__":
    main()
