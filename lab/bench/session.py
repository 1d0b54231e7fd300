"""A real `blimp sim` session watched from outside: messages per topic, loop timing, CPU and RSS.

The bench opens its own Zenoh session (listening on a loopback port that `blimp sim --connect`
joins), counts every sample under `blimp/<vehicle>/**` by topic, keeps the arrival times of the
IMU samples and of the controller's motor commands (one per IMU stamp: an event step re-uses the
stamp of the sample before it and is left out of the loop timing), and keeps each service's last
heartbeat counters (rejections, drops). CPU time and RSS of every child come from /proc.
"""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from lab.bench.machine import ProcSample, read_proc
from lab.bench.processes import BLIMP, REPO
from schemas.codec import decode
from schemas.controller import ControllerStatus
from schemas.health import Heartbeat
from schemas.motors import MotorCommand
from schemas.topics import CONTROLLER_STATUS, HEARTBEAT, IMU, MOTOR_COMMAND, ROOT, topic_for_key
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config
from services.sim import free_tcp_port

SERVICES = ("driver", "controller", "pilot", "telemetry")
_RUNS = itertools.count()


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
    flight_wall_s: float = 0.0
    first_imu_t_s: float | None = None
    """When the first IMU sample was seen, s after launch (proc_samples share this origin)."""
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
        self.lock = threading.Lock()
        self.record = SessionRecord()
        self._last_motor_stamp = -1.0

    def on_sample(self, sample: Any) -> None:
        arrival = time.monotonic_ns()
        key = str(sample.key_expr)
        topic = topic_for_key(key)
        name = topic.suffix.replace("{service}", key.rsplit("/", 1)[-1]) if topic else key
        rec = self.record
        with self.lock:
            rec.per_topic[name] += 1
            if topic is IMU:
                rec.imu_arrivals_ns.append(arrival)
        if topic is MOTOR_COMMAND:
            message = decode(MotorCommand, sample.payload.to_bytes())
            stamp = message.header.stamp_s if isinstance(message, MotorCommand) else -1.0
            if stamp > self._last_motor_stamp:
                self._last_motor_stamp = stamp
                with self.lock:
                    rec.motor_arrivals_ns.append(arrival)
        elif topic is CONTROLLER_STATUS:
            status = decode(ControllerStatus, sample.payload.to_bytes())
            if isinstance(status, ControllerStatus) and status.step_latency_s is not None:
                with self.lock:
                    rec.step_latencies_s.append(status.step_latency_s)
        elif topic is HEARTBEAT:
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


def run_session(duration_s: float, *, imu_rate_hz: float | None = None, vehicle: str | None = None,
                sample_every_s: float = 1.0, telemetry: bool = True, lockstep: bool = False,
                startup_timeout_s: float = 90.0) -> SessionRecord:
    """Run `blimp sim` and watch it; returns what was seen.

    Real time: the session is stopped (SIGTERM, so `blimp sim` stops its children in its safety
    order) `duration_s` after the first IMU sample is seen, so start-up on a loaded machine does
    not eat the measured time. Lockstep: `--duration` is vehicle time and the sim ends itself.
    """
    # One vehicle id per run: `blimp sim` refuses a second session of a vehicle id that is already
    # running on this machine, so a fixed id made two benches (or a bench beside a test) collide.
    vehicle = vehicle or f"bench{os.getpid()}-{next(_RUNS)}"
    port = free_tcp_port()
    watcher = _Watcher(vehicle)
    with tempfile.TemporaryDirectory(prefix="blimp-bench-") as tmp:
        script = Path(tmp) / "soak.txt"
        script.write_text(soak_script(duration_s))
        argv = [*BLIMP, "sim", "--vehicle-id", vehicle, "--pilot", f"script:{script}",
                "--connect", f"tcp/127.0.0.1:{port}"]
        argv += ["--lockstep", "--duration", str(duration_s)] if lockstep else []
        if telemetry:
            argv += ["--save", str(Path(tmp) / "session.rrd")]
        else:
            argv += ["--no-telemetry"]
        if imu_rate_hz is not None:
            argv += ["--driver-set", f"imu_rate_hz={imu_rate_hz:g}"]
        settings = ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))
        wanted = len(SERVICES) - (0 if telemetry else 1)
        with ZenohBus(build_config(settings), vehicle) as bus:
            bus.session.declare_subscriber(f"{ROOT}/{vehicle}/**", watcher.on_sample)
            t0 = time.monotonic()
            proc = subprocess.Popen(argv, cwd=REPO, stdin=subprocess.DEVNULL,
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                    start_new_session=True)
            try:
                first_imu_s: float | None = None
                children: dict[str, int] = {}
                next_sample = t0
                stopping = False
                while proc.poll() is None:
                    now = time.monotonic()
                    if first_imu_s is None:
                        if watcher.record.imu_arrivals_ns:
                            first_imu_s = now
                            watcher.record.first_imu_t_s = now - t0
                        elif now - t0 > startup_timeout_s:
                            raise RuntimeError(f"no IMU sample within {startup_timeout_s:.0f} s")
                    elif now - first_imu_s > duration_s + 60.0:
                        raise RuntimeError(f"blimp sim still running {duration_s + 60:.0f} s "
                                           "after its first sample")
                    elif not lockstep and not stopping and now - first_imu_s >= duration_s:
                        proc.send_signal(signal.SIGTERM)
                        stopping = True
                    if len(children) < wanted:
                        children = _children(proc.pid)
                    if now >= next_sample and children and not stopping:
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
                        proc.wait(15)
                    except subprocess.TimeoutExpired:
                        proc.kill()
                        proc.wait(5)
            watcher.record.returncode = proc.returncode
            watcher.record.wall_s = time.monotonic() - t0
            watcher.record.flight_wall_s = (time.monotonic() - first_imu_s) if first_imu_s else 0.0
    return watcher.record


def deviation_stats_ms(arrivals_ns: list[int], period_s: float, skip: int = 50) -> dict[str, float]:
    """p50/p99/max of |interval - period| between successive arrivals, ms."""
    from lab.bench.latency import percentile

    kept = arrivals_ns[skip:]
    intervals = [(b - a) / 1e9 for a, b in zip(kept, kept[1:], strict=False)]
    dev = sorted(abs(i - period_s) * 1e3 for i in intervals)
    if not dev:
        return {"n": 0, "p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan"),
                "mean_interval_ms": float("nan")}
    return {"n": len(dev), "p50_ms": percentile(dev, 0.5), "p99_ms": percentile(dev, 0.99),
            "max_ms": dev[-1], "mean_interval_ms": 1e3 * sum(intervals) / len(intervals)}


if __name__ == "__main__":  # a quick look: python -m lab.bench.session SECONDS
    rec = run_session(float(sys.argv[1]) if len(sys.argv) > 1 else 10.0)
    print(rec.returncode, rec.wall_s, dict(rec.per_topic))
    print(rec.proc_samples[-1] if rec.proc_samples else None)
    print(rec.heartbeats)
