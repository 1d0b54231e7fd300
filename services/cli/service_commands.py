"""The commands that run one service each: `driver`, `controller`, `pilot`, `telemetry`,
`router` and `mavlink`. Each builds its service's layered config from the flags, then runs the
service's own `run` on a Zenoh bus (`run_service`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from services.cli.common import (
    CliError,
    ConfigOpt,
    ConnectOpt,
    FlightModeOpt,
    ListenOpt,
    OldModeOpt,
    ServiceVehicleOpt,
    SetOpt,
    VehicleFileOpt,
    VehicleOpt,
    ZenohCfgOpt,
    ZenohModeOpt,
    check_flight_mode,
    check_vehicle_id,
    controller_config,
    guarded,
    refuse_old_mode,
    run_service,
    setup_logging,
    zenoh_settings,
)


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
        from services.pilot.script import SHIPPED_MANEUVERS_DIR
        from services.sim import resolve_pilot

        refuse_old_mode(mode)
        cfg = load_layered(service.PilotConfig, config, {
            "vehicle_id": vehicle_id, "input": resolve_pilot(input_, SHIPPED_MANEUVERS_DIR),
            "lockstep": True if lockstep else None}, parse_set(set_))
        setup_logging()
        source = service.make_source(cfg)  # validates the input (file errors) before zenoh
        settings = zenoh_settings(zenoh_mode, connect, listen, zenoh_config,
                                  attach=(cfg.vehicle_id,))
        return run_service("pilot", cfg.vehicle_id, settings,
                           lambda b, r: service.run(cfg, b, r, source))

    guarded(main)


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


def mavlink_bridge(
    vehicles: Annotated[list[str] | None, typer.Option("--vehicle", help="Vehicle id, or ID=SYSID for its MAVLink system id (repeatable); default blimp1=1.")] = None,
    url: Annotated[str | None, typer.Option("--mavlink", help="MAVLink endpoint: udpout:HOST:PORT (default udpout:127.0.0.1:14550), udpin:, tcp:HOST:PORT or tcpin:HOST:PORT.")] = None,
    identity: Annotated[str | None, typer.Option(help="blimp (ArduPilot airship, Blimp mode numbers) or copter (for QGroundControl's joystick).")] = None,
    attitude_source: Annotated[str | None, typer.Option(help="imu or truth (the sim's ground truth).")] = None,
    signing_key: Annotated[Path | None, typer.Option(help="MAVLink 2 signing: a file with the passphrase given to MAVProxy's `signing setup` (or 64 hex digits); unsigned messages are then refused.")] = None,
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
                                                         zenoh_config, attach=ids), config, set_,
                              signing_key)
        except BridgeArgumentError as exc:
            raise CliError(str(exc)) from None

    guarded(main)
