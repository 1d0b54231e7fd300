"""The MAVLink bridge service: Zenoh topics of one or more vehicles <-> one MAVLink link.

Shell only: the logic is in link.py (state and pilot rules), params.py (short names), modes.py
(identity, mode numbers), sticks.py, rates.py, bridge_params.py, peers.py and messages.py.
Threads: a MAVLink receive loop (stick input is published from it, at once), one parameter
worker per vehicle (controller queries block up to a timeout), and the main loop that sends
the periodic messages, the keep-alive pilot commands and re-attaches lost vehicles. Safety: on
exit, a neutral PilotCommand to every vehicle this bridge was flying.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections.abc import Callable
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from schemas.codec import DecodeError, decode
from schemas.common import VehicleId
from schemas.health import ServiceState
from schemas.params import ParamReply, ParamRequest
from schemas.topics import (
    CONTROLLER_PARAMS,
    CONTROLLER_STATUS,
    IMU,
    PILOT_COMMAND,
    SIM_TRUTH,
    STOP,
)
from services.common.runtime import DeadlineLoop
from services.mavlink import messages, rates
from services.mavlink.bridge_params import BY_NAME as BRIDGE_PARAMS
from services.mavlink.bridge_params import SPECS as BRIDGE_SPECS
from services.mavlink.link import (
    FORCE_DISARM_MAGIC,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_FLIGHTTERMINATION,
    MAV_CMD_DO_SET_MODE,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAVLINK_MSG_ID_SET_MODE,
    LinkConfig,
    VehicleLink,
)
from services.mavlink.modes import identity as find_identity
from services.mavlink.params import BY_SHORT, ParamTable, set_request
from services.mavlink.peers import PeerGuard
from services.mavlink.sticks import ManualControl

log = logging.getLogger("mavlink")
mavlink = messages.mavlink
MAV_COMP_ID_AUTOPILOT1 = 1
MAV_RESULT_UNSUPPORTED = 3
MSG_ID_AUTOPILOT_VERSION = 148
MSG_ID_AVAILABLE_MODES = 435
MSG_ID_RADIO_STATUS = 109
MAV_TYPE_GCS = 6
UNSIGNED_ALLOWED = frozenset({MSG_ID_RADIO_STATUS})
"""With signing on, only a radio's own status may arrive unsigned (as ArduPilot allows)."""


PARAM_SOURCE = "ground"
"""Who asks for a parameter set: the ground station (the bridge runs there, like `blimp param`)."""


def set_body(values: dict[str, Any]) -> dict[str, Any]:
    """A set request; it names its source where the schema has the field (the controller then
    requires it)."""
    body: dict[str, Any] = {"op": "set", "values": values}
    if "source" in ParamRequest.model_fields:
        body["source"] = PARAM_SOURCE
    return body


class MavlinkConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    vehicles: tuple[VehicleId, ...] = ("blimp1",)
    system_ids: tuple[int, ...] = Field((), description="MAVLink system id per vehicle; "
                                        "default 1, 2, ... in order.")
    url: str = Field("udpout:127.0.0.1:14550", description="pymavlink connection string.")
    identity: str = Field("blimp", pattern=r"^(blimp|copter)$")
    param_timeout_s: float = Field(2.0, gt=0, le=10)
    signing_key_file: str | None = Field(
        None, description="MAVLink 2 signing: a file holding the passphrase given to MAVProxy's "
        "`signing setup PASSPHRASE` (its SHA-256 is the key) or the 32-byte key as 64 hex "
        "digits. With a key, every message out is signed and unsigned ones in are refused.")
    link: LinkConfig = LinkConfig()

    def ids(self) -> tuple[int, ...]:
        ids = self.system_ids or tuple(range(1, len(self.vehicles) + 1))
        if len(ids) != len(self.vehicles):
            raise ValueError("give one system id per vehicle")
        if len(set(ids)) != len(ids) or not all(1 <= i <= 254 for i in ids):
            raise ValueError(f"system ids {ids}: distinct, each 1-254 (255 is the GCS's)")
        if len(set(self.vehicles)) != len(self.vehicles):
            raise ValueError("a vehicle id is given twice")
        return ids


