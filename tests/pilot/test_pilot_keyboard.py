"""Keyboard pilot: the pure key state machine, the byte decoder, and the tty source on a pty."""

from __future__ import annotations

import os
import pty
import termios
from collections.abc import Iterator

import pytest

from schemas.common import Mode
from services.pilot.inputs import Sticks
from services.pilot.keyboard import (
    STOP_KEY,
    KeyboardConfig,
    KeyboardPilot,
    KeyboardSource,
    KeyboardUnavailableError,
    KeyDecoder,
)

CFG = KeyboardConfig(latching=False, level_norm=0.5, first_hold_s=0.7, repeat_hold_s=0.15,
                     button_hold_s=0.3)
"""The hold mode (the older behaviour, still available); the latching default is tested below."""


@pytest.fixture
def pilot() -> KeyboardPilot:
    return KeyboardPilot(CFG)


class TestLatching:
    """The default: a press steps the stick and it stays there until stepped back or centred."""

    def test_presses_step_and_latch(self) -> None:
        pilot = KeyboardPilot()
        pilot.press(0.0, "w")
        pilot.press(0.1, "w")
        assert pilot.sample(60.0).surge_norm == 0.5  # no release needed: it latched
        pilot.press(61.0, "s")
        assert pilot.sample(61.0).surge_norm == 0.25

    def test_steps_saturate_and_shift_is_full(self) -> None:
        pilot = KeyboardPilot()
        for k in range(9):
            pilot.press(k * 0.1, "d")
        assert pilot.sample(1.0).yaw_norm == 1.0
        pilot.press(2.0, "A")
        assert pilot.sample(2.0).yaw_norm == -1.0

    def test_space_centres_every_stick(self) -> None:
        pilot = KeyboardPilot()
        for key in ("w", "d", "e", "r"):
            pilot.press(0.0, key)
        pilot.press(1.0, "space")
        assert pilot.sample(1.0) == Sticks()


class TestStateMachine:
    @pytest.mark.parametrize(
        ("key", "field", "value"),
        [
            ("w", "surge_norm", 0.5), ("s", "surge_norm", -0.5), ("up", "surge_norm", 0.5),
            ("d", "yaw_norm", 0.5), ("a", "yaw_norm", -0.5), ("left", "yaw_norm", -0.5),
            ("e", "sway_norm", 0.5), ("q", "sway_norm", -0.5),
            ("r", "heave_norm", 0.5), ("f", "heave_norm", -0.5),
            ("W", "surge_norm", 1.0), ("A", "yaw_norm", -1.0),
        ],
    )  # fmt: skip
    def test_axis_keys(self, pilot: KeyboardPilot, key: str, field: str, value: float) -> None:
        pilot.press(10.0, key)
        assert getattr(pilot.sample(10.0), field) == value

    def test_single_press_holds_then_decays(self, pilot: KeyboardPilot) -> None:
        pilot.press(1.0, "w")
        assert pilot.sample(1.69).surge_norm == 0.5
        assert pilot.sample(1.70).surge_norm == 0.0

    def test_autorepeat_keeps_the_key_down_then_releases_quickly(
        self, pilot: KeyboardPilot
    ) -> None:
        pilot.press(0.0, "d")
        t_s = 0.5  # terminal autorepeat delay
        while t_s < 2.0:
            pilot.press(t_s, "d")
            assert pilot.sample(t_s + 0.03).yaw_norm == 0.5
            t_s += 0.033
        last_s = t_s - 0.033
        assert pilot.sample(last_s + 0.14).yaw_norm == 0.5
        assert pilot.sample(last_s + 0.16).yaw_norm == 0.0  # released: decays fast

    def test_opposite_key_replaces(self, pilot: KeyboardPilot) -> None:
        pilot.press(0.0, "w")
        pilot.press(0.1, "s")
        assert pilot.sample(0.2).surge_norm == -0.5

    def test_axes_combine(self, pilot: KeyboardPilot) -> None:
        pilot.press(0.0, "w")
        pilot.press(0.05, "d")
        assert pilot.sample(0.1) == Sticks(surge_norm=0.5, yaw_norm=0.5)

    def test_space_centres_everything(self, pilot: KeyboardPilot) -> None:
        for key in "wdqr":
            pilot.press(0.0, key)
        pilot.press(0.1, "space")
        assert pilot.sample(0.1).is_neutral()

    @pytest.mark.parametrize(
        ("key", "mode"), [("1", Mode.MANUAL), ("2", Mode.ASSIST), ("3", Mode.CONTINUOUS)]
    )
    def test_mode_keys_request_for_button_hold(
        self, pilot: KeyboardPilot, key: str, mode: Mode
    ) -> None:
        pilot.press(0.0, key)
        assert pilot.sample(0.29).mode_request is mode
        assert pilot.sample(0.31).mode_request is None

    def test_enter_arms_for_button_hold(self, pilot: KeyboardPilot) -> None:
        pilot.press(0.0, "enter")
        assert pilot.sample(0.2).arm
        assert not pilot.sample(0.31).arm

    @pytest.mark.parametrize("key", ["backspace", "x"])
    def test_disarm_cancels_arm_and_centres(self, pilot: KeyboardPilot, key: str) -> None:
        pilot.press(0.0, "enter")
        pilot.press(0.0, "W")
        pilot.press(0.1, key)
        out = pilot.sample(0.2)
        assert out.disarm and not out.arm and out.surge_norm == 0.0

    def test_the_emergency_stop_key_is_a_disarm_with_centred_sticks(
            self, pilot: KeyboardPilot) -> None:
        # `!` goes out as a disarm press, which the pilot service sends as a StopCommand
        pilot.press(0.0, "enter")
        pilot.press(0.0, "W")
        pilot.press(0.1, STOP_KEY)
        out = pilot.sample(0.2)
        assert out.disarm and not out.arm and out.surge_norm == 0.0

    def test_unknown_keys_are_ignored(self, pilot: KeyboardPilot) -> None:
        for key in ["z", "9", "home", "?"]:
            pilot.press(0.0, key)
        assert pilot.sample(0.0).is_neutral() and not pilot.ended

    def test_eof_ends(self, pilot: KeyboardPilot) -> None:
        pilot.press(0.0, "eof")
        assert pilot.ended


