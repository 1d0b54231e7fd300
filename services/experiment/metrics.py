"""Metrics of the crossing experiment: pure functions of a FlightLog's arrays.

The analysed span of a flight runs from arming (the first armed sample) to the ring pass (or
the end of the log when the ring was not passed): that is the piloted flight the paper's
figures show. Every metric uses that span (window ends and automatic action included).
omega_z and omega_y are the true body rates r and q.

The human window is mode-independent: the T_w after each pilot command event found from the
logged sticks by the controller's own `CommandEventDetector` (`human_windows`). Automatic action
is a step whose throttle differs from a shadow MANUAL controller's for the same inputs. The
stabiliser's delivered torque is its command passed through the motors' first-order lag.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from statistics import median
from typing import Any

import numpy as np

from schemas.common import Mode, WindowPhase
from services.common.vehicle import VehicleParams
from services.controller.events import CommandEventDetector
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams
from services.experiment.crossing import PHASE_CODE, FlightLog, participant_name

PERCEPTION_THRESHOLD_RAD_S = 0.05
AUTO_ACTION_TOL = 1e-6
IDLE = PHASE_CODE[WindowPhase.IDLE]
STABILISING = PHASE_CODE[WindowPhase.STABILISING]
_TIME_EPS_S = 1e-9


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def peak_abs(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else float("nan")


DISTINCT_PEAK_RATIO = 3.0
"""A spectral peak counts as a dominant frequency only if its (smoothed) power is at least this
many times the median (smoothed) power of the analysis band; else there is none (NaN)."""
PEAK_BAND_HZ = 3.0
"""Analysis band of the dominant frequency, (0, 3] Hz: the swing (0.70 Hz) and the pilot's
content. Above it the truth rates' spectrum is nearly empty, so a median over the whole
spectrum would make every peak 'distinct'."""
PEAK_SMOOTHING_BINS = 9
"""Moving average over this many periodogram bins (a Daniell estimate; 0.36 Hz for a 25 s
span): one raw bin's power scatters like chi-squared with 2 degrees of freedom, so on raw
bins white noise has a '3x median' peak almost always; smoothed over 9 bins about 1 white-noise
record of 25 s in 10 still passes the 3x rule (measured in tests/experiment/test_metrics.py)."""
SWING_BAND_HZ = (0.5, 0.9)
"""The gondola swing band (free swing 0.70 Hz) for the omega_y power share."""


def power_spectrum(x: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(frequencies, power) of the linearly detrended, Hann-windowed x, DC bin dropped."""
    x = np.asarray(x, dtype=float)
    n = x.size
    if n < 8:
        return np.zeros(0), np.zeros(0)
    k = np.arange(n, dtype=float)
    slope, intercept = np.polyfit(k, x, 1)
    resid = x - (slope * k + intercept)
    if float(np.max(np.abs(resid))) <= 1e-9 * (float(np.max(np.abs(x))) + 1e-300):
        return np.zeros(0), np.zeros(0)  # nothing but a line (round-off is not a spectrum)
    x = resid * np.hanning(n)
    power = np.abs(np.fft.rfft(x)) ** 2
    freqs = np.fft.rfftfreq(n, 1.0 / rate_hz)
    return freqs[1:], power[1:]


def dominant_frequency_hz(x: np.ndarray, rate_hz: float,
                          distinct_ratio: float = DISTINCT_PEAK_RATIO) -> float:
    """Frequency of the distinct peak of x's spectrum, or NaN when there is none.

    Spectrum: `power_spectrum` (linear detrend, Hann window) within (0, PEAK_BAND_HZ]. A peak
    exists only if the spectrum smoothed over PEAK_SMOOTHING_BINS bins has a maximum of at least
    `distinct_ratio` x its median; its frequency is then the largest raw bin's (parabolic
    interpolation on the log power).
    """
    freqs, power = power_spectrum(x, rate_hz)
    band = freqs <= PEAK_BAND_HZ
    freqs, power = freqs[band], power[band]
    if power.size < PEAK_SMOOTHING_BINS + 2 or not np.any(power > 0.0):
        return float("nan")
    smooth = np.convolve(power, np.ones(PEAK_SMOOTHING_BINS) / PEAK_SMOOTHING_BINS, mode="same")
    if float(np.max(smooth)) < distinct_ratio * float(np.median(smooth)):
        return float("nan")
    k = int(np.argmax(power))  # the frequency from the raw bins (smoothing flattens the top)
    df = float(freqs[1] - freqs[0])
    if 0 < k < power.size - 1:
        a, b, c = np.log(power[k - 1:k + 2] + 1e-300)
        denom = a - 2 * b + c
        shift = 0.5 * (a - c) / denom if denom != 0 else 0.0
        return float(freqs[k] + shift * df)
    return float(freqs[k])


