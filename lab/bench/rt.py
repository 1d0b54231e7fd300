"""`blimp bench rt`: the onboard loop beside busy processes, with and without the SBC units'
real-time settings, side by side in one run.

The onboard topology is started from the units in deploy/systemd/ (their ExecStart, with this
machine's paths; the driver's sim backend at the rate measured, no truth, in place of the I2C
hardware): the onboard router from vehicle-router.json5, the driver and the controller as its
clients from vehicle-onboard.json5. Beside them, N busy-looping Python processes at default
scheduling (the issue's "busy SBC": logging, video, a runaway script). Each rate (100, 200 Hz)
is run twice, in turn: `default` (default scheduling, `--realtime off`: the processes as before
these settings) and `units` (what systemd gives each unit: CPUSchedulingPolicy/Priority,
CPUAffinity, LimitMEMLOCK, applied before exec; the units' own `--realtime`).

Measured by the bench's session, a client of the onboard router where the ground's pilot
commands come in (it stands for the driver as the motor commands' receiver, so in `units` it
runs at the controller's priority): every IMU sample's and motor command's arrival (period
deviation |interval - period|; event steps re-use an IMU stamp and are left out), and pilot
event -> motor command against a raw zenoh-python echo (lab.bench.raw_echo, a client of the
same router, with the controller's scheduling), with lab.bench.latency's own measurement.
CPU per service from /proc over the measured window. The floor in Python: a bare loop
(lab.bench.bare_loop) with the same scheduling and hogs; the floor on this kernel: a
compiled loop (`cyclictest`, Debian's rt-tests, when installed).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from lab.bench.latency import measure_events
from lab.bench.machine import load_average, read_proc
from lab.bench.processes import BLIMP, REPO, Children, wait_for_port
from lab.bench.session import _Watcher, deviation_stats_ms
from lab.bench.units import UnitScheduling, bench_argv, preexec_for, read_onboard_units
from schemas.topics import HEARTBEAT, IMU, MOTOR_COMMAND
from services.common.bus import ZenohBus
from services.common.realtime import set_process_scheduler
from services.common.zenoh_config import ZenohSettings, build_config
from services.sim import free_tcp_port

CONDITIONS = ("default", "units")
RATES_HZ = (100, 200)
SERVICES = ("router", "driver", "controller")
HOG = [sys.executable, "-c", "while True: pass"]
EVENT_SPACING_S = 0.25  # lab.bench.latency: one pilot event every 10 slots of 25 ms
_POLICY = {os.SCHED_OTHER: "other", os.SCHED_FIFO: "fifo", os.SCHED_RR: "rr"}


@contextlib.contextmanager
def hogs(n: int) -> Iterator[list[int]]:
    """`n` busy-looping processes at default scheduling, killed on exit."""
    procs = [subprocess.Popen(HOG, stdin=subprocess.DEVNULL, start_new_session=True)
             for _ in range(n)]
    try:
        yield [p.pid for p in procs]
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(10)


@contextlib.contextmanager
def _scheduled(unit: UnitScheduling | None) -> Iterator[None]:
    """This process's threads at the unit's policy for the block (the measuring session is the
    motor commands' receiver: it runs like the driver would), restored after."""
    if unit is None or unit.policy != "fifo":
        yield
        return
    everywhere = os.sched_getaffinity(0)
    set_process_scheduler(os.SCHED_FIFO, unit.priority or 1, unit.cpus)
    try:
        yield
    finally:
        set_process_scheduler(os.SCHED_OTHER, 0, everywhere)


def _configs(tmp: Path, port: int) -> dict[str, str]:
    """The shipped onboard configs with this run's router port; the router connects to no
    ground station (the bench's session is the ground's side)."""
    deploy = REPO / "deploy"
    router = (deploy / "zenoh" / "vehicle-router.json5").read_text()
    onboard = (deploy / "zenoh" / "vehicle-onboard.json5").read_text()
    for text, what in ((router, "tls/192.168.4.1:7447"), (router, "127.0.0.1:7448"),
                       (onboard, "127.0.0.1:7448")):
        if what not in text:
            raise RuntimeError(f"the shipped onboard configs changed: no {what}")
    router = (router.replace('endpoints: ["tls/192.168.4.1:7447"]', "endpoints: []")
              .replace("127.0.0.1:7448", f"127.0.0.1:{port}"))
    (tmp / "vehicle-router.json5").write_text(router)
    (tmp / "vehicle-onboard.json5").write_text(onboard.replace("127.0.0.1:7448",
                                                              f"127.0.0.1:{port}"))
    return {"/etc/blimp/vehicle-router.json5": str(tmp / "vehicle-router.json5"),
            "/etc/blimp/vehicle-onboard.json5": str(tmp / "vehicle-onboard.json5"),
            "/etc/blimp/vehicle.toml": str(deploy / "vehicles" / "gt-mab.toml")}


def _applied(pid: int) -> dict[str, Any]:
    """What the kernel says a child got: policy, priority, CPUs."""
    try:
        return {"policy": _POLICY.get(os.sched_getscheduler(pid), "?"),
                "priority": os.sched_getparam(pid).sched_priority,
                "cpus": sorted(os.sched_getaffinity(pid))}
    except OSError as exc:
        return {"error": exc.strerror}


def run_topology(condition: str, rate_hz: int, seconds: float,
                 units: dict[str, UnitScheduling]) -> dict[str, Any]:
    """One measured run of the onboard topology under `condition`."""
    with_units = condition == "units"
    vehicle = f"rt{os.getpid() % 100000}{condition[0]}{rate_hz}"
    port = free_tcp_port()
    load0 = load_average()
    with tempfile.TemporaryDirectory(prefix="blimp-rt-") as tmp_name, Children() as children:
        replace = {"${BLIMP_VEHICLE_ID}": vehicle, **_configs(Path(tmp_name), port)}
        extra = {"driver": ("--backend", "sim", "--imu-rate", f"{rate_hz}",
                            "--set", "publish_truth=false"), "router": (), "controller": ()}
        pids: dict[str, int] = {}
        for name in SERVICES:
            unit = units[name]
            argv = bench_argv(unit, BLIMP, replace, extra[name], drop_realtime=not with_units)
            proc = children.start(name, argv, preexec_for(unit) if with_units else None)
            pids[name] = proc.pid
            if name == "router":
                wait_for_port(port)
        echo = children.start("echo", [sys.executable, "-m", "lab.bench.raw_echo",
                                       "--mode", "client", "--connect", f"tcp/127.0.0.1:{port}"],
                              preexec_for(units["controller"]) if with_units else None)
        pids["echo"] = echo.pid
        applied = {name: _applied(pid) for name, pid in pids.items()}
        watcher = _Watcher(vehicle)
        settings = ZenohSettings(mode="client", connect=(f"tcp/127.0.0.1:{port}",))
        with _scheduled(units["controller"] if with_units else None), \
                ZenohBus(build_config(settings), vehicle) as bus:
            # Only what is timed and the heartbeats: every decode in this process delays the
            # next arrival's time stamp (one GIL), and status would be one more per step.
            for key in (IMU.key(vehicle), MOTOR_COMMAND.key(vehicle), HEARTBEAT.wildcard(vehicle)):
                bus.session.declare_subscriber(key, watcher.on_sample)
            cpu0 = {n: read_proc(p) for n, p in pids.items()}
            t0 = time.monotonic()
            samples = max(4, round(seconds / EVENT_SPACING_S))
            latency = measure_events(bus, children, f"rt-{condition}-{rate_hz}hz", samples,
                                     vehicle=vehicle)
            t1 = time.monotonic()
            cpu1 = {n: read_proc(p) for n, p in pids.items()}
            children.check_alive()
        with watcher.lock:
            record = watcher.record
            imu_ns, motor_ns = list(record.imu_arrivals_ns), list(record.motor_arrivals_ns)
            beats = {k: dict(v) for k, v in record.heartbeats.items()}
    # The pilot events' window only (arming before it is left out).
    start_ns = round((t1 - samples * EVENT_SPACING_S) * 1e9)
    period = 1.0 / rate_hz
    cpu = {n: (cpu1[n].cpu_s - cpu0[n].cpu_s) / (t1 - t0)
           for n in pids if cpu0.get(n) is not None and cpu1.get(n) is not None}
    return {
        "condition": condition, "rate_hz": rate_hz, "vehicle": vehicle,
        "load_start": load0, "load_end": load_average(), "wall_s": t1 - t0,
        "applied": applied,
        "imu_deviation": deviation_stats_ms([t for t in imu_ns if t >= start_ns], period, skip=0),
        "control_deviation": deviation_stats_ms([t for t in motor_ns if t >= start_ns], period,
                                                skip=0),
        "latency": latency, "cpu_share_of_one_core": cpu,
        "realtime_counters": {s: {k: v for k, v in c.items() if k.startswith("rt.")}
                              for s, c in beats.items()},
    }


def bare_loop(unit: UnitScheduling | None, rate_hz: int, seconds: float) -> dict[str, float]:
    """The bare Python loop's period deviation with `unit`'s scheduling (None: default)."""
    out = subprocess.run([sys.executable, "-m", "lab.bench.bare_loop", "--rate",
                          str(rate_hz), "--seconds", str(seconds)], capture_output=True,
                         text=True, timeout=seconds + 60, cwd=REPO,
                         preexec_fn=preexec_for(unit) if unit is not None else None)
    if out.returncode != 0:
        raise RuntimeError(f"bare loop failed: {out.stderr.strip()[-300:]}")
    wakeups = json.loads(out.stdout)["wakeups_ns"]
    return deviation_stats_ms(wakeups, 1.0 / rate_hz, skip=0)


def parse_cyclictest(text: str) -> dict[str, float]:
    """cyclictest's histogram (`-h`) as p50/p99/max wake-up latency, ms."""
    counts: list[tuple[int, int]] = []
    for line in text.splitlines():
        m = re.fullmatch(r"(\d+)\s+(\d+)", line.strip())
        if m:
            counts.append((int(m.group(1)), int(m.group(2))))
    total = sum(c for _, c in counts)
    maximum = re.search(r"# Max Latencies:\s*(\d+)", text)
    if total == 0 or maximum is None:
        raise RuntimeError("cyclictest printed no histogram")

    def quantile(q: float) -> float:
        seen = 0
        for bucket_us, count in counts:
            seen += count
            if seen >= q * total:
                return bucket_us / 1e3
        return counts[-1][0] / 1e3

    overflows = re.search(r"# Histogram Overflows:\s*(\d+)", text)
    return {"n": total, "p50_ms": quantile(0.5), "p99_ms": quantile(0.99),
            "max_ms": int(maximum.group(1)) / 1e3,
            "overflows": int(overflows.group(1)) if overflows else 0}


def compiled_loop(unit: UnitScheduling | None, rate_hz: int, seconds: float
                  ) -> dict[str, float] | None:
    """cyclictest (a C loop on clock_nanosleep) with the unit's priority; None if absent."""
    exe = shutil.which("cyclictest")
    if exe is None:
        return None
    priority = unit.priority if unit is not None and unit.policy == "fifo" else 0
    argv = [exe, "-q", "-m", "-t", "1", "-D", f"{max(1, round(seconds))}",
            "-i", str(round(1e6 / rate_hz)), "-p", str(priority or 0), "-h", "5000"]
    out = subprocess.run(argv, capture_output=True, text=True, timeout=seconds + 60)
    if out.returncode != 0:
        raise RuntimeError(f"cyclictest failed: {out.stderr.strip()[-300:]}")
    return parse_cyclictest(out.stdout)


def run_rt(n_hogs: int, seconds: float) -> dict[str, Any]:
    """Every condition at every rate, interleaved, beside the same hogs."""
    units = read_onboard_units()
    out: dict[str, Any] = {
        "hogs": n_hogs, "seconds": seconds,
        "units": {n: u.describe() for n, u in units.items()},
        "unit_users": {n: u.user for n, u in units.items()},
        "unit_capabilities": {n: list(u.capabilities) for n, u in units.items()},
        "runs": {}, "bare_loop": {}, "compiled_loop": {}}
    reference_s = min(5.0, max(1.0, seconds / 2))
    with hogs(n_hogs) as hog_pids:
        out["hog_pids"] = hog_pids
        for rate in RATES_HZ:
            for condition in CONDITIONS:
                unit = units["controller"] if condition == "units" else None
                key = f"{condition}_{rate}hz"
                out["bare_loop"][key] = bare_loop(unit, rate, reference_s)
                out["compiled_loop"][key] = compiled_loop(unit, rate, reference_s)
                out["runs"][key] = run_topology(condition, rate, seconds, units)
    return out


def latency_ratio(run: dict[str, Any], stat: str) -> float:
    lat = run["latency"]
    return lat["ours"][f"{stat}_ms"] / lat["raw_echo"][f"{stat}_ms"]

