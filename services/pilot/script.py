"""Scripted maneuvers: the maneuver text format, its strict parser, and a source that plays it.

Format (one keyframe per line; `#` starts a comment, blank lines are ignored)::

    # t_s   surge  sway  heave  yaw   [tokens...]
    0.0     0      0     0      0     arm mode=assist
    1.0     0.6    0     0      0
    5.0     0.6    0     0      0.5   ramp
    8.0     neutral
    20.0    end

- `t_s`: seconds from the start of the script, >= 0, strictly increasing down the file.
- Four stick values in [-1, 1]: surge (forward +), sway (right +), heave (up +), yaw (nose
  right +). The word `neutral` stands for `0 0 0 0`.
- Every value holds from its line's time until the next line (zero-order hold). The token `ramp`
  makes the sticks instead move linearly from the previous line's values, reaching this line's
  values at this line's time. Buttons never ramp.
- Tokens: `arm`, `disarm` (buttons held until the next line; not both on one line),
  `mode=manual|assist|assist_rate|assist_turn|continuous` (a mode request held until the next
  line), `ramp`.
- The last line is `t_s end`: the script ends there (the sticks hold the previous line until
  then). Before the first line the sticks are neutral.

Any violation raises `ManeuverFileError` naming the file, the line number and one reason.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, replace
from pathlib import Path

from schemas.common import Mode
from schemas.flight_modes import FLIGHT_MODE_TABLE
from services.pilot.inputs import PILOT_MODES, Sticks

AXIS_NAMES: tuple[str, ...] = ("surge", "sway", "heave", "yaw")
_MODE_NAMES = {row.script_token: Mode(row.wire) for row in FLIGHT_MODE_TABLE
               if Mode(row.wire) in PILOT_MODES}
"""`mode=<token>`: the flight-mode table's script tokens."""
_TOKENS_HELP = "arm, disarm, ramp, mode=" + "|".join(_MODE_NAMES)

SHIPPED_MANEUVERS_DIR = (Path(__file__).parent / "maneuvers").resolve()
"""The maneuver files `script:NAME` finds by name (`script:default`, `script:square`). In a
checkout `services/pilot/maneuvers` is a link to `deploy/maneuvers`; a wheel carries a copy as
package data (pyproject.toml), so a non-editable install finds them wherever it runs."""


class ManeuverFileError(ValueError):
    """A maneuver file that does not follow the format; `str()` is `source:line: reason`."""

    def __init__(self, source: str, line_no: int, reason: str) -> None:
        super().__init__(f"{source}:{line_no}: {reason}")
        self.source = source
        self.line_no = line_no
        self.reason = reason


@dataclass(frozen=True, slots=True)
class Keyframe:
    """One line of a maneuver: the input from `t_s` on (or reached at `t_s` when `ramp`)."""

    t_s: float
    sticks: Sticks
    ramp: bool = False
    line_no: int = 0


@dataclass(frozen=True, slots=True)
class Maneuver:
    """A parsed maneuver: keyframes in strictly increasing time, and the end time."""

    keyframes: tuple[Keyframe, ...]
    end_t_s: float
    source: str = "<string>"

    def __post_init__(self) -> None:
        times = [k.t_s for k in self.keyframes] + [self.end_t_s]
        if not self.keyframes or any(b <= a for a, b in zip(times, times[1:], strict=False)):
            raise ValueError("keyframes must be non-empty and strictly increasing, before end")

    @property
    def duration_s(self) -> float:
        """Script time at which the maneuver ends, s."""
        return self.end_t_s

    def sample(self, t_s: float) -> Sticks:
        """Input at script time `t_s` (s); neutral before the first keyframe and from the end."""
        if t_s >= self.end_t_s:
            return Sticks.neutral()
        times = [k.t_s for k in self.keyframes]
        i = bisect.bisect_right(times, t_s) - 1
        if i < 0:
            return Sticks.neutral()
        current = self.keyframes[i]
        if i + 1 < len(self.keyframes) and self.keyframes[i + 1].ramp:
            nxt = self.keyframes[i + 1]
            f = min(1.0, max(0.0, (t_s - current.t_s) / (nxt.t_s - current.t_s)))
            a, b = current.sticks, nxt.sticks
            return replace(
                a,  # buttons hold from the current line; only the axes ramp
                surge_norm=a.surge_norm + (b.surge_norm - a.surge_norm) * f,
                sway_norm=a.sway_norm + (b.sway_norm - a.sway_norm) * f,
                heave_norm=a.heave_norm + (b.heave_norm - a.heave_norm) * f,
                yaw_norm=a.yaw_norm + (b.yaw_norm - a.yaw_norm) * f,
            )
        return current.sticks