class MavlinkEndpointError(ValueError):
    """The MAVLink endpoint cannot be opened (one line)."""


def signing_key(text: str) -> bytes:
    """The 32-byte key a key file means: 64 hex digits as they are, else a passphrase hashed
    as MAVProxy's `signing setup` hashes it (SHA-256 of its ASCII)."""
    import hashlib

    text = text.strip()
    if not text:
        raise MavlinkEndpointError("the signing key file is empty")
    if len(text) == 64 and all(c in "0123456789abcdefABCDEF" for c in text):
        return bytes.fromhex(text)
    try:
        return hashlib.sha256(text.encode("ascii")).digest()
    except UnicodeEncodeError:
        raise MavlinkEndpointError("the signing passphrase must be ASCII (as MAVProxy's)") \
            from None


def guard_udp(conn: Any, url: str, release_s: float, counters: dict[str, int],
              announce: Callable[[str], None]) -> None:
    """The sender check: `udpout` connects its socket to the ground station's address (the
    kernel then drops everyone else's datagrams); `udpin` reads one peer (peers.PeerGuard)."""
    import errno
    import socket

    kind, _, rest = url.partition(":")
    host, _, port = rest.rpartition(":")
    if kind == "udpout":
        conn.port.connect((socket.gethostbyname(host), int(port)))
        return
    if kind not in ("udpin", "udp"):
        return
    guard = PeerGuard(release_s)

    def recv(n: int | None = None) -> bytes | str:
        try:
            data, address = conn.port.recvfrom(65535)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                return ""
            raise
        ok, text = guard.accept(address, time.monotonic())
        if not ok:
            counters["mavlink_other_sender"] += 1
            return ""
        if text is not None:
            announce(text)
            conn.clients.clear()
            conn.clients_last_alive.clear()
        conn.clients.add(address)
        conn.clients_last_alive[address] = time.time()
        return data

    conn.recv = recv


def open_connection(url: str) -> Any:
    """A pymavlink connection (udpout:/udpin:/tcp:/tcpin: URLs), MAVLink 2, ardupilotmega."""
    import os

    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    try:
        return mavutil.mavlink_connection(url, dialect="ardupilotmega", source_system=1,
                                          source_component=MAV_COMP_ID_AUTOPILOT1,
                                          autoreconnect=True)
    except OSError as exc:
        raise MavlinkEndpointError(f"--mavlink {url}: {exc.strerror or exc}") from exc


