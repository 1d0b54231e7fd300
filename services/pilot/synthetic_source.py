"""`--input synthetic[:N]`: one of the default synthetic participants as the pilot service's source.

N is the participant, 1..len(DEFAULT_PARTICIPANTS) (default 1). The ring comes from
`PilotConfig.ring` and the pilot's random stream from `PilotConfig.synthetic_seed` (the
participant's own seed when None). The pilot arms and never requests a mode: the controller's
initial mode decides the flight mode, so the same pilot flies every mode.
"""

from __future__ import annotations

from typing import Any

from services.common.config import ConfigError
from services.pilot.synthetic import (
    DEFAULT_PARTICIPANTS,
    ParticipantTraits,
    SyntheticPilot,
    SyntheticSource,
)


def participant_traits(arg: str) -> ParticipantTraits:
    """The participant named by `arg` ('' -> 1); a bad number is a one-line ConfigError."""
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
    traits = participant_traits(arg)
    pilot = SyntheticPilot(traits, config.ring, seed=config.synthetic_seed, mode=None, arm=True)
    return SyntheticSource(pilot, end_after_pass_s=config.synthetic_end_after_pass_s)
