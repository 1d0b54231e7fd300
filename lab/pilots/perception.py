"""What a person watching the blimp gets wrong: noise on the rates and speeds they judge by eye.

People judge motion with an absolute floor and a relative (Weber) error: a slow turn is hard to
tell from none, a fast one is judged to within some fraction of itself. Per decision the pilot
perceives
    rate_seen = rate (1 + weber g1) + floor g2,   velocity_seen = v (1 + weber g3) + floor g(3),
with independent standard normal g (one g3 for the whole velocity vector: a speed misjudged, not
a direction; plus an independent floor per component). Position and heading are left to the
pilot's own heading noise (`ParticipantTraits.heading_noise_rad`).

The defaults (turn-rate floor 0.02 rad/s, speed floor 0.02 m/s, 15 % Weber fraction) are
order-of-magnitude figures for judging a small vehicle's motion by eye at a few metres, chosen
before any flight was measured; they are stated assumptions, not fitted values.
"""

from __future__ import annotations

import dataclasses
import random
from typing import TYPE_CHECKING

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:
    from lab.pilots.scene import PerceivedState


class PerceptionNoise(BaseModel):
    """Errors of a watcher's judgement of turn rate and velocity."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    yaw_rate_floor_rad_s: float = Field(0.02, ge=0.0, description="Std, absolute part.")
    yaw_rate_weber: float = Field(0.15, ge=0.0, le=1.0, description="Std, relative part.")
    velocity_floor_m_s: float = Field(0.02, ge=0.0, description="Std per component.")
    speed_weber: float = Field(0.15, ge=0.0, le=1.0, description="Std of the speed's scale.")


def perceive(state: PerceivedState, noise: PerceptionNoise, rng: random.Random) -> PerceivedState:
    """`state` as the watcher judges it this once (draws 5 normals from `rng`)."""
    rate = state.yaw_rate_rad_s * (1.0 + noise.yaw_rate_weber * rng.gauss(0.0, 1.0))
    rate += noise.yaw_rate_floor_rad_s * rng.gauss(0.0, 1.0)
    scale = 1.0 + noise.speed_weber * rng.gauss(0.0, 1.0)
    velocity = tuple(v * scale + noise.velocity_floor_m_s * rng.gauss(0.0, 1.0)
                     for v in state.velocity_ned_m_s)
    return dataclasses.replace(state, yaw_rate_rad_s=rate,
                               velocity_ned_m_s=(velocity[0], velocity[1], velocity[2]))