class Bridge:
    """All vehicles on one MAVLink connection. `buses[vehicle_id]` publish for that vehicle."""

    def __init__(self, config: MavlinkConfig, buses: dict[str, Any], conn: Any,
                 clock: Callable[[], float] = time.monotonic, signing: bool = False) -> None:
        ident = find_identity(config.identity)
        self.config, self.conn, self.clock = config, conn, clock
        self.start_s = clock()
        self.lock = threading.RLock()
        self.send_lock = threading.Lock()
        self.links: dict[int, VehicleLink] = {}
        self.buses = buses
        self.publishers: dict[int, Any] = {}
        self.stop_publishers: dict[int, Any] = {}
        self.param_queues: dict[int, queue.Queue[tuple[str, Any, tuple[int, int]]]] = {}
        self.tables: dict[int, ParamTable] = {}
        self.text_id = 0
        self.counters = {"mavlink_received": 0, "mavlink_bad": 0, "mavlink_other_target": 0,
                         "mavlink_other_sender": 0, "unsigned_refused": 0,
                         "setup_signing_ignored": 0, "param_sets": 0, "param_refused": 0,
                         "param_timeouts": 0, "requests_refused": 0}
        self.signing = signing
        for vehicle_id, sysid in zip(config.vehicles, config.ids(), strict=True):
            link = VehicleLink(vehicle_id, sysid, ident, config.link, signing_required=signing)
            self.links[sysid] = link
            self.param_queues[sysid] = queue.Queue()
            self.attach(sysid, buses[vehicle_id])

    def attach(self, sysid: int, bus: Any) -> None:
        """Publish and subscribe for this vehicle on `bus` (again after a new session)."""
        vehicle_id = self.links[sysid].vehicle_id
        self.buses[vehicle_id] = bus
        self.publishers[sysid] = bus.publisher(PILOT_COMMAND)
        self.stop_publishers[sysid] = bus.publisher(STOP)
        bus.subscribe(CONTROLLER_STATUS, self._on(sysid, "status"), vehicle_id=vehicle_id)
        bus.subscribe(IMU, self._on(sysid, "imu"), vehicle_id=vehicle_id)
        bus.subscribe(SIM_TRUTH, self._on(sysid, "truth"), vehicle_id=vehicle_id)

    def all_counters(self) -> dict[str, int]:
        """The bridge's counters and its vehicles' (summed over vehicles), for the health
        heartbeat."""
        out = dict(self.counters)
        for link in list(self.links.values()):
            for name, value in link.counters.items():
                out[name] = out.get(name, 0) + value
        return out

    def allow_unsigned(self, _mav: Any, message_id: int) -> bool:
        if message_id in UNSIGNED_ALLOWED:
            return True
        self.counters["unsigned_refused"] += 1
        return False

    def announce(self, sysid: int, text: str, severity: int = mavlink.MAV_SEVERITY_NOTICE
                 ) -> None:
        log.info("%s", text)
        self.send(sysid, messages.statustext(severity, text))

    def now(self) -> float:
        return self.clock() - self.start_s

    # --- bus -> MAVLink ---------------------------------------------------------------------
    def _on(self, sysid: int, kind: str) -> Callable[[Any, str], None]:
        link = self.links[sysid]

        def callback(message: Any, _key: str) -> None:
            with self.lock:
                now = self.now()
                if kind == "status":
                    self.deliver(sysid, link.on_status(message, now))
                elif kind == "imu":
                    link.on_imu(message, now)
                else:
                    link.on_truth(message, now)
        return callback

    def send(self, sysid: int, *msgs: Any) -> None:
        with self.send_lock:
            self.conn.mav.srcSystem = sysid
            self.conn.mav.srcComponent = MAV_COMP_ID_AUTOPILOT1
            for m in msgs:
                self.conn.mav.send(m)

    def deliver(self, sysid: int, out: Any) -> None:
        # A stop first, then the pilot command: a stick change goes to the motors before the rest.
        for stop in out.stop:
            self.stop_publishers[sysid].put(stop)
            log.warning("system %d: %s sent (%s)", sysid, stop.action.value, stop.reason)
        for command in out.pilot:
            self.publishers[sysid].put(command)
        for line in out.log:
            log.info("%s: %s", self.links[sysid].vehicle_id, line)
        if out.mavlink:
            self.send(sysid, *out.mavlink)

    def tick(self) -> None:
        with self.lock:
            now = self.now()
            for sysid, link in self.links.items():
                self.deliver(sysid, link.periodic(now))

    # --- MAVLink -> bus ---------------------------------------------------------------------
    def receive_once(self, timeout_s: float = 0.1) -> None:
        msg = self.conn.recv_match(blocking=True, timeout=timeout_s)
        if msg is None:
            return
        kind = msg.get_type()
        if kind == "BAD_DATA":
            # an unsigned message with signing on is counted by allow_unsigned (and arrives
            # here as bad data: it is never handled)
            self.counters["mavlink_bad"] += 1
            return
        self.counters["mavlink_received"] += 1
        try:
            self.handle(msg, kind)
        except Exception as exc:  # noqa: BLE001 - one odd message must not stop the bridge
            self.counters["mavlink_bad"] += 1
            log.warning("%s not handled: %s", kind, exc)

    def _target(self, msg: Any, field: str = "target_system") -> list[int]:
        target = getattr(msg, field, 0)
        if target == 0:
            return list(self.links)
        if target in self.links:
            return [target]
        self.counters["mavlink_other_target"] += 1
        return []

    def handle(self, msg: Any, kind: str) -> None:
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        if kind == "HEARTBEAT":
            if sender[0] not in self.links:  # a ground station (ours come back over TCP)
                with self.lock:
                    now = self.now()
                    for link in self.links.values():
                        link.on_station_heartbeat(sender[0], now)
        elif kind == "MANUAL_CONTROL":
            for sysid in self._target(msg, "target"):
                with self.lock:
                    out = self.links[sysid].on_manual_control(
                        ManualControl(msg.target, msg.x, msg.y, msg.z, msg.r, msg.buttons),
                        sender, self.now())
                    self.deliver(sysid, out)
                if out.refused:
                    log.debug("%s", out.refused)
        elif kind == "RC_CHANNELS_OVERRIDE":
            channels = tuple(getattr(msg, f"chan{i}_raw", 0) for i in range(1, 19))
            for sysid in self._target(msg):
                with self.lock:
                    out = self.links[sysid].on_rc_override(channels, sender, self.now())
                    self.deliver(sysid, out)
                if out.refused:
                    log.debug("%s", out.refused)
        elif kind == "COMMAND_LONG":
            for sysid in self._target(msg):
                self.command_long(sysid, msg, sender)
        elif kind == "COMMAND_INT":
            for sysid in self._target(msg):
                self.send(sysid, messages.command_ack(msg.command, MAV_RESULT_UNSUPPORTED,
                                                      *sender))
        elif kind == "SET_MODE":
            for sysid in self._target(msg):
                with self.lock:
                    self.deliver(sysid, self.links[sysid].on_mode(
                        msg.custom_mode, sender, self.now(), MAVLINK_MSG_ID_SET_MODE))
        elif kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            for sysid in self._target(msg):
                self.param_queues[sysid].put((kind, msg, sender))
        elif kind == "MISSION_REQUEST_LIST":
            for sysid in self._target(msg):
                self.send(sysid, messages.mission_count(*sender, getattr(msg, "mission_type", 0)))
        elif kind in ("MISSION_COUNT", "MISSION_CLEAR_ALL"):
            # No missions on this vehicle: say so at once, so the station stops retrying.
            for sysid in self._target(msg):
                self.send(sysid, messages.mission_ack_unsupported(
                    *sender, getattr(msg, "mission_type", 0)))
        elif kind == "REQUEST_DATA_STREAM":
            for sysid in self._target(msg):
                with self.lock:
                    try:
                        self.links[sysid].params.rates.request_stream(
                            msg.req_stream_id, float(msg.req_message_rate),
                            bool(msg.start_stop))
                    except rates.RateError as exc:
                        self.counters["requests_refused"] += 1
                        log.debug("REQUEST_DATA_STREAM: %s", exc)
        elif kind == "SETUP_SIGNING":
            # The key is the bridge's configuration, never set over the link it protects.
            for sysid in self._target(msg):
                self.counters["setup_signing_ignored"] += 1
                self.announce(sysid, "SETUP_SIGNING ignored: the key is set on the bridge",
                              mavlink.MAV_SEVERITY_WARNING)

    def command_long(self, sysid: int, msg: Any, sender: tuple[int, int]) -> None:
        link = self.links[sysid]
        command = msg.command
        with self.lock:
            now = self.now()
            if command == MAV_CMD_COMPONENT_ARM_DISARM:
                force = round(msg.param2) == FORCE_DISARM_MAGIC
                self.deliver(sysid, link.on_arm(msg.param1 >= 0.5, sender, now, force=force))
                return
            if command == MAV_CMD_DO_FLIGHTTERMINATION:
                self.deliver(sysid, link.on_terminate(msg.param1 >= 0.5, sender, now))
                return
            if command == MAV_CMD_DO_SET_MODE:
                self.deliver(sysid, link.on_mode(int(msg.param2), sender, now, command))
                return
        if command == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES or (
                command == mavlink.MAV_CMD_REQUEST_MESSAGE
                and int(msg.param1) == MSG_ID_AUTOPILOT_VERSION):
            self.send(sysid, messages.command_ack(command, MAV_RESULT_ACCEPTED, *sender),
                      messages.autopilot_version(sysid))
            return
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == \
                MSG_ID_AVAILABLE_MODES:
            modes = messages.available_mode_list(link.identity)
            index = int(msg.param2)
            if not 0 <= index <= len(modes):
                self.send(sysid, messages.command_ack(command, MAV_RESULT_DENIED, *sender))
                return
            wanted = range(1, len(modes) + 1) if index == 0 else [index]
            self.send(sysid, messages.command_ack(command, MAV_RESULT_ACCEPTED, *sender),
                      *(messages.available_modes(link.identity, i) for i in wanted))
            return
        if command in (mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAV_CMD_GET_HOME_POSITION):
            message_id = (rates.MSG_HOME_POSITION if command == mavlink.MAV_CMD_GET_HOME_POSITION
                          else int(msg.param1))
            with self.lock:
                built = link.build(message_id, self.now()) \
                    if message_id in (*rates.DEFAULT_INTERVALS_S, rates.MSG_HEARTBEAT) else None
            if built is None:
                self.counters["requests_refused"] += 1
                self.send(sysid, messages.command_ack(command, MAV_RESULT_DENIED, *sender))
                return
            self.send(sysid, messages.command_ack(command, MAV_RESULT_ACCEPTED, *sender), built)
            return
        if command in (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
                       mavlink.MAV_CMD_GET_MESSAGE_INTERVAL):
            message_id = int(msg.param1)
            try:
                with self.lock:
                    if command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                        link.params.rates.set_interval(message_id, float(msg.param2))
                    interval = link.params.rates.interval_s(message_id)
            except rates.RateError as exc:
                self.counters["requests_refused"] += 1
                self.send(sysid, messages.command_ack(command, MAV_RESULT_DENIED, *sender),
                          messages.statustext(mavlink.MAV_SEVERITY_WARNING, str(exc)))
                return
            self.send(sysid, messages.command_ack(command, MAV_RESULT_ACCEPTED, *sender),
                      messages.message_interval(message_id, interval))
            return
        self.send(sysid, messages.command_ack(command, MAV_RESULT_UNSUPPORTED, *sender))

    # --- parameters ---------------------------------------------------------------------------
    def query_params(self, sysid: int, body: dict[str, Any]) -> ParamReply | None:
        bus = self.buses[self.links[sysid].vehicle_id]
        key = CONTROLLER_PARAMS.key(self.links[sysid].vehicle_id)
        replies = bus.query(key, json.dumps(body).encode(), self.config.param_timeout_s)
        for raw in replies:
            reply = decode(ParamReply, raw)
            if not isinstance(reply, DecodeError):
                return reply
        self.counters["param_timeouts"] += 1
        return None

    def param_worker(self, sysid: int, stop: threading.Event) -> None:
        q = self.param_queues[sysid]
        while not stop.is_set():
            try:
                kind, msg, sender = q.get(timeout=0.1)
            except queue.Empty:
                continue
            try:
                self.handle_param(sysid, kind, msg, sender)
            except Exception as exc:  # noqa: BLE001
                log.warning("%s failed: %s", kind, exc)

    def handle_param(self, sysid: int, kind: str, msg: Any, sender: tuple[int, int]) -> None:
        reply = self.query_params(sysid, {"op": "get"})
        if reply is None:
            self.send(sysid, messages.statustext(mavlink.MAV_SEVERITY_WARNING,
                                                 "no controller answered the parameter query"))
            return
        table = ParamTable.for_values(reply.values)
        self.tables[sysid] = table
        if kind == "PARAM_REQUEST_LIST":
            self.send(sysid, *(messages.param_value(s, reply.values[s.name], i,
                                                    self.param_count(table))
                               for i, s in enumerate(table.specs)))
            self.send(sysid, *(self.bridge_param_value(sysid, table, spec.short_name)
                               for spec in BRIDGE_SPECS))
            return
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else \
            msg.param_id.decode(errors="replace").rstrip("\x00")
        if self.handle_bridge_param(sysid, table, kind, msg, name, sender):
            return
        if kind == "PARAM_REQUEST_READ":
            found = table.lookup(name, msg.param_index)
            if found is None:
                self.send(sysid, messages.param_error(
                    *sender, name, msg.param_index, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST))
                return
            i, spec = found
            self.send(sysid, messages.param_value(spec, reply.values[spec.name], i,
                                                  self.param_count(table)))
            return
        # PARAM_SET
        index = table.index_of(name)
        spec = BY_SHORT.get(name)
        if index is None or spec is None:
            self.counters["param_refused"] += 1
            self.send(sysid, messages.param_error(*sender, name, -1,
                                                  mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST),
                      messages.statustext(mavlink.MAV_SEVERITY_WARNING, f"no parameter {name}"))
            return
        reason = spec.check(msg.param_value)
        values = None if reason else set_request(spec, msg.param_value)
        result = None if reason else self.query_params(sysid, set_body(values))
        if result is not None and not result.ok:
            reason = result.error or "refused"
        elif result is None and reason is None:
            reason = "the controller did not answer"
        if reason:
            self.counters["param_refused"] += 1
            current = reply.values if result is None else result.values
            self.text_id += 1
            self.send(sysid,
                      messages.param_error(*sender, name, index,
                                           mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
                      messages.param_value(spec, current[spec.name], index,
                                           self.param_count(table)),
                      *messages.statustexts(mavlink.MAV_SEVERITY_WARNING,
                                            f"{name} refused: {reason}", self.text_id))
            return
        self.counters["param_sets"] += 1
        assert result is not None and values is not None
        # The set and whatever the controller's rules changed with it (the other window phase).
        changed = [s for s in table.specs
                   if s.name in values or result.values.get(s.name) != reply.values.get(s.name)]
        self.send(sysid, *(messages.param_value(s, result.values[s.name], table.index_of(
            s.short_name) or 0, self.param_count(table)) for s in changed))

    # --- the bridge's own parameters (after the controller's; bridge_params.py) -------------
    @staticmethod
    def param_count(table: ParamTable) -> int:
        return table.count + len(BRIDGE_SPECS)

    def bridge_param_value(self, sysid: int, table: ParamTable, name: str) -> Any:
        index = table.count + [s.short_name for s in BRIDGE_SPECS].index(name)
        with self.lock:
            value = self.links[sysid].params.value(name)
        return mavlink.MAVLink_param_value_message(
            name.encode(), value, BRIDGE_PARAMS[name].param_type, self.param_count(table), index)

    def handle_bridge_param(self, sysid: int, table: ParamTable, kind: str, msg: Any,
                            name: str, sender: tuple[int, int]) -> bool:
        """Read or set one of the bridge's parameters; False if `msg` is not about one."""
        if kind == "PARAM_REQUEST_READ" and msg.param_index >= table.count:
            i = msg.param_index - table.count
            if i >= len(BRIDGE_SPECS):
                return False
            name = BRIDGE_SPECS[i].short_name
        elif name not in BRIDGE_PARAMS or (kind == "PARAM_REQUEST_READ"
                                           and msg.param_index >= 0):
            return False
        if kind == "PARAM_SET":
            with self.lock:
                reason = self.links[sysid].params.set(name, float(msg.param_value))
            if reason is not None:
                self.counters["param_refused"] += 1
                self.text_id += 1
                self.send(sysid, messages.param_error(
                    *sender, name, table.count + [s.short_name for s in BRIDGE_SPECS].index(
                        name), mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
                    self.bridge_param_value(sysid, table, name),
                    *messages.statustexts(mavlink.MAV_SEVERITY_WARNING,
                                          f"{name} refused: {reason}", self.text_id))
                return True
            self.counters["param_sets"] += 1
        self.send(sysid, self.bridge_param_value(sysid, table, name))
        return True

    def reattach_lost(self, reattach: Callable[[str], tuple[Any, str] | None]) -> None:
        """Attach every lost (or never seen) vehicle to its new session, if one started."""
        with self.lock:
            now = self.now()
            lost = [(sysid, link.vehicle_id) for sysid, link in self.links.items()
                    if not link.seen(now)]
        for sysid, vehicle_id in lost:
            found = reattach(vehicle_id)
            if found is None:
                continue
            bus, label = found
            with self.lock:
                self.attach(sysid, bus)
            self.announce(sysid, f"vehicle {vehicle_id}: attached to session {label}")

    # --- exit ---------------------------------------------------------------------------------
    def final_neutral(self) -> None:
        with self.lock:
            now = self.now()
            for sysid, link in self.links.items():
                command = link.final_command(now)
                if command is not None:
                    self.publishers[sysid].put(command)


def read_signing_key(path: str | None) -> bytes | None:
    if path is None:
        return None
    from pathlib import Path

    try:
        return signing_key(Path(path).read_text())
    except OSError as exc:
        raise MavlinkEndpointError(f"signing key file {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise MavlinkEndpointError(f"signing key file {path}: not text") from None


LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
REATTACH_PERIOD_S = 1.0


def run(config: MavlinkConfig, buses: dict[str, Any], runtimes: list[Any],
        conn_factory: Callable[[str], Any] = open_connection,
        announce: Callable[[str], None] = print,
        reattach: Callable[[str], tuple[Any, str] | None] | None = None) -> int:
    """`reattach(vehicle_id)`: a bus on that vehicle's new `blimp sim` session and a label
    for it, or None (no new session); asked about a lost vehicle once a second."""
    runtime = runtimes[0]
    key = read_signing_key(config.signing_key_file)
    conn = conn_factory(config.url)
    bridge = Bridge(config, buses, conn, signing=key is not None)
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True,
                           allow_unsigned_callback=bridge.allow_unsigned)
    if hasattr(conn, "port"):
        guard_udp(conn, config.url, config.link.gcs_timeout_s, bridge.counters,
                  lambda text: log.info("mavlink: %s", text))
    kind, _, rest = config.url.partition(":")
    host = rest.rpartition(":")[0]
    if kind in ("udpin", "tcpin") and host not in LOOPBACK_HOSTS and key is None:
        announce(f"mavlink: WARNING listening on {host} without signing: anyone who can reach "
                 "it can fly the vehicle (give link signing_key_file)")
    for rt in runtimes:
        rt.counter_sources.append(bridge.all_counters)
        rt.start()
        rt.set_state(ServiceState.RUNNING)
    stop = runtime.stop
    workers = [threading.Thread(target=bridge.param_worker, args=(sysid, stop), daemon=True,
                                name=f"params-{sysid}") for sysid in bridge.links]

    def receive() -> None:
        while not stop.is_set():
            try:
                bridge.receive_once(0.1)
            except OSError as exc:  # a TCP peer went away: pymavlink reconnects
                log.debug("mavlink receive: %s", exc)
                time.sleep(0.1)

    receiver = threading.Thread(target=receive, daemon=True, name="mavlink-rx")
    for t in (*workers, receiver):
        t.start()
    pairs = ", ".join(f"{v}=system {s}" for v, s in zip(config.vehicles, config.ids(),
                                                          strict=True))
    announce(f"mavlink: {config.url} ({config.identity} identity): {pairs}")
    loop = DeadlineLoop(1.0 / config.link.rate_hz)
    next_reattach_s = 0.0
    try:
        while loop.wait(stop):
            try:
                bridge.tick()
            except OSError as exc:
                log.debug("mavlink send: %s", exc)
            if reattach is not None and time.monotonic() >= next_reattach_s:
                next_reattach_s = time.monotonic() + REATTACH_PERIOD_S
                bridge.reattach_lost(reattach)
        return 0
    finally:
        stop.set()
        bridge.final_neutral()
        for t in (*workers, receiver):
            t.join(timeout=1.0)
        for rt in runtimes:
            rt.stop.set()
        for rt in reversed(runtimes):
            rt.shutdown()
        conn.close()

