"""The hand between a pilot's decision and the stick: lag, tremor, drift, sampled at 50 Hz.

A person does not put a stick where they decided at once and does not hold it still there:
- second-order lag: the arm and thumb reach a new position in ~150-300 ms (natural frequency
  `natural_frequency_rad_s`, damping `damping_ratio`; 9 rad/s and 0.75 reach 50 % of a step after
  ~0.17 s and 90 % after ~0.30 s, overshoot ~3 %),
- physiological tremor: narrow-band noise around 8-12 Hz, ~0.01-0.03 of full stick (RMS),
- slow drift: the held position wanders (white noise through two first-order lags of
  `drift_time_constant_s` each, so it has no fast content: under 0.5 Hz),
- sampling: the pilot service publishes the stick at 50 Hz, so the output is the stick as it was
  at the latest 50 Hz tick (a zero-order hold between ticks).
The output is clipped to the stick's travel [-1, 1]. When the hand lets go (`contact=False`) the
stick's spring centres it through the same lag and the hand's tremor and drift fade out (time
constant `release_fade_s`), so a released stick reads exactly neutral after the deadband.

Pure: explicit time, a seeded `random.Random`; no wall clock.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from pydantic import BaseModel, ConfigDict, Field, model_validator

AXES = 4
"""surge, sway, heave, yaw (the order of `Sticks`' axes)."""
_TICK_EPS_S = 1e-9


class NeuromuscularParams(BaseModel):
    """One hand: lag, tremor, drift and the publish rate."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    natural_frequency_rad_s: float = Field(9.0, gt=0.0, le=100.0)
    damping_ratio: float = Field(0.75, gt=0.0, lt=1.0, description="Under-damped (< 1).")
    tremor_rms_norm: float = Field(0.02, ge=0.0, le=0.2)
    tremor_centre_hz: float = Field(10.0, gt=0.0)
    tremor_bandwidth_hz: float = Field(
        4.0, gt=0.0, description="-3 dB width of the tremor's resonance (8-12 Hz at the defaults)."
    )
    drift_rms_norm: float = Field(0.02, ge=0.0, le=0.2)
    drift_time_constant_s: float = Field(2.0, gt=0.0, description="Each of the two lags, s.")
    output_rate_hz: float = Field(50.0, gt=0.0, le=1000.0, description="The service's rate.")
    release_fade_s: float = Field(0.1, gt=0.0, description="Tremor/drift fade after letting go.")

    @model_validator(mode="after")
    def _tremor_below_nyquist(self) -> NeuromuscularParams:
        if self.tremor_centre_hz + 0.5 * self.tremor_bandwidth_hz >= 0.5 * self.output_rate_hz:
            raise ValueError("tremor band must lie below half the output rate")
        return self


@dataclass
class _Axis:
    position_norm: float = 0.0
    velocity_norm_s: float = 0.0
    tremor: tuple[float, float] = (0.0, 0.0)  # the AR(2) resonator's last two outputs
    drift_inner: float = 0.0  # the first lag's output (unit variance)
    drift_norm: float = 0.0


def second_order_step(params: NeuromuscularParams, position: float, velocity: float,
                      target: float, dt_s: float) -> tuple[float, float]:
    """Exact solution of x'' + 2 zeta w x' + w^2 x = w^2 target over dt_s (target held)."""
    w, zeta = params.natural_frequency_rad_s, params.damping_ratio
    sigma = zeta * w
    wd = w * math.sqrt(1.0 - zeta * zeta)
    e0 = position - target
    decay = math.exp(-sigma * dt_s)
    c, s = math.cos(wd * dt_s), math.sin(wd * dt_s)
    e = decay * (e0 * c + (velocity + sigma * e0) / wd * s)
    v = decay * (velocity * c - (w * w * e0 + sigma * velocity) / wd * s)
    return target + e, v


class NeuromuscularStick:
    """Four stick axes driven by a hand: `sample(t_s, target, contact)` at any rate >= 50 Hz.

    `target` is the position the pilot has decided on (piecewise constant: it changes when the
    pilot decides); the stick starts moving towards it at `t_s`. Returns the stick as published
    at the latest output tick at or before `t_s` (tick 0 is the first call).
    """

    def __init__(self, params: NeuromuscularParams, rng: random.Random) -> None:
        self.params = params
        self._rng = rng
        self._axes = [_Axis() for _ in range(AXES)]
        self._period_s = 1.0 / params.output_rate_hz
        self._t0_s: float | None = None
        self._state_t_s = 0.0
        self._next_tick = 0
        self._target: tuple[float, ...] = (0.0,) * AXES
        self._contact = 0.0  # 1 = the hand holds the stick (tremor and drift reach it)
        self._contact_target = 0.0
        self._published: tuple[float, ...] = (0.0,) * AXES
        # the tremor: white noise through a two-pole resonator at the tick rate, scaled so its
        # stationary RMS is tremor_rms_norm (the AR(2) variance formula)
        r = math.exp(-math.pi * params.tremor_bandwidth_hz * self._period_s)
        theta = 2.0 * math.pi * params.tremor_centre_hz * self._period_s
        self._a1, self._a2 = 2.0 * r * math.cos(theta), -r * r
        unit_var = (1.0 - self._a2) / ((1.0 + self._a2) * ((1.0 - self._a2) ** 2 - self._a1 ** 2))
        self._tremor_gain = params.tremor_rms_norm / math.sqrt(unit_var)
        # drift: x1 = a x1 + sqrt(1 - a^2) w (unit variance), x2 = a x2 + c x1; two equal poles
        # give var(x2) = c^2 (1 + a^2) / (1 - a^2)^2 for a unit-variance x1 driven that way
        a = math.exp(-self._period_s / params.drift_time_constant_s)
        self._drift_decay = a
        self._drift_inner_gain = math.sqrt(1.0 - a * a)
        self._drift_gain = params.drift_rms_norm * (1.0 - a * a) / math.sqrt(1.0 + a * a)
        self._fade = math.exp(-self._period_s / params.release_fade_s)
        self._warm_up()

    def _warm_up(self) -> None:
        # start the noise processes (nearly) in their stationary state, not at zero
        ticks = int(5.0 * self.params.output_rate_hz * max(
            1.0 / self.params.tremor_bandwidth_hz, 2.0 * self.params.drift_time_constant_s)) + 10
        for _ in range(ticks):
            for axis in self._axes:
                self._advance_tremor(axis)
                self._advance_drift(axis)

    def _advance_drift(self, axis: _Axis) -> float:
        a = self._drift_decay
        axis.drift_inner = a * axis.drift_inner + self._drift_inner_gain * self._rng.gauss(0.0, 1.0)
        axis.drift_norm = a * axis.drift_norm + self._drift_gain * axis.drift_inner
        return axis.drift_norm

    def _advance_tremor(self, axis: _Axis) -> float:
        y1, y2 = axis.tremor
        y = self._a1 * y1 + self._a2 * y2 + self._tremor_gain * self._rng.gauss(0.0, 1.0)
        axis.tremor = (y, y1)
        return y

    def sample(self, t_s: float, target: tuple[float, ...], contact: bool = True
               ) -> tuple[float, ...]:
        """The published stick at t_s; `target` and `contact` take effect from t_s on."""
        if len(target) != AXES:
            raise ValueError(f"target needs {AXES} axes, got {len(target)}")
        if self._t0_s is None:
            self._t0_s = self._state_t_s = t_s
        if t_s < self._state_t_s - _TICK_EPS_S:
            raise ValueError(f"time went back: {t_s} s < {self._state_t_s} s")
        while self._t0_s + self._next_tick * self._period_s <= t_s + _TICK_EPS_S:
            self._tick(self._t0_s + self._next_tick * self._period_s)
            self._next_tick += 1
        self._propagate(t_s)
        self._target = tuple(min(1.0, max(-1.0, float(x))) for x in target)
        self._contact_target = 1.0 if contact else 0.0
        return self._published

    def _propagate(self, t_s: float) -> None:
        dt = t_s - self._state_t_s
        if dt > 0.0:
            for axis, goal in zip(self._axes, self._target, strict=True):
                axis.position_norm, axis.velocity_norm_s = second_order_step(
                    self.params, axis.position_norm, axis.velocity_norm_s, goal, dt)
            self._state_t_s = t_s

    def _tick(self, tick_t_s: float) -> None:
        self._propagate(tick_t_s)
        # contact follows the hand with the fade time constant, one step per tick
        self._contact = self._contact_target + (self._contact - self._contact_target) * self._fade
        out = []
        for axis in self._axes:
            tremor = self._advance_tremor(axis)
            drift = self._advance_drift(axis)
            value = axis.position_norm + self._contact * (tremor + drift)
            out.append(min(1.0, max(-1.0, value)) + 0.0)
        self._published = tuple(out)
