"""A real `blimp sim` session watched from outside: messages per topic, loop timing, CPU and RSS.

The bench opens its own Zenoh session (listening on a loopback port that `blimp sim --connect`
joins), counts every sample under `blimp/<vehicle>/**` by topic, keeps the arrival times of the
IMU samples and of the controller's motor commands (one per IMU stamp: an event step re-uses the
stamp of the sample before it and is left out of the loop timing), and keeps each service's last
heartbeat counters (rejections, drops). CPU time and RSS of every child come from /proc.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from schemas.codec import decode
from schemas.controller import ControllerStatus
from schemas.health import Heartbeat
from schemas.motors import MotorCommand
from services.bench.machine import ProcSample, read_proc
from services.bench.processes import BLIMP, REPO
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config
from services.sim import free_tcp_port

SERVICES = ("driver", "controller", "pilot", "telemetry")


def soak_script(duration_s: float) -> str:
    """A maneuver that keeps flying for `duration_s`: arm, then a 20 s pattern over and over."""
    lines = ["0.0 neutral arm", "1.5 neutral"]
    t = 2.0
    pattern = ((0.0, "0.6 0 0 0"), (4.0, "0.3 0 0 0.8"), (8.0, "neutral"),
               (10.0, "0.6 0 0.2 -0.5"), (15.0, "neutral"))
    while t + 20.0 < duration_s:
        lines += [f"{t + dt:.1f} {sticks}" for dt, sticks in pattern]
        t += 20.0
    lines += [f"{max(t, 2.0):.1f} neutral", f"{max(t, 2.0) + 0.5:.1f} neutral disarm",
              f"{duration_s + 5.0:.1f} end"]
    return "\n".join(lines) + "\n"


@dataclass
class SessionRecord:
    wall_s: float = 0.0
    per_topic: Counter[str] = field(default_factory=Counter)
    imu_arrivals_ns: list[int] = field(default_factory=list)
    motor_arrivals_ns: list[int] = field(default_factory=list)
    heartbeats: dict[str, dict[str, int]] = field(default_factory=dict)
    step_latencies_s: list[float] = field(default_factory=list)
    """ControllerStatus.step_latency_s: input arrival -> motor command put, the controller's
    own monotonic clock."""
    proc_samples: list[tuple[float, dict[str, ProcSample]]] = field(default_factory=list)
    returncode: int | None = None


class _Watcher:
    def __init__(self, vehicle: str) -> None:
        self.prefix = f"blimp/{vehicle}/"
        self.lock = threading.Lock()
        self.record = SessionRecord()
        self._last_motor_stamp = -1.0

    def on_sample(self, sample: Any) -> None:
        arrival = time.monotonic_ns()
        key = str(sample.key_expr)
        topic = key[len(self.prefix):] if key.startswith(self.prefix) else key
        rec = self.record
        with self.lock:
            rec.per_topic[topic] += 1
            if topic == "imu":
                rec.imu_arrivals_ns.append(arrival)
        if topic == "motors/command":
            message = decode(MotorCommand, sample.payload.to_bytes())
            stamp = message.header.stamp_s if isinstance(message, MotorCommand) else -1.0
            if stamp > self._last_motor_stamp:
                self._last_motor_stamp = stamp
                with self.lock:
                    rec.motor_arrivals_ns.append(arrival)
        elif topic == "controller/status":
            status = decode(ControllerStatus, sample.payload.to_bytes())
            if isinstance(status, ControllerStatus) and status.step_latency_s is not None:
                with self.lock:
                    rec.step_latencies_s.append(status.step_latency_s)
        elif topic.startswith("health/"):
            beat = decode(Heartbeat, sample.payload.to_bytes())
            if isinstance(beat, Heartbeat):
                with self.lock:
                    rec.heartbeats[beat.service] = dict(beat.counters)


def _children(pid: int) -> dict[str, int]:
    """The sim's service children: name (from `services.cli NAME`) -> pid."""
    out: dict[str, int] = {}
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            pids = [int(p) for p in f.read().split()]
    except OSError:
        return out
    for child in pids:
        try:
            with open(f"/proc/{child}/cmdline", "rb") as f:
                argv = f.read().decode(errors="replace").split("\0")
        except OSError:
            continue
        if "services.cli" in argv:
            i = argv.index("services.cli")
            if i + 1 < len(argv) and argv[i + 1] in SERVICES:
                out[argv[i + 1]] = child
    return out


