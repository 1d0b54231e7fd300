"""A hand on an analog stick, for tests: decisions -> second-order lag + tremor + drift, 50 Hz.

Pure and seeded (numpy Generator). Independent of the controller's event detector: it models
what the issue describes (lag 9 rad/s, damping 0.75; 8-12 Hz tremor ~0.02 RMS; slow drift ~0.02
RMS; published at 50 Hz), so the detector is judged against a hand, not against itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PILOT_RATE_HZ = 50.0


@dataclass(frozen=True)
class Hand:
    omega_rad_s: float = 9.0
    damping: float = 0.75
    tremor_rms_norm: float = 0.02
    drift_rms_norm: float = 0.02
    drift_time_constant_s: float = 3.0


def stick_signal(
    decisions: list[tuple[float, float]],
    duration_s: float,
    seed: int,
    hand: Hand = Hand(),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, stick, intended): one axis at 50 Hz; `decisions` are (time, target) steps, sorted."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / PILOT_RATE_HZ
    n = int(round(duration_s * PILOT_RATE_HZ)) + 1
    t = np.arange(n) * dt
    target = np.zeros(n)
    for t0, value in decisions:
        target[t >= t0 - 1e-9] = value
    # Second-order lag of the thumb, integrated finely (10 substeps per sample).
    x = v = 0.0
    w, z = hand.omega_rad_s, hand.damping
    lagged = np.zeros(n)
    h = dt / 10
    for k in range(n):
        lagged[k] = x
        for _ in range(10):
            a = w * w * (target[k] - x) - 2 * z * w * v
            v += a * h
            x += v * h
    # Tremor: five sinusoids at random 8-12 Hz frequencies and phases, scaled to the RMS.
    freqs = rng.uniform(8.0, 12.0, 5)
    phases = rng.uniform(0.0, 2 * math.pi, 5)
    tremor = np.sum(np.sin(2 * math.pi * freqs[:, None] * t[None, :] + phases[:, None]), axis=0)
    tremor *= hand.tremor_rms_norm / math.sqrt(5 / 2)
    # Drift: an Ornstein-Uhlenbeck process with the given RMS and time constant.
    a = math.exp(-dt / hand.drift_time_constant_s)
    drift = np.zeros(n)
    d = rng.normal(0.0, hand.drift_rms_norm)
    for k in range(n):
        drift[k] = d
        d = a * d + math.sqrt(1 - a * a) * hand.drift_rms_norm * rng.normal()
    stick = np.clip(lagged + tremor + drift, -1.0, 1.0)
    return t, stick, target


def random_decisions(
    rng: np.random.Generator, duration_s: float, min_gap_s: float = 0.3, max_gap_s: float = 1.5
) -> list[tuple[float, float]]:
    """A pilot deciding a new stick position every 0.3-1.5 s (some returns to centre)."""
    out: list[tuple[float, float]] = []
    t = 0.5
    while t < duration_s - 0.5:
        value = 0.0 if rng.random() < 0.25 else float(rng.uniform(-1.0, 1.0))
        if not out or abs(value - out[-1][1]) > 0.2:
            out.append((t, value))
        t += float(rng.uniform(min_gap_s, max_gap_s))
    return out
