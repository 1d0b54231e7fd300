"""Telemetry throughput bench: synthetic high-rate traffic through the queue and logging path.

Payloads are encoded up front and injected as raw bytes, so the bench measures what the
telemetry process itself spends: decoding and queueing on the bus's delivery thread, and logging
on the worker. Over Zenoh (`transport="zenoh"`) a separate sender process
(lab.bench.telemetry_sender) publishes over loopback TCP, so it does not share this
interpreter with the pipeline it measures. Run `python -m lab.bench.telemetry` for a report.

Lag: for every IMU sample, the time from its `put` to the return of the Rerun log call that
recorded it (the data is then in the Rerun SDK's buffer; the SDK's flush, at most
`flush_interval_s` later, and the viewer's own rendering are not included).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import rerun as rr

from lab.bench.telemetry_sender import traffic as make_traffic
from schemas.topics import CONTROLLER_STATUS, IMU, MOTOR_COMMAND, SIM_TRUTH
from services.common.bus import ZenohBus
from services.common.memory_bus import MemoryBus
from services.common.zenoh_config import ZenohSettings, build_config
from services.sim import free_tcp_port
from services.telemetry.config import TelemetryConfig
from services.telemetry.service import TelemetryPipeline

_HIGH_RATE = {IMU.name, SIM_TRUTH.name, CONTROLLER_STATUS.name, MOTOR_COMMAND.name}


def _quantile(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def _sender(endpoint: str, duration_s: float, vehicles: Sequence[str], imu_rate_hz: float,
            status_rate_hz: float, with_truth: bool, realtime: bool) -> subprocess.Popen[str]:
    argv = [sys.executable, "-m", "lab.bench.telemetry_sender", "--connect", endpoint,
            "--duration", str(duration_s), "--vehicles", ",".join(vehicles),
            "--imu-rate", str(imu_rate_hz), "--status-rate", str(status_rate_hz)]
    argv += [] if with_truth else ["--no-truth"]
    argv += [] if realtime else ["--max"]
    return subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                            cwd=Path(__file__).resolve().parents[2])


def run_telemetry_bench(duration_s: float = 5.0, vehicles: Sequence[str] = ("blimp1", "blimp2"),
                        imu_rate_hz: float = 200.0, status_rate_hz: float = 200.0, *,
                        transport: str = "memory", with_truth: bool = True,
                        realtime: bool = True, queue_size: int = 20000,
                        save_path: Path | None = None) -> dict[str, Any]:
    """Feed `duration_s` of traffic and report drops and throughput.

    Per vehicle: IMU (plus sim truth when `with_truth`) at `imu_rate_hz`, controller status
    plus motor command at `status_rate_hz`, pilot at 50 Hz and four heartbeats at 1 Hz.
    `realtime=False` publishes as fast as possible, to find the sustainable ceiling.
    """
    if transport not in ("memory", "zenoh"):
        raise ValueError("transport: memory or zenoh")
    traffic = make_traffic(duration_s, vehicles, imu_rate_hz, status_rate_hz, with_truth)
    tmp = tempfile.TemporaryDirectory(prefix="telemetry-bench-")
    path = Path(save_path) if save_path else Path(tmp.name) / "bench.rrd"
    rec = rr.RecordingStream("blimp-bench")
    rec.set_sinks(rr.FileSink(str(path)))
    config = TelemetryConfig(vehicle_id="ground", queue_size=queue_size)
    sender: subprocess.Popen[str] | None = None
    if transport == "memory":
        hub: dict[str, list[Any]] = defaultdict(list)
        ground: Any = MemoryBus("ground", hub)
    else:
        endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
        ground = ZenohBus(build_config(ZenohSettings(listen=(endpoint,))), "ground")
        ground.__enter__()
    pipeline = TelemetryPipeline(rec, config, bus_stats=ground.stats)
    put_s: dict[tuple[str, int], float] = {}
    lags_s: list[float] = []
    log_one = pipeline.logger.log

    def timed_log(vid: str, topic: Any, message: Any, arrival: float) -> Any:
        result = log_one(vid, topic, message, arrival)
        if topic.name == IMU.name:
            sent = put_s.get((vid, message.header.seq))
            if sent is not None:
                lags_s.append(time.monotonic() - sent)
        return result

    pipeline.logger.log = timed_log  # type: ignore[method-assign]
    try:
        pipeline.subscribe(ground)
        pipeline.start()
        sender_report: dict[str, Any] = {}
        late = 0
        if transport == "zenoh":
            sender = _sender(endpoint, duration_s, vehicles, imu_rate_hz, status_rate_hz,
                             with_truth, realtime)
            assert sender.stdin is not None and sender.stdout is not None
            if sender.stdout.readline().strip() != "ready":
                raise RuntimeError("telemetry bench sender did not start")
            time.sleep(1.0)  # let the subscriptions reach the sender
            cpu0, wall0 = time.process_time(), time.monotonic()
            for stamp, _, _, imu_id in traffic:
                if imu_id is not None:  # its scheduled put time (the sender reports lateness)
                    put_s[imu_id] = wall0 + stamp
            sender.stdin.write(f"{wall0!r}\n")
            sender.stdin.flush()
            out, _ = sender.communicate(timeout=duration_s + 120.0)
            sender_report = json.loads(out.strip().splitlines()[-1])
            published_s = time.monotonic() - wall0
            deadline = time.monotonic() + 10.0
            while (sum(pipeline.received.values()) < len(traffic)
                   and time.monotonic() < deadline):
                time.sleep(0.01)
        else:
            cpu0, wall0 = time.process_time(), time.monotonic()
            for stamp, key, payload, imu_id in traffic:
                if realtime:
                    ahead = stamp - (time.monotonic() - wall0)
                    if ahead > 0.0005:
                        time.sleep(ahead)
                    elif ahead < -0.05:
                        late += 1
                if imu_id is not None:
                    put_s[imu_id] = time.monotonic()
                ground.put_raw(key, payload)
            published_s = time.monotonic() - wall0
        drained = pipeline.drain(timeout_s=60.0)
        drain_s = time.monotonic() - wall0 - published_s
        pipeline.stop()
        elapsed = time.monotonic() - wall0
        cpu = time.process_time() - cpu0
        rec.flush()
        rec.disconnect()
        logged = sum(pipeline.logged.values())
        dropped = sum(pipeline.dropped.values())
        received = sum(pipeline.received.values())
        high_rate = [(topic, vid) for (vid, topic) in pipeline.logged if topic in _HIGH_RATE]
        return {
            "transport": transport,
            "realtime": realtime,
            "vehicles": len(vehicles),
            "duration_s": duration_s,
            "offered_msgs": len(traffic),
            "offered_rate_hz": len(traffic) / duration_s,
            "received_msgs": received,
            "lost_in_transport": len(traffic) - received,
            "dropped_msgs": dropped,
            "logged_msgs": logged,
            "rejected_msgs": sum(c.rejected for c in ground.stats.topics.values()),
            "log_errors": pipeline.log_errors,
            "drained": drained,
            "publish_s": published_s,
            "drain_after_publish_s": drain_s,
            "elapsed_s": elapsed,
            "throughput_msgs_s": logged / elapsed if elapsed > 0 else 0.0,
            "cpu_s": cpu,
            "cpu_share_of_one_core": cpu / elapsed if elapsed > 0 else 0.0,
            "max_queue_depth": pipeline.max_queue_depth,
            "scalar_rows_sent": pipeline.logger.rows_logged,
            "late_publishes": late,
            "sender": sender_report,
            "high_rate_streams": len(high_rate),
            "rrd_bytes": path.stat().st_size if path.exists() else 0,
            "imu_lag_samples": len(lags_s),
            "imu_lag_p50_ms": 1e3 * _quantile(lags_s, 0.5),
            "imu_lag_p99_ms": 1e3 * _quantile(lags_s, 0.99),
            "imu_lag_max_ms": 1e3 * max(lags_s) if lags_s else float("nan"),
            "flush_interval_s": config.flush_interval_s,
        }
    finally:
        if sender is not None and sender.poll() is None:
            sender.kill()
            sender.wait(5)
        if transport == "zenoh":
            ground.__exit__(None, None, None)
        tmp.cleanup()


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--vehicles", type=int, default=2)
    parser.add_argument("--imu-rate", type=float, default=200.0)
    parser.add_argument("--status-rate", type=float, default=200.0)
    parser.add_argument("--transport", choices=("memory", "zenoh"), default="memory")
    parser.add_argument("--no-truth", action="store_true")
    parser.add_argument("--max", action="store_true", help="As fast as possible, not real time.")
    args = parser.parse_args(argv)
    result = run_telemetry_bench(
        args.duration, [f"blimp{i + 1}" for i in range(args.vehicles)], args.imu_rate,
        args.status_rate, transport=args.transport, with_truth=not args.no_truth,
        realtime=not args.max)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
