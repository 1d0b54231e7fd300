"""The bridge with two vehicles on the in-memory bus and a fake MAVLink connection: routing by
system id, one source system per vehicle, parameters through the controller's own handler."""

from __future__ import annotations

import json
from types import SimpleNamespace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from schemas.common import Mode
from schemas.topics import CONTROLLER_STATUS, PILOT_COMMAND
from services.common.memory_bus import MemoryBus
from services.common.runtime import ServiceRuntime
from services.controller.service import ControllerConfig, ControllerNode
from services.mavlink.service import Bridge, MavlinkConfig
from tests.mavlink.test_units import status


class FakeConn:
    """What the bridge uses of a pymavlink connection; `sent` holds (srcSystem, message)."""

    def __init__(self) -> None:
        self.sent: list[tuple[int, Any]] = []
        self.inbox: list[Any] = []
        self.mav = SimpleNamespace(srcSystem=0, srcComponent=0, send=self._send)

    def _send(self, message: Any) -> None:
        self.sent.append((self.mav.srcSystem, message))

    def recv_match(self, blocking: bool = True, timeout: float = 0.1) -> Any:
        return self.inbox.pop(0) if self.inbox else None


class ParamBus(MemoryBus):
    """MemoryBus plus the one query the bridge makes, answered by a real ControllerNode."""

    nodes: dict[str, ControllerNode]

    def query(self, key: str, payload: bytes, timeout_s: float = 2.0) -> list[bytes]:
        vehicle = key.split("/")[1]
        return [self.nodes[vehicle].handle_param_query(payload)]


def incoming(kind: str, src: tuple[int, int] = (255, 190), **fields: Any) -> Any:
    msg = SimpleNamespace(**fields)
    msg.get_type = lambda: kind
    msg.get_srcSystem = lambda: src[0]
    msg.get_srcComponent = lambda: src[1]
    return msg


def make_bridge() -> tuple[Bridge, FakeConn, dict[str, ParamBus], dict[str, list]]:
    hub: dict[str, list[Any]] = {}
    buses = {v: ParamBus(v, hub) for v in ("alpha", "beta")}
    nodes = {}
    for v in buses:
        ctl_bus = MemoryBus(v, hub)
        nodes[v] = ControllerNode(ControllerConfig(vehicle_id=v), ctl_bus,
                                  ServiceRuntime(ctl_bus, "controller"))
    for bus in buses.values():
        bus.nodes = nodes
    seen: dict[str, list] = {"alpha": [], "beta": []}
    watcher = MemoryBus("watch", hub)
    for v in seen:
        watcher.subscribe(PILOT_COMMAND, lambda m, _k, v=v: seen[v].append(m), vehicle_id=v)
    conn = FakeConn()
    clock = iter(i * 0.01 for i in range(100000))
    bridge = Bridge(MavlinkConfig(vehicles=("alpha", "beta"), system_ids=(4, 9)), buses, conn,
                    clock=lambda: next(clock))
    return bridge, conn, buses, seen


def test_two_vehicles_two_system_ids_and_input_goes_to_its_own_vehicle():
    bridge, conn, buses, seen = make_bridge()
    for v in ("alpha", "beta"):
        buses[v].publisher(CONTROLLER_STATUS).put(status(0.0))
    bridge.tick()
    beats = [(src, m) for src, m in conn.sent if m.get_type() == "HEARTBEAT"]
    assert sorted(src for src, _ in beats) == [4, 9]
    bridge.handle(incoming("MANUAL_CONTROL", target=9, x=500, y=0, z=0, r=0, buttons=0),
                  "MANUAL_CONTROL")
    for _ in range(5):
        bridge.tick()
    assert seen["alpha"] == [] and seen["beta"] and seen["beta"][-1].surge_norm > 0.4
    bridge.handle(incoming("COMMAND_LONG", target_system=4, command=176, param1=1, param2=1),
                  "COMMAND_LONG")
    bridge.tick()
    assert any(p.mode_request is Mode.MANUAL for p in seen["alpha"])
    assert not any(p.mode_request for p in seen["beta"])
    # Disarmed, the selection is acknowledged once alpha's status shows it (the truth), and only
    # alpha's answers.
    assert not [m for _, m in conn.sent if m.get_type() == "COMMAND_ACK"]
    buses["beta"].publisher(CONTROLLER_STATUS).put(status(0.1, Mode.MANUAL))
    buses["alpha"].publisher(CONTROLLER_STATUS).put(status(0.1, Mode.MANUAL))
    acks = [(src, m.command) for src, m in conn.sent if m.get_type() == "COMMAND_ACK"]
    assert acks == [(4, 176)]


def test_parameter_set_reaches_only_the_targeted_controller():
    bridge, conn, buses, _ = make_bridge()
    bridge.handle_param(9, "PARAM_SET", incoming("PARAM_SET", param_id="PIT_KD",
                                                 param_value=0.5), (255, 190))
    values = {v: json.loads(buses[v].query(f"blimp/{v}/x", b"")[0])["values"] for v in buses}
    assert values["beta"]["balancing.kd_n_s_per_rad"] == 0.5
    assert values["alpha"]["balancing.kd_n_s_per_rad"] == 0.45
    sent = [(src, m.get_type(), getattr(m, "param_id", "")) for src, m in conn.sent]
    assert sent == [(9, "PARAM_VALUE", "PIT_KD")]
    bridge.handle_param(9, "PARAM_SET", incoming("PARAM_SET", param_id="PIT_KD",
                                                 param_value=float("nan")), (255, 190))
    kinds = [m.get_type() for _, m in conn.sent[1:]]
    assert kinds[:2] == ["PARAM_ERROR", "PARAM_VALUE"] and "STATUSTEXT" in kinds
    assert conn.sent[1][1].error == mavlink.MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE


