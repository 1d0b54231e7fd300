"""The synthetic participants: one `ParticipantTraits` per person (reaction timing, steering
gains, beliefs, noise, seed) and the five default ones: three like the paper's three, and two
more at the edges of the issue's pilot model (eyes 0.20-0.30 s late, new decisions every
0.25-0.6 s) so a law is judged on more than one kind of hand: a slow, heavily damping
participant with coarse aim (p4) and a quick, under-damped one with a shaky hand (p5). Each keeps
the same gains in every mode: none of them practises a mode."""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

DELAY_FLOOR_S = 0.1
"""No participant reacts faster than this, whatever the jitter draws."""


class ParticipantTraits(BaseModel):
    """One synthetic participant: reaction timing, steering gains, beliefs, noise and seed."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    name: str = "participant"
    delay_mean_s: float = Field(0.20, ge=DELAY_FLOOR_S, le=1.0)
    delay_jitter_s: float = Field(0.02, ge=0.0, le=0.2, description="Std of the delay, s.")
    yaw_gain_norm_per_rad: float = Field(1.2, ge=0.0)
    yaw_rate_gain_norm_per_rad_s: float = Field(1.0, ge=0.0, description="Turn-rate damping.")
    yaw_persistence_norm_per_rad_s: float = Field(
        0.5, ge=0.0, description="Growth of the extra push on a heading error that persists."
    )
    yaw_persistence_max_norm: float = Field(0.6, ge=0.0, le=1.0)
    align_threshold_rad: float = Field(0.4, gt=0.0, le=math.pi, description="No surge beyond.")
    cruise_surge_norm: float = Field(0.6, gt=0.0, le=1.0)
    cruise_speed_m_s: float = Field(
        0.3, gt=0.0, description="The pilot's belief of the speed at cruise stick (feedforward)."
    )
    speed_gain_norm_per_m_s: float = Field(2.0, ge=0.0)
    slow_distance_m: float = Field(2.5, gt=0.0, description="Starts slowing within this range.")
    approach_speed_fraction: float = Field(0.4, gt=0.0, le=1.0)
    lookahead_m: float = Field(
        1.0, gt=0.0, description="How far ahead along the ring's axis the pilot looks up close."
    )
    height_gain_norm_per_m: float = Field(1.0, ge=0.0)
    climb_rate_gain_norm_per_m_s: float = Field(1.5, ge=0.0)
    sway_gain_norm_per_m: float = Field(0.0, ge=0.0)
    sway_damping_norm_per_m_s: float = Field(
        1.0, ge=0.0, description="Sway against a perceived sideways slide."
    )
    command_step_norm: float = Field(0.1, gt=0.0, le=0.5, description="Stick resolution.")
    command_noise_norm: float = Field(0.03, ge=0.0, description="Std of stick noise.")
    heading_noise_rad: float = Field(0.01, ge=0.0, description="Std of heading misperception.")
    seed: int = 0

    @property
    def delay_bounds_s(self) -> tuple[float, float]:
        """Smallest and largest reaction delay this participant can draw, s."""
        lo = max(DELAY_FLOOR_S, self.delay_mean_s - 2.0 * self.delay_jitter_s)
        return lo, max(lo, self.delay_mean_s + 2.0 * self.delay_jitter_s)


DEFAULT_PARTICIPANTS: tuple[ParticipantTraits, ...] = (
    ParticipantTraits(
        name="p1-quick",
        delay_mean_s=0.20,
        delay_jitter_s=0.02,
        yaw_gain_norm_per_rad=1.2,
        yaw_rate_gain_norm_per_rad_s=1.0,
        cruise_surge_norm=0.6,
        command_noise_norm=0.03,
        heading_noise_rad=0.01,
        seed=1,
    ),
    ParticipantTraits(
        name="p2-aggressive",
        delay_mean_s=0.25,
        delay_jitter_s=0.03,
        yaw_gain_norm_per_rad=1.5,
        yaw_rate_gain_norm_per_rad_s=0.8,
        cruise_surge_norm=0.7,
        speed_gain_norm_per_m_s=2.5,
        sway_gain_norm_per_m=0.3,
        command_noise_norm=0.05,
        heading_noise_rad=0.02,
        seed=2,
    ),
    ParticipantTraits(
        name="p3-cautious",
        delay_mean_s=0.30,
        delay_jitter_s=0.04,
        yaw_gain_norm_per_rad=0.9,
        yaw_rate_gain_norm_per_rad_s=1.5,
        align_threshold_rad=0.3,
        cruise_surge_norm=0.5,
        approach_speed_fraction=0.3,
        height_gain_norm_per_m=0.7,
        command_noise_norm=0.08,
        heading_noise_rad=0.03,
        seed=3,
    ),
    # Slow and careful: the longest reaction of the model's range with a wide jitter, low
    # heading gain and strong rate damping (turns late, rarely overshoots), a coarse heading
    # percept; the stick held steady (little noise).
    ParticipantTraits(
        name="p4-slow",
        delay_mean_s=0.30,
        delay_jitter_s=0.05,
        yaw_gain_norm_per_rad=0.8,
        yaw_rate_gain_norm_per_rad_s=1.8,
        yaw_persistence_norm_per_rad_s=0.3,
        align_threshold_rad=0.35,
        cruise_surge_norm=0.5,
        approach_speed_fraction=0.35,
        lookahead_m=1.3,
        command_noise_norm=0.04,
        heading_noise_rad=0.04,
        seed=4,
    ),
    # Quick and jumpy: short reaction, the highest heading gain with the least rate damping
    # (overshoots and corrects), pushes on a persisting error sooner, a shaky placement.
    ParticipantTraits(
        name="p5-jumpy",
        delay_mean_s=0.22,
        delay_jitter_s=0.03,
        yaw_gain_norm_per_rad=1.8,
        yaw_rate_gain_norm_per_rad_s=0.6,
        yaw_persistence_norm_per_rad_s=0.7,
        yaw_persistence_max_norm=0.7,
        align_threshold_rad=0.5,
        cruise_surge_norm=0.65,
        speed_gain_norm_per_m_s=2.2,
        lookahead_m=0.8,
        command_noise_norm=0.06,
        heading_noise_rad=0.015,
        seed=5,
    ),
)
"""Five participants differing in reaction delay, gains and noise (p1-p3 like the paper's)."""
