"""The MAVLink bridge service: Zenoh topics of one or more vehicles <-> one MAVLink link.

Shell only: the logic is in link.py (state and pilot rules), params.py (short names), modes.py
(identity, mode numbers), sticks.py and messages.py. Threads: a MAVLink receive loop, one
parameter worker per vehicle (controller queries block up to a timeout), and the main loop that
sends the periodic messages and the pilot commands. Safety: on exit, a neutral PilotCommand to
every vehicle this bridge was flying.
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
from services.mavlink import messages
from services.mavlink.link import (
    FORCE_DISARM_MAGIC,
    MAV_CMD_COMPONENT_ARM_DISARM,
    MAV_CMD_DO_FLIGHTTERMINATION,
    MAV_CMD_DO_SET_MODE,
    MAV_RESULT_ACCEPTED,
    MAVLINK_MSG_ID_SET_MODE,
    LinkConfig,
    VehicleLink,
)
from services.mavlink.modes import identity as find_identity
from services.mavlink.params import BY_SHORT, ParamTable, set_request
from services.mavlink.sticks import ManualControl

log = logging.getLogger("mavlink")
mavlink = messages.mavlink
MAV_COMP_ID_AUTOPILOT1 = 1
MAV_RESULT_UNSUPPORTED = 3
MSG_ID_AUTOPILOT_VERSION = 148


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
                 clock: Callable[[], float] = time.monotonic) -> None:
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
                         "param_sets": 0, "param_refused": 0, "param_timeouts": 0}
        for vehicle_id, sysid in zip(config.vehicles, config.ids(), strict=True):
            link = VehicleLink(vehicle_id, sysid, ident, config.link)
            self.links[sysid] = link
            bus = buses[vehicle_id]
            self.publishers[sysid] = bus.publisher(PILOT_COMMAND)
            self.stop_publishers[sysid] = bus.publisher(STOP)
            self.param_queues[sysid] = queue.Queue()
            bus.subscribe(CONTROLLER_STATUS, self._on(sysid, "status"), vehicle_id=vehicle_id)
            bus.subscribe(IMU, self._on(sysid, "imu"), vehicle_id=vehicle_id)
            bus.subscribe(SIM_TRUTH, self._on(sysid, "truth"), vehicle_id=vehicle_id)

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
        for stop in out.stop:  # first: a stop goes out before anything else of this call
            self.stop_publishers[sysid].put(stop)
            log.warning("system %d: %s sent (%s)", sysid, stop.action.value, stop.reason)
        if out.mavlink:
            self.send(sysid, *out.mavlink)
        for command in out.pilot:
            self.publishers[sysid].put(command)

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
        if kind == "MANUAL_CONTROL":
            for sysid in self._target(msg, "target"):
                with self.lock:
                    why = self.links[sysid].on_manual_control(
                        ManualControl(msg.target, msg.x, msg.y, msg.z, msg.r, msg.buttons),
                        sender, self.now())
                if why:
                    log.debug("%s", why)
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
        if command == mavlink.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) in (0, 1):
            with self.lock:
                state = link.state(self.now())
            built = (messages.heartbeat(link.identity, state) if int(msg.param1) == 0
                     else messages.sys_status(state))
            self.send(sysid, messages.command_ack(command, MAV_RESULT_ACCEPTED, *sender), built)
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
            self.send(sysid, *(messages.param_value(s, reply.values[s.name], i, table.count)
                               for i, s in enumerate(table.specs)))
            return
        name = msg.param_id.rstrip("\x00") if isinstance(msg.param_id, str) else \
            msg.param_id.decode(errors="replace").rstrip("\x00")
        if kind == "PARAM_REQUEST_READ":
            found = table.lookup(name, msg.param_index)
            if found is None:
                self.send(sysid, messages.param_error(
                    *sender, name, msg.param_index, mavlink.MAV_PARAM_ERROR_DOES_NOT_EXIST))
                return
            i, spec = found
            self.send(sysid, messages.param_value(spec, reply.values[spec.name], i, table.count))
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
                      messages.param_value(spec, current[spec.name], index, table.count),
                      *messages.statustexts(mavlink.MAV_SEVERITY_WARNING,
                                            f"{name} refused: {reason}", self.text_id))
            return
        self.counters["param_sets"] += 1
        assert result is not None and values is not None
        # The set and whatever the controller's rules changed with it (the other window phase).
        changed = [s for s in table.specs
                   if s.name in values or result.values.get(s.name) != reply.values.get(s.name)]
        self.send(sysid, *(messages.param_value(s, result.values[s.name], table.index_of(
            s.short_name) or 0, table.count) for s in changed))

    # --- exit ---------------------------------------------------------------------------------
    def final_neutral(self) -> None:
        with self.lock:
            now = self.now()
            for sysid, link in self.links.items():
                command = link.final_command(now)
                if command is not None:
                    self.publishers[sysid].put(command)


def run(config: MavlinkConfig, buses: dict[str, Any], runtimes: list[Any],
        conn_factory: Callable[[str], Any] = open_connection,
        announce: Callable[[str], None] = print) -> int:
    runtime = runtimes[0]
    conn = conn_factory(config.url)
    bridge = Bridge(config, buses, conn)
    for rt in runtimes:
        rt.counter_sources.append(lambda: dict(bridge.counters))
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
    try:
        while loop.wait(stop):
            try:
                bridge.tick()
            except OSError as exc:
                log.debug("mavlink send: %s", exc)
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

