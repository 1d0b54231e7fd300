"""Measure how long `blimp telemetry` takes to exit on SIGTERM while peers flood it.

`python -m services.telemetry.flood` starts telemetry (recording to a temporary file), waits for
its heartbeat, then puts IMU samples under 3,000 invented vehicle ids (and a wildcard key every
tenth put) as fast as one Python session can for `--flood-s`, sends SIGTERM midway and prints
the time from SIGTERM to exit. A speed figure for the closing note, not a test.
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from schemas.common import Header
from schemas.imu import ImuSample
from schemas.topics import HEARTBEAT, IMU
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config
from services.sim import free_tcp_port


def measure(flood_s: float = 15.0, ids: int = 3000) -> tuple[int, int, float]:
    """(puts, exit code, seconds from SIGTERM to exit)."""
    port = free_tcp_port()
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.cli", "telemetry", "--listen",
             f"tcp/127.0.0.1:{port}", "--save", str(Path(tmp) / "flood.rrd"), "--no-spawn"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        payload = ImuSample(header=Header(source="driver", seq=1, stamp_s=0.01),
                            gyro_rad_s=(0, 0, 0), accel_m_s2=(0, 0, -9.81)).model_dump_json()
        config = build_config(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",)))
        with ZenohBus(config, "flood") as session:
            up = threading.Event()
            session.subscribe(HEARTBEAT, lambda _m, _k: up.set(), vehicle_id="blimp1",
                              service="telemetry")
            if not up.wait(60):
                proc.kill()
                raise RuntimeError("telemetry sent no heartbeat in 60 s")
            time.sleep(0.5)
            end = time.monotonic() + flood_s
            n, sent_term = 0, None
            while proc.poll() is None and time.monotonic() < end + 10:
                session.put_raw(IMU.key(f"v{n % ids}"), payload.encode())
                n += 1
                if n % 10 == 0:
                    session.put_raw(IMU.key("*"), payload.encode())  # a wildcard put
                if sent_term is None and time.monotonic() > end - flood_s / 2:
                    proc.send_signal(signal.SIGTERM)
                    sent_term = time.monotonic()
            proc.wait(30)
            assert sent_term is not None
            return n, proc.returncode, time.monotonic() - sent_term


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--flood-s", type=float, default=15.0)
    parser.add_argument("--runs", type=int, default=3)
    args = parser.parse_args()
    for _ in range(args.runs):
        n, code, exit_s = measure(args.flood_s)
        print(f"flooded {n} puts; exit code {code}; {exit_s:.2f} s from SIGTERM to exit")


if __name__ == "__main__":
    main()
