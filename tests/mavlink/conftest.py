"""A real sim (driver + controller processes) with `blimp mavlink` attached, and pymavlink as the
ground station over loopback UDP. Explicit endpoints, hard timeouts, processes always killed."""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import pytest

from schemas.topics import CONTROLLER_STATUS, PILOT_COMMAND
from tests.helpers.procs import BLIMP, free_port, spawn
from tests.helpers.recorder import Recorder, recording
from tests.mavlink.gcs import Gcs

VEHICLE = "mavtest"
SYSID = 7


class Arrivals:
    """(host arrival time, message) of the topics whose timing a test measures."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.items: dict[str, list[tuple[float, Any]]] = {"pilot": [], "status": []}

    def on(self, name: str):  # noqa: ANN201
        def callback(message: Any, _key: str) -> None:
            with self.lock:
                self.items[name].append((time.monotonic(), message))
        return callback

    def get(self, name: str) -> list[tuple[float, Any]]:
        with self.lock:
            return list(self.items[name])


@dataclass
class Session:
    rec: Recorder
    arrivals: Arrivals
    gcs: Gcs
    zenoh_endpoints: tuple[str, ...]
    bus: Any
    sysid: int = SYSID


class Sticks:
    """A ground station's joystick: MANUAL_CONTROL at 25 Hz (QGC's rate while sticks move)."""

    def __init__(self, heard: Arrivals, gcs: Gcs, target: int,
                 axes: tuple[int, int, int, int] = (0, 0, 0, 0)) -> None:
        # The first MANUAL_CONTROL already carries `axes`: a copter-identity station's centred
        # throttle is z=500, and z=0 would be a full-down heave the bridge's rate limit then
        # takes a while to bring back (an arm sent meanwhile is rightly refused).
        self.heard, self.gcs, self.target = heard, gcs, target
        self.axes = axes
        self.last_sent = 0.0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self.stop.wait(0.04):
            self.gcs.manual(self.target, *self.axes)
            self.last_sent = time.monotonic()

    def __enter__(self) -> Sticks:
        started = time.monotonic()
        self.thread.start()
        # Until the bridge published what it made of them (it does at once, on arrival): from
        # then on its input is fresh and a command that needs a flying station is answered.
        deadline = started + 10
        while not any(a >= started and p.header.source == "mavlink"
                      for a, p in self.heard.get("pilot")):
            assert time.monotonic() < deadline, "no PilotCommand from the bridge within 10 s"
            time.sleep(0.02)
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop.set()
        self.thread.join(timeout=2)


@pytest.fixture(scope="package")
def session() -> Iterator[Session]:
    rec_port, drv_port, ctl_port, bridge_port = (free_port() for _ in range(4))
    udp_port = free_port()
    eps = {n: f"tcp/127.0.0.1:{p}" for n, p in
           (("rec", rec_port), ("drv", drv_port), ("ctl", ctl_port), ("bridge", bridge_port))}

    def others(me: str) -> list[str]:
        return [a for n, e in eps.items() if n != me for a in ("--connect", e)]

    with contextlib.ExitStack() as stack:
        rec, bus = stack.enter_context(recording(rec_port, VEHICLE))
        arrivals = Arrivals()
        bus.subscribe(PILOT_COMMAND, arrivals.on("pilot"))
        bus.subscribe(CONTROLLER_STATUS, arrivals.on("status"))
        gcs = Gcs(f"udpin:127.0.0.1:{udp_port}")
        stack.callback(gcs.close)
        stack.enter_context(spawn(*BLIMP, "driver", "--vehicle-id", VEHICLE, "--backend", "sim",
                                  "--listen", eps["drv"], *others("drv")))
        stack.enter_context(spawn(*BLIMP, "controller", "--vehicle-id", VEHICLE,
                                  "--listen", eps["ctl"], *others("ctl")))
        bridge = stack.enter_context(spawn(
            *BLIMP, "mavlink", "--vehicle", f"{VEHICLE}={SYSID}",
            "--mavlink", f"udpout:127.0.0.1:{udp_port}", "--listen", eps["bridge"],
            *others("bridge")))
        try:
            gcs.wait_for("HEARTBEAT", lambda m: m.get_srcSystem() == SYSID, timeout_s=40)
        except AssertionError:
            bridge.kill()
            raise AssertionError(bridge.communicate(timeout=5)[0]) from None
        yield Session(rec, arrivals, gcs, tuple(e for n, e in eps.items() if n != "bridge"), bus)


def wait_status(session: Session, predicate: Any, timeout_s: float = 5.0) -> Any:
    deadline = time.monotonic() + timeout_s
    since = max(len(session.rec.get("controller_status")) - 1, 0)  # the latest counts too
    while time.monotonic() < deadline:
        for s in session.rec.get("controller_status")[since:]:
            if predicate(s):
                return s
        time.sleep(0.02)
    last = session.rec.get("controller_status")[-1:]
    raise AssertionError(f"no matching controller status within {timeout_s} s; last {last}")


def query_params(session: Session) -> dict[str, Any]:
    """The controller's parameters, asked on the bus (not through MAVLink)."""
    import json

    from schemas.topics import CONTROLLER_PARAMS

    replies = session.bus.query(CONTROLLER_PARAMS.key(VEHICLE), json.dumps({"op": "get"}).encode(),
                                3.0)
    assert replies, "no controller answered"
    return json.loads(replies[0])["values"]
