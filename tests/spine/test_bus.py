"""The bus: bad payloads counted, never raised or delivered; real Zenoh across processes."""

from __future__ import annotations

import sys
import threading
import time

import pytest

from schemas.common import Header
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from schemas.topics import HEARTBEAT, IMU, PILOT_COMMAND
from services.common.bus import ZenohBus
from services.common.memory_bus import MemoryBus
from services.common.zenoh_config import ZenohConfigError, ZenohSettings, build_config
from tests.helpers.procs import free_port, spawn
from tests.helpers.zenoh_publisher import BAD_PAYLOADS


def imu(seq: int) -> ImuSample:
    return ImuSample(header=Header(source="driver", seq=seq, stamp_s=seq * 0.01),
                     gyro_rad_s=(0.0, 0.0, 0.0), accel_m_s2=(0.0, 0.0, -9.81))


def test_memory_bus_rejects_and_counts_bad_payloads():
    bus = MemoryBus("v1")
    got: list[ImuSample] = []
    bus.subscribe(IMU, lambda m, _k: got.append(m))
    pub = bus.publisher(IMU)
    pub.put(imu(0))
    for payload in BAD_PAYLOADS:
        bus.put_raw(IMU.key("v1"), payload)
    pub.put(imu(1))
    assert [m.header.seq for m in got] == [0, 1]
    counters = bus.stats.topics["imu"]
    assert counters.received == 2 and counters.rejected == len(BAD_PAYLOADS)
    assert counters.last_reject_reason


def test_memory_bus_survives_a_failing_callback():
    bus = MemoryBus("v1")
    bus.subscribe(IMU, lambda m, _k: 1 / 0)
    bus.publisher(IMU).put(imu(0))
    assert bus.stats.callback_errors == 1


def test_memory_bus_latest_value_and_wildcards():
    hub: dict = {}
    a, b = MemoryBus("v1", hub), MemoryBus("v2", hub)
    latest = a.latest(PILOT_COMMAND)
    beats: list[str] = []
    a.subscribe(HEARTBEAT, lambda _m, k: beats.append(k), vehicle_id="*")
    pub = a.publisher(PILOT_COMMAND)
    for i in range(3):
        pub.put(PilotCommand(header=Header(source="pilot", seq=i, stamp_s=i), surge_norm=i / 10))
    held = latest.get()
    assert held is not None and held[0].header.seq == 2
    from schemas.health import Heartbeat, ServiceState

    for bus, name in ((a, "driver"), (b, "pilot")):
        bus.publisher(HEARTBEAT, service=name).put(Heartbeat(
            header=Header(source=name, seq=0, stamp_s=0), service=name,
            state=ServiceState.RUNNING, uptime_s=0))
    assert beats == ["blimp/v1/health/driver", "blimp/v2/health/pilot"]


def test_publisher_refuses_wrong_model():
    bus = MemoryBus("v1")
    with pytest.raises(TypeError):
        bus.publisher(IMU).put(PilotCommand(header=Header(source="p", seq=0, stamp_s=0)))


@pytest.mark.parametrize("settings,fragment", [
    (ZenohSettings(mode="satellite"), "mode"),
    (ZenohSettings(connect=("127.0.0.1:7447",)), "tcp/HOST:PORT"),
    (ZenohSettings(config_file="/nonexistent.json5"), "does not exist"),
])
def test_bad_zenoh_settings_give_one_line(settings, fragment):
    with pytest.raises(ZenohConfigError) as info:
        build_config(settings)
    assert fragment in str(info.value) and "\n" not in str(info.value)


@pytest.mark.zenoh
@pytest.mark.timeout(60)
def test_real_zenoh_across_processes_counts_bad_payloads():
    port = free_port()
    count = 40
    got: list[int] = []
    done = threading.Event()

    def on_imu(message: ImuSample, _key: str) -> None:
        got.append(message.header.seq)
        if len(got) == count:
            done.set()

    config = build_config(ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",)))
    with ZenohBus(config, "bench") as bus:
        bus.subscribe(IMU, on_imu)
        with spawn(sys.executable, "-m", "tests.helpers.zenoh_publisher", str(port),
                   str(count)) as proc:
            assert done.wait(30), f"received {len(got)} of {count}"
            proc.wait(20)
            time.sleep(0.2)
        stats = bus.stats.topics["imu"]
        assert got == list(range(count))
        assert stats.rejected == count // 5
        assert stats.received == count


def test_defaults_are_loopback_only_without_multicast():
    import json

    plain = build_config(ZenohSettings())
    assert json.loads(plain.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    assert json.loads(plain.get_json("scouting/multicast/enabled")) is False
    asked = build_config(ZenohSettings(multicast_scouting=True))
    assert json.loads(asked.get_json("scouting/multicast/enabled")) is True
    client = build_config(ZenohSettings(mode="client", connect=("tcp/127.0.0.1:7447",)))
    assert json.loads(client.get_json("listen/endpoints")) != ["tcp/127.0.0.1:0"]
