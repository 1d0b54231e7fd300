"""Terminal keyboard pilot: a pure key-to-sticks state machine and a raw-tty source that feeds it.

Terminals send key presses (and autorepeat) but never key releases, so "hold to deflect, release
to centre" cannot be done honestly in a terminal. The default is therefore **latching**: each
press of an axis key moves that stick one `step_norm` (0.25) its way and it stays there; the
opposite key steps it back; Shift jumps to full; space centres every stick. The terminal UI
(`services.pilot.tui`) shows the sticks as bars, so a latched stick is never a surprise.
`latching=False` gives the older hold mode: a press holds its deflection for `first_hold_s`
(longer than the autorepeat delay) and `repeat_hold_s` while autorepeat runs, then decays.
Keys (see `KEY_HELP`)::

    w / s   surge forward / back        (arrow up / down too)
    a / d   yaw left / right            (arrow left / right too)
    q / e   sway left / right
    r / f   heave up / down
    Shift   full deflection
    space   all sticks neutral at once (centre)
    1 2 3 4 5 request MANUAL / ASSIST / CONTINUOUS / ASSIST_RATE / ASSIST_TURN (the keys are
            the flight-mode table's)
    Enter   arm          Backspace or x   disarm (also centres the sticks)
    !       EMERGENCY STOP: disarm now whoever holds the vehicle (a StopCommand), sticks centred
    Ctrl-D  end the session (the source returns None); Ctrl-C still raises KeyboardInterrupt
"""

from __future__ import annotations

import atexit
import contextlib
import os
import select
import sys
import termios
import time
import tty
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from schemas.common import Mode
from schemas.flight_modes import FLIGHT_MODE_TABLE
from services.pilot.inputs import PILOT_MODES, Sticks

KEY_HELP = (
    "w/s surge  a/d yaw  q/e sway  r/f heave: each press steps 0.25 and latches (Shift = full)  "
    "space centre all  1-5 manual/assist/continuous/assist_rate/assist_turn  Enter arm  "
    "Backspace/x disarm  ! EMERGENCY STOP  Ctrl-D quit"
)

_AXIS_KEYS: dict[str, tuple[str, float]] = {
    "w": ("surge", 1.0),
    "s": ("surge", -1.0),
    "up": ("surge", 1.0),
    "down": ("surge", -1.0),
    "d": ("yaw", 1.0),
    "a": ("yaw", -1.0),
    "right": ("yaw", 1.0),
    "left": ("yaw", -1.0),
    "e": ("sway", 1.0),
    "q": ("sway", -1.0),
    "r": ("heave", 1.0),
    "f": ("heave", -1.0),
}
_MODE_KEYS = {row.keyboard_key: Mode(row.wire) for row in FLIGHT_MODE_TABLE
              if Mode(row.wire) in PILOT_MODES}
"""Mode keys: the flight-mode table's."""
STOP_KEY = "!"
_AXES = ("surge", "sway", "heave", "yaw")


