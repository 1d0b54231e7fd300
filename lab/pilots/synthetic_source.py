"""`--input synthetic[:N[:KIND]]`: a default synthetic participant as the pilot service's source.

N is the participant, 1..len(DEFAULT_PARTICIPANTS) (default 1); KIND one of
`lab.pilots.kinds.PILOT_KINDS` (default `discrete`, the original pilot). The ring comes from
`PilotConfig.ring` and the pilot's random stream from `PilotConfig.synthetic_seed` (the
participant's own seed when None). The pilot arms and never requests a mode: the controller's
initial mode decides the flight mode, so the same pilot flies every mode.
"""

from __future__ import annotations

from typing import Any

from lab.pilots.kinds import DEFAULT_PILOT_KIND, PILOT_KINDS, make_pilot
from lab.pilots.participants import DEFAULT_PARTICIPANTS, ParticipantTraits
from lab.pilots.synthetic import SyntheticSource
from services.common.config import ConfigError


def parse_synthetic_arg(arg: str) -> tuple[ParticipantTraits, str]:
    """(participant, pilot kind) of `N[:KIND]`; a bad one is a one-line ConfigError."""
    number, _, kind = arg.partition(":")
    kind = kind.strip() or DEFAULT_PILOT_KIND
    if kind not in PILOT_KINDS:
        raise ConfigError(f"synthetic:{arg}: pilot kind must be one of {', '.join(PILOT_KINDS)}")
    return _participant(number), kind


def participant_traits(arg: str) -> ParticipantTraits:
    """The participant named by `N[:KIND]` ('' -> 1); a bad number or kind is a one-line
    ConfigError (callers that validate a `--pilot synthetic:...` spec use this)."""
    return parse_synthetic_arg(arg)[0]


def _participant(arg: str) -> ParticipantTraits:
    text = arg.strip() or "1"
    try:
        index = int(text)
    except ValueError:
        index = 0
    if not 1 <= index <= len(DEFAULT_PARTICIPANTS):
        raise ConfigError(
            f"synthetic:{arg}: participant must be 1..{len(DEFAULT_PARTICIPANTS)}"
        )
    return DEFAULT_PARTICIPANTS[index - 1]


def make_synthetic_source(arg: str, config: Any) -> SyntheticSource:
    """The synthetic pilot for `--input synthetic[:N]` with the config's ring and seed."""
    traits, kind = parse_synthetic_arg(arg)
    pilot = make_pilot(kind, traits, config.ring, seed=config.synthetic_seed, mode=None, arm=True)
    return SyntheticSource(pilot, end_after_pass_s=config.synthetic_end_after_pass_s)