def band_power_share(x: np.ndarray, rate_hz: float,
                     band_hz: tuple[float, float] = SWING_BAND_HZ) -> float:
    """Share of the (detrended, Hann-windowed, non-DC) power of x inside `band_hz`; NaN if none."""
    freqs, power = power_spectrum(x, rate_hz)
    total = float(np.sum(power))
    if power.size == 0 or total <= 0.0:
        return float("nan")
    inside = (freqs >= band_hz[0]) & (freqs <= band_hz[1])
    return float(np.sum(power[inside]) / total)


def path_length_m(position: np.ndarray) -> float:
    p = np.asarray(position, dtype=float)
    return float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def heading_change_rad(yaw: np.ndarray) -> float:
    """Net heading change of an unwrapped yaw trace, rad."""
    y = np.unwrap(np.asarray(yaw, dtype=float))
    return float(y[-1] - y[0]) if y.size else 0.0


def window_end_rates(phase: np.ndarray, window_count: np.ndarray, omega_z: np.ndarray,
                     command_yaw: np.ndarray | None = None) -> np.ndarray:
    """|omega_z| at the end of each completed window (the first sample after its last in-window
    sample: the moment the window hands the blimp back or a new window replaces it).

    With `command_yaw`, returns (N, 2): |omega_z| and the yaw stick of the window's command.
    """
    phase, count, wz = np.asarray(phase), np.asarray(window_count), np.asarray(omega_z)
    in_window = phase != IDLE
    ends: list[tuple[float, float]] = []
    for k in range(len(phase) - 1):
        if in_window[k] and (not in_window[k + 1] or count[k + 1] != count[k]):
            ends.append((abs(float(wz[k + 1])),
                         0.0 if command_yaw is None else float(command_yaw[k])))
    out = np.asarray(ends, dtype=float).reshape(-1, 2)
    return out if command_yaw is not None else out[:, 0]


def window_end_rate_errors(phase: np.ndarray, window_count: np.ndarray, omega_z: np.ndarray,
                           r_cmd: np.ndarray) -> np.ndarray:
    """|omega_z - r_cmd| at the end of each completed window (ends as `window_end_rates`), with
    r_cmd the turn rate the controller's stick implied at the window's last sample (ASSIST_RATE).
    """
    phase, count = np.asarray(phase), np.asarray(window_count)
    wz, rc = np.asarray(omega_z, dtype=float), np.asarray(r_cmd, dtype=float)
    in_window = phase != IDLE
    k = np.nonzero(in_window[:-1] & (~in_window[1:] | (count[1:] != count[:-1])))[0]
    return np.abs(wz[k + 1] - rc[k])


def stabiliser_outside_share(phase: np.ndarray, torque: np.ndarray) -> float | None:
    """Commanded: share of the steps with a non-zero stabiliser torque command not in
    STABILISING. The controller only assigns that torque in STABILISING, so this is 0 by
    construction; `delivered_impulse_shares` is the measure that can fail."""
    active = np.abs(np.asarray(torque)) > 0.0
    if not np.any(active):
        return None
    return float(np.mean(np.asarray(phase)[active] != STABILISING))


def automatic_action(throttle: np.ndarray, manual_throttle: np.ndarray,
                     armed: np.ndarray) -> np.ndarray:
    """Per step: the controller's output differs from MANUAL's for the same inputs."""
    diff = np.max(np.abs(np.asarray(throttle) - np.asarray(manual_throttle)), axis=1)
    return (diff > AUTO_ACTION_TOL) & np.asarray(armed, dtype=bool)


