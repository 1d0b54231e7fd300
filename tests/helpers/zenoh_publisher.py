"""A separate process that publishes valid and malformed IMU payloads: `python -m ... PORT N`."""

from __future__ import annotations

import sys
import time

from schemas.common import Header
from schemas.imu import ImuSample
from schemas.topics import IMU
from services.common.bus import ZenohBus
from services.common.zenoh_config import ZenohSettings, build_config

BAD_PAYLOADS = (
    b"not json",
    b'{"header": {"source": "driver", "seq": 1, "stamp_s": 0.1}, "gyro_rad_s": [NaN, 0, 0], '
    b'"accel_m_s2": [0, 0, -9.81]}',
    b'{"header": {"source": "driver", "seq": -1, "stamp_s": 0.1}, "gyro_rad_s": [0, 0, 0], '
    b'"accel_m_s2": [0, 0, -9.81]}',
    b'{"header": {"source": "driver", "seq": 2, "stamp_s": 0.1}, "gyro_rad_s": [0, 0], '
    b'"accel_m_s2": [0, 0, -9.81]}',
)


def main() -> None:
    port, count = int(sys.argv[1]), int(sys.argv[2])
    config = build_config(ZenohSettings(connect=(f"tcp/127.0.0.1:{port}",)))
    with ZenohBus(config, "bench") as bus:
        # Publish once the receiver's subscription reached this session: zenoh's own matching
        # status, an event, with a deadline.
        probe = bus.session.declare_publisher(IMU.key("bench"))
        deadline = time.monotonic() + 30
        while not probe.matching_status.matching:
            if time.monotonic() > deadline:
                raise SystemExit("no subscriber of the IMU topic reachable within 30 s")
            time.sleep(0.01)
        probe.undeclare()
        pub = bus.publisher(IMU)
        for i in range(count):
            pub.put(ImuSample(header=Header(source="driver", seq=i, stamp_s=i * 0.01),
                              gyro_rad_s=(0.0, 0.0, 0.01 * i), accel_m_s2=(0.0, 0.0, -9.81)))
            if i % 5 == 0:
                bus.put_raw(IMU.key("bench"), BAD_PAYLOADS[(i // 5) % len(BAD_PAYLOADS)])
            time.sleep(0.002)  # paced: a flood is not what the receivers of this test test
    # Closing the session writes what its transmission queue still holds (zenoh drains it on
    # close), so nothing sent is lost by ending here.
    print("done", flush=True)


if __name__ == "__main__":
    main()
