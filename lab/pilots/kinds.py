"""Synthetic pilot kinds, selectable by name; each seeded and deterministic (explicit time).

- `discrete`: the original synthetic pilot (lab/pilots/synthetic.py): exact perception
  except heading, sticks that jump to a quantised position at each decision and stay there.
- `analog`: the same decisions, from a watcher's noisy perception of turn rate and speed
  (lab/pilots/perception.py), executed by a hand (lab/pilots/neuromuscular.py): the
  stick moves to each decided position through a second-order lag, with a placement error per
  decision (the participant's `command_noise_norm`, on the axes it deflects), tremor and slow
  drift, published at 50 Hz; the hand lets go after the pass (the stick springs to centre).
- `analog-no-persistence`: `analog` without the yaw-persistence push (people pushing further
  while the blimp does not turn), so a mode that does not turn is not rescued by the pilot.
"""

from __future__ import annotations

import random

from lab.pilots.neuromuscular import NeuromuscularParams, NeuromuscularStick
from lab.pilots.participants import ParticipantTraits
from lab.pilots.perception import PerceptionNoise
from lab.pilots.scene import PerceivedState, TargetRing
from lab.pilots.synthetic import SyntheticPilot
from schemas.common import Mode
from services.pilot.inputs import Sticks

PILOT_KINDS: tuple[str, ...] = ("discrete", "analog", "analog-no-persistence")
DEFAULT_PILOT_KIND = "discrete"


class AnalogPilot:
    """A synthetic pilot's decisions executed by a hand; the `SyntheticPilot` interface."""

    def __init__(self, traits: ParticipantTraits, ring: TargetRing, seed: int | None = None, *,
                 mode: Mode | None = None, arm: bool = True, start_buttons_s: float = 1.0,
                 hand: NeuromuscularParams | None = None,
                 perception: PerceptionNoise | None = None) -> None:
        own_seed = traits.seed if seed is None else seed
        self.decider = SyntheticPilot(traits, ring, own_seed, mode=mode, arm=arm,
                                      start_buttons_s=start_buttons_s,
                                      perception=perception or PerceptionNoise(), analog=True)
        self.hand = NeuromuscularStick(hand or NeuromuscularParams(),
                                       random.Random(f"hand:{own_seed}"))
        self._placement_rng = random.Random(f"placement:{own_seed}")
        self._target: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
        self._decisions_seen = 0

    traits = property(lambda self: self.decider.traits)
    ring = property(lambda self: self.decider.ring)
    passed_t_s = property(lambda self: self.decider.passed_t_s)
    passed = property(lambda self: self.decider.passed)
    decision_times_s = property(lambda self: self.decider.decision_times_s)
    intention_events_t_s = property(lambda self: self.decider.intention_events_t_s)

    def observe(self, t_s: float, state: PerceivedState) -> None:
        self.decider.observe(t_s, state)

    def command(self, t_s: float, observed_state: PerceivedState) -> Sticks:
        self.observe(t_s, observed_state)
        return self.decide(t_s)

    def decide(self, t_s: float) -> Sticks:
        """The stick as the pilot service publishes it at `t_s` (the latest 50 Hz tick)."""
        intent = self.decider.decide(t_s)
        if len(self.decider.decision_times_s) != self._decisions_seen:
            self._decisions_seen = len(self.decider.decision_times_s)
            noise = self.decider.traits.command_noise_norm
            self._target = tuple(
                min(1.0, max(-1.0, v + self._placement_rng.gauss(0.0, noise))) if v != 0.0
                else 0.0
                for v in (intent.surge_norm, intent.sway_norm, intent.heave_norm, intent.yaw_norm))
        surge, sway, heave, yaw = self.hand.sample(t_s, self._target,
                                                   contact=self.decider.holding_sticks(t_s))
        return Sticks(surge_norm=surge, sway_norm=sway, heave_norm=heave, yaw_norm=yaw,
                         arm=intent.arm, disarm=intent.disarm, mode_request=intent.mode_request)


def make_pilot(kind: str, traits: ParticipantTraits, ring: TargetRing, seed: int | None = None,
               *, mode: Mode | None = None, arm: bool = True,
               start_buttons_s: float = 1.0) -> SyntheticPilot | AnalogPilot:
    """The pilot of `kind` (one of PILOT_KINDS); ValueError names the kinds otherwise."""
    if kind == "discrete":
        return SyntheticPilot(traits, ring, seed, mode=mode, arm=arm,
                              start_buttons_s=start_buttons_s)
    if kind == "analog":
        return AnalogPilot(traits, ring, seed, mode=mode, arm=arm, start_buttons_s=start_buttons_s)
    if kind == "analog-no-persistence":
        calm = traits.model_copy(update={"yaw_persistence_norm_per_rad_s": 0.0,
                                         "yaw_persistence_max_norm": 0.0})
        return AnalogPilot(calm, ring, seed, mode=mode, arm=arm, start_buttons_s=start_buttons_s)
    raise ValueError(f"pilot kind {kind!r}: use {', '.join(PILOT_KINDS)}")
