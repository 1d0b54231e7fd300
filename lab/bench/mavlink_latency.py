"""MAVLink latency: a MANUAL_CONTROL stick change -> the PilotCommand the bridge publishes -> the
motor command it causes, across real processes.

The bench process plays the ground station (pymavlink on loopback UDP: HEARTBEATs at 1 Hz, mode
MANUAL, arm, then a stick step every `period_s`) and watches the bus; a real driver (sim), a
real controller and a real `blimp mavlink` run as separate processes in the `peers` topology.
Three times per event, on one CLOCK_MONOTONIC: the MANUAL_CONTROL's send, the first PilotCommand
that moves towards the new stick (the bridge's share: UDP in, decode, stick mapping, encode,
one Zenoh hop to the bench) and the first motor command with changed throttles (the whole path).
The surge steps -0.5 <-> +0.5 (MAVLink x -500 <-> 500), so every event changes the throttles.
"""

from __future__ import annotations

import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from lab.bench.latency import summary_ms
from lab.bench.processes import Children, Endpoints
from schemas.codec import decode
from schemas.motors import MotorCommand
from schemas.pilot import PilotCommand
from schemas.topics import MOTOR_COMMAND, PILOT_COMMAND
from services.common.bus import ZenohBus
from services.common.zenoh_config import build_config
from services.sim import free_tcp_port

VEHICLE = "benchmav"
SYSID = 1
STICK_X = 500
REPLY_TIMEOUT_S = 0.2


@dataclass
class _Event:
    sent_ns: int = 0
    towards: float = 0.0
    """+1 or -1: the direction the surge must move for a PilotCommand to be this event's."""
    pilot_before: float | None = None
    motor_before: tuple[float, ...] | None = None
    pilot_ns: int | None = None
    motor_ns: int | None = None
    done: threading.Event = field(default_factory=threading.Event)


class _Watch:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.event: _Event | None = None
        self.last_surge: float | None = None
        self.last_throttle: tuple[float, ...] | None = None
        self.armed = False

    def on_pilot(self, sample: Any) -> None:
        now = time.monotonic_ns()
        message = decode(PilotCommand, bytes(sample.payload))
        if not isinstance(message, PilotCommand) or message.header.source != "mavlink":
            return
        with self.lock:
            event = self.event
            if event is not None and event.pilot_ns is None and event.pilot_before is not None \
                    and (message.surge_norm - event.pilot_before) * event.towards > 1e-6:
                event.pilot_ns = now
            self.last_surge = message.surge_norm

    def on_motor(self, sample: Any) -> None:
        now = time.monotonic_ns()
        message = decode(MotorCommand, bytes(sample.payload))
        if not isinstance(message, MotorCommand):
            return
        throttle = tuple(message.throttle_norm)
        with self.lock:
            self.armed = message.armed
            event = self.event
            if event is not None and event.motor_ns is None and event.pilot_ns is not None \
                    and event.motor_before is not None and throttle != event.motor_before:
                event.motor_ns = now
                event.done.set()
            self.last_throttle = throttle


def _wait(predicate: Any, timeout_s: float, children: Children, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        children.check_alive()
        if time.monotonic() > deadline:
            raise RuntimeError(f"mavlink bench: {what} within {timeout_s:.0f} s")
        time.sleep(0.02)


def measure(samples: int, period_s: float = 0.25, warmup: int = 4) -> dict[str, Any]:
    os.environ.setdefault("MAVLINK20", "1")
    from pymavlink import mavutil

    udp_port = free_tcp_port()
    names = ("bench", "driver", "controller", "bridge")
    ends = Endpoints("peers", names)
    gcs = mavutil.mavlink_connection(f"udpin:127.0.0.1:{udp_port}", dialect="ardupilotmega",
                                     source_system=255, source_component=190)
    watch = _Watch()
    try:
        with Children() as children, \
                ZenohBus(build_config(ends.settings("bench")), VEHICLE) as bus:
            bus.session.declare_subscriber(PILOT_COMMAND.key(VEHICLE), watch.on_pilot)
            bus.session.declare_subscriber(MOTOR_COMMAND.key(VEHICLE), watch.on_motor)
            children.start_blimp("driver", "driver", "--vehicle-id", VEHICLE, "--backend", "sim",
                                 *ends.args("driver"))
            children.start_blimp("controller", "controller", "--vehicle-id", VEHICLE,
                                 "--flight-mode", "manual", *ends.args("controller"))
            children.start_blimp("bridge", "mavlink", "--vehicle", f"{VEHICLE}={SYSID}",
                                 "--mavlink", f"udpout:127.0.0.1:{udp_port}",
                                 *ends.args("bridge"))
            beat_at = [0.0]

            def pump(timeout_s: float = 0.02) -> Any:
                if time.monotonic() - beat_at[0] >= 1.0:
                    beat_at[0] = time.monotonic()
                    gcs.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS,
                                           mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                return gcs.recv_match(blocking=True, timeout=timeout_s)

            seen: dict[str, Any] = {}

            def got(kind: str) -> bool:
                m = pump()
                if m is not None:
                    seen[m.get_type()] = m
                return kind in seen

            _wait(lambda: got("HEARTBEAT"), 60.0, children, "no HEARTBEAT from the bridge")
            asked_at = [-1.0]

            def armed() -> bool:
                # Ask again each second, as a ground station's operator would: the bridge's
                # first heartbeat can come before the controller is up (a cold start compiles
                # every module), and an arm it refuses then is not queued for later.
                if time.monotonic() - asked_at[0] >= 1.0:
                    asked_at[0] = time.monotonic()
                    gcs.mav.manual_control_send(SYSID, 0, 0, 0, 0, 0)
                    gcs.mav.command_long_send(SYSID, 1, 176, 0, 1, 1, 0, 0, 0, 0, 0)  # MANUAL
                    gcs.mav.command_long_send(SYSID, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)  # arm
                pump()
                return watch.armed

            _wait(armed, 30.0, children, "the controller never armed through the bridge")
            to_pilot: list[int] = []
            to_motor: list[int] = []
            lost = 0
            x = -STICK_X
            for i in range(samples + warmup):
                x = -x
                with watch.lock:
                    event = _Event(towards=1.0 if x > 0 else -1.0,
                                   pilot_before=watch.last_surge,
                                   motor_before=watch.last_throttle)
                    watch.event = event
                event.sent_ns = time.monotonic_ns()
                gcs.mav.manual_control_send(SYSID, x, 0, 0, 0, 0)
                event.done.wait(REPLY_TIMEOUT_S)
                if i >= warmup:
                    if event.pilot_ns is None or event.motor_ns is None:
                        lost += 1
                    else:
                        to_pilot.append(event.pilot_ns - event.sent_ns)
                        to_motor.append(event.motor_ns - event.sent_ns)
                # keep the station's heartbeats and the stick held until the next event
                until = event.sent_ns / 1e9 + period_s
                while time.monotonic() < until:
                    pump(min(0.02, max(until - time.monotonic(), 0.0)))
                    if time.monotonic() < until - 0.1:
                        gcs.mav.manual_control_send(SYSID, x, 0, 0, 0, 0)
            gcs.mav.command_long_send(SYSID, 1, 400, 0, 0, 0, 0, 0, 0, 0, 0)  # disarm
    finally:
        gcs.close()
    return {"to_pilot": summary_ms(to_pilot), "to_motor": summary_ms(to_motor), "lost": lost,
            "period_s": period_s}