def sent_of(conn: FakeConn, since: int) -> list[tuple[str, Any]]:
    return [(m.get_type(), m) for _, m in conn.sent[since:]]


def test_requests_a_ground_station_walks_through_finish_with_an_answer():
    bridge, conn, buses, _ = make_bridge()
    buses["beta"].publisher(CONTROLLER_STATUS).put(status(0.0))
    mark = len(conn.sent)
    # MAVProxy asks GET_HOME_POSITION every 2 s until it has one
    bridge.handle(incoming("COMMAND_LONG", target_system=9, command=410, param1=0, param2=0),
                  "COMMAND_LONG")
    got = sent_of(conn, mark)
    assert [k for k, _ in got] == ["COMMAND_ACK", "HOME_POSITION"]
    assert got[0][1].result == mavlink.MAV_RESULT_ACCEPTED
    mark = len(conn.sent)
    bridge.handle(incoming("COMMAND_LONG", target_system=9, command=511, param1=30,
                           param2=200_000), "COMMAND_LONG")  # ATTITUDE at 5 Hz
    bridge.handle(incoming("COMMAND_LONG", target_system=9, command=510, param1=30, param2=0),
                  "COMMAND_LONG")
    bridge.handle(incoming("COMMAND_LONG", target_system=9, command=511, param1=30, param2=10),
                  "COMMAND_LONG")  # 100 kHz: outside the bounds
    got = sent_of(conn, mark)
    intervals = [m.interval_us for k, m in got if k == "MESSAGE_INTERVAL"]
    results = [m.result for k, m in got if k == "COMMAND_ACK"]
    assert intervals == [200_000, 200_000]
    assert results == [mavlink.MAV_RESULT_ACCEPTED] * 2 + [mavlink.MAV_RESULT_DENIED]
    mark = len(conn.sent)
    for kind in ("MISSION_COUNT", "MISSION_CLEAR_ALL"):
        bridge.handle(incoming(kind, target_system=9, target_component=1, count=3,
                               mission_type=0), kind)
    acks = [m for k, m in sent_of(conn, mark) if k == "MISSION_ACK"]
    assert [a.type for a in acks] == [mavlink.MAV_MISSION_UNSUPPORTED] * 2
    mark = len(conn.sent)
    bridge.handle(incoming("COMMAND_LONG", target_system=9, command=512, param1=435, param2=0),
                  "COMMAND_LONG")
    kinds = [k for k, _ in sent_of(conn, mark)]
    assert kinds[0] == "COMMAND_ACK" and kinds.count("AVAILABLE_MODES") == 6
    bridge.handle(incoming("REQUEST_DATA_STREAM", target_system=9, req_stream_id=6,
                           req_message_rate=2, start_stop=1), "REQUEST_DATA_STREAM")
    assert bridge.links[9].params.rates.stream_rate_hz(6) == 2.0
    assert bridge.links[4].params.rates.stream_rate_hz(6) == 4.0  # the other vehicle's own


def test_the_bridge_parameters_follow_the_controllers_in_one_list():
    bridge, conn, _, _ = make_bridge()
    bridge.handle_param(4, "PARAM_REQUEST_LIST", incoming("PARAM_REQUEST_LIST"), (255, 190))
    values = [m for _, m in conn.sent if m.get_type() == "PARAM_VALUE"]
    assert sorted(v.param_index for v in values) == list(range(values[0].param_count))
    by_name = {v.param_id: v for v in values}
    assert by_name["RCMAP_THROTTLE"].param_value == 3 and by_name["ARMING_CHECK"].param_value == 1
    assert by_name["SYSID_THISMAV"].param_value == 4 and "PIT_KD" in by_name
    mark = len(conn.sent)
    bridge.handle_param(4, "PARAM_SET", incoming("PARAM_SET", param_id="RCMAP_YAW",
                                                 param_value=5.0), (255, 190))
    bridge.handle_param(4, "PARAM_SET", incoming("PARAM_SET", param_id="ARMING_CHECK",
                                                 param_value=0.0), (255, 190))
    got = sent_of(conn, mark)
    assert got[0][0] == "PARAM_VALUE" and got[0][1].param_value == 5.0
    assert [k for k, _ in got[1:3]] == ["PARAM_ERROR", "PARAM_VALUE"]
    assert "read-only" in got[3][1].text
    assert bridge.links[4].params.rcmap.yaw == 5 and bridge.links[9].params.rcmap.yaw == 4
    mark = len(conn.sent)
    index = by_name["RCMAP_YAW"].param_index
    bridge.handle_param(4, "PARAM_REQUEST_READ", incoming("PARAM_REQUEST_READ", param_id="",
                                                          param_index=index), (255, 190))
    assert sent_of(conn, mark)[0][1].param_id == "RCMAP_YAW"


def test_a_stick_change_is_published_on_arrival_not_on_the_tick():
    bridge, _, buses, seen = make_bridge()
    buses["beta"].publisher(CONTROLLER_STATUS).put(status(0.0))
    bridge.handle(incoming("MANUAL_CONTROL", target=9, x=0, y=0, z=0, r=0, buttons=0),
                  "MANUAL_CONTROL")
    before = len(seen["beta"])
    assert before == 1  # no tick ran: it went out with the message
    bridge.handle(incoming("RC_CHANNELS_OVERRIDE", target_system=9, target_component=1,
                           **{f"chan{i}_raw": 1900 if i == 1 else 0 for i in range(1, 19)}),
                  "RC_CHANNELS_OVERRIDE")
    assert len(seen["beta"]) == 2 and seen["beta"][-1].sway_norm > 0
    counted = bridge.all_counters()
    assert (counted["manual_control"], counted["rc_override"]) == (1, 1)
