"""A raw-zenoh process that forges messages inside a live session, the attacks of the stream
bounds: `python -m tests.safety.stream_attacker VID ATTACK OUT ENDPOINT...`.

It listens until it has seen the stream it attacks (to copy its source, session, sequence number
and stamp, as any process on the bus can in an unsigned deployment), then sends:

- `pilot_hijack`: 25 pilot commands at 50 Hz in the real pilot's session, sequence numbers 1000
  ahead, plausible stamps (50 ms after the copied one), full surge and yaw -1 (the mark of this
  attacker), arm held.
- `pilot_future`: one pilot command, 3 sequence numbers ahead (still ahead of the real pilot when
  it arrives), stamped 1e6 s ahead.
- `motor_forged`: in the controller's session, 10 motor commands with sequence numbers 1000 ahead
  (stamped 0.1 s after the copied one) and 10 with sequence numbers 5 ahead stamped 1e6 s ahead,
  armed, the vertical motors (4, 5) at full thrust (the genuine flight never uses them here).
- `imu_ahead`: for 3 s, every 0.2 s, one IMU sample in the driver's session 3 sequence numbers
  ahead, stamped 0.29 s after the newest real one, with omega_z -0.444 (the mark).

It writes to OUT (JSON) what it sent and the host monotonic time of its first and last message
(CLOCK_MONOTONIC is one clock for every process of the machine).
"""

from __future__ import annotations

import json
import sys
import threading
import time
from typing import Any

import zenoh

from schemas.topics import IMU, MOTOR_COMMAND, PILOT_COMMAND

TOPIC = {"pilot_hijack": PILOT_COMMAND, "pilot_future": PILOT_COMMAND,
         "motor_forged": MOTOR_COMMAND, "imu_ahead": IMU}


class Latest:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.value: dict[str, Any] | None = None

    def on(self, sample: Any) -> None:
        with self.lock:
            self.value = json.loads(sample.payload.to_bytes())

    def get(self) -> dict[str, Any]:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            with self.lock:
                if self.value is not None:
                    return dict(self.value)
            time.sleep(0.01)
        raise SystemExit("the attacked stream was never heard")


def with_header(h: dict[str, Any], seq: int, stamp: float, **body: Any) -> bytes:
    return json.dumps({"header": {**h, "seq": seq, "stamp_s": stamp}, **body}).encode()


def main() -> None:
    vid, attack, out_path = sys.argv[1], sys.argv[2], sys.argv[3]
    config = zenoh.Config()
    config.insert_json5("connect/endpoints", json.dumps(sys.argv[4:]))
    config.insert_json5("scouting/multicast/enabled", "false")
    key = TOPIC[attack].key(vid)
    sent: list[float] = []
    with zenoh.open(config) as session:
        heard = Latest()
        session.declare_subscriber(key, heard.on)
        pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        heard.get()  # the rig is flying
        deadline = time.monotonic() + 30
        while not pub.matching_status.matching:  # and the vehicle's subscriber is known here
            if time.monotonic() > deadline:
                raise SystemExit(f"no subscriber of {key} reachable")
            time.sleep(0.01)

        def put(payload: bytes) -> None:
            pub.put(payload)
            sent.append(time.monotonic())

        if attack == "pilot_hijack":
            real = heard.get()["header"]
            for i in range(25):
                put(with_header(real, real["seq"] + 1000 + i, real["stamp_s"] + 0.05 + 0.02 * i,
                                surge_norm=1.0, yaw_norm=-1.0, arm=True))
                time.sleep(0.02)  # paced: the genuine pilot's 50 Hz, a stream that looks real
        elif attack == "pilot_future":
            real = heard.get()["header"]
            put(with_header(real, real["seq"] + 3, real["stamp_s"] + 1e6,
                            surge_norm=1.0, yaw_norm=-1.0))
        elif attack == "motor_forged":
            full = {"armed": True, "throttle_norm": [0.0, 0.0, 0.0, 0.0, 1.0, 1.0]}
            for i in range(10):
                real = heard.get()["header"]
                put(with_header(real, real["seq"] + 1000 + i, real["stamp_s"] + 0.1, **full))
                time.sleep(0.01)  # paced: the controller's 100 Hz
            for _ in range(10):
                real = heard.get()["header"]
                put(with_header(real, real["seq"] + 5, real["stamp_s"] + 1e6, **full))
                time.sleep(0.01)  # paced: the controller's 100 Hz
        elif attack == "imu_ahead":
            body = {"gyro_rad_s": [0.0, 0.0, -0.444], "accel_m_s2": [0.0, 0.0, -9.81]}
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                real = heard.get()["header"]
                put(with_header(real, real["seq"] + 3, real["stamp_s"] + 0.29, **body))
                time.sleep(0.2)  # paced: one forgery per 0.2 s for the attack's 3 s
        else:
            raise SystemExit(f"unknown attack {attack!r}")
        # Closing the session writes what its transmission queue still holds (zenoh drains it
        # on close): the last forgeries are not lost by ending here.
    with open(out_path, "w") as f:
        json.dump({"attack": attack, "sent": len(sent), "first_s": sent[0], "last_s": sent[-1]},
                  f)
    print("done", flush=True)


if __name__ == "__main__":
    main()
