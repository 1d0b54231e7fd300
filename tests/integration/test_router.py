"""`blimp router`: a Zenoh router process that relays between client sessions."""

from __future__ import annotations

import sys
import threading
import time

import pytest

from schemas.imu import ImuSample
from schemas.topics import HEARTBEAT, IMU
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config
from tests.helpers.procs import BLIMP, free_port, spawn

pytestmark = [pytest.mark.zenoh]


@pytest.mark.timeout(90)
def test_router_relays_between_clients():
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    with spawn(*BLIMP, "router", "--listen", endpoint, "--vehicle-id", "bench"):
        got: list[int] = []
        beats: list[str] = []
        done = threading.Event()

        def on_imu(message: ImuSample, _key: str) -> None:
            got.append(message.header.seq)
            if len(got) == 20:
                done.set()

        settings = ZenohSettings(mode="client", connect=(endpoint,),
                                 extra_json5={"connect/timeout_ms": "-1"})
        with ZenohBus(build_config(settings), "bench") as bus:
            bus.subscribe(IMU, on_imu)
            bus.subscribe(HEARTBEAT, lambda m, _k: beats.append(m.service))
            # The publisher is a separate process connecting to the router only.
            with spawn(sys.executable, "-m", "tests.helpers.zenoh_publisher", str(port), "20"):
                assert done.wait(40), f"received {len(got)} of 20 through the router"
            deadline = time.monotonic() + 5
            while "router" not in beats and time.monotonic() < deadline:
                time.sleep(0.1)
    assert got == list(range(20))
    assert "router" in beats
