"""Latency: a pilot command event -> the motor command it causes, across the real processes.

The bench process plays the pilot (it publishes `PilotCommand`s through the project's bus, as
the pilot service does) and watches `motors/command`; a real driver (sim, real time, at its
default 100 Hz IMU) and a real controller (MANUAL, so a stick maps straight to the mixer and the
caused command is recognised by its changed throttles) run as separate processes. Beside them,
in the same run and the same topology, a raw zenoh-python echo process (lab.bench.raw_echo)
answers pings of the same payload size: pilot events and pings alternate every `period_s`, so
load on the machine falls on both alike. The figure to judge is the ratio ours / raw echo: both
are a round trip through one other process; the difference is what the project's code adds
(decoding, validation, the control step, encoding two messages, locks and thread hand-offs).

The timing starts just before `put` and stops at the first line of the subscriber callback, on
one CLOCK_MONOTONIC (shared by all processes of the machine), so raw one-way times are exact.
"""

from __future__ import annotations

import collections
import statistics
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from lab.bench import raw_echo
from lab.bench.processes import TOPOLOGIES, Children, Endpoints, Topology, wait_for_port
from schemas.codec import decode, encode
from schemas.common import Header, Mode
from schemas.controller import ControllerStatus
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.pilot import PilotCommand
from schemas.topics import CONTROLLER_STATUS, MOTOR_COMMAND, PILOT_COMMAND
from services.common.bus import ZenohBus
from services.common.zenoh_config import build_config

VEHICLE = "benchlat"
STICK_A, STICK_B = -0.5, 0.5
REPLY_TIMEOUT_S = 0.2
SLOTS_PER_EVENT = 10
"""An event every 10 slots (0.25 s): longer than the controller's movement settle time (0.15 s),
so every step of the stick starts a new movement, an event acted on at once."""


