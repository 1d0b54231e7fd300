"""Game controller end to end: an SDL virtual pad drives JoystickSource (layout, hot-plug)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from lab.emulation.virtual_joystick import VirtualGamepad, VirtualJoystickUnavailableError
from schemas.common import Mode
from services.pilot.inputs import Sticks
from services.pilot.joystick import JoystickConfig, JoystickSource
from services.pilot.mapping import StickMapper

pytestmark = pytest.mark.timeout(30)


@pytest.fixture
def source(monkeypatch: pytest.MonkeyPatch) -> Iterator[JoystickSource]:
    # init_sdl writes these; monkeypatch puts the test process's environment back afterwards
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
    src = JoystickSource()
    try:
        yield src
    finally:
        src.close()


def _poll(source: JoystickSource, t_s: float) -> Sticks:
    out = source.poll(t_s)
    assert out is not None  # a joystick source only ends when closed
    return out


def _pad() -> VirtualGamepad:
    try:
        return VirtualGamepad()
    except VirtualJoystickUnavailableError as exc:  # pragma: no cover - platform dependent
        pytest.skip(f"SDL virtual joysticks unavailable here: {exc}")


def test_sticks_and_buttons_reach_raw_sticks(source: JoystickSource) -> None:
    assert source.poll(0.0) == Sticks()  # nothing plugged in: neutral
    with _pad() as pad:
        pad.set_axis("lefty", -1.0)  # SDL: stick pushed up reads negative
        pad.set_axis("leftx", 0.5)
        pad.set_axis("righty", 0.25)
        pad.set_axis("rightx", -0.75)
        pad.set_button("a", True)
        out = _poll(source, 0.1)
        assert source.connected and source.device_name
        assert out.surge_norm == pytest.approx(1.0, abs=1e-4)
        assert out.yaw_norm == pytest.approx(0.5, abs=1e-4)
        assert out.heave_norm == pytest.approx(-0.25, abs=1e-4)
        assert out.sway_norm == pytest.approx(-0.75, abs=1e-4)
        assert out.arm and not out.disarm and out.mode_request is None

        mapped = StickMapper().apply(0.1, out)  # the one mapping applies to joystick input too
        assert mapped.surge_norm == pytest.approx(1.0, abs=1e-4)

        pad.set_button("a", False)
        pad.set_button("b", True)
        out = _poll(source, 0.2)
        assert out.disarm and not out.arm


def test_the_stop_button_is_a_disarm(source: JoystickSource) -> None:
    # the layout's emergency stop (Guide), sent by the pilot service as a StopCommand
    with _pad() as pad:
        pad.set_button("a", True)
        assert _poll(source, 0.0).arm
        pad.set_button("a", False)
        pad.set_button(source.config.layout.stop, True)
        out = _poll(source, 0.1)
        assert out.disarm and not out.arm


MODE_BUTTONS = [("x", Mode.MANUAL), ("y", Mode.ASSIST), ("back", Mode.CONTINUOUS),
                ("start", Mode.ASSIST_RATE)]


@pytest.mark.parametrize(("button", "mode"), MODE_BUTTONS)
def test_mode_buttons(source: JoystickSource, button: str, mode: Mode) -> None:
    with _pad() as pad:
        pad.set_button(button, True)
        assert _poll(source, 0.0).mode_request is mode


def test_hot_unplug_sends_neutral_and_replug_resumes(source: JoystickSource) -> None:
    pad = _pad()
    pad.set_axis("lefty", -0.8)
    pad.set_button("a", True)
    assert _poll(source, 0.0).surge_norm == pytest.approx(0.8, abs=1e-4)
    pad.detach()
    assert source.poll(0.1) == Sticks()
    assert not source.connected
    with _pad() as again:
        again.set_axis("leftx", 1.0)
        out = source.poll(0.2)
        assert source.connected and out is not None and out.yaw_norm == pytest.approx(1.0)


def test_device_selected_by_name(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    for selector, expect in (("no such pad", False), ("virtual", True), (0, True), (3, False)):
        src = JoystickSource(JoystickConfig(device=selector))
        try:
            with _pad() as pad:
                pad.set_axis("lefty", -1.0)
                out = src.poll(0.0)
                assert src.connected is expect, selector
                assert out is not None and (out.surge_norm > 0.9) is expect
        finally:
            src.close()


@pytest.mark.parametrize(("device", "expect"), [("0", 0), (" 2 ", 2), ("Xbox", "Xbox"), ("", None)])
def test_device_strings_from_the_command_line(device: str, expect: int | str | None) -> None:
    assert JoystickConfig(device=device).device == expect


def test_device_keyword_overrides_config(source: JoystickSource) -> None:
    src = JoystickSource(JoystickConfig(device="nothing"), device="1")
    try:
        assert src.config.device == 1
    finally:
        src.close()


def test_closed_source_ends(source: JoystickSource) -> None:
    source.close()
    assert source.poll(0.0) is None


def test_both_layouts_read_every_pilot_mode_the_same_way() -> None:
    """Without a device: the SDL-mapped and the raw layout go through one reader, every mode a
    pilot may request has a button in both, and the first held mode button wins."""
    from services.pilot.inputs import PILOT_MODES
    from services.pilot.joystick import MODE_BUTTONS, JoystickLayout, RawLayout, read_layout

    assert {mode for _, mode in MODE_BUTTONS} == set(PILOT_MODES)
    for layout in (JoystickLayout(), RawLayout()):
        axes = {layout.surge: 0.5, layout.sway: -0.25, layout.heave: 0.75, layout.yaw: -1.0}
        held = {layout.arm, layout.mode_assist_rate, layout.mode_assist_turn}
        out = read_layout(layout, axes.__getitem__, held.__contains__)
        assert (out.surge_norm, out.sway_norm, out.heave_norm, out.yaw_norm) == (
            0.5, -0.25, 0.75, -1.0)
        assert out.arm and not out.disarm and out.mode_request is Mode.ASSIST_RATE
        assert read_layout(layout, axes.__getitem__, set().__contains__).mode_request is None