def human_windows(t: np.ndarray, sticks: np.ndarray, armed: np.ndarray,
                  params: ControllerParams) -> tuple[np.ndarray, np.ndarray]:
    """(events, in_window) per sample, from the logged sticks alone, the same for every mode.

    The pilot's command events are found with the controller's own `CommandEventDetector`
    (threshold and debounce of `params`); arming is an event too (a button, as in
    `HybridController.is_command_event`). The human window is the T_w = `params.window_s`
    after each event, preempted by the next one; nothing else (no back-to-back repeats, no
    controller phase label) enters it.
    """
    t = np.asarray(t, dtype=float)
    sticks = np.asarray(sticks, dtype=float)
    armed = np.asarray(armed, dtype=bool)
    det = CommandEventDetector(params.event_threshold_norm, params.event_debounce_s)
    events = np.zeros(t.size, dtype=bool)
    in_window = np.zeros(t.size, dtype=bool)
    was_armed = False
    opened: float | None = None
    for k in range(t.size):
        if not armed[k]:
            det.reset()
            was_armed, opened = False, None
            continue
        st = (float(sticks[k, 0]), float(sticks[k, 1]), float(sticks[k, 2]),
              float(sticks[k, 3]))
        events[k] = det.update(float(t[k]), st, forced=not was_armed)
        was_armed = True
        if events[k]:
            opened = float(t[k])
        if opened is not None and float(t[k]) - opened + _TIME_EPS_S < params.window_s:
            in_window[k] = True
    return events, in_window


def lagged_torque_impulse(t: np.ndarray, torque: np.ndarray, tau_s: float) -> np.ndarray:
    """Per interval [t_k, t_k+1): integral of |delivered torque| dt, N m s, with the commanded
    torque (held over the interval) passed through the motors' first-order lag tau_s (exact
    for a step; the last sample has no interval and gets 0)."""
    t = np.asarray(t, dtype=float)
    cmd = np.asarray(torque, dtype=float)
    out = np.zeros(t.size)
    lag = 0.0
    for k in range(t.size - 1):
        dt = float(t[k + 1] - t[k])
        c = float(cmd[k])
        if dt <= 0.0:
            continue
        if tau_s <= 0.0:
            out[k], lag = abs(c) * dt, c
            continue
        d = lag - c  # lag(s) = c + d exp(-s / tau)

        def area(s: float, c: float = c, d: float = d) -> float:
            return c * s + d * tau_s * (1.0 - math.exp(-s / tau_s))

        s0 = dt
        if c != 0.0 and d != 0.0 and 0.0 < -c / d < 1.0:  # lag crosses zero inside
            s0 = min(-tau_s * math.log(-c / d), dt)
        out[k] = abs(area(s0)) + abs(area(dt) - area(s0))
        lag = c + d * math.exp(-dt / tau_s)
    return out


def delivered_impulse_shares(impulse: np.ndarray, phase: np.ndarray,
                             in_window: np.ndarray) -> tuple[float | None, float | None]:
    """Shares of the delivered stabiliser impulse outside STABILISING and outside the human
    window (None when the stabiliser delivered nothing)."""
    imp = np.asarray(impulse, dtype=float)
    total = float(np.sum(imp))
    if total <= 0.0:
        return None, None
    outside_stab = float(np.sum(imp[np.asarray(phase) != STABILISING]) / total)
    outside_human = float(np.sum(imp[~np.asarray(in_window, dtype=bool)]) / total)
    return outside_stab, outside_human


def yaw_authority_limit_rad_s(vehicle: VehicleParams, params: ControllerParams,
                              surge_norm: float, mode: Mode = Mode.MANUAL) -> float:
    """Largest omega_z change one stabilising phase can make at this surge (instant motors),
    with the surge force the mode actually commands (MANUAL: full planar force; ASSIST,
    ASSIST_RATE and CONTINUOUS: `planar_authority_fraction` of it)."""
    mixer = Mixer(vehicle)
    fraction = 1.0 if mode is Mode.MANUAL else params.planar_authority_fraction
    fx = abs(surge_norm) * fraction * mixer.fx_max_n
    return mixer.yaw_authority_n_m(fx, 0.0) / vehicle.inertia_cg_kg_m2[2] * params.stabilising_s


