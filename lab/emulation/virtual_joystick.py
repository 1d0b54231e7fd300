"""An SDL2 virtual game controller in this process (ctypes into pygame-ce's libSDL2), for tests.

There is no /dev/uinput here, so kernel-level fake devices are impossible; SDL's own virtual
joysticks (`SDL_JoystickAttachVirtual`) reach ordinary pygame code through the same event queue
and standard controller mapping as a real pad. They are visible only inside this process.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
from pathlib import Path

from services.pilot.joystick import AXIS_INDEX, BUTTON_INDEX

_SDL_JOYSTICK_TYPE_GAMECONTROLLER = 1
_SDL_INIT_JOYSTICK = 0x200
_SDL_INIT_GAMECONTROLLER = 0x2000


class VirtualJoystickUnavailableError(RuntimeError):
    """pygame-ce's SDL2 library could not be found or refuses virtual joysticks."""


def find_pygame_sdl2() -> str:
    """Path of the libSDL2 that pygame-ce itself loaded (so both share one SDL instance)."""
    import pygame  # noqa: F401  (loads the bundled libSDL2 into the process)

    maps = Path("/proc/self/maps")
    if maps.exists():
        for line in maps.read_text().splitlines():
            path = line.split()[-1] if line.split() else ""
            name = os.path.basename(path)
            if name.startswith("libSDL2-2") or name.startswith("libSDL2.so"):
                return path
    pygame_dir = Path(sys.modules["pygame"].__file__ or "").parent
    patterns = [
        str(pygame_dir.parent / "pygame_ce.libs" / "libSDL2-2*"),
        str(pygame_dir / ".dylibs" / "libSDL2*"),
        str(pygame_dir / "SDL2.dll"),
    ]
    for pattern in patterns:
        found = sorted(glob.glob(pattern))
        if found:
            return found[0]
    raise VirtualJoystickUnavailableError(f"no libSDL2 found next to pygame in {pygame_dir}")


class VirtualGamepad:
    """A virtual standard game controller (6 axes, 15 buttons); values set by name.

    Axis values are normalised like SDL reports them: sticks -1..1 with "up" negative, triggers
    -1 (released) .. 1. Use as a context manager, or call `detach()`.
    """

    def __init__(self) -> None:
        self._sdl = ctypes.CDLL(find_pygame_sdl2())
        sdl = self._sdl
        sdl.SDL_InitSubSystem.argtypes = [ctypes.c_uint32]
        sdl.SDL_QuitSubSystem.argtypes = [ctypes.c_uint32]
        sdl.SDL_GetError.restype = ctypes.c_char_p
        sdl.SDL_JoystickAttachVirtual.argtypes = [ctypes.c_int] * 4
        sdl.SDL_JoystickAttachVirtual.restype = ctypes.c_int
        sdl.SDL_JoystickDetachVirtual.argtypes = [ctypes.c_int]
        sdl.SDL_JoystickOpen.argtypes = [ctypes.c_int]
        sdl.SDL_JoystickOpen.restype = ctypes.c_void_p
        sdl.SDL_JoystickClose.argtypes = [ctypes.c_void_p]
        sdl.SDL_JoystickInstanceID.argtypes = [ctypes.c_void_p]
        sdl.SDL_JoystickGetDeviceInstanceID.argtypes = [ctypes.c_int]
        sdl.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
        sdl.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
        self._subsystems = _SDL_INIT_JOYSTICK | _SDL_INIT_GAMECONTROLLER
        if sdl.SDL_InitSubSystem(self._subsystems) != 0:
            raise VirtualJoystickUnavailableError(f"SDL_InitSubSystem: {self._error()}")
        index = sdl.SDL_JoystickAttachVirtual(
            _SDL_JOYSTICK_TYPE_GAMECONTROLLER, len(AXIS_INDEX), len(BUTTON_INDEX), 0
        )
        if index < 0:
            sdl.SDL_QuitSubSystem(self._subsystems)
            raise VirtualJoystickUnavailableError(f"SDL_JoystickAttachVirtual: {self._error()}")
        self._handle: int | None = sdl.SDL_JoystickOpen(index)
        if not self._handle:
            sdl.SDL_JoystickDetachVirtual(index)
            sdl.SDL_QuitSubSystem(self._subsystems)
            raise VirtualJoystickUnavailableError(f"SDL_JoystickOpen: {self._error()}")
        self.instance_id: int = sdl.SDL_JoystickInstanceID(self._handle)
        for trigger in ("lefttrigger", "righttrigger"):
            self.set_axis(trigger, -1.0)

    def _error(self) -> str:
        message: bytes | None = self._sdl.SDL_GetError()
        return (message or b"unknown error").decode(errors="replace")

    def __enter__(self) -> VirtualGamepad:
        return self

    def __exit__(self, *exc: object) -> None:
        self.detach()

    def set_axis(self, name: str, value_norm: float) -> None:
        """Set an axis ("leftx", "lefty", ...) to `value_norm` in [-1, 1]."""
        if self._handle is None:
            raise RuntimeError("virtual gamepad is detached")
        raw = round(max(-1.0, min(1.0, value_norm)) * 32767)
        if self._sdl.SDL_JoystickSetVirtualAxis(self._handle, AXIS_INDEX[name], raw) != 0:
            raise RuntimeError(f"SDL_JoystickSetVirtualAxis: {self._error()}")

    def set_button(self, name: str, pressed: bool) -> None:
        """Press or release a button ("a", "b", "x", "y", "back", ...)."""
        if self._handle is None:
            raise RuntimeError("virtual gamepad is detached")
        if (
            self._sdl.SDL_JoystickSetVirtualButton(
                self._handle, BUTTON_INDEX[name], 1 if pressed else 0
            )
            != 0
        ):
            raise RuntimeError(f"SDL_JoystickSetVirtualButton: {self._error()}")

    def detach(self) -> None:
        """Unplug the device (SDL sends the removal event); idempotent."""
        handle, self._handle = self._handle, None
        if handle is None:
            return
        sdl = self._sdl
        self._sdl.SDL_JoystickClose(handle)
        for index in range(sdl.SDL_NumJoysticks()):
            if sdl.SDL_JoystickGetDeviceInstanceID(index) == self.instance_id:
                sdl.SDL_JoystickDetachVirtual(index)
                break
        sdl.SDL_QuitSubSystem(self._subsystems)
