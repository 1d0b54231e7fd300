"""Maneuver files: the format's semantics, strict errors with line numbers, shipped examples."""

from __future__ import annotations

from pathlib import Path

import pytest

from schemas.common import Mode
from services.pilot.inputs import Sticks
from services.pilot.script import (
    SHIPPED_MANEUVERS_DIR,
    ManeuverFileError,
    ScriptSource,
    load_maneuver,
    parse_maneuver,
)

MANEUVERS = Path(__file__).resolve().parents[2] / "deploy" / "maneuvers"

EXAMPLE = """\
# a comment line
0.0   neutral              arm mode=assist
1.0   0.6  0    0    0     # forward, inline comment
3.0   0.6  0    0    1.0   ramp
4.0   0   -0.5  0.2  0     disarm

6.0   end
"""


class TestSemantics:
    def test_zero_order_hold_between_lines(self) -> None:
        m = parse_maneuver(EXAMPLE)
        assert m.sample(1.0) == Sticks(surge_norm=0.6)
        assert m.sample(4.5) == Sticks(sway_norm=-0.5, heave_norm=0.2, disarm=True)
        assert m.sample(5.999).sway_norm == -0.5

    def test_ramp_interpolates_axes_but_not_buttons(self) -> None:
        m = parse_maneuver(EXAMPLE)
        mid = m.sample(2.0)
        assert mid.yaw_norm == pytest.approx(0.5)
        assert mid.surge_norm == pytest.approx(0.6)
        assert m.sample(3.0).yaw_norm == pytest.approx(1.0)

    def test_buttons_hold_until_the_next_line(self) -> None:
        m = parse_maneuver(EXAMPLE)
        assert m.sample(0.5) == Sticks(arm=True, mode_request=Mode.ASSIST)
        assert not m.sample(1.0).arm

    def test_neutral_before_first_line_and_from_end(self) -> None:
        m = parse_maneuver("1.0 0.5 0 0 0\n2.0 end\n")
        assert m.sample(0.5).is_neutral()
        assert m.sample(2.0).is_neutral()
        assert m.duration_s == 2.0

    def test_source_starts_at_first_poll_and_ends(self) -> None:
        source = ScriptSource(parse_maneuver(EXAMPLE))
        assert source.poll(100.0) == Sticks(arm=True, mode_request=Mode.ASSIST)
        assert source.poll(101.0) == Sticks(surge_norm=0.6)
        assert source.poll(105.9) is not None
        assert source.poll(106.0) is None

    def test_case_and_whitespace_are_forgiving(self) -> None:
        m = parse_maneuver("  0\t0.1 0 0 0  ARM  Mode=Manual\n 1 END\n")
        assert m.sample(0.0) == Sticks(surge_norm=0.1, arm=True, mode_request=Mode.MANUAL)