@dataclass
class RunMetrics:
    participant: int
    participant_name: str
    mode: str
    seed: int
    transport: str
    samples: int
    passed: bool
    time_to_pass_s: float | None
    flight_time_s: float
    path_length_m: float
    rms_omega_z_rad_s: float
    peak_omega_z_rad_s: float
    rms_omega_y_rad_s: float
    dominant_omega_y_hz: float
    """NaN when the omega_y spectrum has no distinct peak (see DISTINCT_PEAK_RATIO)."""
    omega_y_swing_band_share: float
    """Share of the omega_y power in the swing band SWING_BAND_HZ."""
    heading_change_deg: float
    turning_floor_rad_s: float
    windows: int
    windows_end_below_threshold_share: float | None
    straight_windows: int
    straight_windows_end_below_threshold_share: float | None
    stabiliser_commanded_outside_stabilising_share: float | None
    """Steps with a stabiliser torque command outside STABILISING (0 by construction)."""
    stabiliser_delivered_impulse_n_m_s: float
    """Integral of |stabiliser torque through the motor lag| over the span, N m s."""
    stabiliser_delivered_outside_stabilising_share: float | None
    stabiliser_delivered_outside_human_window_share: float | None
    human_events: int
    """Pilot command events found from the logged sticks (the same detector in every mode)."""
    armed_time_in_human_window_share: float | None
    automatic_action_steps: int
    automatic_action_outside_human_window_share: float | None
    """Share of the automatic-action steps outside the human windows (mode-independent)."""
    automatic_action_outside_phase_label_share: float | None
    """By the controller's own phase label (IDLE): true by construction, kept for reference."""
    mean_surge_norm: float
    yaw_limit_zero_surge_rad_s: float
    yaw_limit_mean_surge_rad_s: float
    windows_end_near_command_share: float | None = None
    """ASSIST_RATE only: share of windows ending with |omega_z - r_cmd| below the threshold."""

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def run_metrics(log: FlightLog, vehicle: VehicleParams | None = None,
                params: ControllerParams | None = None) -> RunMetrics:
    vehicle = vehicle or VehicleParams()
    params = params or ControllerParams()
    t = log.t
    armed_idx = np.nonzero(log.armed)[0]
    k0 = int(armed_idx[0]) if armed_idx.size else 0
    if log.passed_t_s is not None:
        k1 = int(np.searchsorted(t, log.passed_t_s - 1e-9)) + 1
    else:
        k1 = len(t)
    span = slice(k0, max(k1, k0 + 1))
    rate_hz = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 100.0
    wz, wy = log.rate[span, 2], log.rate[span, 1]
    flight_time = float(t[span][-1] - t[span][0]) if len(t[span]) > 1 else 0.0
    heading = heading_change_rad(log.yaw[span])
    phase, count = log.phase[span], log.window_count[span]
    ends_yaw = window_end_rates(phase, count, log.rate[span, 2], log.command_yaw[span])
    ends = ends_yaw[:, 0]
    straight = ends_yaw[ends_yaw[:, 1] == 0.0, 0]
    armed = np.asarray(log.armed[span], dtype=bool)
    auto = automatic_action(log.throttle[span], log.manual_throttle[span], armed)
    events, in_window = human_windows(t, log.sticks, log.armed, params)
    events, in_window = events[span], in_window[span]
    impulse = lagged_torque_impulse(t, log.stabiliser_torque, vehicle.motor_lag_s)[span]
    delivered_stab, delivered_human = delivered_impulse_shares(impulse, phase, in_window)
    mean_surge = float(np.mean(log.sticks[span, 0])) if len(t[span]) else 0.0
    near_cmd: float | None = None
    if log.mode is Mode.ASSIST_RATE and ends.size:
        err = window_end_rate_errors(phase, count, log.rate[span, 2],
                                     log.sticks[span, 3] * params.assist_rate_max_yaw_rate_rad_s)
        near_cmd = float(np.mean(err < PERCEPTION_THRESHOLD_RAD_S))
    return RunMetrics(
        participant=log.participant,
        participant_name=participant_name(log.participant),
        mode=log.mode.value,
        seed=log.seed,
        transport=log.transport,
        samples=len(t),
        passed=log.passed_t_s is not None,
        time_to_pass_s=(log.passed_t_s - float(t[k0])) if log.passed_t_s is not None else None,
        flight_time_s=flight_time,
        path_length_m=path_length_m(log.position[span]),
        rms_omega_z_rad_s=rms(wz),
        peak_omega_z_rad_s=peak_abs(wz),
        rms_omega_y_rad_s=rms(wy),
        dominant_omega_y_hz=dominant_frequency_hz(wy, rate_hz),
        omega_y_swing_band_share=band_power_share(wy, rate_hz),
        heading_change_deg=math.degrees(heading),
        turning_floor_rad_s=abs(heading) / flight_time if flight_time > 0 else float("nan"),
        windows=int(ends.size),
        windows_end_below_threshold_share=(float(np.mean(ends < PERCEPTION_THRESHOLD_RAD_S))
                                           if ends.size else None),
        straight_windows=int(straight.size),
        straight_windows_end_below_threshold_share=(
            float(np.mean(straight < PERCEPTION_THRESHOLD_RAD_S)) if straight.size else None),
        stabiliser_commanded_outside_stabilising_share=stabiliser_outside_share(
            phase, log.stabiliser_torque[span]),
        stabiliser_delivered_impulse_n_m_s=float(np.sum(impulse)),
        stabiliser_delivered_outside_stabilising_share=delivered_stab,
        stabiliser_delivered_outside_human_window_share=delivered_human,
        human_events=int(np.sum(events)),
        armed_time_in_human_window_share=(float(np.mean(in_window[armed]))
                                          if np.any(armed) else None),
        automatic_action_steps=int(np.sum(auto)),
        automatic_action_outside_human_window_share=(float(np.mean(~in_window[auto]))
                                                     if np.any(auto) else None),
        automatic_action_outside_phase_label_share=(float(np.mean(phase[auto] == IDLE))
                                                    if np.any(auto) else None),
        mean_surge_norm=mean_surge,
        yaw_limit_zero_surge_rad_s=yaw_authority_limit_rad_s(vehicle, params, 0.0, log.mode),
        yaw_limit_mean_surge_rad_s=yaw_authority_limit_rad_s(vehicle, params, mean_surge,
                                                             log.mode),
        windows_end_near_command_share=near_cmd,
    )