def percentile(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile of an already sorted list (q in [0, 1])."""
    if not sorted_values:
        return float("nan")
    index = min(len(sorted_values) - 1, max(0, round(q * (len(sorted_values) - 1))))
    return sorted_values[index]


def summary_ms(samples_ns: list[int]) -> dict[str, float]:
    ms = sorted(s / 1e6 for s in samples_ns)
    return {"n": len(ms), "p50_ms": statistics.median(ms) if ms else float("nan"),
            "p99_ms": percentile(ms, 0.99), "max_ms": ms[-1] if ms else float("nan")}


@dataclass
class _Pending:
    sent_ns: int = 0
    before: tuple[float, ...] | None = None
    reply_ns: int | None = None
    done: threading.Event = field(default_factory=threading.Event)
    reply_stamp_s: float | None = None
    reply_throttle: tuple[float, ...] | None = None
    inner_s: float | None = None
    """The controller's own step_latency_s for the caused command (from its status)."""
    inner_done: threading.Event = field(default_factory=threading.Event)


class _Observer:
    """Subscriber callbacks: timestamp first, then decide whether this is the awaited reply."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.last_throttle: tuple[float, ...] | None = None
        self.last_stamp_s: float | None = None
        self.armed = False
        self.motor_commands = 0
        self.event: _Pending | None = None
        self.ping: _Pending | None = None
        self.one_way_ns: list[int] = []
        self.mailbox_one_way_ns: list[int] = []
        self.ping_is_mailbox = False
        self.warming = True
        self.recent_status: collections.deque[tuple[float, tuple[float, ...], float | None]] = (
            collections.deque(maxlen=16))

    def on_motor(self, sample: Any) -> None:
        arrival = time.monotonic_ns()
        message = decode(MotorCommand, sample.payload.to_bytes())
        if not isinstance(message, MotorCommand):
            return
        with self.lock:
            self.motor_commands += 1
            self.armed = message.armed
            throttle = tuple(round(x, 6) for x in message.throttle_norm)
            # An event step re-uses the stamp of the IMU sample before it: that is how the
            # command caused by the pilot's event is told from the 100 Hz IMU steps around it.
            event_step = message.header.stamp_s == self.last_stamp_s
            self.last_throttle, self.last_stamp_s = throttle, message.header.stamp_s
            pending = self.event
            if pending is not None and pending.reply_ns is None and event_step:
                pending.reply_ns = arrival
                pending.reply_stamp_s = message.header.stamp_s
                pending.reply_throttle = throttle
                pending.done.set()
                for stamp, status_throttle, latency in self.recent_status:
                    if stamp == pending.reply_stamp_s and status_throttle == throttle:
                        pending.inner_s = latency  # the status overtook its motor command
                        pending.inner_done.set()

    def on_status(self, sample: Any) -> None:
        status = decode(ControllerStatus, sample.payload.to_bytes())
        if not isinstance(status, ControllerStatus):
            return
        throttle = tuple(round(x, 6) for x in status.throttle_norm)
        with self.lock:
            self.recent_status.append((status.header.stamp_s, throttle, status.step_latency_s))
            pending = self.event
            if (pending is not None and pending.inner_s is None
                    and pending.reply_stamp_s == status.header.stamp_s
                    and pending.reply_throttle == throttle):
                pending.inner_s = status.step_latency_s
                pending.inner_done.set()

    def on_pong(self, sample: Any) -> None:
        arrival = time.monotonic_ns()
        data = sample.payload.to_bytes()
        sent = int.from_bytes(data[:8], "little")
        echo_arrival = int.from_bytes(data[8:16], "little")
        with self.lock:
            pending = self.ping
            if pending is not None and pending.sent_ns == sent and pending.reply_ns is None:
                pending.reply_ns = arrival
                if not self.warming:
                    (self.mailbox_one_way_ns if self.ping_is_mailbox else self.one_way_ns).append(
                        echo_arrival - sent)
                pending.done.set()


def _pilot(seq: int, surge: float, arm: bool) -> PilotCommand:
    return PilotCommand(header=Header(source="pilot", seq=seq, stamp_s=time.monotonic()),
                        surge_norm=surge, arm=arm)


def measure_topology(topology: Topology, samples: int, period_s: float = 0.025,
                     warmup: int = 4, imu_rate_hz: float | None = None) -> dict[str, Any]:
    """`samples` pilot events with raw and mailbox pings between them, through the processes
    of `topology`."""
    names = ("driver", "controller", "echo", "bench")
    ends = Endpoints(topology, names)
    with Children() as children:
        if topology == "router":
            children.start_blimp("router", "router", "--vehicle-id", VEHICLE,
                                 "--listen", ends.endpoint("router"))
            wait_for_port(ends.ports["router"])  # clients fail at once with no router up
        rate = ["--imu-rate", f"{imu_rate_hz:g}"] if imu_rate_hz is not None else []
        children.start_blimp("driver", "driver", "--vehicle-id", VEHICLE, "--backend", "sim",
                             *rate, *ends.args("driver"))
        children.start_blimp("controller", "controller", "--vehicle-id", VEHICLE,
                             "--flight-mode", "manual", *ends.args("controller"))
        children.start("echo", [sys.executable, "-m", "lab.bench.raw_echo",
                                *ends.args("echo", mode_flag="--mode")])
        observer = _Observer()
        with ZenohBus(build_config(ends.settings("bench")), VEHICLE) as bus:
            pilot_pub = bus.publisher(PILOT_COMMAND)
            ping_pub = bus.session.declare_publisher(raw_echo.PING_KEY, **raw_echo.qos())
            mailbox_pub = bus.session.declare_publisher(raw_echo.PING_MAILBOX_KEY,
                                                        **raw_echo.qos())
            bus.session.declare_subscriber(MOTOR_COMMAND.key(VEHICLE), observer.on_motor)
            bus.session.declare_subscriber(raw_echo.PONG_KEY, observer.on_pong)
            bus.session.declare_subscriber(CONTROLLER_STATUS.key(VEHICLE), observer.on_status)
            seq = 0
            # Arm: released, then pressed with the sticks centred (a rising edge).
            deadline = time.monotonic() + 30.0
            while not observer.armed:
                children.check_alive()
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{topology}: the controller never armed")
                pilot_pub.put(_pilot(seq, 0.0, arm=seq % 40 >= 5))
                seq += 1
                time.sleep(0.02)
            payload_bytes = len(encode(_pilot(seq, STICK_B, arm=True)))
            ours: list[int] = []
            inner: list[int] = []
            raw: list[int] = []
            raw_mailbox: list[int] = []
            lost = {"ours": 0, "raw": 0, "raw_mailbox": 0}
            stick = STICK_A
            pings = 0
            # Slots of `period_s`: every SLOTS_PER_EVENT-th a stick event (-0.5 <-> 0.5, from rest,
            # so each is a movement onset the controller acts on at once), raw and mailbox pings
            # taking turns in the slots between.
            for i in range(SLOTS_PER_EVENT * (samples + warmup)):
                tick = time.monotonic()
                counted = i // SLOTS_PER_EVENT >= warmup
                if i % SLOTS_PER_EVENT == 0:
                    stick = STICK_B if stick == STICK_A else STICK_A
                    message = _pilot(seq, stick, arm=True)
                    seq += 1
                    with observer.lock:
                        pending = _Pending(before=observer.last_throttle)
                        observer.event = pending
                    pending.sent_ns = time.monotonic_ns()
                    pilot_pub.put(message)
                    bucket, kind = ours, "ours"
                else:
                    mailbox = pings % 2 == 1
                    pings += 1
                    pending = _Pending()
                    pending.sent_ns = time.monotonic_ns()
                    with observer.lock:
                        observer.ping = pending
                        observer.ping_is_mailbox = mailbox
                        observer.warming = not counted
                    (mailbox_pub if mailbox else ping_pub).put(
                        pending.sent_ns.to_bytes(8, "little") + bytes(payload_bytes - 8))
                    bucket, kind = (raw_mailbox, "raw_mailbox") if mailbox else (raw, "raw")
                pending.done.wait(REPLY_TIMEOUT_S)
                if kind == "ours" and pending.reply_ns is not None:
                    pending.inner_done.wait(REPLY_TIMEOUT_S)
                if counted:
                    if pending.reply_ns is None:
                        lost[kind] += 1
                    else:
                        bucket.append(pending.reply_ns - pending.sent_ns)
                        if kind == "ours" and pending.inner_s is not None:
                            inner.append(round(pending.inner_s * 1e9))
                rest = period_s - (time.monotonic() - tick)
                if rest > 0:
                    time.sleep(rest)
            one_way = observer.one_way_ns
            mailbox_one_way = observer.mailbox_one_way_ns
            children.check_alive()
    ours_s, raw_s, one_s = summary_ms(ours), summary_ms(raw), summary_ms(one_way)
    return {"topology": topology, "payload_bytes": payload_bytes, "ours": ours_s,
            "controller_inner": summary_ms(inner),
            "raw_echo": raw_s, "raw_one_way": one_s, "lost": lost,
            "raw_mailbox_echo": summary_ms(raw_mailbox),
            "raw_mailbox_one_way": summary_ms(mailbox_one_way),
            "ratio_p50": ours_s["p50_ms"] / raw_s["p50_ms"],
            "ratio_p99": ours_s["p99_ms"] / raw_s["p99_ms"]}


def path_costs_us(n: int = 2000) -> dict[str, float]:
    """Median cost, in this process, of the Python work on the controller's event path.

    Decoding + validating the pilot command, one control step, building and encoding the motor
    command and the status: what the path adds over the raw echo besides threads and locks.
    """
    from services.common.vehicle import VehicleParams
    from services.controller.core import HybridController
    from services.controller.params import ControllerParams

    pilot_payload = encode(_pilot(1, STICK_B, arm=True))
    imu = ImuSample(header=Header(source="driver", seq=1, stamp_s=1.0), gyro_rad_s=(0.0, 0.0, 0.0),
                    accel_m_s2=(0.0, 0.0, -9.81), attitude=(1.0, 0.0, 0.0, 0.0))
    core = HybridController(VehicleParams(), ControllerParams(), initial_mode=Mode.MANUAL)
    for k, arm in enumerate((False, True)):  # arm on a rising edge, sticks centred
        core.step(0.5 + 0.005 * k, imu, _pilot(k, 0.0, arm=arm), 0.0)
    timings: dict[str, list[float]] = {k: [] for k in ("decode_pilot", "control_step",
                                                       "encode_motor", "encode_status")}
    for k in range(n):
        t0 = time.perf_counter_ns()
        pilot = decode(PilotCommand, pilot_payload)
        t1 = time.perf_counter_ns()
        assert isinstance(pilot, PilotCommand)
        step = core.step(1.0 + 0.005 * k, imu, pilot, 0.0)
        if not step.armed:
            raise RuntimeError("path cost bench must fly armed")
        t2 = time.perf_counter_ns()
        motor = MotorCommand(header=Header(source="controller", seq=k, stamp_s=1.0),
                             armed=step.armed, throttle_norm=tuple(step.throttle_norm))
        encode(motor)
        t3 = time.perf_counter_ns()
        status = ControllerStatus(header=Header(source="controller", seq=k, stamp_s=1.0),
                                  throttle_norm=tuple(step.throttle_norm), pilot_age_s=0.0,
                                  step_latency_s=0.0, **step.status_fields())
        encode(status)
        t4 = time.perf_counter_ns()
        for key, dt in zip(timings, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            timings[key].append(dt / 1000.0)
    out = {f"{k}_us": statistics.median(v) for k, v in timings.items()}
    out["total_us"] = sum(out.values())
    return out


def run_latency(quick: bool = False) -> dict[str, Any]:
    samples = 100 if quick else 1000
    return {"topologies": {t: measure_topology(t, samples) for t in TOPOLOGIES},
            "path_costs_us": path_costs_us(500 if quick else 3000)}
