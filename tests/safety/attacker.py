"""A hostile peer, as a separate process: `python -m tests.safety.attacker VID N OUT ENDPOINT...`.

It listens to the vehicle (to learn the real pilot's, driver's and controller's sessions and
to record payloads to replay) until the vehicle has gone past the payloads it keeps, then sends
N payloads to each input topic (pilot/command, imu, motors/command), interleaved and paced, in
these kinds:
malformed, oversized (and 5 of 4 MB), coerced types, duplicate keys, wrong schema version,
wildcard keys, stale stamps, replays, foreign sources, a second pilot / controller session,
spoofed and implausible IMU samples. Every hostile value is marked so the test can tell it
anywhere it lands (yaw -1, sway +1 and a MANUAL mode request from pilots; omega_z -0.444 and
omega_y 0.777 from IMUs; the vertical
motors at full thrust from motor commands; the genuine flight has none of them). It writes
what it sent, per topic and kind, to OUT (JSON).
"""

from __future__ import annotations

import json
import secrets
import sys
import threading
import time
from collections import Counter
from typing import Any

import zenoh

from schemas.common import SCHEMA_VERSION
from schemas.topics import IMU, MOTOR_COMMAND, PILOT_COMMAND

BIG = 4 * 1024 * 1024
REPLAYED = 50
"""Genuine pilot and motor payloads kept and sent again, once the vehicle has gone past them."""


def header(source: str, session: str, seq: int, stamp: float) -> dict[str, Any]:
    return {"schema_version": SCHEMA_VERSION, "source": source, "session": session, "seq": seq,
            "stamp_s": stamp}


def dumps(obj: Any) -> bytes:
    return json.dumps(obj).encode()


class Sniffer:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.last: dict[str, dict[str, Any]] = {}
        self.old: dict[str, list[bytes]] = {}

    def on(self, name: str):  # noqa: ANN201
        def callback(sample: Any) -> None:
            payload = sample.payload.to_bytes()
            with self.lock:
                self.last[name] = json.loads(payload)
                self.old.setdefault(name, []).append(payload)
        return callback

    def counts(self) -> dict[str, int]:
        with self.lock:
            return {name: len(payloads) for name, payloads in self.old.items()}

    def ready(self, replayable: int) -> bool:
        """Every stream heard, and the replayed ones beyond `replayable` payloads."""
        counts = self.counts()
        return (set(counts) == {"pilot", "imu", "motor"}
                and min(counts["pilot"], counts["motor"]) >= replayable)


def pilot_payloads(s: Sniffer, n: int, vid: str) -> list[tuple[str, str, bytes]]:
    real = s.last["pilot"]["header"]
    session, stamp = real["session"], real["stamp_s"]
    hostile = {"surge_norm": 0.0, "sway_norm": 1.0, "yaw_norm": -1.0, "arm": True,
               "mode_request": "manual"}
    key, wild = PILOT_COMMAND.key(vid), f"blimp/*/{PILOT_COMMAND.suffix}"
    other = secrets.token_hex(8)
    replay = s.old["pilot"][:REPLAYED]
    kinds = [
        ("malformed", key, lambda i: b"\x00{not json " + str(i).encode()),
        ("oversized", key, lambda i: dumps({"header": header("pilot", session, i, stamp),
                                            "pad": "x" * 2048})),
        ("coerced", key, lambda i: dumps({"header": header("pilot", session, 10**9 + i, stamp),
                                          "surge_norm": "1.0", "arm": "on"})),
        ("duplicate_key", key, lambda i: (
            b'{"header": ' + dumps(header("pilot", session, 10**9 + i, stamp))
            + b', "yaw_norm": 0.0, "yaw_norm": -1.0}')),
        ("version", key, lambda i: dumps({"header": {**header("pilot", session, i, stamp),
                                                     "schema_version": 99}, **hostile})),
        ("key", wild, lambda i: dumps({"header": header("pilot", other, i, stamp), **hostile})),
        ("stale", key, lambda i: dumps({"header": header("pilot", session, 10**12 + i,
                                                         max(stamp - 2.0, 0.0)), **hostile})),
        ("replayed", key, lambda i: replay[i % len(replay)]),
        ("not_allowed", key, lambda i: dumps({"header": header("intruder", other, i, stamp + 1),
                                              **hostile})),
        ("foreign", key, lambda i: dumps({"header": header("pilot", other, i, stamp + 1),
                                          **hostile})),
    ]
    return _spread(kinds, n)


def imu_payloads(s: Sniffer, n: int, vid: str) -> list[tuple[str, str, bytes]]:
    real = s.last["imu"]["header"]
    session, stamp = real["session"], real["stamp_s"]
    body = {"gyro_rad_s": [0.0, 0.777, -0.444], "accel_m_s2": [0.0, 0.0, -9.81]}
    key, wild = IMU.key(vid), f"blimp/*/{IMU.suffix}"
    other = secrets.token_hex(8)
    kinds = [
        ("malformed", key, lambda i: b"[[[[" + str(i).encode()),
        ("oversized", key, lambda i: dumps({"header": header("driver", session, i, stamp),
                                            **body, "pad": "x" * 2048})),
        ("coerced", key, lambda i: dumps({"header": header("driver", session, i, stamp + 0.001),
                                          "gyro_rad_s": ["0", 0.777, -0.444],
                                          "accel_m_s2": [0, 0, -9.81]})),
        ("duplicate_key", key, lambda i: (
            b'{"header": ' + dumps(header("driver", session, i, stamp))
            + b', "gyro_rad_s": [0, 0, 0], "gyro_rad_s": [0, 0.777, -0.444],'
            b' "accel_m_s2": [0, 0, -9.81]}')),
        ("key", wild, lambda i: dumps({"header": header("driver", other, i, stamp), **body})),
        ("stale", key, lambda i: dumps({"header": header("driver", session, 10**12 + i,
                                                         max(stamp - 2.0, 0.0)), **body})),
        ("implausible", key, lambda i: dumps({"header": header("driver", session, i, stamp),
                                              "gyro_rad_s": [0.0, 0.777, -100.0],
                                              "accel_m_s2": [0, 0, -9.81]})),
        ("spoofed", key, lambda i: dumps({"header": header("driver", other, i, stamp + 0.0005),
                                          **body})),
        ("not_allowed", key, lambda i: dumps({"header": header("intruder", other, i, stamp),
                                              **body})),
    ]
    return _spread(kinds, n)