@pytest.mark.parametrize(
    ("text", "line_no", "reason"),
    [
        ("abc 0 0 0 0\n1 end\n", 1, "time 'abc' is not a number"),
        ("-1 0 0 0 0\n1 end\n", 1, "time must be >= 0 s"),
        ("0 0 0 0 0\n# c\n0 0 0 0 0\n1 end\n", 3, "times must strictly increase"),
        ("0 0 0 0 0\n2 0 0 0 0\n1 end\n", 3, "times must strictly increase"),
        ("0 0.5 0 0\n1 end\n", 1, "expected 4 stick values"),
        ("0 0.5 0 0 0 0\n1 end\n", 1, "expected 4 stick values (surge sway heave yaw), got 5"),
        ("0 0.5 zz 0 0\n1 end\n", 1, "sway value 'zz' is not a number"),
        ("0 0 0 1.5 0\n1 end\n", 1, "heave value 1.5 is outside [-1, 1]"),
        ("0 0 0 0 nan\n1 end\n", 1, "yaw value 'nan' is not a finite number"),
        ("0 0 0 0 0 jump\n1 end\n", 1, "unknown token 'jump'"),
        ("0 0 0 0 0 mode=auto\n1 end\n", 1, "unknown mode 'auto'"),
        ("0 0 0 0 0 mode=failsafe\n1 end\n", 1, "unknown mode 'failsafe'"),
        ("0 0 0 0 0 arm arm\n1 end\n", 1, "'arm' given twice"),
        ("0 0 0 0 0 mode=manual mode=assist\n1 end\n", 1, "'mode' given twice"),
        ("0 0 0 0 0 arm disarm\n1 end\n", 1, "arm and disarm on the same line"),
        ("0 0 0 0 0 ramp\n1 end\n", 1, "'ramp' on the first line"),
        ("0 0 0 0 0\n", 1, "missing 'end' line"),
        ("", 1, "missing 'end' line"),
        ("1 end\n", 1, "no keyframe before 'end'"),
        ("0 0 0 0 0\n1 end now\n", 2, "'end' takes no other fields"),
        ("0 0 0 0 0\n1 end\n2 0 0 0 0\n", 3, "nothing may follow the end line (end is on line 2)"),
        ("0\n1 end\n", 1, "expected 4 stick values"),
    ],
)
def test_bad_files_name_line_and_reason(text: str, line_no: int, reason: str) -> None:
    with pytest.raises(ManeuverFileError) as info:
        parse_maneuver(text, source="bad.txt")
    err = info.value
    assert err.line_no == line_no
    assert reason in err.reason
    assert str(err).startswith(f"bad.txt:{line_no}: ")
    assert "\n" not in str(err)


def test_comments_and_blank_lines_may_follow_end() -> None:
    assert parse_maneuver("0 0 0 0 0\n1 end\n\n# trailing comment\n").end_t_s == 1.0


def test_load_reports_path_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "m.txt"
    path.write_text("0 0 0 0 0\n0.5 0 0 0\n1 end\n")
    with pytest.raises(ManeuverFileError, match=rf"^{path}:2: expected 4 stick values"):
        load_maneuver(path)
    with pytest.raises(ManeuverFileError, match="cannot read file"):
        load_maneuver(tmp_path / "absent.txt")


class TestShippedManeuvers:
    def test_script_by_name_finds_the_shipped_file(self) -> None:
        """`script:default` is the file in deploy/maneuvers (the package's link to it), the
        pilot service's default input too; a path is taken as it is."""
        from services.pilot.service import PilotConfig
        from services.sim import resolve_pilot

        assert MANEUVERS.resolve() == SHIPPED_MANEUVERS_DIR
        assert resolve_pilot("script:default", SHIPPED_MANEUVERS_DIR) == (
            f"script:{MANEUVERS.resolve() / 'default.txt'}")
        assert PilotConfig().input == f"script:{MANEUVERS.resolve() / 'default.txt'}"
        given = "script:runs/mine.txt"
        assert resolve_pilot(given, SHIPPED_MANEUVERS_DIR) == given

    @pytest.mark.parametrize("name", ["default.txt", "square.txt"])
    def test_loads(self, name: str) -> None:
        m = load_maneuver(MANEUVERS / name)
        assert m.duration_s > 10.0

    def test_default_arms_flies_forward_turns_and_stops(self) -> None:
        m = load_maneuver(MANEUVERS / "default.txt")
        samples = [m.sample(k * 0.1) for k in range(int(m.duration_s * 10))]
        assert samples[0].arm  # the mode is left to `blimp sim --mode`
        assert 15.0 <= m.duration_s <= 25.0
        assert max(s.surge_norm for s in samples) == pytest.approx(0.6)
        assert any(abs(s.yaw_norm) > 0.3 for s in samples)
        forward = [s.surge_norm > 0.3 for s in samples]
        runs = sum(1 for a, b in zip(forward, forward[1:], strict=False) if b and not a)
        assert runs == 2  # forward, neutral, forward again
        assert samples[-1].surge_norm == 0.0
