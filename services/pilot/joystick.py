"""Game-controller pilot through SDL2 (pygame-ce), with hot-plug and device selection.

Default layout on SDL's standard controller mapping (Xbox names; PlayStation: A = cross,
B = circle, X = square, Y = triangle, Back = share/select)::

    left stick   up/down = surge forward/back     left/right = yaw left/right
    right stick  up/down = heave up/down          left/right = sway left/right
    A = arm   B = disarm   X = MANUAL   Y = ASSIST   Back = CONTINUOUS   Start = ASSIST_RATE
    RB (right shoulder) = ASSIST_TURN   Guide (the centre button) = EMERGENCY STOP

Forward and turn share the left thumb, as in driving games, because the ring task is mostly
"go forward and turn"; heave and sway are secondary and the paper's model decouples heave. The
layout is configurable (`JoystickLayout`). Devices without an SDL mapping fall back to raw axis
and button numbers (`RawLayout`). On removal the source sends neutral until a matching device
appears again.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, get_args

from pydantic import BaseModel, ConfigDict, Field, field_validator

from schemas.common import Mode
from schemas.flight_modes import FLIGHT_MODE_TABLE
from services.pilot.inputs import PILOT_MODES, Sticks

if TYPE_CHECKING:
    import pygame._sdl2.controller as sdl_controller
    import pygame.joystick

AxisName = Literal["leftx", "lefty", "rightx", "righty", "lefttrigger", "righttrigger"]
ButtonName = Literal[
    "a", "b", "x", "y", "back", "guide", "start", "leftstick", "rightstick",
    "leftshoulder", "rightshoulder", "dpup", "dpdown", "dpleft", "dpright",
]  # fmt: skip

# In SDL_GameControllerAxis / SDL_GameControllerButton enum order (= pygame CONTROLLER_* values).
AXIS_INDEX: dict[str, int] = {name: i for i, name in enumerate(get_args(AxisName))}
BUTTON_INDEX: dict[str, int] = {name: i for i, name in enumerate(get_args(ButtonName))}
_AXIS_FULL_SCALE = 32767.0


class AxisBinding(BaseModel):
    """One controller axis bound to a command; `invert` because SDL's stick "up" is negative."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    axis: AxisName
    invert: bool = False


class JoystickLayout(BaseModel):
    """Which standard-mapping axis and button drives what."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    surge: AxisBinding = AxisBinding(axis="lefty", invert=True)
    yaw: AxisBinding = AxisBinding(axis="leftx")
    heave: AxisBinding = AxisBinding(axis="righty", invert=True)
    sway: AxisBinding = AxisBinding(axis="rightx")
    arm: ButtonName = "a"
    disarm: ButtonName = "b"
    stop: ButtonName = "guide"
    """Emergency stop: a StopCommand, honoured whoever holds the vehicle."""
    mode_manual: ButtonName = "x"
    mode_assist: ButtonName = "y"
    mode_continuous: ButtonName = "back"
    mode_assist_rate: ButtonName = "start"
    mode_assist_turn: ButtonName = "rightshoulder"


class RawAxisBinding(BaseModel):
    """An axis by its raw joystick number, for devices without an SDL controller mapping."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    axis: int = Field(ge=0)
    invert: bool = False


class RawLayout(BaseModel):
    """Fallback layout by raw numbers (the common order: 0/1 left stick, 2/3 right stick)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    surge: RawAxisBinding = RawAxisBinding(axis=1, invert=True)
    yaw: RawAxisBinding = RawAxisBinding(axis=0)
    heave: RawAxisBinding = RawAxisBinding(axis=3, invert=True)
    sway: RawAxisBinding = RawAxisBinding(axis=2)
    arm: int = Field(0, ge=0)
    disarm: int = Field(1, ge=0)
    stop: int = Field(7, ge=0)
    mode_manual: int = Field(2, ge=0)
    mode_assist: int = Field(3, ge=0)
    mode_continuous: int = Field(4, ge=0)
    mode_assist_rate: int = Field(5, ge=0)
    mode_assist_turn: int = Field(6, ge=0)


class JoystickConfig(BaseModel):
    """Which device to use and how to read it."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    device: int | str | None = Field(
        None,
        description="SDL device index, or a case-insensitive substring of the device name; "
        "None takes the first device that appears.",
    )
    layout: JoystickLayout = JoystickLayout()
    raw_layout: RawLayout = RawLayout()

    @field_validator("device", mode="before")
    @classmethod
    def _index_from_digits(cls, value: object) -> object:
        """`--input joystick:1` arrives as the string "1": that is an index, not a name."""
        if isinstance(value, str):
            value = value.strip()
            if value.isdigit():
                return int(value)
            return value or None
        return value


def init_sdl() -> None:
    """Prepare SDL for headless joystick input; call before anything else touches pygame.

    The dummy video driver needs no display; background events let a process without a focused
    window still receive controller input.
    """
    os.environ["SDL_VIDEODRIVER"] = "dummy"
    os.environ["SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS"] = "1"
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    import pygame
    import pygame._sdl2.controller as sdl_controller

    pygame.display.init()  # the event queue lives in the video subsystem
    pygame.joystick.init()
    sdl_controller.init()