# --- aggregates ------------------------------------------------------------------------------
@dataclass
class Target:
    name: str
    measured: float | None
    target: str
    ok: bool | None
    note: str = ""

    @property
    def status(self) -> str:
        return "n/a" if self.ok is None else ("PASS" if self.ok else "MISS")


def _by_key(runs: list[RunMetrics]) -> dict[tuple[int, int, str], RunMetrics]:
    return {(r.participant, r.seed, r.mode): r for r in runs}


def _pairs(runs: list[RunMetrics], a: str, b: str) -> list[tuple[RunMetrics, RunMetrics]]:
    idx = _by_key(runs)
    return [(r, idx[(r.participant, r.seed, b)]) for r in runs
            if r.mode == a and (r.participant, r.seed, b) in idx]


def _median(values: list[float]) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return float(median(values)) if values else None


def comparison(runs: list[RunMetrics], a: str, b: str) -> dict[str, Any]:
    """Mode a against baseline b over matching (participant, seed) pairs."""
    pairs = _pairs(runs, a, b)
    both = [(x, y) for x, y in pairs if x.passed and y.passed]
    b_passed = [(x, y) for x, y in pairs if y.passed]
    return {
        "pairs": len(pairs),
        "median_rms_omega_z_ratio": _median([x.rms_omega_z_rad_s / y.rms_omega_z_rad_s
                                             for x, y in pairs if y.rms_omega_z_rad_s > 0]),
        "median_rms_omega_y_ratio": _median([x.rms_omega_y_rad_s / y.rms_omega_y_rad_s
                                             for x, y in pairs if y.rms_omega_y_rad_s > 0]),
        "median_dominant_omega_y_hz": _median([x.dominant_omega_y_hz for x, _ in pairs]),
        "baseline_median_dominant_omega_y_hz": _median([y.dominant_omega_y_hz for _, y in pairs]),
        "median_omega_y_swing_band_share": _median([x.omega_y_swing_band_share
                                                    for x, _ in pairs]),
        "baseline_median_omega_y_swing_band_share": _median([y.omega_y_swing_band_share
                                                             for _, y in pairs]),
        "passes": sum(x.passed for x, _ in pairs),
        "baseline_passes": sum(y.passed for _, y in pairs),
        "passes_every_baseline_ring": all(x.passed for x, _ in b_passed),
        "median_time_ratio": _median([x.time_to_pass_s / y.time_to_pass_s for x, y in both]),
        "max_time_ratio": max((x.time_to_pass_s / y.time_to_pass_s for x, y in both),
                              default=None),
    }


