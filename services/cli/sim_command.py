"""`blimp sim`: every option checked here (the children's `--set` values against their own
config models), so a bad one is one line before any child process starts; then
`services.sim.run_sim` runs the session."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from services.cli.common import (
    CliError,
    ConnectOpt,
    FlightModeOpt,
    OldModeOpt,
    VehicleFileOpt,
    VehicleOpt,
    check_flight_mode,
    check_vehicle_id,
    controller_config,
    guarded,
    refuse_old_mode,
)


def _checked_sets(model: Any, pairs: list[str] | None, vehicle_id: str,
                  flags: dict[str, Any] | None = None) -> tuple[str, ...]:
    """`--x-set K=V` as the child's `--set K=V` arguments, validated against the child's own
    config model here, so a bad value is one line before any child starts."""
    _loaded(model, pairs, vehicle_id, flags)
    out: list[str] = []
    for pair in pairs or []:
        out += ["--set", pair]
    return tuple(out)


def _loaded(model: Any, pairs: list[str] | None, vehicle_id: str,
            flags: dict[str, Any] | None = None) -> Any:
    from services.common.config import load_layered, parse_set

    return load_layered(model, None, {"vehicle_id": vehicle_id, **(flags or {})},
                        parse_set(pairs))


def sim(
    duration: Annotated[float | None, typer.Option(help="A cap: stop after at most this many seconds (sim seconds with --lockstep). The session ends earlier when the pilot's task is done (script ended, ring passed), unless --hold; default: no cap.")] = None,
    hold: Annotated[bool, typer.Option("--hold", help="Keep the session up after the pilot's task is done (its pilot gone, the vehicle disarmed, free for another pilot such as `blimp mavlink`), until --duration or Ctrl-C.")] = False,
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
    pilot_set: Annotated[list[str] | None, typer.Option("--pilot-set", help="Pass --set KEY=VALUE to the pilot (repeatable), e.g. rate_hz=100, or a plugin input's own synthetic.seed=7.")] = None,
    telemetry_set: Annotated[list[str] | None, typer.Option("--telemetry-set", help="Pass --set KEY=VALUE to telemetry (repeatable).")] = None,
    secure: Annotated[bool, typer.Option(help="Fly through a local router with mutual TLS and per-role access control (certificates made in runs/secure/).")] = False,
) -> None:
    """Simulated session: driver(sim), controller, pilot and telemetry as child processes."""

    def main() -> int:
        from services.pilot.script import SHIPPED_MANEUVERS_DIR
        from services.sim import SimConfig, prepare_pilot, recording_target, run_sim

        refuse_old_mode(mode)
        check_vehicle_id(vehicle_id)
        check_flight_mode(flight_mode)
        if duration is not None and duration <= 0:
            raise CliError("--duration must be positive")
        pilot_spec, pilot_extra = prepare_pilot(pilot_, SHIPPED_MANEUVERS_DIR)
        if vehicle_file is not None:
            from services.common.vehicle import load_vehicle_params

            load_vehicle_params(vehicle_file)  # a bad file is one line, before any child
        from services.driver.config import DriverConfig
        from services.pilot.service import PilotConfig
        from services.telemetry.config import TelemetryConfig

        vf = {"vehicle_file": vehicle_file}
        driver_args = _checked_sets(DriverConfig, driver_set, vehicle_id, vf)
        driver_timeouts = _loaded(DriverConfig, driver_set, vehicle_id, vf).timeouts()
        controller_config(None, {"vehicle_id": vehicle_id, **vf}, controller_set,
                          driver=driver_timeouts)  # the timeouts' order, with both real values
        controller_args = tuple(a for p in controller_set or [] for a in ("--set", p))
        pilot_args = _checked_sets(PilotConfig, [*pilot_extra, *(pilot_set or [])], vehicle_id,
                                   {"input": pilot_spec})
        telemetry_args = _checked_sets(TelemetryConfig, telemetry_set, vehicle_id)
        save_path, sinks = (None, ()) if no_telemetry else recording_target(
            vehicle_id, save, web=web, viewer=viewer)
        cfg = SimConfig(vehicle_id=vehicle_id, duration_s=duration, hold=hold, pilot=pilot_spec,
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
