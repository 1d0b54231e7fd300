"""Named parameter presets: every departure from the paper's reading of ASSIST has a name.

The defaults of the `window` section are the paper's, literally: one window per command event
(`hand_back = literal`), a new command preempts the window outside its balancing phase
(`protected_s = balancing_s`), the balancing PID in the balancing phase only, control handed back
after T_w = 200 ms even with a stick held. A departure is a preset, set with
`blimp param preset NAME` (a parameter set of the values below, so the usual bounds, locks and
window rule apply) and reported in the status (`param_preset`: the preset the current values
match, `paper` for the defaults, `custom` when the window section matches none).

Laws that declare their own window policy (services/controller/laws/*.py) are not moved by these
presets; they change ASSIST. Pure: no transport, no clock.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

from services.controller.params import ControllerParams, WindowParams

_PAPER = WindowParams()

PRESETS: MappingProxyType[str, MappingProxyType[str, Any]] = MappingProxyType({
    name: MappingProxyType(values) for name, values in {
        "paper": {
            "window.hand_back": _PAPER.hand_back,
            "window.pid_in_stabilising_phase": _PAPER.pid_in_stabilising_phase,
            "window.protected_s": _PAPER.protected_s,
            "window.stabiliser_release_before_end_s": _PAPER.stabiliser_release_before_end_s,
        },
        # Windows back to back while a stick is held (the reading the project flew before):
        # forward flight stays balanced, but the hand never has the vehicle alone.
        "held-repeat": {
            "window.hand_back": "repeat",
            "window.pid_in_stabilising_phase": True,
            "window.protected_s": _PAPER.protected_s,
            "window.stabiliser_release_before_end_s": _PAPER.stabiliser_release_before_end_s,
        },
        # One window per event, with the pitch PID kept on through the stabilising phase (it
        # damps the swing further than the paper's balancing-only PID).
        "pid-through": {
            "window.hand_back": "literal",
            "window.pid_in_stabilising_phase": True,
            "window.protected_s": _PAPER.protected_s,
            "window.stabiliser_release_before_end_s": _PAPER.stabiliser_release_before_end_s,
        },
    }.items()
})
"""Preset name -> the parameter values it sets (dotted names)."""

PAPER_PRESET = "paper"
CUSTOM = "custom"


def preset_values(name: str) -> dict[str, Any]:
    """The values of preset `name`; ValueError names the presets otherwise."""
    if name not in PRESETS:
        raise ValueError(f"preset {name!r}: use {', '.join(PRESETS)}")
    return dict(PRESETS[name])


def _value(params: ControllerParams, dotted: str) -> Any:
    section, _, name = dotted.partition(".")
    return getattr(getattr(params, section), name)


def active_preset(params: ControllerParams) -> str:
    """The preset the current values match (every value it sets), else `custom`."""
    for name, values in PRESETS.items():
        if all(_value(params, k) == v for k, v in values.items()):
            return name
    return CUSTOM