MODE_BUTTONS: tuple[tuple[str, Mode], ...] = tuple(
    (row.joystick_button, Mode(row.wire)) for row in FLIGHT_MODE_TABLE
    if Mode(row.wire) in PILOT_MODES
)
"""Each mode's button field in a layout, in the order a press is looked for (the first held
button wins)."""


def read_layout(layout: JoystickLayout | RawLayout, axis: Callable[[Any], float],
                button: Callable[[Any], bool]) -> Sticks:
    """The sticks and buttons of `layout` through a device's readers: `axis(binding)` and
    `button(key)` (a standard-mapped controller's names, or a bare joystick's numbers)."""
    return Sticks(
        surge_norm=axis(layout.surge),
        sway_norm=axis(layout.sway),
        heave_norm=axis(layout.heave),
        yaw_norm=axis(layout.yaw),
        arm=button(layout.arm),
        # The emergency stop is a disarm: the pilot service sends it as a StopCommand.
        disarm=button(layout.disarm) or button(layout.stop),
        mode_request=next((m for name, m in MODE_BUTTONS if button(getattr(layout, name))), None),
    )


def _norm(value: float, invert: bool) -> float:
    value = max(-1.0, min(1.0, value))
    return (-value if invert else value) + 0.0  # + 0.0 turns -0.0 into 0.0


@dataclass
class _Device:
    """An opened device: a standard-mapped controller, or a bare joystick."""

    joystick: pygame.joystick.JoystickType
    controller: sdl_controller.Controller | None
    name: str

    @property
    def instance_id(self) -> int:
        return self.joystick.get_instance_id()

    def read(self, config: JoystickConfig) -> Sticks:
        if self.controller is not None:
            c = self.controller
            return read_layout(
                config.layout,
                lambda b: _norm(c.get_axis(AXIS_INDEX[b.axis]) / _AXIS_FULL_SCALE, b.invert),
                lambda name: bool(c.get_button(BUTTON_INDEX[name])))
        j = self.joystick
        return read_layout(
            config.raw_layout,
            lambda b: _norm(j.get_axis(b.axis), b.invert) if b.axis < j.get_numaxes() else 0.0,
            lambda i: i < j.get_numbuttons() and bool(j.get_button(i)))

    def close(self) -> None:
        if self.controller is not None:
            self.controller.quit()
        self.joystick.quit()


class JoystickSource:
    """Pilot source for a game controller; neutral while no matching device is connected."""

    def __init__(
        self, config: JoystickConfig | None = None, *, device: int | str | None = None
    ) -> None:
        """Open SDL; `device` (index, digits or name substring) overrides `config.device`."""
        config = config if config is not None else JoystickConfig()
        if device is not None:
            config = config.model_copy(update={"device": JoystickConfig(device=device).device})
        self.config = config
        init_sdl()
        import pygame

        self._pygame = pygame
        self._device: _Device | None = None
        self._closed = False
        self._scan()

    @property
    def connected(self) -> bool:
        """True while a device is open."""
        return self._device is not None

    @property
    def device_name(self) -> str | None:
        """Name of the open device, if any."""
        return None if self._device is None else self._device.name

    def _matches(self, index: int, name: str) -> bool:
        want = self.config.device
        if want is None:
            return True
        if isinstance(want, int):
            return index == want
        return want.lower() in name.lower()

    def _try_open(self, index: int) -> bool:
        import pygame._sdl2.controller as sdl_controller

        pg = self._pygame
        try:
            joystick = pg.joystick.Joystick(index)
            name = joystick.get_name()
            if not self._matches(index, name):
                joystick.quit()
                return False
            controller = (
                sdl_controller.Controller(index) if sdl_controller.is_controller(index) else None
            )
        except pg.error:
            return False  # unplugged between the event and the open
        self._device = _Device(joystick=joystick, controller=controller, name=name)
        return True

    def _scan(self) -> None:
        for index in range(self._pygame.joystick.get_count()):
            if self._try_open(index):
                return

    def poll(self, t_s: float) -> Sticks | None:
        """Handle hot-plug events, then read the device (neutral if none). Never ends by itself."""
        if self._closed:
            return None
        pg = self._pygame
        for event in pg.event.get():
            if event.type == pg.JOYDEVICEADDED and self._device is None:
                self._try_open(event.device_index)
            elif (
                event.type == pg.JOYDEVICEREMOVED
                and self._device is not None
                and event.instance_id == self._device.instance_id
            ):
                self._device.close()
                self._device = None
                self._scan()
        if self._device is None:
            return Sticks.neutral()
        return self._device.read(self.config)

    def close(self) -> None:
        """Close the device and shut the SDL subsystems this source started."""
        if self._closed:
            return
        self._closed = True
        if self._device is not None:
            self._device.close()
            self._device = None
        import pygame._sdl2.controller as sdl_controller

        sdl_controller.quit()
        self._pygame.joystick.quit()
        self._pygame.display.quit()