def run_session(duration_s: float, *, imu_rate_hz: float | None = None, vehicle: str = "benchsim",
                sample_every_s: float = 1.0, telemetry: bool = True,
                extra_args: tuple[str, ...] = ()) -> SessionRecord:
    """Run `blimp sim --duration D` (real time) and watch it; returns what was seen."""
    port = free_tcp_port()
    watcher = _Watcher(vehicle)
    with tempfile.TemporaryDirectory(prefix="blimp-bench-") as tmp:
        script = Path(tmp) / "soak.txt"
        script.write_text(soak_script(duration_s))
        argv = [*BLIMP, "sim", "--duration", str(duration_s), "--vehicle-id", vehicle,
                "--pilot", f"script:{script}", "--connect", f"tcp/127.0.0.1:{port}", *extra_args]
        if telemetry:
            argv += ["--save", str(Path(tmp) / "session.rrd")]
        else:
            argv += ["--no-telemetry"]
        if imu_rate_hz is not None:
            argv += ["--driver-set", f"imu_rate_hz={imu_rate_hz:g}"]
        settings = ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))
        with ZenohBus(build_config(settings), vehicle) as bus:
            bus.session.declare_subscriber(f"blimp/{vehicle}/**", watcher.on_sample)
            t0 = time.monotonic()
            proc = subprocess.Popen(argv, cwd=REPO, stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                    start_new_session=True)
            try:
                deadline = t0 + duration_s + 90.0
                children: dict[str, int] = {}
                next_sample = t0
                while proc.poll() is None:
                    now = time.monotonic()
                    if now > deadline:
                        raise RuntimeError(f"blimp sim did not end within {duration_s + 90:.0f} s")
                    if len(children) < len(SERVICES) - (0 if telemetry else 1):
                        children = _children(proc.pid)
                    if now >= next_sample and children:
                        readings = {n: r for n, p in children.items()
                                    if (r := read_proc(p)) is not None}
                        with watcher.lock:
                            watcher.record.proc_samples.append((now - t0, readings))
                        next_sample += sample_every_s
                    time.sleep(0.05)
            finally:
                if proc.poll() is None:
                    proc.terminate()
                    try:
                        proc.wait(10)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait(5)
            watcher.record.returncode = proc.returncode
            watcher.record.wall_s = time.monotonic() - t0
    return watcher.record


def deviation_stats_ms(arrivals_ns: list[int], period_s: float, skip: int = 50) -> dict[str, float]:
    """p50/p99/max of |interval - period| between successive arrivals, ms."""
    from services.bench.latency import percentile

    kept = arrivals_ns[skip:]
    intervals = [(b - a) / 1e9 for a, b in zip(kept, kept[1:], strict=False)]
    dev = sorted(abs(i - period_s) * 1e3 for i in intervals)
    if not dev:
        return {"n": 0, "p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan"),
                "mean_interval_ms": float("nan")}
    return {"n": len(dev), "p50_ms": percentile(dev, 0.5), "p99_ms": percentile(dev, 0.99),
            "max_ms": dev[-1], "mean_interval_ms": 1e3 * sum(intervals) / len(intervals)}


if __name__ == "__main__":  # a quick look: python -m services.bench.session SECONDS
    rec = run_session(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
    print(rec.returncode, rec.wall_s, dict(rec.per_topic))
    print(rec.proc_samples[-1] if rec.proc_samples else None)
    print(rec.heartbeats)
