"""The controller's and the driver's safety rules, specified on the in-memory bus with explicit
arrival times (no processes, no sleeps): who may command, IMU loss and its recovery, pilot gaps.

The same rules are exercised over real Zenoh processes in test_faults.py and test_hostile.py.
"""

from __future__ import annotations

import json
import threading
import time

import pytest

from schemas.common import FailsafeState, Header
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.params import ParamReply
from schemas.pilot import PilotCommand
from schemas.stop import StopAction, StopCommand
from schemas.topics import CONTROLLER_PARAMS, CONTROLLER_STATUS, MOTOR_COMMAND
from services.common.memory_bus import MemoryBus
from services.common.runtime import ServiceRuntime
from services.controller import service as controller_service
from services.controller.service import ControllerConfig, ControllerNode
from services.driver.service import MotorInbox
from tests.helpers.vehicle_state import in_failsafe

DRIVER_A = "a" * 16
DRIVER_B = "b" * 16
PILOT_A = "1" * 16
PILOT_B = "2" * 16


class Rig:
    """A ControllerNode on a MemoryBus, fed with explicit arrival times (host seconds)."""

    def __init__(self, **config: object) -> None:
        self.bus = MemoryBus("mem")
        self.motors: list[MotorCommand] = []
        self.statuses: list = []
        self.bus.subscribe(MOTOR_COMMAND, lambda m, _k: self.motors.append(m))
        self.bus.subscribe(CONTROLLER_STATUS, lambda m, _k: self.statuses.append(m))
        self.node = ControllerNode(ControllerConfig(vehicle_id="mem", **config), self.bus,
                                   ServiceRuntime(self.bus, "controller"))
        self.t = 1000.0  # host clock
        self.stamp = 0.0  # the driver's clock
        self.seq = {"imu": 0, "pilot": 0}

    def imu(self, *, session: str = DRIVER_A, stamp: float | None = None, source: str = "driver",
            gyro: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> None:
        self.seq["imu"] += 1
        s = self.stamp if stamp is None else stamp
        self.node.handle_imu(ImuSample(
            header=Header(source=source, session=session, seq=self.seq["imu"], stamp_s=s),
            gyro_rad_s=gyro, accel_m_s2=(0.0, 0.0, -9.81), attitude=(1.0, 0.0, 0.0, 0.0)), self.t)

    def pilot(self, *, surge: float = 0.0, arm: bool = False, session: str = PILOT_A,
              source: str = "pilot", seq: int | None = None, stamp: float | None = None,
              takeover: bool = False) -> None:
        if seq is None:
            self.seq["pilot"] += 1
            seq = self.seq["pilot"]
        self.node.handle_pilot(PilotCommand(
            header=Header(source=source, session=session, seq=seq,
                          stamp_s=self.t - 900.0 if stamp is None else stamp),
            surge_norm=surge, arm=arm, takeover=takeover), self.t)

    def tick(self, dt: float = 0.01, **pilot: object) -> None:
        """One 100 Hz period: the pilot's command, then the IMU sample."""
        self.t += dt
        self.stamp += dt
        self.pilot(**pilot)
        self.imu()

    def fly(self, seconds: float = 0.5, surge: float = 0.6) -> None:
        """Arm with centred sticks, then hold `surge`."""
        for _ in range(5):
            self.tick(arm=True)
        for _ in range(int(seconds / 0.01)):
            self.tick(surge=surge)
        assert self.motors[-1].armed
        assert self.flying or surge == 0.0, "armed and thrusting"

    @property
    def flying(self) -> bool:
        m = self.motors[-1]
        return m.armed and sum(m.throttle_norm) > 0.1

    @property
    def neutral(self) -> bool:
        m = self.motors[-1]  # disarmed, or armed in failsafe: every motor at zero either way
        return sum(map(abs, m.throttle_norm)) == 0.0

    @property
    def counters(self) -> dict[str, int]:
        return self.node.runtime.counters


# --- who may command ---------------------------------------------------------------------------

def test_a_second_pilot_is_counted_and_ignored_while_the_first_one_flies():
    rig = Rig()
    rig.fly()
    for _ in range(20):
        rig.t += 0.01
        rig.pilot(surge=0.0, session=PILOT_B, arm=True)  # centred, with arm: still not obeyed
        rig.tick(surge=0.6)
    assert rig.counters["pilot_foreign"] == 20
    assert rig.flying and rig.node.binding.followed == ("pilot", PILOT_A)


def test_taking_over_is_explicit_and_needs_centred_sticks(caplog):
    rig = Rig()
    rig.fly()
    rig.t += 0.01
    rig.pilot(surge=1.0, session=PILOT_B, takeover=True)
    assert rig.counters["pilot_takeover_refused"] == 1
    with caplog.at_level("WARNING", logger="controller"):
        rig.t += 0.01
        rig.pilot(surge=0.0, session=PILOT_B, takeover=True, seq=1)
    assert rig.counters["pilot_takeovers"] == 1
    assert any("takeover" in r.getMessage() for r in caplog.records)
    rig.tick(surge=0.3)  # now the first pilot is the foreign one
    assert rig.counters["pilot_foreign"] >= 1


def test_sources_not_in_the_table_never_fly():
    rig = Rig()
    for _ in range(5):
        rig.t += 0.01
        rig.stamp += 0.01
        rig.pilot(arm=True, source="intruder")
        rig.imu()
    for _ in range(20):
        rig.t += 0.01
        rig.stamp += 0.01
        rig.pilot(surge=1.0, source="intruder")
        rig.imu()
    assert rig.counters["pilot_not_allowed"] == 25
    assert all(not m.armed for m in rig.motors)


def test_replayed_backwards_and_delayed_commands_are_refused():
    rig = Rig()
    rig.fly(surge=0.0)
    last = rig.seq["pilot"]
    rig.t += 0.01
    rig.pilot(surge=1.0, seq=last)  # the same sequence number again
    rig.pilot(surge=1.0, seq=last - 10)  # an old one: a replay
    rig.pilot(surge=1.0, seq=last + 1, stamp=rig.t - 900.0 - 0.02)  # stamp went backwards
    rig.pilot(surge=1.0, seq=last + 2, stamp=rig.t - 900.0 - 0.6)  # held back 0.6 s
    assert (rig.counters["pilot_duplicate"], rig.counters["pilot_seq_backwards"],
            rig.counters["pilot_stale"]) == (1, 1, 2)
    rig.stamp += 0.01
    rig.imu()
    assert rig.motors[-1].armed and sum(rig.motors[-1].throttle_norm) < 0.05


def test_parameters_are_set_only_by_the_ground_identity_and_never_coerced():
    rig = Rig()
    handle = rig.node.handle_param_query

    def reply(body: dict) -> ParamReply:
        return ParamReply.model_validate_json(handle(json.dumps(body).encode()))

    assert not reply({"op": "set", "values": {"pilot_timeout_s": 5}}).ok
    assert not reply({"op": "set", "source": "pilot", "values": {"pilot_timeout_s": 5}}).ok
    refused = reply({"op": "set", "source": "ground", "values": {"pilot_timeout_s": "5"}})
    assert not refused.ok and "pilot_timeout_s" in refused.error
    assert not reply({"op": "set", "source": "ground",
                      "values": {"pid_in_stabilising_phase": "false"}}).ok
    ok = reply({"op": "set", "source": "ground", "values": {"pilot_timeout_s": 0.8}})
    assert ok.ok and ok.values["safety.pilot_timeout_s"] == 0.8
    assert (rig.counters["param_refused"], rig.counters["param_sets"]) == (4, 1)


@pytest.mark.timeout(30)
def test_the_parameter_queryable_of_the_running_service_answers_on_the_memory_bus():
    hub: dict = {}
    bus, ground = MemoryBus("mem", hub), MemoryBus("mem", hub)
    runtime = ServiceRuntime(bus, "controller")
    thread = threading.Thread(target=controller_service.run,
                              args=(ControllerConfig(vehicle_id="mem"), bus, runtime))
    thread.start()
    try:
        deadline = time.monotonic() + 10
        replies: list[bytes] = []
        while not replies and time.monotonic() < deadline:
            replies = ground.query(CONTROLLER_PARAMS.key("mem"), b'{"op": "get"}')
            time.sleep(0.01)
        assert ParamReply.model_validate_json(replies[0]).values["safety.pilot_timeout_s"] == 0.5
        body = b'{"op": "set", "source": "ground", "values": {"window_s": 0.05}}'
        [answer] = ground.query(CONTROLLER_PARAMS.key("mem"), body)
        assert not ParamReply.model_validate_json(answer).ok  # no room left for stabilising_s
    finally:
        runtime.stop.set()
        thread.join(10)
    assert not thread.is_alive()


def test_the_driver_obeys_only_the_controller_it_is_bound_to():
    inbox = MotorInbox(rebind_after_s=0.25)

    def cmd(source: str, session: str, seq: int, thrust: float) -> MotorCommand:
        return MotorCommand(header=Header(source=source, session=session, seq=seq, stamp_s=0.0),
                            armed=True, throttle_norm=(thrust, thrust, 0, 0, 0, 0))

    inbox.on_message(cmd("controller", "c" * 16, 5, 0.1), "")
    inbox.on_message(cmd("intruder", "d" * 16, 6, 1.0), "")
    inbox.on_message(cmd("controller", "d" * 16, 7, 1.0), "")  # a second controller
    inbox.on_message(cmd("controller", "c" * 16, 4, 1.0), "")  # going backwards
    assert inbox.command is not None and inbox.command.throttle_norm[0] == 0.1
    assert (inbox.counters["motor_not_allowed"], inbox.counters["motor_foreign"],
            inbox.counters["motor_seq_backwards"]) == (1, 1, 1)
    inbox.arrival_s -= 1.0  # the bound controller fell silent (restart): the next one binds,
    inbox.on_message(MotorCommand.neutral(Header(source="controller", session="d" * 16, seq=0,
                                                 stamp_s=0.0)), "")  # from its disarmed start
    inbox.on_message(cmd("controller", "d" * 16, 1, 0.2), "")
    assert inbox.command.throttle_norm[0] == 0.2 and inbox.counters["motor_rebinds"] == 1


# --- IMU loss ---------------------------------------------------------------------------------

def test_imu_loss_is_a_failsafe_reported_from_the_controllers_own_clock():
    rig = Rig()
    rig.fly()
    n_status = len(rig.statuses)
    for _ in range(40):  # 0.8 s without a sample; the pilot keeps the stick deflected
        rig.t += 0.02
        rig.pilot(surge=0.6)
        rig.node.check_imu_watchdog(rig.t)
    assert rig.neutral
    lost = rig.statuses[n_status:]
    assert len(lost) > 20 and lost[-1].failsafe is FailsafeState.IMU_LOST
    assert in_failsafe(lost[-1])
    assert rig.counters["imu_lost_events"] == 1
    # Samples return; the stick is still deflected: neutral holds.
    for _ in range(50):
        rig.tick(surge=0.6)
        assert rig.neutral
    rig.tick(surge=0.0)  # centred: the previous flight mode resumes
    assert rig.motors[-1].armed and rig.statuses[-1].failsafe is FailsafeState.OK


def test_a_gap_longer_than_the_timeout_is_a_loss_even_before_the_watchdog_ticks():
    rig = Rig()
    rig.fly()
    rig.t += 0.5  # no watchdog tick in between
    rig.stamp += 0.01
    rig.pilot(surge=0.6)
    rig.imu()
    assert rig.neutral and rig.counters["imu_lost_events"] == 1


def test_a_driver_restart_is_recognised_at_its_first_sample():
    rig = Rig()
    rig.fly()
    rig.t += 1.5  # the old driver died; the watchdog saw it
    rig.node.check_imu_watchdog(rig.t)
    rig.stamp = 0.0  # the new driver's clock starts again
    rig.imu(session=DRIVER_B)
    assert rig.counters["imu_new_sessions"] == 1
    assert rig.statuses[-1].header.stamp_s == 0.0, "stepped on the new sample at once"
    for _ in range(10):
        rig.t += 0.01
        rig.stamp += 0.01
        rig.pilot(surge=0.6)
        rig.imu(session=DRIVER_B)
        assert rig.neutral  # the rule: neutral until the sticks are centred
    rig.t += 0.01
    rig.stamp += 0.01
    rig.pilot(surge=0.0)
    rig.imu(session=DRIVER_B)
    assert rig.motors[-1].armed


def test_a_second_imu_source_cannot_displace_a_live_driver():
    rig = Rig()
    rig.fly()
    for _ in range(30):
        rig.t += 0.005
        rig.imu(session=DRIVER_B, stamp=rig.stamp, gyro=(0.0, 0.0, -0.44))  # a spoofer
        rig.imu(source="intruder", stamp=rig.stamp + 0.001)
        rig.tick(surge=0.6)
    assert rig.counters["imu_foreign"] == 60
    assert rig.flying and all(s.omega_z_rad_s == 0.0 for s in rig.statuses[-30:])


def test_one_sample_stamped_1e6_s_neither_freezes_nor_stops_the_flight():
    rig = Rig()
    rig.fly()
    rig.t += 0.005
    rig.imu(stamp=1e6)
    rig.imu(stamp=rig.stamp - 0.5)  # a late (or replayed) one
    assert (rig.counters["imu_stamp_ahead"], rig.counters["imu_stale"]) == (1, 1)
    rig.tick(surge=0.6)
    assert rig.flying and rig.statuses[-1].header.stamp_s == pytest.approx(rig.stamp)


def test_a_clock_that_really_moved_starts_a_new_time_base_after_the_loss():
    rig = Rig()
    rig.fly()
    for _ in range(20):  # every sample now 100 s ahead: none is valid, so the IMU is lost
        rig.t += 0.02
        rig.pilot(surge=0.6)
        rig.imu(stamp=rig.stamp + 100.0)
        rig.node.check_imu_watchdog(rig.t)
    assert rig.neutral and rig.counters["imu_lost_events"] == 1
    assert rig.counters["imu_discontinuities"] == 1, "re-based once the session was silent"
    rig.tick(surge=0.0)
    rig.stamp += 100.0  # (tick used the old base; the driver's clock is the new one)
    for _ in range(3):
        rig.t += 0.01
        rig.stamp += 0.01
        rig.pilot(surge=0.0)
        rig.imu()
    assert rig.motors[-1].armed and rig.statuses[-1].header.stamp_s == pytest.approx(rig.stamp)


def test_implausible_samples_are_counted_and_never_stepped():
    rig = Rig()
    rig.fly()
    steps = rig.counters["steps"]
    rig.t += 0.01
    rig.imu(stamp=rig.stamp + 0.005, gyro=(0.0, 0.0, 100.0))
    assert rig.counters["imu_implausible"] == 1 and rig.counters["steps"] == steps


# --- pilot loss ---------------------------------------------------------------------------------

def test_a_pilot_silence_longer_than_the_timeout_fails_safe_whatever_the_imu_did():
    """A router restart stalls the pilot and the IMU together; whichever comes back first, the
    vehicle is in FAILSAFE and stays neutral until the sticks are centred."""
    for imu_first in (True, False):
        rig = Rig()
        rig.fly()
        rig.t += 0.28  # both silent; the IMU just short of its own timeout
        rig.stamp += 0.01
        if imu_first:
            rig.imu()
        rig.t += 0.27  # the pilot's silence now exceeds 0.5 s
        rig.pilot(surge=0.6)
        rig.stamp += 0.01
        rig.imu()
        assert rig.neutral, f"imu_first={imu_first}"
        assert in_failsafe(rig.statuses[-1])
        for _ in range(20):
            rig.tick(surge=0.6)
            assert rig.neutral
        rig.tick(surge=0.0)
        assert rig.motors[-1].armed


def test_the_driver_never_binds_a_session_that_joins_with_thrust():
    inbox = MotorInbox(rebind_after_s=0.25)

    def cmd(session: str, seq: int, armed: bool) -> MotorCommand:
        return MotorCommand(header=Header(source="controller", session=session, seq=seq,
                                          stamp_s=0.0), armed=armed,
                            throttle_norm=(0.3, 0.3, 0, 0, 0, 0) if armed else (0,) * 6)

    inbox.on_message(cmd("c" * 16, 0, True), "")
    inbox.arrival_s -= 1.0  # the real controller stalls
    inbox.on_message(cmd("e" * 16, 7, True), "")  # someone waiting for that moment
    assert inbox.bound == ("controller", "c" * 16) and inbox.counters["motor_foreign"] == 1
    inbox.on_message(cmd("e" * 16, 0, False), "")  # a starting controller: disarmed first
    assert inbox.bound == ("controller", "e" * 16)


def test_a_session_that_joins_late_in_its_life_is_not_taken_for_a_restart():
    rig = Rig()
    rig.fly()
    rig.t += 1.0  # the driver stalls; the watchdog declares the IMU lost
    rig.node.check_imu_watchdog(rig.t)
    rig.seq["imu"] = 10_000
    rig.imu(session=DRIVER_B, gyro=(0.0, 0.0, -0.44))
    assert rig.counters["imu_foreign"] == 1 and rig.counters["imu_new_sessions"] == 0


def _stop(rig: Rig, source: str, action: StopAction = StopAction.DISARM) -> None:
    rig.node.handle_stop(StopCommand(
        header=Header(source=source, session="3" * 16, seq=0, stamp_s=0.0), action=action,
        reason="test stop"), rig.t)


def test_a_stop_is_honoured_at_its_arrival_whoever_holds_the_vehicle():
    rig = Rig()
    rig.fly()  # pilot A holds the vehicle
    n = len(rig.motors)
    _stop(rig, "mavlink")  # another station, with no IMU sample in between
    assert len(rig.motors) == n + 1 and rig.neutral and not rig.motors[-1].armed
    status = rig.statuses[-1]
    assert not status.armed and status.stop and "disarm by mavlink" in status.stop
    assert rig.counters["stops"] == 1
    for _ in range(30):  # pilot A flies on: the vehicle stays disarmed
        rig.tick(surge=0.6)
        assert rig.neutral and not rig.motors[-1].armed


def test_a_stop_from_a_source_not_allowed_is_counted_and_ignored():
    rig = Rig()
    rig.fly()
    _stop(rig, "telemetry")
    assert rig.flying and rig.counters["stop_not_allowed"] == 1 and rig.counters["stops"] == 0


def test_a_terminate_refuses_every_arm_until_a_restart():
    rig = Rig()
    rig.fly()
    _stop(rig, "stop", StopAction.TERMINATE)
    for _ in range(5):
        rig.tick()
    for _ in range(20):
        rig.tick(arm=True)
        assert not rig.motors[-1].armed
    assert "terminate by stop" in (rig.statuses[-1].stop or "")
