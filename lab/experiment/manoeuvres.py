"""Scripted manoeuvres beside the crossing: held-stick turn authority and a stick sweep.

Each manoeuvre is a stick script (arm for 1 s, then targets by time), flown in process like a
crossing flight (crossing.fly_in_process) from the start pose, in one variant, on one plant seed.
The sticks are either exactly the script (`discrete`: a perfect stick) or the script as targets
of a hand (`analog`: lab/pilots/neuromuscular.py, lag, tremor and drift, 50 Hz, seeded by
the run's seed); the perception of a pilot plays no part in a script, so the analog kinds share
one stick.

- turn: surge 0.4 from 1 s; at TURN_START_S the yaw stick to a level held TURN_HOLD_S (4 s);
  then every stick centred (the release) until the end. Measured: heading change over the hold,
  steady rate = mean omega_z over its last second, peak |omega_z| in it; 3 s after the release,
  the pitch swing and |omega_z| (metrics.release_measures).
- sweep: surge 0.4 from 1 s; the yaw stick a chirp of amplitude 0.6 from 0.1 to 1.0 Hz over
  SWEEP_S; then released. Measured in the chirp: windows per second and the share whose
  stabilising phase runs (the controller's labels), RMS omega_y, RMS and peak omega_z, the lag
  of omega_z behind the stick (cross-correlation peak), automatic action outside the sticks'
  human windows.
"""

from __future__ import annotations

import math
import random
from dataclasses import asdict, dataclass
from statistics import median
from typing import Any

import numpy as np

from lab.experiment.crossing import (
    PHASE_CODE,
    CrossingConfig,
    RawFlight,
    fly_in_process,
    shadow_throttle,
)
from lab.experiment.metrics import (
    automatic_action_amount,
    release_measures,
    rms,
    stick_events,
    window_stats,
    windows_after,
)
from lab.experiment.variants import VARIANTS
from lab.pilots.neuromuscular import NeuromuscularParams, NeuromuscularStick
from schemas.truth import VehicleTruth
from services.common.vehicle import VehicleParams
from services.pilot.inputs import Sticks
from services.pilot.mapping import StickMapper, StickMapping

ARM_S = 1.0
SURGE = 0.4
TURN_LEVELS: tuple[float, ...] = (0.3, 0.6, 1.0)
TURN_START_S = 4.0
TURN_HOLD_S = 4.0
RELEASE_TAIL_S = 5.0
SWEEP_START_S = 4.0
SWEEP_S = 12.0
SWEEP_AMPLITUDE = 0.6
SWEEP_HZ = (0.1, 1.0)
STICK_KINDS: tuple[str, ...] = ("discrete", "analog")
"""Scripted sticks: perfect, or through a hand (the analog pilot kinds share it)."""


def stick_kind_of(pilot_kind: str) -> str:
    return "discrete" if pilot_kind == "discrete" else "analog"


def turn_targets(level: float, t_s: float) -> tuple[float, float, float, float]:
    if t_s < ARM_S or t_s >= TURN_START_S + TURN_HOLD_S:
        return (0.0, 0.0, 0.0, 0.0)
    yaw = level if t_s >= TURN_START_S else 0.0
    return (SURGE, 0.0, 0.0, yaw)


def sweep_targets(t_s: float) -> tuple[float, float, float, float]:
    end = SWEEP_START_S + SWEEP_S
    if t_s < ARM_S or t_s >= end:
        return (0.0, 0.0, 0.0, 0.0)
    if t_s < SWEEP_START_S:
        return (SURGE, 0.0, 0.0, 0.0)
    s = t_s - SWEEP_START_S
    f0, f1 = SWEEP_HZ
    phase = 2.0 * math.pi * (f0 * s + 0.5 * (f1 - f0) / SWEEP_S * s * s)  # linear chirp
    return (SURGE, 0.0, 0.0, SWEEP_AMPLITUDE * math.sin(phase))


