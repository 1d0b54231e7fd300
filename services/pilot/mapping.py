"""The one stick mapping every pilot input goes through: deadband, expo, scale, rate limit."""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

from services.pilot.inputs import Sticks


class AxisMapping(BaseModel):
    """How one raw axis in [-1, 1] becomes a command in [-1, 1].

    Order: clamp (NaN -> 0), invert, deadband with rescaling, expo, scale, rate limit.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    deadband_norm: float = Field(
        0.05,
        ge=0.0,
        lt=1.0,
        description="Centre band that reads as 0; outside it the output is rescaled so that it "
        "starts at 0 on the band's edge (continuous, no jump) and still reaches 1 at full stick.",
    )
    expo: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="Blend between linear (0) and cubic (1): y = (1 - expo) x + expo x^3, "
        "the RC/QGC convention. Softer near centre, same full-stick value.",
    )
    scale: float = Field(1.0, ge=0.0, le=1.0, description="Gain after expo; full stick gives this.")
    invert: bool = Field(False, description="Flip the sign of the raw axis first.")
    rate_limit_norm_s: float | None = Field(
        None,
        gt=0.0,
        allow_inf_nan=False,
        description="Largest rate (1/s) at which the output may move AWAY from neutral; None = "
        "off. Moves toward neutral are never limited, so a released stick stops at once.",
    )

    def shape(self, raw_norm: float) -> float:
        """The static part of the mapping (everything but the rate limit)."""
        x = raw_norm if math.isfinite(raw_norm) else 0.0
        x = min(1.0, max(-1.0, x))
        if self.invert:
            x = -x
        magnitude = abs(x)
        if magnitude <= self.deadband_norm:
            return 0.0
        magnitude = (magnitude - self.deadband_norm) / (1.0 - self.deadband_norm)
        magnitude = (1.0 - self.expo) * magnitude + self.expo * magnitude**3
        return math.copysign(min(1.0, magnitude * self.scale), x)


class StickMapping(BaseModel):
    """Per-axis mapping. Deadbands follow ArduPilot Blimp (~4-5 % sticks, ~6 % throttle/heave)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    surge: AxisMapping = AxisMapping()
    sway: AxisMapping = AxisMapping()
    heave: AxisMapping = AxisMapping(deadband_norm=0.06)
    yaw: AxisMapping = AxisMapping()


def _rate_limited(previous: float, target: float, max_step: float) -> float:
    """Move from `previous` toward `target`, limiting only motion away from neutral."""
    if previous * target < 0.0:
        previous = 0.0  # crossing zero: the release half is free, the new deflection is limited
    if abs(target) <= abs(previous):
        return target
    return previous + math.copysign(min(abs(target - previous), max_step), target - previous)


class StickMapper:
    """Applies a `StickMapping` to successive raw samples; stateful only for the rate limit.

    The limiter starts at neutral, so the first sample after start-up cannot jump the command.
    Buttons pass through, except that disarm wins over arm when both are held (a disarm, and so
    the emergency stop, also goes out as a StopCommand from the pilot service).
    """

    def __init__(self, mapping: StickMapping | None = None) -> None:
        self.mapping = mapping if mapping is not None else StickMapping()
        self._last_t_s: float | None = None
        self._last = Sticks()

    def reset(self) -> None:
        """Forget the limiter state (output restarts from neutral)."""
        self._last_t_s = None
        self._last = Sticks()

    def apply(self, t_s: float, raw: Sticks) -> Sticks:
        """Map `raw`, sampled at `t_s` (s); times must not decrease between calls."""
        if not math.isfinite(t_s):
            raise ValueError(f"t_s must be finite (got {t_s})")
        if self._last_t_s is not None and t_s < self._last_t_s:
            raise ValueError(f"time went backwards: {t_s} s after {self._last_t_s} s")
        dt_s = 0.0 if self._last_t_s is None else t_s - self._last_t_s
        m = self.mapping

        def axis(cfg: AxisMapping, raw_norm: float, previous: float) -> float:
            target = cfg.shape(raw_norm)
            if cfg.rate_limit_norm_s is None:
                return target
            return _rate_limited(previous, target, cfg.rate_limit_norm_s * dt_s)

        last = self._last
        out = Sticks(
            surge_norm=axis(m.surge, raw.surge_norm, last.surge_norm),
            sway_norm=axis(m.sway, raw.sway_norm, last.sway_norm),
            heave_norm=axis(m.heave, raw.heave_norm, last.heave_norm),
            yaw_norm=axis(m.yaw, raw.yaw_norm, last.yaw_norm),
            arm=raw.arm and not raw.disarm,
            disarm=raw.disarm,
            mode_request=raw.mode_request,
        )
        self._last_t_s = t_s
        self._last = out
        return out
