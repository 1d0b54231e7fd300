"""`--input synthetic[:N[:KIND]]`: a default synthetic participant as the pilot service's source.

N is the participant, 1..len(DEFAULT_PARTICIPANTS) (default 1); KIND one of
`lab.pilots.kinds.PILOT_KINDS` (default `discrete`, the original pilot). The ring comes from
`PilotConfig.ring`; the kind's own settings (`SyntheticSettings`: seed, give-up and end times)
are the `[synthetic]` table of the pilot's config, `--set synthetic.seed=7`. The pilot arms and
never requests a mode: the controller's initial mode decides the flight mode, so the same pilot
flies every mode.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from lab.pilots.kinds import DEFAULT_PILOT_KIND, PILOT_KINDS, make_pilot
from lab.pilots.participants import DEFAULT_PARTICIPANTS, ParticipantTraits
from lab.pilots.synthetic import SyntheticSource
from services.common.config import ConfigError

INPUT_NAME = "synthetic"
"""The entry point's name (lab/pyproject.toml): `--input synthetic`, the `[synthetic]` table."""


class SyntheticSettings(BaseModel):
    """The synthetic input's own settings: the `[synthetic]` table of the pilot's config."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    seed: int | None = Field(
        None, description="The pilot's random seed; None = the participant's own.")
    end_after_pass_s: float | None = Field(
        None, ge=0, description="The input ends this long after passing, s; None = never.")
    give_up_s: float | None = Field(
        120.0, gt=0, description="The input ends (gives up) if not passed by then, s.")


def settings_of(config: Any) -> SyntheticSettings:
    """The synthetic settings a pilot config gives, or the defaults."""
    given = config.input_settings(INPUT_NAME)
    return given if given is not None else SyntheticSettings()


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


def make_synthetic_source(arg: str, config: Any, *, end_after_pass_s: float | None = None,
                          give_up_s: float | None = None) -> SyntheticSource:
    """The synthetic pilot for `--input synthetic[:N]` with the config's ring and seed; it ends
    `end_after_pass_s` after the pass (default: the config's), and at `give_up_s` if given."""
    traits, kind = parse_synthetic_arg(arg)
    settings = settings_of(config)
    pilot = make_pilot(kind, traits, config.ring, seed=settings.seed, mode=None, arm=True)
    if end_after_pass_s is None:
        end_after_pass_s = settings.end_after_pass_s
    return SyntheticSource(pilot, end_after_pass_s=end_after_pass_s, give_up_s=give_up_s)


class SyntheticInput:
    """`--input synthetic[:N[:KIND]]`, the pilot input kind the lab adds to the product
    (entry point `blimp.pilot_inputs`, `services.plugins.PilotInputKind`)."""

    usage = f"{INPUT_NAME}[:N]"
    flies_to_ring = True
    settings = SyntheticSettings

    def check(self, arg: str) -> None:
        parse_synthetic_arg(arg)

    def make_source(self, arg: str, config: Any) -> SyntheticSource:
        """The pilot service's source: it gives up at `give_up_s`; with `exit_when_done` it
        ends a little after the pass (the session ends with the task)."""
        settings = settings_of(config)
        end_after_pass_s = settings.end_after_pass_s
        if config.exit_when_done and end_after_pass_s is None:
            end_after_pass_s = 2.0
        return make_synthetic_source(arg, config, end_after_pass_s=end_after_pass_s,
                                     give_up_s=settings.give_up_s)


SYNTHETIC = SyntheticInput()