def _max(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return max(values) if values else None


def mode_summary(runs: list[RunMetrics], mode: str) -> dict[str, Any]:
    rs = [r for r in runs if r.mode == mode]
    windows = sum(r.windows for r in rs)
    below = sum(round((r.windows_end_below_threshold_share or 0.0) * r.windows) for r in rs)
    straight = sum(r.straight_windows for r in rs)
    straight_below = sum(round((r.straight_windows_end_below_threshold_share or 0.0)
                               * r.straight_windows) for r in rs)
    near = [r for r in rs if r.windows_end_near_command_share is not None]
    near_windows = sum(r.windows for r in near)
    near_below = sum(round(r.windows_end_near_command_share * r.windows) for r in near)
    return {
        "runs": len(rs),
        "passes": sum(r.passed for r in rs),
        "median_rms_omega_z_rad_s": _median([r.rms_omega_z_rad_s for r in rs]),
        "max_peak_omega_z_rad_s": max((r.peak_omega_z_rad_s for r in rs), default=None),
        "median_peak_omega_z_rad_s": _median([r.peak_omega_z_rad_s for r in rs]),
        "median_rms_omega_y_rad_s": _median([r.rms_omega_y_rad_s for r in rs]),
        "median_dominant_omega_y_hz": _median([r.dominant_omega_y_hz for r in rs]),
        "distinct_omega_y_peaks": sum(math.isfinite(r.dominant_omega_y_hz) for r in rs),
        "median_omega_y_swing_band_share": _median([r.omega_y_swing_band_share for r in rs]),
        "median_time_to_pass_s": _median([r.time_to_pass_s for r in rs if r.passed]),
        "median_turning_floor_rad_s": _median([r.turning_floor_rad_s for r in rs]),
        "max_stabiliser_commanded_outside_stabilising_share": _max(
            [r.stabiliser_commanded_outside_stabilising_share for r in rs]),
        "max_stabiliser_delivered_outside_stabilising_share": _max(
            [r.stabiliser_delivered_outside_stabilising_share for r in rs]),
        "median_stabiliser_delivered_outside_stabilising_share": _median(
            [r.stabiliser_delivered_outside_stabilising_share for r in rs]),
        "max_stabiliser_delivered_outside_human_window_share": _max(
            [r.stabiliser_delivered_outside_human_window_share for r in rs]),
        "median_stabiliser_delivered_outside_human_window_share": _median(
            [r.stabiliser_delivered_outside_human_window_share for r in rs]),
        "windows": windows,
        "windows_end_below_threshold_share": below / windows if windows else None,
        "straight_windows": straight,
        "straight_windows_end_below_threshold_share": (straight_below / straight
                                                       if straight else None),
        "median_human_events": _median([float(r.human_events) for r in rs]),
        "median_armed_time_in_human_window_share": _median(
            [r.armed_time_in_human_window_share for r in rs]),
        "median_automatic_action_outside_human_window_share": _median(
            [r.automatic_action_outside_human_window_share for r in rs]),
        "median_automatic_action_outside_phase_label_share": _median(
            [r.automatic_action_outside_phase_label_share for r in rs]),
        "median_yaw_limit_zero_surge_rad_s": _median([r.yaw_limit_zero_surge_rad_s for r in rs]),
        "median_yaw_limit_mean_surge_rad_s": _median([r.yaw_limit_mean_surge_rad_s for r in rs]),
        "windows_end_near_command_share": near_below / near_windows if near_windows else None,
    }


def targets(runs: list[RunMetrics], mode: Mode = Mode.ASSIST) -> list[Target]:
    """The issue's targets for ASSIST (or `mode`) against MANUAL, measured; never tuned to pass."""
    m = Mode.MANUAL.value
    a = mode.value
    name = a.upper()
    vs = comparison(runs, a, m)
    s = mode_summary(runs, a)
    out: list[Target] = []

    def add(name: str, value: float | None, text: str, ok: bool | None, note: str = "") -> None:
        out.append(Target(name, value, text, ok, note))

    r = vs["median_rms_omega_z_ratio"]
    add(f"median RMS omega_z ratio {name}/MANUAL", r, "<= 0.35", None if r is None else r <= 0.35)
    p = s["max_peak_omega_z_rad_s"]
    add(f"{name} peak |omega_z| (max over runs), rad/s", p, "<= 0.25",
        None if p is None else p <= 0.25)
    ry = vs["median_rms_omega_y_ratio"]
    red = None if ry is None else 1.0 - ry
    add("RMS omega_y reduction vs MANUAL (median)", red, ">= 0.50",
        None if red is None else red >= 0.5,
        f"omega_y power in the {SWING_BAND_HZ[0]}-{SWING_BAND_HZ[1]} Hz swing band (median): "
        f"{_pct(vs['median_omega_y_swing_band_share'])} vs MANUAL "
        f"{_pct(vs['baseline_median_omega_y_swing_band_share'])}; distinct omega_y peaks: "
        f"{s['distinct_omega_y_peaks']}/{s['runs']} runs")
    tr = vs["max_time_ratio"]
    ok_ring = vs["passes_every_baseline_ring"] and (tr is None or tr <= 1.5)
    add(f"{name} passes every ring MANUAL passes, max time ratio", tr,
        "all passed, <= 1.5x", ok_ring if vs["baseline_passes"] else None,
        f"{name} {vs['passes']}/{vs['pairs']}, MANUAL {vs['baseline_passes']}/{vs['pairs']}")
    o = s["max_stabiliser_delivered_outside_stabilising_share"]
    add(f"delivered stabiliser yaw impulse outside STABILISING ({name}, max share)", o, "0 %",
        None if o is None else o == 0.0,
        f"through the {VehicleParams().motor_lag_s * 1000:.0f} ms motor lag; median "
        f"{_pct(s['median_stabiliser_delivered_outside_stabilising_share'], 1)}; outside the "
        f"human window: max {_pct(s['max_stabiliser_delivered_outside_human_window_share'], 1)}"
        f", median {_pct(s['median_stabiliser_delivered_outside_human_window_share'], 1)}; "
        f"commanded torque outside STABILISING: "
        f"{_pct(s['max_stabiliser_commanded_outside_stabilising_share'], 1)} (by construction)")
    w = s["windows_end_below_threshold_share"]
    near = s["windows_end_near_command_share"]
    add(f"windows ending |omega_z| < {PERCEPTION_THRESHOLD_RAD_S} rad/s ({name}, pooled)", w,
        ">= 0.90", None if w is None else w >= 0.9,
        f"{s['windows']} windows; of the {s['straight_windows']} opened with the yaw stick "
        f"centred: {_pct(s['straight_windows_end_below_threshold_share'])}"
        + ("" if near is None else f"; ending |omega_z - r_cmd| < {PERCEPTION_THRESHOLD_RAD_S}:"
           f" {_pct(near)}"))
    return out


def _pct(x: float | None, digits: int = 0) -> str:
    return "-" if x is None else f"{100 * x:.{digits}f} %"


def aggregate(runs: list[RunMetrics]) -> dict[str, Any]:
    modes = sorted({r.mode for r in runs})
    m, a, c = Mode.MANUAL.value, Mode.ASSIST.value, Mode.CONTINUOUS.value
    out = {
        "modes": {mode: mode_summary(runs, mode) for mode in modes},
        "assist_vs_manual": comparison(runs, a, m),
        "continuous_vs_manual": comparison(runs, c, m),
        "assist_vs_continuous": comparison(runs, a, c),
        "targets": [{**asdict(t), "status": t.status} for t in targets(runs)],
    }
    ar = Mode.ASSIST_RATE.value
    if ar in modes:  # the variant: only when flown, so the default report is unchanged
        out.update({
            "assist_rate_vs_manual": comparison(runs, ar, m),
            "assist_rate_vs_continuous": comparison(runs, ar, c),
            "assist_rate_vs_assist": comparison(runs, ar, a),
            "targets_assist_rate": [{**asdict(t), "status": t.status}
                                    for t in targets(runs, Mode.ASSIST_RATE)],
        })
    return out
