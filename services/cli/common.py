"""What every `blimp` command shares: the option declarations, the one-line `error:` guard,
the checks whose spellings come from the schemas (flight modes, vehicle ids), the Zenoh
settings from the flags (or the running `blimp sim`'s session file) and the service runner."""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

if TYPE_CHECKING:  # imported where used: `blimp --help` stays quick
    from services.common.bus import Bus
    from services.common.runtime import ServiceRuntime
    from services.common.timeouts import Timeouts
    from services.common.zenoh_config import ZenohSettings
    from services.controller.service import ControllerConfig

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
    from services.common.extras import MissingExtraError
    from services.common.vehicle import VehicleParamsError
    from services.common.zenoh_config import ZenohConfigError
    from services.session import SessionBusyError

    errors: list[type[BaseException]] = [CliError, ConfigError, ZenohConfigError,
                                         VehicleParamsError, FileNotFoundError, SessionBusyError,
                                         MissingExtraError]
    from dashboards.viewer import RendererUnavailable
    from services.pilot.keyboard import KeyboardUnavailableError
    from services.pilot.script import ManeuverFileError
    from services.secure import SecureSetupError

    errors += [ManeuverFileError, RendererUnavailable, KeyboardUnavailableError, SecureSetupError]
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


def setup_logging(verbose: bool = False) -> None:
    logging.basicConfig(level=logging.DEBUG if verbose else logging.INFO,
                        format="%(levelname).1s %(name)s: %(message)s", stream=sys.stderr)


# --- checks (spellings from the schemas) --------------------------------------------------------
def flight_mode_names() -> tuple[str, ...]:
    """Flight modes a user may choose: the flight-mode table's selectable rows."""
    from schemas.flight_modes import FLIGHT_MODE_TABLE

    return tuple(r.wire for r in FLIGHT_MODE_TABLE if r.selectable)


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
                   zenoh_config: Path | None, *, attach: tuple[str, ...] | None = None
                   ) -> ZenohSettings:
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


INGRESS_LIMIT_HZ = 2000.0
"""Per link and key, the most puts a vehicle service takes of its inputs: twice the fastest real
publisher (a pilot polled at 1000 Hz, an IMU at 1000 Hz, a controller stepping on both)."""


def with_ingress_limits(name: str, settings: ZenohSettings) -> ZenohSettings:
    """The controller's and the driver's inputs limited per connected peer (one flooding peer
    cannot take the interpreter from the control loop); other services unchanged. Not the
    router: there a limit per client would also thin the vehicle's legitimate back-to-back puts
    (an event step's motor command and the next sample's), which every subscriber behind it
    needs."""
    import dataclasses

    from schemas.topics import IMU, MOTOR_COMMAND, PILOT_COMMAND

    inputs = {"controller": (PILOT_COMMAND, IMU), "driver": (MOTOR_COMMAND,)}.get(name, ())
    if not inputs:
        return settings
    return dataclasses.replace(settings, ingress_limits=tuple(
        (topic.wildcard(), INGRESS_LIMIT_HZ) for topic in inputs))


def run_service(name: str, vehicle_id: str, settings: ZenohSettings,
                body: Callable[[Bus, ServiceRuntime], int]) -> int:
    """Open the bus, build the runtime, install signal handlers, run `body(bus, runtime)`."""
    from services.common.bus import ZenohBus
    from services.common.runtime import ServiceRuntime
    from services.common.zenoh_config import build_config

    setup_logging()
    config = build_config(with_ingress_limits(name, settings))
    if settings.connect:
        logging.getLogger(name).info("zenoh: connecting to %s", " ".join(settings.connect))
    with ZenohBus(config, vehicle_id) as bus:
        runtime = ServiceRuntime(bus, name)
        runtime.install_signal_handlers()
        return body(bus, runtime)


def controller_config(config: Path | None, flags: dict[str, Any],
                      sets: list[str] | None, driver: Timeouts | None = None) -> ControllerConfig:
    """The controller's layered config, its parameters and timeouts checked (shared with `blimp
    sim`, which passes the driver's own timeouts; else the driver's documented ones)."""
    from services.common.config import load_layered, parse_set
    from services.common.timeouts import DOCUMENTED, check_order
    from services.controller import service
    from services.controller.params import (
        ControllerParams,
        apply_param_update,
        controller_timeouts,
    )

    cfg = load_layered(service.ControllerConfig, config, flags, parse_set(sets))
    try:
        params = apply_param_update(ControllerParams(), cfg.params)
    except ValueError as exc:
        raise CliError(f"controller params: {exc}") from exc
    try:
        check_order(controller_timeouts(params, cfg.imu_timeout_s, driver or DOCUMENTED))
    except ValueError as exc:
        raise CliError(f"timeouts out of order: {exc}") from exc
    return cfg
