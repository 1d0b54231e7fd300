"""Service shells on the in-memory bus: safety behaviour with no processes involved."""

from __future__ import annotations

from schemas.common import Header
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.pilot import PilotCommand
from schemas.topics import IMU, MOTOR_COMMAND, PILOT_COMMAND
from services.common.memory_bus import MemoryBus
from services.common.runtime import DeadlineLoop, ServiceRuntime
from services.controller.service import ControllerConfig, ControllerNode


def _node() -> tuple[ControllerNode, MemoryBus, list[MotorCommand]]:
    bus = MemoryBus("mem")
    motors: list[MotorCommand] = []
    bus.subscribe(MOTOR_COMMAND, lambda m, _k: motors.append(m))
    node = ControllerNode(
        ControllerConfig(vehicle_id="mem"), bus, ServiceRuntime(bus, "controller")
    )
    bus.subscribe(PILOT_COMMAND, node.on_pilot)
    bus.subscribe(IMU, node.on_imu)
    return node, bus, motors


def _imu(k: int) -> ImuSample:
    return ImuSample(
        header=Header(source="driver", seq=k, stamp_s=k * 0.01),
        gyro_rad_s=(0.0, 0.0, 0.0),
        accel_m_s2=(0.0, 0.0, -9.81),
        attitude=(1.0, 0.0, 0.0, 0.0),
    )


def test_no_motor_turns_before_arming_and_bad_pilot_payloads_never_reach_motors():
    node, bus, motors = _node()
    imu_pub, pilot_pub = bus.publisher(IMU), bus.publisher(PILOT_COMMAND)
    for k in range(5):
        pilot_pub.put(
            PilotCommand(header=Header(source="pilot", seq=k, stamp_s=k * 0.01), surge_norm=1.0)
        )
        imu_pub.put(_imu(k))
    assert motors and all(not m.armed and sum(m.throttle_norm) == 0 for m in motors)
    bus.put_raw(
        PILOT_COMMAND.key("mem"),
        b'{"header": {"source": "pilot", "seq": 9, "stamp_s": 1}, "surge_norm": 7.0, "arm": true}',
    )
    imu_pub.put(_imu(6))
    assert not motors[-1].armed
    assert bus.stats.topics["pilot_command"].rejected == 1


def test_repeated_imu_stamp_is_answered_again_without_a_new_step():
    node, bus, motors = _node()
    imu_pub = bus.publisher(IMU)
    imu_pub.put(_imu(1))
    steps = node.runtime.counters["steps"]
    imu_pub.put(_imu(1))
    assert node.runtime.counters["steps"] == steps
    assert node.runtime.counters["repeated_samples"] == 1
    assert motors[-1] == motors[-2]


def test_imu_watchdog_neutralises_armed_motors():
    node, bus, motors = _node()
    imu_pub, pilot_pub = bus.publisher(IMU), bus.publisher(PILOT_COMMAND)
    for k in range(150):
        arm = k < 100
        pilot_pub.put(
            PilotCommand(
                header=Header(source="pilot", seq=k, stamp_s=k * 0.01),
                surge_norm=0.0 if arm else 0.5,
                arm=arm,
            )
        )
        imu_pub.put(_imu(k))
    assert motors[-1].armed, "armed and flying before the IMU stops"
    node.check_imu_watchdog(node.imu_arrival_s + 1.0)
    # Failsafe: still armed (reported as it is), every motor at zero.
    assert sum(motors[-1].throttle_norm) == 0.0
    assert node.last_status is not None and node.last_status.failsafe.value == "imu_lost"


def test_deadline_loop_counts_overruns_without_bursting():
    now = [0.0]
    loop = DeadlineLoop(0.01, clock=lambda: now[0], sleep=lambda d: now.__setitem__(0, now[0] + d))
    loop.wait()
    now[0] += 0.035  # a stall of 3.5 periods
    loop.wait()
    assert loop.overruns == 1
    before = now[0]
    loop.wait()
    assert now[0] > before  # the next deadline is in the future: no burst of catch-up steps