class TestDecoder:
    def test_plain_named_and_arrow_keys(self) -> None:
        keys = KeyDecoder().feed(b"wW \r\n\x7f\x08\x1b[A\x1b[D\x1bOB\x04")
        assert keys == [
            "w", "W", "space", "enter", "enter", "backspace", "backspace",
            "up", "left", "down", "eof",
        ]  # fmt: skip

    def test_escape_split_across_reads(self) -> None:
        decoder = KeyDecoder()
        assert decoder.feed(b"w\x1b") == ["w"]
        assert decoder.feed(b"[") == []
        assert decoder.feed(b"Cd") == ["right", "d"]

    def test_unknown_sequences_and_lone_escape_dropped(self) -> None:
        assert KeyDecoder().feed(b"\x1b[1;5H\x1bxw") == ["x", "w"]


@pytest.fixture
def terminal() -> Iterator[tuple[int, int]]:
    master, slave = pty.openpty()
    try:
        yield master, slave
    finally:
        os.close(master)
        os.close(slave)


class TestTtySource:
    def test_reads_keys_and_restores_the_terminal(self, terminal: tuple[int, int]) -> None:
        master, slave = terminal
        before = termios.tcgetattr(slave)
        with KeyboardSource(CFG, fd=slave) as source:
            lflag = termios.tcgetattr(slave)[3]
            assert not lflag & termios.ECHO and not lflag & termios.ICANON
            assert lflag & termios.ISIG  # Ctrl-C still interrupts
            assert source.poll(0.0) == Sticks()
            os.write(master, b"wd2")
            out = source.poll(0.1)
            assert out == Sticks(surge_norm=0.5, yaw_norm=0.5, mode_request=Mode.ASSIST)
            assert source.poll(1.0) == Sticks()  # decayed: terminals send no key-up
            os.write(master, b"\x04")
            assert source.poll(1.1) is None
        assert termios.tcgetattr(slave) == before
        source.close()  # idempotent

    def test_restores_even_when_the_body_raises(self, terminal: tuple[int, int]) -> None:
        _, slave = terminal
        before = termios.tcgetattr(slave)
        with pytest.raises(RuntimeError, match="boom"), KeyboardSource(CFG, fd=slave):
            raise RuntimeError("boom")
        assert termios.tcgetattr(slave) == before

    def test_refuses_a_non_terminal(self) -> None:
        read_fd, write_fd = os.pipe()
        try:
            with pytest.raises(KeyboardUnavailableError, match="terminal"):
                KeyboardSource(fd=read_fd)
        finally:
            os.close(read_fd)
            os.close(write_fd)