class ScriptedSticks:
    """A script's targets as a pilot: arm for ARM_S, then perfect or hand-made sticks."""

    def __init__(self, targets: Any, stick_kind: str, seed: int,
                 hand: NeuromuscularParams | None = None) -> None:
        self.targets = targets
        self.hand = (NeuromuscularStick(hand or NeuromuscularParams(),
                                        random.Random(f"script-hand:{seed}"))
                     if stick_kind == "analog" else None)

    def __call__(self, t_s: float, _truth: VehicleTruth) -> Sticks:
        goal = self.targets(t_s)
        if self.hand is not None:
            holding = t_s >= ARM_S and any(goal)
            goal = self.hand.sample(t_s, goal, contact=holding)
        return Sticks(surge_norm=goal[0], sway_norm=goal[1], heave_norm=goal[2],
                         yaw_norm=goal[3], arm=t_s < ARM_S)


@dataclass
class ScriptedFlight:
    label: str
    stick_kind: str
    seed: int
    t: np.ndarray
    rate: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    sticks: np.ndarray
    armed: np.ndarray
    phase: np.ndarray
    window_count: np.ndarray
    throttle: np.ndarray
    rest_throttle: np.ndarray


def fly_script(config: CrossingConfig, label: str, seed: int, targets: Any, stick_kind: str,
               duration_s: float) -> ScriptedFlight:
    vehicle = VehicleParams()
    params = config.controller_params_obj(label)
    mode = VARIANTS[label].mode
    raw: RawFlight = fly_in_process(
        vehicle, config.plant_config(seed), params, mode,
        ScriptedSticks(targets, stick_kind, seed), StickMapper(StickMapping()),
        lambda t, _truths: t >= duration_s - 1e-9)
    samples = [(x.header.stamp_s, i, p) for x, i, p in zip(raw.truths, raw.imus, raw.pilots,
                                                            strict=True)]
    return ScriptedFlight(
        label=label, stick_kind=stick_kind, seed=seed,
        t=np.array([x.header.stamp_s for x in raw.truths]),
        rate=np.array([x.rate_body_rad_s for x in raw.truths]),
        yaw=np.array([x.yaw_rad for x in raw.truths]),
        pitch=np.array([x.pitch_rad for x in raw.truths]),
        sticks=np.array([(p.surge_norm, p.sway_norm, p.heave_norm, p.yaw_norm)
                         for p in raw.pilots]),
        armed=np.array([s.armed for s in raw.statuses]),
        phase=np.array([PHASE_CODE[s.window_phase] for s in raw.statuses], dtype=int),
        window_count=np.array([s.window_count for s in raw.statuses], dtype=int),
        throttle=np.array([s.throttle_norm if s.armed else (0.0,) * 6 for s in raw.statuses]),
        rest_throttle=shadow_throttle(vehicle, params, mode, samples, at_rest=True),
    )


@dataclass
class TurnResult:
    mode: str
    flight_mode: str
    stick_kind: str
    level: float
    seed: int
    heading_change_deg: float
    steady_rate_rad_s: float
    peak_omega_z_rad_s: float
    release_pitch_swing_deg: float | None
    release_max_omega_z_rad_s: float | None
    hold_windows: int
    hold_windows_with_stabilising_share: float | None


def turn_flight(config: CrossingConfig, label: str, level: float, seed: int,
                stick_kind: str) -> TurnResult:
    release_s = TURN_START_S + TURN_HOLD_S
    f = fly_script(config, label, seed, lambda t: turn_targets(level, t), stick_kind,
                   release_s + RELEASE_TAIL_S)
    hold = (f.t >= TURN_START_S - 1e-9) & (f.t < release_s - 1e-9)
    last = (f.t >= release_s - 1.0 - 1e-9) & (f.t < release_s - 1e-9)
    yaw = np.unwrap(f.yaw[hold])
    swing, wz = release_measures(f.t, f.pitch, f.rate[:, 2], release_s)
    n, n_stab = window_stats(f.phase[hold], f.window_count[hold])
    return TurnResult(
        mode=label, flight_mode=VARIANTS[label].mode.value, stick_kind=stick_kind, level=level,
        seed=seed, heading_change_deg=math.degrees(float(yaw[-1] - yaw[0])),
        steady_rate_rad_s=float(np.mean(f.rate[last, 2])),
        peak_omega_z_rad_s=float(np.max(np.abs(f.rate[hold, 2]))),
        release_pitch_swing_deg=swing, release_max_omega_z_rad_s=wz, hold_windows=n,
        hold_windows_with_stabilising_share=n_stab / n if n else None)


