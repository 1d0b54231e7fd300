"""`blimp mavlink`: parse the command's options, open one bus per vehicle, run the bridge."""

from __future__ import annotations

import dataclasses
import logging
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pydantic import ValidationError

_VEHICLE = re.compile(r"^([a-z0-9][a-z0-9_-]{0,31})(?:=(\d{1,3}))?$")


class BridgeArgumentError(ValueError):
    """A bad `blimp mavlink` argument or endpoint; the message is one line. (The command turns
    it into the CLI's error: this module does not import that class, because under
    `python -m services.cli` it would be another module's copy.)"""


def parse_vehicles(items: list[str] | None) -> tuple[tuple[str, ...], tuple[int, ...]]:
    ids: list[str] = []
    sysids: list[int] = []
    for item in items or ["blimp1"]:
        m = _VEHICLE.match(item)
        if not m:
            raise BridgeArgumentError(f"--vehicle {item!r}: use ID or ID=SYSID (1-254)")
        ids.append(m.group(1))
        if m.group(2) is not None:
            sysids.append(int(m.group(2)))
    if sysids and len(sysids) != len(ids):
        raise BridgeArgumentError("--vehicle: give a system id for every vehicle or for none")
    return tuple(ids), tuple(sysids)


def check_url(url: str) -> None:
    kind, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    if kind not in ("udpout", "udpin", "udp", "tcp", "tcpin") or not host or not port.isdigit() \
            or not 0 < int(port) < 65536:
        raise BridgeArgumentError(
            f"--mavlink {url!r}: use udpout:HOST:PORT, udpin:HOST:PORT, tcp:HOST:PORT or "
            "tcpin:HOST:PORT")


def build_config(vehicles: list[str] | None, url: str | None, identity: str | None,
                 attitude_source: str | None, config_file: Path | None,
                 sets: list[str] | None, signing_key: Path | None = None) -> Any:
    from services.common.config import load_layered, parse_set
    from services.mavlink.service import MavlinkConfig

    ids, sysids = parse_vehicles(vehicles)
    if url is not None:
        check_url(url)
    if identity is not None and identity not in ("blimp", "copter"):
        raise BridgeArgumentError(f"--identity {identity!r}: use blimp or copter")
    if attitude_source is not None and attitude_source not in ("imu", "truth"):
        raise BridgeArgumentError(f"--attitude-source {attitude_source!r}: use imu or truth")
    overrides = parse_set(sets)
    if attitude_source is not None:
        overrides.setdefault("link", {})["attitude_source"] = attitude_source
    cfg = load_layered(MavlinkConfig, config_file, {
        "vehicles": ids if vehicles else None, "system_ids": sysids or None, "url": url,
        "identity": identity,
        "signing_key_file": None if signing_key is None else str(signing_key)}, overrides)
    try:
        cfg.ids()
    except ValueError as exc:
        raise BridgeArgumentError(f"--vehicle: {exc}") from None
    check_url(cfg.url)
    from services.mavlink.service import MavlinkEndpointError, read_signing_key

    try:
        read_signing_key(cfg.signing_key_file)  # a bad key file fails here, before any session
    except MavlinkEndpointError as exc:
        raise BridgeArgumentError(f"--signing-key: {exc}") from None
    return cfg


def run_bridge(vehicles: list[str] | None, url: str | None, identity: str | None,
               attitude_source: str | None, settings_for: Callable[[tuple[str, ...]], Any],
               config_file: Path | None, sets: list[str] | None,
               signing_key: Path | None = None) -> int:
    """`settings_for(vehicle ids)`: the Zenoh settings (a running `blimp sim` of those vehicles
    is attached to when no endpoint was given)."""
    import contextlib

    from services.cli.common import setup_logging
    from services.common.bus import ZenohBus
    from services.common.runtime import ServiceRuntime
    from services.common.zenoh_config import build_config as zenoh_config

    # pymavlink is in the 'ground' extra: without it this import fails and the CLI says which
    # extra to install (services.common.extras), in one line.
    from services.mavlink import service

    try:
        cfg = build_config(vehicles, url, identity, attitude_source, config_file, sets,
                           signing_key)
    except ValidationError as exc:
        raise BridgeArgumentError(str(exc).splitlines()[0]) from None
    settings = settings_for(cfg.vehicles)
    setup_logging()
    if settings.connect:
        logging.getLogger("mavlink").info("zenoh: connecting to %s", " ".join(settings.connect))
    with contextlib.ExitStack() as stack:
        buses: dict[str, Any] = {}
        runtimes = []
        for i, vehicle_id in enumerate(cfg.vehicles):
            # Only the first session listens (a port binds once); the others connect.
            s = settings if i == 0 else dataclasses.replace(settings, listen=())
            bus = stack.enter_context(ZenohBus(zenoh_config(s), vehicle_id))
            buses[vehicle_id] = bus
            runtimes.append(ServiceRuntime(bus, "mavlink"))
        runtimes[0].install_signal_handlers()
        for rt in runtimes[1:]:
            rt.stop = runtimes[0].stop
        reattach = None
        if attached_to_sessions(settings, cfg.vehicles):
            reattach = session_reattacher(stack, settings, cfg.vehicles, zenoh_config,
                                          ZenohBus)
        try:
            return service.run(cfg, buses, runtimes, reattach=reattach)
        except service.MavlinkEndpointError as exc:
            raise BridgeArgumentError(str(exc)) from None


def attached_to_sessions(settings: Any, vehicle_ids: tuple[str, ...]) -> bool:
    """Whether the Zenoh settings are the session files' (the user gave no endpoints): then a
    new `blimp sim` of the same vehicle id is followed when the old one ends."""
    from services.session import attach_endpoints

    found: list[str] = []
    for vid in vehicle_ids:
        found += [e for e in attach_endpoints(vid) if e not in found]
    return not settings.listen and settings.config_file is None and \
        tuple(settings.connect) == tuple(found)


def session_reattacher(stack: Any, settings: Any, vehicle_ids: tuple[str, ...],
                       zenoh_config: Callable[[Any], Any],
                       bus_type: Any) -> Callable[[str], tuple[Any, str] | None]:
    """`reattach(vehicle_id)` for service.run: a new bus when that vehicle's session file names
    another `blimp sim` than the one attached to (the old bus stays open until exit: the
    service's own health heartbeat keeps publishing on it)."""
    from services.session import find_session

    def key(info: Any) -> tuple[int, float] | None:
        return None if info is None else (info.pid, info.started_unix_s)

    # the sessions the first buses connected to (none when no sim ran at start)
    attached = {vid: key(find_session(vid)) if settings.connect else None
                for vid in vehicle_ids}

    def reattach(vehicle_id: str) -> tuple[Any, str] | None:
        info = find_session(vehicle_id)
        if info is None or key(info) == attached[vehicle_id]:
            return None
        attached[vehicle_id] = key(info)
        new = dataclasses.replace(settings, connect=tuple(info.endpoints), listen=())
        bus = stack.enter_context(bus_type(zenoh_config(new), vehicle_id))
        logging.getLogger("mavlink").info("zenoh: %s: connecting to %s", vehicle_id,
                                          " ".join(info.endpoints))
        return bus, f"pid {info.pid}"

    return reattach
