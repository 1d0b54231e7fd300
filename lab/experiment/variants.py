"""What the experiment flies: a variant = a label, a flight mode and parameters on top.

The same law can fly under several settings (the paper's ASSIST under both readings of "control
is handed back", a parameter sweep), so results are keyed by the variant's label, not the mode.

`full_stick_rate_rad_s` is the turn rate a variant's fixed stick map asks for at full yaw stick
(0 for the torque maps of MANUAL and ASSIST, whose windows are meant to stop the rotation): the
"rate the pilot commands" of the window-end measure. It is read from the variant's documented
parameter, not from anything the controller reports.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from schemas.common import Mode


@dataclass(frozen=True)
class Variant:
    label: str
    mode: Mode
    params: MappingProxyType = field(default_factory=lambda: MappingProxyType({}))
    description: str = ""
    rate_param: str | None = None
    """Controller parameter holding the full-stick turn rate, rad/s (rate laws); None: 0."""

    def full_stick_rate_rad_s(self, params: Any) -> float:
        if self.rate_param is None:
            return 0.0
        value: Any = params
        for part in self.rate_param.split("."):
            value = getattr(value, part)
        return float(value)


def _v(label: str, mode: Mode, description: str, params: dict[str, Any] | None = None,
       rate_param: str | None = None) -> Variant:
    return Variant(label, mode, MappingProxyType(dict(params or {})), description, rate_param)


VARIANTS: dict[str, Variant] = {
    v.label: v for v in (
        _v("manual", Mode.MANUAL, "sticks straight to the motors (the paper's baseline)"),
        _v("assist", Mode.ASSIST, "the paper's hybrid controller as the paper states it (the "
           "defaults, preset 'paper'): one window per command event, then the sticks alone"),
        _v("assist-repeat", Mode.ASSIST, "the paper's hybrid controller under preset "
           "held-repeat: windows back to back while a stick is held, PID through the "
           "stabilising phase", {"window.hand_back": "repeat",
                                 "window.pid_in_stabilising_phase": True}),
        _v("assist-literal", Mode.ASSIST, "the paper's hybrid controller, one window per "
           "command event, then the sticks alone (the paper's words; the defaults now)",
           {"window.hand_back": "literal"}),
        _v("assist_rate", Mode.ASSIST_RATE, "yaw stick as a turn-rate request in the window",
           rate_param="assist_rate.max_yaw_rate_rad_s"),
        _v("assist_turn", Mode.ASSIST_TURN, "the default: a turn-rate stick map the pilot owns, "
           "feedback in the window and a fading tail after the sticks centre",
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-classic", Mode.ASSIST_TURN, "ASSIST_TURN as issue 22 measured it "
           "(0.4 rad/s at full stick, linear, 0.85 planar authority, windows back to back "
           "while a stick is held)",
           {"turn.max_yaw_rate_rad_s": 0.4, "turn.expo": 0.0, "turn.shaping": "none",
            "turn.planar_authority_fraction": 0.85, "turn.hand_back": "repeat",
            "turn.opposing_torque_fraction": 1.0, "turn.tail_balance": "hold",
            "turn.release_tail_s": 2.5, "turn.tail_fade_s": 1.5,
            "turn.pitch_kd_n_s_per_rad": 0.45},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-shaped", Mode.ASSIST_TURN, "ASSIST_TURN with the turn authority "
           "measured on the vehicle (1.2 rad/s at full stick, expo keeping 0.4 rad/s per unit "
           "near centre), the pilot's commands ZV-shaped against the swing, MANUAL's planar "
           "authority, one window per command event plus the release tail",
           {"turn.max_yaw_rate_rad_s": 1.2, "turn.expo": 2.0 / 3.0, "turn.shaping": "zv",
            "turn.planar_authority_fraction": 1.0, "turn.hand_back": "literal"},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-hold", Mode.ASSIST_TURN, "ASSIST_TURN as it was before the floor and "
           "the tail's damper: the rate feedback brakes against a held stick "
           "(opposing_torque_fraction 1) and the release tail holds the pitch target until it "
           "has faded (and its 2.5 s tail, ASSIST's Kd)",
           {"turn.opposing_torque_fraction": 1.0, "turn.tail_balance": "hold",
            "turn.release_tail_s": 2.5, "turn.tail_fade_s": 1.5,
            "turn.pitch_kd_n_s_per_rad": 0.45},
           rate_param="turn.max_yaw_rate_rad_s"),
        # The frontier of goals 2-4 (`python -m lab.experiment.frontier`): one setting moved
        # from the default at a time.
        _v("assist_turn-oppose0.3", Mode.ASSIST_TURN, "the default with up to 30 % of the full "
           "yaw couple allowed against a held stick", {"turn.opposing_torque_fraction": 0.3},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-oppose1", Mode.ASSIST_TURN, "the default without the floor: the rate "
           "feedback brakes against a held stick", {"turn.opposing_torque_fraction": 1.0},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-tailhold", Mode.ASSIST_TURN, "the default with a release tail that holds "
           "the pitch target until it has faded", {"turn.tail_balance": "hold"},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-tail1.5", Mode.ASSIST_TURN, "the default with a 1.5 s release tail "
           "(1.0 s fade)", {"turn.release_tail_s": 1.5, "turn.tail_fade_s": 1.0},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-tail3.5", Mode.ASSIST_TURN, "the default with a 3.5 s release tail "
           "(1.5 s fade)", {"turn.release_tail_s": 3.5, "turn.tail_fade_s": 1.5},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-tail2.5", Mode.ASSIST_TURN, "the default with the 2.5 s release tail "
           "(1.5 s fade) of the previous default", {"turn.release_tail_s": 2.5,
                                                     "turn.tail_fade_s": 1.5},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-kd0.45", Mode.ASSIST_TURN, "the default with the balancing Kd of ASSIST "
           "(0.45, the previous default)", {"turn.pitch_kd_n_s_per_rad": 0.45},
           rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-kd0.8", Mode.ASSIST_TURN, "the default with the balancing Kd at 0.8",
           {"turn.pitch_kd_n_s_per_rad": 0.8}, rate_param="turn.max_yaw_rate_rad_s"),
        _v("assist_turn-literal-windows", Mode.ASSIST_TURN, "the default with one window per "
           "command event while a stick is held (turn.hand_back literal), then the stick map "
           "alone", {"turn.hand_back": "literal"}, rate_param="turn.max_yaw_rate_rad_s"),
        _v("continuous", Mode.CONTINUOUS, "always-on stabiliser (the peer)",
           rate_param="continuous.max_yaw_rate_rad_s"),
    )
}
"""Every variant `--modes` accepts, by label."""

DEFAULT_VARIANTS: tuple[str, ...] = ("manual", "assist", "assist-literal", "assist_rate",
                                     "assist_turn", "continuous")
"""The default comparison: every mode, the paper's ASSIST under both readings of "handed back"."""
CANDIDATE = "assist_turn"
"""The default assisted mode the issue's targets judge (the controller's default mode)."""
PAPER = "assist"
"""The paper's ASSIST (the reference the candidate must beat)."""


def register(label: str, mode: Mode, description: str, params: dict[str, Any] | None = None,
             rate_param: str | None = None) -> Variant:
    """Add a variant (a parameter sweep's points); an existing label must not change."""
    v = _v(label, mode, description, params, rate_param)
    old = VARIANTS.get(label)
    if old is not None and old != v:
        raise ValueError(f"variant {label!r} exists with other settings")
    VARIANTS[label] = v
    return v



def pick_candidate(labels: tuple[str, ...] | list[str], wanted: str | None = None) -> str | None:
    """The variant the targets judge: `wanted`, else CANDIDATE, else the first windowed
    (assisted) variant flown, else None."""
    for label in (wanted, CANDIDATE):
        if label is not None and label in labels:
            return label
    return next((v for v in labels if VARIANTS[v].mode not in (Mode.MANUAL, Mode.CONTINUOUS)),
                None)