@dataclass
class SweepResult:
    mode: str
    flight_mode: str
    stick_kind: str
    seed: int
    windows_per_s: float
    windows_with_stabilising_share: float | None
    rms_omega_y_rad_s: float
    rms_omega_z_rad_s: float
    peak_omega_z_rad_s: float
    omega_z_lag_s: float | None
    """Lag of omega_z behind the yaw stick at the cross-correlation peak (0-1.5 s)."""
    auto_outside_stick_window_share: float | None


def sweep_flight(config: CrossingConfig, label: str, seed: int, stick_kind: str) -> SweepResult:
    end = SWEEP_START_S + SWEEP_S
    f = fly_script(config, label, seed, sweep_targets, stick_kind, end + RELEASE_TAIL_S)
    chirp = (f.t >= SWEEP_START_S - 1e-9) & (f.t < end - 1e-9)
    n, n_stab = window_stats(f.phase[chirp], f.window_count[chirp])
    wz, stick = f.rate[chirp, 2], f.sticks[chirp, 3]
    lag: float | None = None
    if np.std(wz) > 1e-9 and np.std(stick) > 1e-9:
        dt = float(np.median(np.diff(f.t)))
        lags = np.arange(0, int(1.5 / dt) + 1)
        a, b = stick - stick.mean(), wz - wz.mean()
        xc = [float(np.dot(a[: a.size - k], b[k:])) for k in lags]
        lag = float(lags[int(np.argmax(xc))] * dt)
    events = stick_events(f.t, f.sticks, f.armed)
    in_win = windows_after(f.t, f.t[events])
    amount = automatic_action_amount(f.throttle, f.rest_throttle, f.armed)[chirp]
    total = float(np.sum(amount))
    return SweepResult(
        mode=label, flight_mode=VARIANTS[label].mode.value, stick_kind=stick_kind, seed=seed,
        windows_per_s=n / SWEEP_S, windows_with_stabilising_share=n_stab / n if n else None,
        rms_omega_y_rad_s=rms(f.rate[chirp, 1]), rms_omega_z_rad_s=rms(wz),
        peak_omega_z_rad_s=float(np.max(np.abs(wz))), omega_z_lag_s=lag,
        auto_outside_stick_window_share=(float(np.sum(amount[~in_win[chirp]]) / total)
                                         if total > 0 else None))


def _med(values: list[float | None]) -> float | None:
    v = [x for x in values if x is not None and math.isfinite(x)]
    return float(median(v)) if v else None


def turn_summary(results: list[TurnResult]) -> dict[str, Any]:
    """{label: {stick_kind: {level: medians and ranges over seeds}}}."""
    out: dict[str, Any] = {}
    for r in results:
        out.setdefault(r.mode, {}).setdefault(r.stick_kind, {}).setdefault(
            f"{r.level:.1f}", []).append(r)
    for label, kinds in out.items():
        for kind, levels in kinds.items():
            for level, rs in levels.items():
                rates = [x.steady_rate_rad_s for x in rs]
                levels[level] = {
                    "seeds": len(rs),
                    "median_heading_change_deg": _med([x.heading_change_deg for x in rs]),
                    "median_steady_rate_rad_s": _med(rates),
                    "min_steady_rate_rad_s": min(rates), "max_steady_rate_rad_s": max(rates),
                    "median_peak_omega_z_rad_s": _med([x.peak_omega_z_rad_s for x in rs]),
                    "max_release_pitch_swing_deg": max(
                        (x.release_pitch_swing_deg for x in rs
                         if x.release_pitch_swing_deg is not None), default=None),
                    "max_release_max_omega_z_rad_s": max(
                        (x.release_max_omega_z_rad_s for x in rs
                         if x.release_max_omega_z_rad_s is not None), default=None),
                    "median_hold_windows_with_stabilising_share": _med(
                        [x.hold_windows_with_stabilising_share for x in rs]),
                }
            out[label][kind] = levels
    return out


def sweep_summary(results: list[SweepResult]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for r in results:
        out.setdefault(r.mode, {}).setdefault(r.stick_kind, []).append(r)
    for label, kinds in out.items():
        for kind, rs in kinds.items():
            kinds[kind] = {"seeds": len(rs), **{
                f"median_{k}": _med([getattr(x, k) for x in rs])
                for k in asdict(rs[0]) if k not in ("mode", "flight_mode", "stick_kind", "seed")}}
        out[label] = kinds
    return out



