"""The stream bounds in the controller and the driver, on the in-memory bus with explicit arrival
times: a forgery beyond them is refused by kind and the real stream flies on at its next message
(the same attacks over real processes: test_stream_attacks.py)."""

from __future__ import annotations

from schemas.common import FailsafeState, Header
from schemas.motors import MotorCommand
from services.driver.service import MotorInbox
from tests.safety.test_shell_rules import PILOT_A, Rig


def test_a_forged_higher_sequence_number_neither_flies_nor_locks_the_pilot_out():
    rig = Rig()
    rig.fly()
    last = rig.seq["pilot"]
    rig.pilot(surge=1.0, seq=last + 1000)  # in the bound session, full throttle
    assert rig.counters["pilot_seq_jump"] == 1
    for _ in range(30):
        rig.tick(surge=0.3)  # the real pilot's next commands (seq last + 1, ...)
    assert rig.counters["pilot_seq_backwards"] == 0 and rig.counters["pilot_stale"] == 0
    assert rig.flying and rig.statuses[-1].command_surge_norm == 0.3
    assert rig.node.binding.followed == ("pilot", PILOT_A)


def test_one_command_stamped_1e6_s_ahead_is_refused_and_the_pilot_followed():
    rig = Rig()
    rig.fly()
    rig.pilot(surge=1.0, seq=rig.seq["pilot"] + 1, stamp=1e6)
    assert rig.counters["pilot_stamp_ahead"] == 1
    for _ in range(10):
        rig.tick(surge=0.3)
    assert rig.counters["pilot_stale"] == 0 and rig.flying


def test_a_pilot_left_behind_by_accepted_forgeries_is_followed_again_before_the_failsafe():
    rig = Rig()
    rig.fly()
    # An unsigned forger within the bounds: its sequence numbers 16 ahead of the last accepted.
    forged = rig.seq["pilot"]
    for _ in range(10):
        rig.t += 0.01
        forged += 16
        rig.pilot(surge=0.0, seq=forged)
    for _ in range(60):  # it stops; the real pilot's sequence numbers are far behind now
        rig.tick(surge=0.3)
    assert rig.counters["pilot_resyncs"] == 1
    assert rig.flying and rig.statuses[-1].failsafe is FailsafeState.OK


def test_the_driver_refuses_a_motor_command_stamped_after_its_own_newest_sample():
    inbox = MotorInbox(rebind_after_s=0.25)

    def cmd(seq: int, stamp: float, thrust: float) -> MotorCommand:
        return MotorCommand(header=Header(source="controller", session="c" * 16, seq=seq,
                                          stamp_s=stamp), armed=True,
                            throttle_norm=(thrust, thrust, 0, 0, 0, 0))

    inbox.own_stamp_s = 1.00
    inbox.on_message(cmd(1, 1.00, 0.1), "")
    inbox.on_message(cmd(2, 1e6, 1.0), "")  # an answer to a sample never sent
    inbox.on_message(cmd(1000, 1.00, 1.0), "")  # a jump no controller makes in no time
    inbox.on_message(cmd(2, 1.00, 0.5), "")  # the real controller's next command
    assert (inbox.counters["motor_stamp_ahead"], inbox.counters["motor_seq_jump"]) == (1, 1)
    assert inbox.command is not None and inbox.command.throttle_norm[0] == 0.5, \
        "the real controller's next command is obeyed"
    inbox.on_message(cmd(2, 1.00, 0.9), "")  # the same seq, other content: not a re-send
    assert inbox.counters["motor_duplicate"] == 1 and inbox.command.throttle_norm[0] == 0.5
