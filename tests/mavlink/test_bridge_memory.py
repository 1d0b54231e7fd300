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