def _parse_float(text: str, what: str, err: _Err) -> float:
    try:
        value = float(text)
    except ValueError:
        raise err(f"{what} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise err(f"{what} {text!r} is not a finite number")
    return value


class _Err:
    """Builds errors for one line."""

    def __init__(self, source: str, line_no: int) -> None:
        self.source = source
        self.line_no = line_no

    def __call__(self, reason: str) -> ManeuverFileError:
        return ManeuverFileError(self.source, self.line_no, reason)


def parse_maneuver(text: str, source: str = "<string>") -> Maneuver:
    """Parse maneuver text (format in this module's docstring); raise `ManeuverFileError`."""
    keyframes: list[Keyframe] = []
    end: tuple[float, int] | None = None
    last_t_s: float | None = None
    last_line_no = 0
    for line_no, raw_line in enumerate(text.splitlines(), start=1):
        last_line_no = line_no
        fields = raw_line.split("#", 1)[0].split()
        if not fields:
            continue
        err = _Err(source, line_no)
        if end is not None:
            raise err(f"nothing may follow the end line (end is on line {end[1]})")
        t_s = _parse_float(fields[0], "time", err)
        if t_s < 0.0:
            raise err(f"time must be >= 0 s (got {fields[0]})")
        if last_t_s is not None and t_s <= last_t_s:
            raise err(
                f"time {fields[0]} s is not after the previous line's {last_t_s:g} s "
                "(times must strictly increase)"
            )
        rest = fields[1:]
        if not rest:
            raise err("expected 4 stick values (surge sway heave yaw), 'neutral' or 'end'")
        if rest[0].lower() == "end":
            if len(rest) > 1:
                raise err(f"'end' takes no other fields (got {' '.join(rest[1:])!r})")
            if not keyframes:
                raise err("no keyframe before 'end'")
            end = (t_s, line_no)
            continue
        if rest[0].lower() == "neutral":
            values = [0.0, 0.0, 0.0, 0.0]
            tokens = rest[1:]
        else:
            numeric = []
            for field in rest:
                if not _looks_numeric(field):
                    break
                numeric.append(field)
            n = len(numeric)
            if n < len(AXIS_NAMES) and n < len(rest) and not _is_token(rest[n]):
                name = AXIS_NAMES[len(numeric)]
                raise err(f"{name} value {rest[len(numeric)]!r} is not a number")
            if len(numeric) != len(AXIS_NAMES):
                raise err(f"expected 4 stick values (surge sway heave yaw), got {len(numeric)}")
            values = []
            for name, field in zip(AXIS_NAMES, numeric, strict=True):
                value = _parse_float(field, f"{name} value", err)
                if not -1.0 <= value <= 1.0:
                    raise err(f"{name} value {field} is outside [-1, 1]")
                values.append(value)
            tokens = rest[len(numeric) :]
        arm = disarm = ramp = False
        mode: Mode | None = None
        seen: set[str] = set()
        for token in tokens:
            word = token.lower()
            key = word.split("=", 1)[0]
            if key in seen:
                raise err(f"{key!r} given twice on one line")
            seen.add(key)
            if word == "arm":
                arm = True
            elif word == "disarm":
                disarm = True
            elif word == "ramp":
                ramp = True
            elif key == "mode" and "=" in word:
                name = word.split("=", 1)[1]
                if name not in _MODE_NAMES:
                    raise err(f"unknown mode {name!r} (expected {', '.join(_MODE_NAMES)})")
                mode = _MODE_NAMES[name]
            else:
                raise err(f"unknown token {token!r} (expected {_TOKENS_HELP})")
        if arm and disarm:
            raise err("arm and disarm on the same line")
        if ramp and not keyframes:
            raise err("'ramp' on the first line has nothing to ramp from")
        surge, sway, heave, yaw = values
        sticks = Sticks(surge, sway, heave, yaw, arm=arm, disarm=disarm, mode_request=mode)
        keyframes.append(Keyframe(t_s=t_s, sticks=sticks, ramp=ramp, line_no=line_no))
        last_t_s = t_s
    if end is None:
        raise ManeuverFileError(
            source, max(last_line_no, 1), "missing 'end' line (the last line must be 't_s end')"
        )
    return Maneuver(keyframes=tuple(keyframes), end_t_s=end[0], source=source)


def _is_token(field: str) -> bool:
    word = field.lower()
    return word in ("arm", "disarm", "ramp") or word.startswith("mode=")


def _looks_numeric(field: str) -> bool:
    """True for fields meant as numbers (so 'arm' is a token and '0.x' a bad number)."""
    return field[:1].isdigit() or field[:1] in "+-." or field.lower() in ("nan", "inf")


def load_maneuver(path: str | Path) -> Maneuver:
    """Read and parse a maneuver file (UTF-8)."""
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as exc:
        raise ManeuverFileError(str(file), 0, f"cannot read file: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ManeuverFileError(str(file), 0, f"not UTF-8 text ({exc.reason})") from None
    return parse_maneuver(text, source=str(file))


class ScriptSource:
    """Plays a maneuver as a pilot source; script time 0 is the first poll (or `start_t_s`)."""

    def __init__(self, maneuver: Maneuver, start_t_s: float | None = None) -> None:
        self.maneuver = maneuver
        self._start_t_s = start_t_s

    def poll(self, t_s: float) -> Sticks | None:
        """The scripted input at `t_s`, or None once the script reached its end line."""
        if self._start_t_s is None:
            self._start_t_s = t_s
        script_t_s = t_s - self._start_t_s
        if script_t_s >= self.maneuver.end_t_s:
            return None
        return self.maneuver.sample(script_t_s)

    def close(self) -> None:
        """Nothing to release."""