class KeyboardConfig(BaseModel):
    """Deflections and hold times of the keyboard pilot."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    latching: bool = Field(True, description="Presses step and latch (else: hold and decay).")
    step_norm: float = Field(0.25, gt=0.0, le=1.0, description="Latching step of one press.")
    level_norm: float = Field(0.5, gt=0.0, le=1.0, description="Hold mode: a plain key.")
    full_level_norm: float = Field(1.0, gt=0.0, le=1.0, description="Deflection with Shift.")
    first_hold_s: float = Field(
        0.7, gt=0.0, description="Hold after a single press; must exceed the autorepeat delay."
    )
    repeat_hold_s: float = Field(
        0.15, gt=0.0, description="Hold after an autorepeated press (repeat period ~30-40 ms)."
    )
    button_hold_s: float = Field(0.3, gt=0.0, description="How long a button press is held.")


@dataclass(slots=True)
class _AxisState:
    value_norm: float = 0.0
    key: str = ""
    last_press_t_s: float = float("-inf")
    release_t_s: float = float("-inf")


class KeyboardPilot:
    """Pure state machine: key tokens in at explicit times, `Sticks` out at explicit times.

    Tokens are single characters ("w", "W", "1", ...) or the names "space", "enter",
    "backspace", "up", "down", "left", "right", "eof", as `KeyDecoder` produces them.
    """

    def __init__(self, config: KeyboardConfig | None = None) -> None:
        self.config = config if config is not None else KeyboardConfig()
        self._axes = {name: _AxisState() for name in _AXES}
        self._arm_until_s = float("-inf")
        self._disarm_until_s = float("-inf")
        self._stop_until_s = float("-inf")
        self._mode: Mode | None = None
        self._mode_until_s = float("-inf")
        self.ended = False

    def press(self, t_s: float, key: str) -> None:
        """Register one key press (or autorepeat) at `t_s`; unknown keys are ignored."""
        cfg = self.config
        lower = key.lower() if len(key) == 1 else key
        if lower in _AXIS_KEYS:
            name, sign = _AXIS_KEYS[lower]
            axis = self._axes[name]
            full = len(key) == 1 and key.isupper()
            if cfg.latching:
                stepped = sign * cfg.full_level_norm if full else axis.value_norm + sign * \
                    cfg.step_norm
                axis.value_norm = max(-1.0, min(1.0, round(stepped, 6)))
                axis.key, axis.last_press_t_s, axis.release_t_s = key, t_s, float("inf")
                return
            level = cfg.full_level_norm if full else cfg.level_norm
            repeating = axis.key == key and t_s - axis.last_press_t_s <= cfg.first_hold_s
            hold_s = cfg.repeat_hold_s if repeating else cfg.first_hold_s
            axis.value_norm = sign * level
            axis.key = key
            axis.last_press_t_s = t_s
            axis.release_t_s = t_s + hold_s
        elif key == "space":
            self._centre()
        elif key == "enter":
            self._arm_until_s = t_s + cfg.button_hold_s
            self._disarm_until_s = float("-inf")
        elif key == STOP_KEY:
            self._stop_until_s = t_s + cfg.button_hold_s
            self._arm_until_s = float("-inf")
            self._centre()
        elif key in ("backspace", "x", "X"):
            self._disarm_until_s = t_s + cfg.button_hold_s
            self._arm_until_s = float("-inf")
            self._centre()
        elif key in _MODE_KEYS:
            self._mode = _MODE_KEYS[key]
            self._mode_until_s = t_s + cfg.button_hold_s
        elif key == "eof":
            self.ended = True

    def _centre(self) -> None:
        for name in _AXES:
            self._axes[name] = _AxisState()

    def sample(self, t_s: float) -> Sticks:
        """The input at `t_s`: held keys keep their deflection until their release time."""

        def value(name: str) -> float:
            axis = self._axes[name]
            return axis.value_norm if t_s < axis.release_t_s else 0.0

        return Sticks(
            surge_norm=value("surge"),
            sway_norm=value("sway"),
            heave_norm=value("heave"),
            yaw_norm=value("yaw"),
            arm=t_s < self._arm_until_s,
            # The emergency stop is a disarm: the pilot service sends it as a StopCommand.
            disarm=t_s < self._disarm_until_s or t_s < self._stop_until_s,
            mode_request=self._mode if t_s < self._mode_until_s else None,
        )


_ESCAPES = {
    "[A": "up",
    "[B": "down",
    "[C": "right",
    "[D": "left",
    "OA": "up",
    "OB": "down",
    "OC": "right",
    "OD": "left",
}
_NAMED = {" ": "space", "\r": "enter", "\n": "enter", "\x7f": "backspace", "\x08": "backspace"}


class KeyDecoder:
    """Turns terminal bytes into key tokens; keeps an incomplete escape sequence for next time."""

    def __init__(self) -> None:
        self._pending = ""

    def feed(self, data: bytes) -> list[str]:
        """Decode `data`; unknown escape sequences and control bytes are dropped."""
        text = self._pending + data.decode("utf-8", errors="ignore")
        self._pending = ""
        keys: list[str] = []
        i = 0
        while i < len(text):
            ch = text[i]
            if ch == "\x1b":
                if i + 1 >= len(text) or (text[i + 1] in "[O" and i + 2 >= len(text)):
                    self._pending = text[i:]
                    break
                if text[i + 1] not in "[O":
                    i += 1  # a lone ESC (or Alt+key): drop the ESC
                    continue
                j = i + 2
                while j < len(text) and not ("@" <= text[j] <= "~"):
                    j += 1  # CSI parameter bytes up to the final byte
                if j >= len(text):
                    self._pending = text[i:]
                    break
                name = _ESCAPES.get(text[i + 1 : j + 1])
                if name is not None:
                    keys.append(name)
                i = j + 1
                continue
            if ch in _NAMED:
                keys.append(_NAMED[ch])
            elif ch == "\x04":
                keys.append("eof")
            elif ch.isprintable():
                keys.append(ch)
            i += 1
        return keys


class KeyboardUnavailableError(RuntimeError):
    """The keyboard pilot needs an interactive terminal on its file descriptor."""


class KeyboardSource:
    """Pilot source reading a terminal in cbreak mode (no echo, no line buffering, signals on).

    The terminal settings are restored by `close()` (idempotent), by the context manager, and at
    interpreter exit as a last resort.
    """

    quits_when_input_ends = True
    """Ctrl-D (or a hung-up terminal) is the person quitting, not a script ending: the pilot
    service sends neutral and exits, whether or not it was told to exit when done."""

    def __init__(self, config: KeyboardConfig | None = None, fd: int | None = None,
                 display: bool | None = None) -> None:
        self._fd = sys.stdin.fileno() if fd is None else fd
        self._status: Any = None
        self._status_at: float | None = None
        self._live: Any = None
        self._next_draw = 0.0
        self._last: Sticks = Sticks()
        if not os.isatty(self._fd):
            raise KeyboardUnavailableError(
                "keyboard input needs an interactive terminal (stdin is not a tty)"
            )
        self.pilot = KeyboardPilot(config)
        self._decoder = KeyDecoder()
        self._saved: list[Any] | None = termios.tcgetattr(self._fd)
        try:
            tty.setcbreak(self._fd, termios.TCSANOW)
        except BaseException:
            self.close()
            raise
        atexit.register(self.close)
        if display if display is not None else os.isatty(sys.stdout.fileno()):
            from rich.live import Live

            self._live = Live(auto_refresh=False, transient=False)
            self._live.start()

    def observe_status(self, status: Any) -> None:
        """The vehicle's latest ControllerStatus, for the display (mode, arming, window, link)."""
        self._status, self._status_at = status, time.monotonic()

    def _draw(self) -> None:
        now = time.monotonic()
        if self._live is None or now < self._next_draw:
            return
        self._next_draw = now + 0.1  # 10 Hz is plenty for a person and cheap for the terminal
        from services.pilot.tui import render

        age = None if self._status_at is None else now - self._status_at
        from schemas.common import PROCESS_SESSION

        self._live.update(render(self._last, self._status, age, KEY_HELP,
                                 own_session=PROCESS_SESSION), refresh=True)

    def __enter__(self) -> KeyboardSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def poll(self, t_s: float) -> Sticks | None:
        """Read every key waiting (never blocks), then sample the state machine at `t_s`."""
        if self._saved is None:
            return None
        while select.select([self._fd], [], [], 0.0)[0]:
            try:
                data = os.read(self._fd, 1024)
            except OSError:
                data = b""
            if not data:  # terminal hung up
                self.pilot.ended = True
                break
            for key in self._decoder.feed(data):
                self.pilot.press(t_s, key)
        if self.pilot.ended:
            return None
        self._last = self.pilot.sample(t_s)
        self._draw()
        return self._last

    def close(self) -> None:
        """Restore the terminal's original settings."""
        saved, self._saved = self._saved, None
        if saved is None:
            return
        if self._live is not None:
            with contextlib.suppress(Exception):
                self._live.stop()
        atexit.unregister(self.close)
        with contextlib.suppress(termios.error):  # a terminal that is gone needs no restoring
            termios.tcsetattr(self._fd, termios.TCSADRAIN, saved)