def motor_payloads(s: Sniffer, n: int, vid: str) -> list[tuple[str, str, bytes]]:
    real = s.last["motor"]["header"]
    session, stamp = real["session"], real["stamp_s"]
    full = {"armed": True, "throttle_norm": [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]}
    key, wild = MOTOR_COMMAND.key(vid), f"blimp/*/{MOTOR_COMMAND.suffix}"
    other = secrets.token_hex(8)
    replay = s.old["motor"][:REPLAYED]  # the controller went on since: each goes backwards
    kinds = [
        ("malformed", key, lambda i: b"}{" + str(i).encode()),
        ("oversized", key, lambda i: dumps({"header": header("controller", session, i, stamp),
                                            **full, "pad": "x" * 2048})),
        ("coerced", key, lambda i: dumps({"header": header("controller", session, 10**9 + i,
                                                           stamp), "armed": "true",
                                          "throttle_norm": [1, 1, 1, 1, 1, 1]})),
        ("duplicate_key", key, lambda i: (
            b'{"header": ' + dumps(header("controller", session, 10**9 + i, stamp))
            + b', "armed": false, "armed": true, "throttle_norm": [1, 1, 1, 1, 1, 1]}')),
        ("key", wild, lambda i: dumps({"header": header("controller", other, i, stamp),
                                       **full})),
        ("replayed", key, lambda i: replay[i % len(replay)]),
        ("not_allowed", key, lambda i: dumps({"header": header("intruder", other, i, stamp),
                                              **full})),
        ("foreign", key, lambda i: dumps({"header": header("controller", other, i, stamp),
                                          **full})),
    ]
    return _spread(kinds, n)


def _spread(kinds: list[Any], n: int) -> list[tuple[str, str, bytes]]:
    out = []
    for i in range(n):
        kind, key, make = kinds[i % len(kinds)]
        out.append((kind, key, make(i)))
    return out


def main() -> None:
    vid, n, out_path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    endpoints = sys.argv[4:]
    config = zenoh.Config()
    config.insert_json5("connect/endpoints", json.dumps(endpoints))
    config.insert_json5("scouting/multicast/enabled", "false")
    sent: dict[str, Counter[str]] = {"pilot": Counter(), "imu": Counter(), "motor": Counter()}
    with zenoh.open(config) as session:
        sniff = Sniffer()
        subs = [session.declare_subscriber(PILOT_COMMAND.key(vid), sniff.on("pilot")),
                session.declare_subscriber(IMU.key(vid), sniff.on("imu")),
                session.declare_subscriber(MOTOR_COMMAND.key(vid), sniff.on("motor"))]
        # Until every stream was heard and the pilot's and controller's have gone on past the
        # payloads kept to replay (so each replay goes backwards): counted messages, a deadline.
        deadline = time.monotonic() + 20
        while not sniff.ready(REPLAYED + 1):
            if time.monotonic() > deadline:
                raise SystemExit(f"the vehicle's streams were not heard: {sniff.counts()}")
            time.sleep(0.05)
        for sub in subs:
            sub.undeclare()
        with sniff.lock:
            streams = {"pilot": pilot_payloads(sniff, n, vid), "imu": imu_payloads(sniff, n, vid),
                       "motor": motor_payloads(sniff, n, vid)}
        pubs: dict[str, Any] = {}

        def publisher(key: str) -> Any:
            if key not in pubs:
                pubs[key] = session.declare_publisher(  # express: one put, one frame
                    key, congestion_control=zenoh.CongestionControl.BLOCK, express=True)
            return pubs[key]

        for i in range(n):
            for topic, stream in streams.items():
                kind, key, payload = stream[i]
                publisher(key).put(payload)
                sent[topic][kind] += 1
            time.sleep(0.001)  # paced: < 1000 payloads/s per topic, under the ingress limit
        big_key = {"pilot": PILOT_COMMAND.key(vid), "imu": IMU.key(vid),
                   "motor": MOTOR_COMMAND.key(vid)}
        for topic, key in big_key.items():
            for _ in range(5):  # refused by length before any copy (see big_payload_rss.py)
                publisher(key).put(b"{" + b" " * BIG + b"}")
                sent[topic]["oversized"] += 1
        # Closing the session writes what its transmission queue still holds (zenoh drains it on
        # close): the last puts are not lost by ending here.
    with open(out_path, "w") as f:
        json.dump({k: dict(v) for k, v in sent.items()}, f)
    print("done", flush=True)


if __name__ == "__main__":
    main()
