"""Metrics of the crossing experiment: pure functions of a FlightLog's arrays.

Every measure is defined from outside the controller being judged: the truth the plant
reports, the pilot's own decisions, the logged sticks, and counterfactual controllers fed the
same pilot stream. Only the window measures (`windows_*`) read the controller's own phase labels,
because they are claims about its own mechanism. Every measure's limits are printed with the
tables (report.py, `RULES`).

Spans: *piloted* = arming to the ring pass (the paper's figures); *whole* = arming to the end of
the log, which includes the release (the pilot lets go at its first decision that sees the pass
and the sticks stay centred to the end, >= 5 s). omega_z and omega_y are the true body rates r, q.

Human windows (the same for every variant, both mode-independent):
- *pilot*: the HUMAN_WINDOW_S after each of the pilot's intention events (arm press, a decision
  that moved some axis >= 0.1 from the last intention, the release): the synthetic pilot knows
  when it decided, so this is ground truth of intention;
- *sticks*: the HUMAN_WINDOW_S after each event of the experiment's own stick detector: the
  logged (mapped) sticks' centred 100 ms running median moving >= STICK_EVENT_NORM on some axis
  from its value at the last event, or arming.

Automatic action: at each armed step, |throttle - rest_throttle| summed over the six motors,
where rest_throttle is the same variant's output for the same pilot stream with its IMU reading
a vehicle at rest (level, not rotating): what the law does with the sticks alone through its
own fixed stick map. A step acts automatically when that exceeds AUTO_ACTION_TOL; its amount is
the sum. Shares outside a human window are given by steps and by amount.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from statistics import median
from typing import Any

import numpy as np

from schemas.common import Mode, WindowPhase
from services.common.vehicle import VehicleParams
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams
from services.experiment.crossing import PHASE_CODE, FlightLog, participant_name
from services.experiment.variants import VARIANTS

PERCEPTION_THRESHOLD_RAD_S = 0.05
AUTO_ACTION_TOL = 1e-6
HUMAN_WINDOW_S = 0.2
"""The paper's perception-reaction window T_w, the experiment's own constant (not the
controller's parameter, which a law may change)."""
STICK_EVENT_NORM = 0.05
"""A stick event: the trailing-mean stick moved this far on some axis since the last one."""
STICK_SMOOTHING_S = 0.1
"""Centred running median of the sticks for the stick detector: about one period of 10 Hz
tremor (a sinusoid's median over a period is its centre), while a step stays a step at its own
time (a mean would spread it into one event per 0.05 of its height)."""
SWING_PERIOD_S = 1.43
"""The gondola's free swing period (0.70 Hz, docs/controller.md): the moving-average length that
separates the oscillating part of omega_z from the commanded turn, and the interval over which
the swing after a release is measured."""
RELEASE_SETTLE_S = 3.0
"""The release measures are taken this long after the pilot lets go (the issue's 3 s)."""
FAST_TURN_RAD_S = 0.25
"""The peak |omega_z| target's exception: samples where the stick asks for a faster turn."""
STOP_ALLOWANCE_S = 0.4
"""A diagnostic beside that target (not the target): the time a turn the stick just asked for
needs to slow below FAST_TURN_RAD_S, from the physics alone: from 0.5 rad/s (the fastest full-stick
rate of any variant) at the 0.71 rad/s^2 yaw authority of surge 0.4 (docs/controller.md) that is
0.35 s, plus the 50 ms motor lag. A sample counts as 'settled slow' when the stick has asked for
< FAST_TURN_RAD_S over the whole preceding STOP_ALLOWANCE_S."""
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


def automatic_action(throttle: np.ndarray, reference_throttle: np.ndarray,
                     armed: np.ndarray) -> np.ndarray:
    """Per step: the controller's output differs from the reference's for the same inputs."""
    return automatic_action_amount(throttle, reference_throttle, armed) > AUTO_ACTION_TOL


def automatic_action_amount(throttle: np.ndarray, reference_throttle: np.ndarray,
                            armed: np.ndarray) -> np.ndarray:
    """Per step: sum over the motors of |throttle - reference| (0 when disarmed)."""
    diff = np.sum(np.abs(np.asarray(throttle) - np.asarray(reference_throttle)), axis=1)
    return np.where(np.asarray(armed, dtype=bool), diff, 0.0)


def windows_after(t: np.ndarray, events_t_s: np.ndarray,
                  window_s: float = HUMAN_WINDOW_S) -> np.ndarray:
    """Per sample: inside [e, e + window_s) of some event time e."""
    t = np.asarray(t, dtype=float)
    ev = np.sort(np.asarray(events_t_s, dtype=float))
    if ev.size == 0:
        return np.zeros(t.size, dtype=bool)
    k = np.searchsorted(ev, t + _TIME_EPS_S, side="right") - 1  # the latest event at or before
    ok = k >= 0
    out = np.zeros(t.size, dtype=bool)
    out[ok] = t[ok] - ev[k[ok]] + _TIME_EPS_S < window_s
    return out


def running_median(x: np.ndarray, n: int) -> np.ndarray:
    """Median over a centred window of n samples (n odd; the ends padded with the edge
    values), along axis 0."""
    x = np.asarray(x, dtype=float)
    half = n // 2
    pad = [(half, half)] + [(0, 0)] * (x.ndim - 1)
    windows = np.lib.stride_tricks.sliding_window_view(np.pad(x, pad, mode="edge"), 2 * half + 1,
                                                       axis=0)
    return np.median(windows, axis=-1)


def trailing_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Mean of the last n samples (fewer at the start), along axis 0."""
    x = np.asarray(x, dtype=float)
    c = np.cumsum(np.concatenate([np.zeros((1, *x.shape[1:])), x]), axis=0)
    k = np.arange(1, x.shape[0] + 1)
    lo = np.maximum(k - n, 0)
    counts = (k - lo).reshape(-1, *([1] * (x.ndim - 1)))
    return (c[k] - c[lo]) / counts


def centred_mean(x: np.ndarray, n: int) -> np.ndarray:
    """Mean over a centred window of n samples (shortened at the ends)."""
    x = np.asarray(x, dtype=float)
    c = np.concatenate([[0.0], np.cumsum(x)])
    k = np.arange(x.size)
    lo = np.maximum(k - n // 2, 0)
    hi = np.minimum(k + (n - n // 2), x.size)
    return (c[hi] - c[lo]) / (hi - lo)


def oscillating_part(x: np.ndarray, rate_hz: float, period_s: float = SWING_PERIOD_S) -> np.ndarray:
    """x minus its centred moving average over one period: what is not the slow trend."""
    n = max(1, int(round(period_s * rate_hz)))
    return np.asarray(x, dtype=float) - centred_mean(x, n)


def stick_events(t: np.ndarray, sticks: np.ndarray, armed: np.ndarray,
                 threshold_norm: float = STICK_EVENT_NORM,
                 smoothing_s: float = STICK_SMOOTHING_S) -> np.ndarray:
    """Per sample: an event of the experiment's own stick detector (module docstring)."""
    t = np.asarray(t, dtype=float)
    armed = np.asarray(armed, dtype=bool)
    rate_hz = 1.0 / float(np.median(np.diff(t))) if t.size > 1 else 100.0
    smooth = running_median(np.asarray(sticks, dtype=float),
                            max(1, int(round(smoothing_s * rate_hz))) | 1)
    events = np.zeros(t.size, dtype=bool)
    ref: np.ndarray | None = None
    for k in range(t.size):
        if not armed[k]:
            ref = None
            continue
        if ref is None or float(np.max(np.abs(smooth[k] - ref))) >= threshold_norm - 1e-12:
            events[k] = True
            ref = smooth[k].copy()
    return events


def release_measures(t: np.ndarray, pitch: np.ndarray, omega_z: np.ndarray,
                     release_t_s: float | None, settle_s: float = RELEASE_SETTLE_S,
                     period_s: float = SWING_PERIOD_S) -> tuple[float | None, float | None]:
    """(pitch swing in deg, max |omega_z|) over one swing period starting `settle_s` after the
    release: swing = half the pitch's peak-to-peak there. None when the log is too short."""
    if release_t_s is None or pitch is None:
        return None, None
    t = np.asarray(t, dtype=float)
    start = release_t_s + settle_s
    if t.size == 0 or t[-1] < start + period_s - 0.5 * (t[1] - t[0] if t.size > 1 else 0.0):
        return None, None
    sel = (t >= start - _TIME_EPS_S) & (t <= start + period_s + _TIME_EPS_S)
    p = np.asarray(pitch, dtype=float)[sel]
    return (math.degrees(0.5 * float(np.max(p) - np.min(p))),
            float(np.max(np.abs(np.asarray(omega_z, dtype=float)[sel]))))


def settled_slow(t: np.ndarray, slow: np.ndarray, allowance_s: float) -> np.ndarray:
    """Per sample: `slow` at every sample in (t - allowance_s, t] (and since the log began)."""
    t = np.asarray(t, dtype=float)
    slow = np.asarray(slow, dtype=bool)
    idx = np.arange(t.size)
    last_fast = np.maximum.accumulate(np.where(~slow, idx, -1)) if t.size else idx
    out = slow.copy()
    has = last_fast >= 0
    out[has] &= t[has] - t[last_fast[has]] >= allowance_s - _TIME_EPS_S
    return out


def window_stats(phase: np.ndarray, window_count: np.ndarray) -> tuple[int, int]:
    """(windows seen, of them with at least one STABILISING step), by the controller's labels:
    a window is a run of non-IDLE steps with one window_count."""
    phase, count = np.asarray(phase), np.asarray(window_count)
    in_window = phase != IDLE
    if not np.any(in_window):
        return 0, 0
    ids = count[in_window]
    stab = phase[in_window] == STABILISING
    # a new window starts where the count changes or a non-window gap ends
    starts = np.ones(ids.size, dtype=bool)
    idx = np.nonzero(in_window)[0]
    starts[1:] = (ids[1:] != ids[:-1]) | (idx[1:] != idx[:-1] + 1)
    group = np.cumsum(starts) - 1
    with_stab = np.zeros(int(group[-1]) + 1, dtype=bool)
    np.logical_or.at(with_stab, group, stab)
    return int(with_stab.size), int(np.sum(with_stab))


def _share(mask_outside: np.ndarray, weights: np.ndarray | None = None) -> float | None:
    """Share (by count, or by weight) of the selected items that are outside."""
    if weights is None:
        return float(np.mean(mask_outside)) if mask_outside.size else None
    total = float(np.sum(weights))
    return float(np.sum(weights[mask_outside]) / total) if total > 0.0 else None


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
    """The variant's label (variants.py)."""
    flight_mode: str
    pilot_kind: str
    seed: int
    transport: str
    samples: int
    passed: bool
    time_to_pass_s: float | None
    flight_time_s: float
    path_length_m: float
    # piloted span (arming -> pass)
    rms_omega_z_rad_s: float
    osc_rms_omega_z_rad_s: float
    """RMS of omega_z minus its centred SWING_PERIOD_S moving average."""
    peak_omega_z_rad_s: float
    peak_omega_z_slow_stick_rad_s: float | None
    """Peak |omega_z| over the samples where the stick asks for < FAST_TURN_RAD_S (the
    variant's own full-stick rate times the yaw stick; torque maps ask for 0)."""
    peak_omega_z_settled_slow_stick_rad_s: float | None
    """The same over the samples where the stick has asked for < FAST_TURN_RAD_S for at least
    STOP_ALLOWANCE_S (a diagnostic: a turn just asked for cannot stop at once)."""
    rms_omega_y_rad_s: float
    dominant_omega_y_hz: float
    """NaN when the omega_y spectrum has no distinct peak (see DISTINCT_PEAK_RATIO)."""
    omega_y_swing_band_share: float
    heading_change_deg: float
    turning_floor_rad_s: float
    mean_abs_yaw_stick_norm: float
    # whole span (arming -> end, the release included)
    whole_rms_omega_z_rad_s: float
    whole_osc_rms_omega_z_rad_s: float
    whole_rms_omega_y_rad_s: float
    # release (sticks centred after the pass)
    release_t_s: float | None
    release_pitch_swing_deg: float | None
    """Half the pitch's peak-to-peak over one swing period starting RELEASE_SETTLE_S after it."""
    release_max_omega_z_rad_s: float | None
    # windows, by the controller's own labels (piloted span)
    windows: int
    windows_with_stabilising_share: float | None
    windows_end_below_threshold_share: float | None
    windows_end_near_command_share: float | None
    """|omega_z - r_cmd| < PERCEPTION_THRESHOLD at the window's end, r_cmd from the stick map."""
    armed_time_idle_share: float | None
    stabiliser_delivered_outside_stabilising_share: float | None
    stabiliser_delivered_outside_pilot_window_share: float | None
    # human windows (mode-independent; piloted span)
    pilot_events: int
    stick_events: int
    armed_time_in_pilot_window_share: float | None
    armed_time_in_stick_window_share: float | None
    # automatic action (state-dependent) over the whole span
    automatic_action_steps: int
    automatic_action_amount: float
    auto_outside_pilot_window_share: float | None
    """By amount (the headline measure)."""
    auto_outside_pilot_window_steps_share: float | None
    auto_outside_stick_window_share: float | None
    auto_outside_stick_window_steps_share: float | None
    differs_from_manual_outside_stick_window_steps_share: float | None
    """The old measure (any difference from a shadow MANUAL), for reference."""
    self_reported_auto_outside_pilot_window_share: float | None
    """The law's own report of its state-dependent demand, share by amount outside the pilot
    windows (in process only): the controller's definition, a cross-check, not the measure."""
    mean_surge_norm: float
    yaw_limit_zero_surge_rad_s: float
    yaw_limit_mean_surge_rad_s: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _nan_to_none(x: float) -> float | None:
    return x if math.isfinite(x) else None


def run_metrics(log: FlightLog, vehicle: VehicleParams | None = None,
                params: ControllerParams | None = None) -> RunMetrics:
    vehicle = vehicle or VehicleParams()
    params = params or ControllerParams()
    variant = VARIANTS.get(log.label)
    full_rate = variant.full_stick_rate_rad_s(params) if variant is not None else 0.0
    t = log.t
    n = len(t)
    armed_idx = np.nonzero(log.armed)[0]
    k0 = int(armed_idx[0]) if armed_idx.size else 0
    passed = log.passed_t_s
    k1 = n if passed is None else int(np.searchsorted(t, passed - 1e-9)) + 1
    span = slice(k0, max(k1, k0 + 1))
    whole = slice(k0, max(n, k0 + 1))
    rate_hz = 1.0 / float(np.median(np.diff(t))) if n > 1 else 100.0
    wz_all, wy_all = log.rate[:, 2], log.rate[:, 1]
    osc_all = oscillating_part(wz_all, rate_hz)
    wz, wy = wz_all[span], wy_all[span]
    flight_time = float(t[span][-1] - t[span][0]) if len(t[span]) > 1 else 0.0
    heading = heading_change_rad(log.yaw[span])
    r_cmd_all = log.sticks[:, 3] * full_rate
    slow = np.abs(r_cmd_all[span]) < FAST_TURN_RAD_S
    settled = settled_slow(t, np.abs(r_cmd_all) < FAST_TURN_RAD_S, STOP_ALLOWANCE_S)[span]
    phase, count = log.phase[span], log.window_count[span]
    ends = window_end_rates(phase, count, wz)
    near = window_end_rate_errors(phase, count, wz, r_cmd_all[span])
    n_windows, n_stab = window_stats(phase, count)
    armed = np.asarray(log.armed, dtype=bool)
    pilot_ev = log.pilot_events_t_s if log.pilot_events_t_s is not None else np.zeros(0)
    in_pilot = windows_after(t, pilot_ev)
    s_events = stick_events(t, log.sticks, armed)
    in_stick = windows_after(t, t[s_events])
    rest = log.rest_throttle if log.rest_throttle is not None else log.manual_throttle
    amount = automatic_action_amount(log.throttle, rest, armed)[whole]
    auto = amount > AUTO_ACTION_TOL
    differs = automatic_action(log.throttle, log.manual_throttle, armed)[whole]
    inp, ins = in_pilot[whole], in_stick[whole]
    impulse = lagged_torque_impulse(t, log.stabiliser_torque, vehicle.motor_lag_s)[span]
    delivered_stab, delivered_pilot = delivered_impulse_shares(impulse, phase, in_pilot[span])
    armed_span = armed[span]
    mean_surge = float(np.mean(log.sticks[span, 0])) if len(t[span]) else 0.0
    swing, release_wz = release_measures(t, log.pitch, wz_all, log.release_t_s)
    pilot_events_in_span = int(np.sum((pilot_ev >= t[span][0] - 1e-9)
                                      & (pilot_ev <= t[span][-1] + 1e-9))) if n else 0
    return RunMetrics(
        participant=log.participant,
        participant_name=participant_name(log.participant),
        mode=log.label,
        flight_mode=log.mode.value,
        pilot_kind=log.pilot_kind,
        seed=log.seed,
        transport=log.transport,
        samples=n,
        passed=log.passed_t_s is not None,
        time_to_pass_s=(log.passed_t_s - float(t[k0])) if log.passed_t_s is not None else None,
        flight_time_s=flight_time,
        path_length_m=path_length_m(log.position[span]),
        rms_omega_z_rad_s=rms(wz),
        osc_rms_omega_z_rad_s=rms(osc_all[span]),
        peak_omega_z_rad_s=peak_abs(wz),
        peak_omega_z_slow_stick_rad_s=peak_abs(wz[slow]) if np.any(slow) else None,
        peak_omega_z_settled_slow_stick_rad_s=peak_abs(wz[settled]) if np.any(settled) else None,
        rms_omega_y_rad_s=rms(wy),
        dominant_omega_y_hz=dominant_frequency_hz(wy, rate_hz),
        omega_y_swing_band_share=band_power_share(wy, rate_hz),
        heading_change_deg=math.degrees(heading),
        turning_floor_rad_s=abs(heading) / flight_time if flight_time > 0 else float("nan"),
        mean_abs_yaw_stick_norm=float(np.mean(np.abs(log.sticks[span, 3]))) if n else 0.0,
        whole_rms_omega_z_rad_s=rms(wz_all[whole]),
        whole_osc_rms_omega_z_rad_s=rms(osc_all[whole]),
        whole_rms_omega_y_rad_s=rms(wy_all[whole]),
        release_t_s=log.release_t_s,
        release_pitch_swing_deg=swing,
        release_max_omega_z_rad_s=release_wz,
        windows=n_windows,
        windows_with_stabilising_share=n_stab / n_windows if n_windows else None,
        windows_end_below_threshold_share=(float(np.mean(ends < PERCEPTION_THRESHOLD_RAD_S))
                                           if ends.size else None),
        windows_end_near_command_share=(float(np.mean(near < PERCEPTION_THRESHOLD_RAD_S))
                                        if near.size else None),
        armed_time_idle_share=(float(np.mean(phase[armed_span] == IDLE))
                               if np.any(armed_span) and n_windows else None),
        stabiliser_delivered_outside_stabilising_share=delivered_stab,
        stabiliser_delivered_outside_pilot_window_share=delivered_pilot,
        pilot_events=pilot_events_in_span,
        stick_events=int(np.sum(s_events[span])),
        armed_time_in_pilot_window_share=(float(np.mean(in_pilot[span][armed_span]))
                                          if np.any(armed_span) else None),
        armed_time_in_stick_window_share=(float(np.mean(in_stick[span][armed_span]))
                                          if np.any(armed_span) else None),
        automatic_action_steps=int(np.sum(auto)),
        automatic_action_amount=float(np.sum(amount)),
        auto_outside_pilot_window_share=_share(~inp, amount),
        auto_outside_pilot_window_steps_share=_share(~inp[auto]) if np.any(auto) else None,
        auto_outside_stick_window_share=_share(~ins, amount),
        auto_outside_stick_window_steps_share=_share(~ins[auto]) if np.any(auto) else None,
        differs_from_manual_outside_stick_window_steps_share=(
            _share(~ins[differs]) if np.any(differs) else None),
        self_reported_auto_outside_pilot_window_share=(
            _share(~inp, np.asarray(log.self_reported_auto)[whole])
            if log.self_reported_auto is not None else None),
        mean_surge_norm=mean_surge,
        yaw_limit_zero_surge_rad_s=yaw_authority_limit_rad_s(vehicle, params, 0.0, log.mode),
        yaw_limit_mean_surge_rad_s=yaw_authority_limit_rad_s(vehicle, params, mean_surge,
                                                             log.mode),
    )


# --- aggregates ------------------------------------------------------------------------------
@dataclass
class Target:
    name: str
    measured: float | None
    target: str
    ok: bool | None
    note: str = ""
    kind: str = ""

    @property
    def status(self) -> str:
        return "n/a" if self.ok is None else ("met" if self.ok else "MISSED")


def _select(runs: list[RunMetrics], kind: str | None) -> list[RunMetrics]:
    return [r for r in runs if kind is None or r.pilot_kind == kind]


def _pairs(runs: list[RunMetrics], a: str, b: str,
           kind: str | None = None) -> list[tuple[RunMetrics, RunMetrics]]:
    idx = {(r.pilot_kind, r.participant, r.seed, r.mode): r for r in runs}
    return [(r, idx[(r.pilot_kind, r.participant, r.seed, b)]) for r in _select(runs, kind)
            if r.mode == a and (r.pilot_kind, r.participant, r.seed, b) in idx]


def _median(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return float(median(values)) if values else None


def _max(values: list[float | None]) -> float | None:
    values = [v for v in values if v is not None and math.isfinite(v)]
    return max(values) if values else None


def _ratio(x: float | None, y: float | None) -> float | None:
    return x / y if x is not None and y is not None and y > 1e-12 else None  # no 0/0 noise


RATIO_FIELDS = ("rms_omega_z_rad_s", "osc_rms_omega_z_rad_s", "rms_omega_y_rad_s",
                "whole_rms_omega_z_rad_s", "whole_osc_rms_omega_z_rad_s", "whole_rms_omega_y_rad_s")


def comparison(runs: list[RunMetrics], a: str, b: str, kind: str | None = None) -> dict[str, Any]:
    """Variant a against baseline b over matching (pilot kind, participant, seed) pairs."""
    pairs = _pairs(runs, a, b, kind)
    both = [(x, y) for x, y in pairs if x.passed and y.passed]
    b_passed = [(x, y) for x, y in pairs if y.passed]
    out: dict[str, Any] = {"pairs": len(pairs)}
    for f in RATIO_FIELDS:
        out[f"median_{f}_ratio"] = _median([_ratio(getattr(x, f), getattr(y, f))
                                            for x, y in pairs])
    times = [x.time_to_pass_s / y.time_to_pass_s for x, y in both]
    out.update({
        "passes": sum(x.passed for x, _ in pairs),
        "baseline_passes": sum(y.passed for _, y in pairs),
        "passes_every_baseline_ring": all(x.passed for x, _ in b_passed),
        "median_time_ratio": _median(times),
        "max_time_ratio": max(times, default=None),
        "faster_pairs": sum(t < 1.0 for t in times),
        "timed_pairs": len(times),
        "omega_y_better_pairs": sum(x.rms_omega_y_rad_s < y.rms_omega_y_rad_s for x, y in pairs),
        "omega_z_better_pairs": sum(x.rms_omega_z_rad_s < y.rms_omega_z_rad_s for x, y in pairs),
    })
    return out


def _pooled(rs: list[RunMetrics], share: str, count: str) -> float | None:
    n = sum(getattr(r, count) for r in rs if getattr(r, share) is not None)
    k = sum(round(getattr(r, share) * getattr(r, count)) for r in rs
            if getattr(r, share) is not None)
    return k / n if n else None


def mode_summary(runs: list[RunMetrics], mode: str, kind: str | None = None) -> dict[str, Any]:
    rs = [r for r in _select(runs, kind) if r.mode == mode]
    med = {f: _median([getattr(r, f) for r in rs]) for f in (
        "rms_omega_z_rad_s", "osc_rms_omega_z_rad_s", "peak_omega_z_rad_s", "rms_omega_y_rad_s",
        "dominant_omega_y_hz", "omega_y_swing_band_share", "turning_floor_rad_s",
        "mean_abs_yaw_stick_norm", "whole_rms_omega_z_rad_s", "whole_osc_rms_omega_z_rad_s",
        "whole_rms_omega_y_rad_s", "release_pitch_swing_deg", "release_max_omega_z_rad_s",
        "armed_time_idle_share", "stabiliser_delivered_outside_stabilising_share",
        "stabiliser_delivered_outside_pilot_window_share", "armed_time_in_pilot_window_share",
        "armed_time_in_stick_window_share", "auto_outside_pilot_window_share",
        "auto_outside_pilot_window_steps_share", "auto_outside_stick_window_share",
        "auto_outside_stick_window_steps_share",
        "differs_from_manual_outside_stick_window_steps_share",
        "self_reported_auto_outside_pilot_window_share", "yaw_limit_zero_surge_rad_s",
        "yaw_limit_mean_surge_rad_s")}
    duration = sum(r.flight_time_s for r in rs)
    return {
        "runs": len(rs),
        "passes": sum(r.passed for r in rs),
        "median_time_to_pass_s": _median([r.time_to_pass_s for r in rs if r.passed]),
        **{f"median_{k}": v for k, v in med.items()},
        "max_peak_omega_z_rad_s": _max([r.peak_omega_z_rad_s for r in rs]),
        "max_peak_omega_z_slow_stick_rad_s": _max([r.peak_omega_z_slow_stick_rad_s for r in rs]),
        "max_peak_omega_z_settled_slow_stick_rad_s": _max(
            [r.peak_omega_z_settled_slow_stick_rad_s for r in rs]),
        "max_release_pitch_swing_deg": _max([r.release_pitch_swing_deg for r in rs]),
        "max_release_max_omega_z_rad_s": _max([r.release_max_omega_z_rad_s for r in rs]),
        "releases": sum(r.release_pitch_swing_deg is not None for r in rs),
        "distinct_omega_y_peaks": sum(math.isfinite(r.dominant_omega_y_hz) for r in rs),
        "windows": sum(r.windows for r in rs),
        "windows_per_s": sum(r.windows for r in rs) / duration if duration > 0 else None,
        "windows_with_stabilising_share": _pooled(rs, "windows_with_stabilising_share",
                                                  "windows"),
        "windows_end_below_threshold_share": _pooled(rs, "windows_end_below_threshold_share",
                                                     "windows"),
        "windows_end_near_command_share": _pooled(rs, "windows_end_near_command_share",
                                                  "windows"),
        "pilot_events_per_s": sum(r.pilot_events for r in rs) / duration if duration else None,
        "stick_events_per_s": sum(r.stick_events for r in rs) / duration if duration else None,
        "max_stabiliser_delivered_outside_stabilising_share": _max(
            [r.stabiliser_delivered_outside_stabilising_share for r in rs]),
    }


def _pct(x: float | None, digits: int = 0) -> str:
    return "-" if x is None else f"{100 * x:.{digits}f} %"


def _le(x: float | None, bound: float) -> bool | None:
    return None if x is None else x <= bound + 1e-12


def targets(runs: list[RunMetrics], kind: str, candidate: str, paper: str = "assist",
            turns: dict[str, Any] | None = None) -> list[Target]:
    """The issue's targets for `candidate` under pilot `kind`, measured; never tuned to pass.

    `turns`: the turn-authority summary (manoeuvres.turn_summary) for the full-stick rates."""
    out: list[Target] = []
    name = candidate.upper()
    modes = {r.mode for r in _select(runs, kind)}

    def add(label: str, value: float | None, goal: str, ok: bool | None, note: str = "") -> None:
        out.append(Target(label, value, goal, ok, note, kind))

    s = mode_summary(runs, candidate, kind)
    if paper in modes and paper != candidate:
        vp = comparison(runs, candidate, paper, kind)
        for label, key, better, of in (
                ("ring time", "median_time_ratio", "faster_pairs", "timed_pairs"),
                ("RMS omega_y", "median_rms_omega_y_rad_s_ratio", "omega_y_better_pairs", "pairs"),
                ("RMS omega_z", "median_rms_omega_z_rad_s_ratio", "omega_z_better_pairs", "pairs")):
            r = vp[key]
            add(f"{name} / {paper.upper()}: {label} (median ratio)", r, "< 1",
                None if r is None else r < 1.0, f"better in {vp[better]} of {vp[of]} pairs")
        a = s["median_auto_outside_pilot_window_share"]
        b = mode_summary(runs, paper, kind)["median_auto_outside_pilot_window_share"]
        add(f"{name} vs {paper.upper()}: automatic action outside the pilot windows (median)",
            a, f"< {paper.upper()}'s", None if a is None or b is None else a < b,
            f"{paper.upper()}: {_pct(b, 1)}")
        if turns is not None:
            ra = _full_stick_rate(turns, candidate, kind)
            rb = _full_stick_rate(turns, paper, kind)
            add(f"{name} vs {paper.upper()}: steady turn rate at full yaw stick, rad/s", ra,
                f"> {paper.upper()}'s", None if ra is None or rb is None else ra > rb,
                f"{paper.upper()}: {_fmt3(rb)}")
    if "continuous" in modes and candidate != "continuous":
        vc = comparison(runs, candidate, "continuous", kind)
        r = vc["median_time_ratio"]
        add(f"{name} / CONTINUOUS: ring time (median ratio)", r, "<= 1.0", _le(r, 1.0),
            f"faster in {vc['faster_pairs']} of {vc['timed_pairs']} pairs; "
            f"max {_fmt3(vc['max_time_ratio'])}")
        for label, key in (("RMS omega_y", "median_rms_omega_y_rad_s_ratio"),
                           ("RMS omega_z", "median_rms_omega_z_rad_s_ratio")):
            r = vc[key]
            add(f"{name} / CONTINUOUS: {label} (median ratio)", r, "<= 1.0", _le(r, 1.0))
        add(f"{name}: share of rings passed", s["passes"] / s["runs"] if s["runs"] else None,
            "1.0 (every ring)", s["passes"] == s["runs"] if s["runs"] else None,
            f"{s['passes']} of {s['runs']}; CONTINUOUS {vc['baseline_passes']} of {vc['pairs']}")
    if "manual" in modes and candidate != "manual":
        vm = comparison(runs, candidate, "manual", kind)
        r = vm["median_rms_omega_z_rad_s_ratio"]
        add(f"{name} / MANUAL: RMS omega_z (median ratio)", r, "<= 0.35", _le(r, 0.35))
        r = vm["median_osc_rms_omega_z_rad_s_ratio"]
        add(f"{name} / MANUAL: RMS of the oscillating part of omega_z (median ratio)", r,
            "<= 0.35", _le(r, 0.35))
        r = vm["median_rms_omega_y_rad_s_ratio"]
        red = None if r is None else 1.0 - r
        add(f"{name} vs MANUAL: RMS omega_y reduction (median)", red, ">= 0.50",
            None if red is None else red >= 0.5)
    p = s["max_peak_omega_z_slow_stick_rad_s"]
    add(f"{name}: peak |omega_z| where the stick asks < {FAST_TURN_RAD_S} rad/s (worst run)", p,
        f"<= {FAST_TURN_RAD_S}", _le(p, FAST_TURN_RAD_S),
        f"median run {_fmt3(s['median_peak_omega_z_rad_s'])} (all samples); worst run where the "
        f"stick asked < {FAST_TURN_RAD_S} for >= {STOP_ALLOWANCE_S:g} s: "
        f"{_fmt3(s['max_peak_omega_z_settled_slow_stick_rad_s'])}")
    sw = s["max_release_pitch_swing_deg"]
    add(f"{name}: pitch swing {RELEASE_SETTLE_S:g} s after release, deg (worst run)", sw,
        "<= 0.2", _le(sw, 0.2), f"median {_fmt3(s['median_release_pitch_swing_deg'])}; "
        f"{s['releases']} releases")
    wz = s["max_release_max_omega_z_rad_s"]
    add(f"{name}: |omega_z| {RELEASE_SETTLE_S:g} s after release, rad/s (worst run)", wz,
        "<= 0.02", _le(wz, 0.02), f"median {_fmt3(s['median_release_max_omega_z_rad_s'])}")
    w = s["windows_with_stabilising_share"]
    add(f"{name}: windows whose stabilising phase runs (pooled)", w, ">= 0.90",
        None if w is None else w >= 0.9, f"{s['windows']} windows")
    w = s["windows_end_near_command_share"]
    add(f"{name}: windows ending within {PERCEPTION_THRESHOLD_RAD_S} rad/s of the commanded rate",
        w, ">= 0.90", None if w is None else w >= 0.9)
    if turns is not None:
        r = _full_stick_rate(turns, candidate, kind)
        add(f"{name}: steady turn rate at full yaw stick (surge 0.4), rad/s", r, ">= 0.25",
            None if r is None else r >= 0.25)
    a = s["median_auto_outside_pilot_window_share"]
    add(f"{name}: automatic action outside the pilot windows (median, by amount)", a,
        "<= 0.05 (moonshot)", _le(a, 0.05),
        f"by steps {_pct(s['median_auto_outside_pilot_window_steps_share'], 1)}; "
        f"the sticks' windows: {_pct(s['median_auto_outside_stick_window_share'], 1)}")
    return out


def _fmt3(x: float | None) -> str:
    return "-" if x is None else f"{x:.3f}"


def _full_stick_rate(turns: dict[str, Any], label: str, kind: str) -> float | None:
    """Median steady rate at full yaw stick for `label` (kind's stick, else the ideal one)."""
    by = turns.get(label, {})
    row = by.get("discrete" if kind == "discrete" else "analog")  # the scripted stick kinds
    if not row:
        return None
    return row.get("1.0", {}).get("median_steady_rate_rad_s")


def aggregate(runs: list[RunMetrics], candidate: str | None = None, paper: str = "assist",
              turns: dict[str, Any] | None = None) -> dict[str, Any]:
    from services.experiment.variants import pick_candidate

    candidate = pick_candidate(list(dict.fromkeys(r.mode for r in runs)), candidate)
    from services.pilot.kinds import PILOT_KINDS

    kinds = sorted({r.pilot_kind for r in runs}, key=PILOT_KINDS.index)
    modes = list(dict.fromkeys(r.mode for r in runs))
    out: dict[str, Any] = {"candidate": candidate, "paper": paper, "kinds": {}}
    for kind in kinds:
        present = [m for m in modes if any(r.mode == m and r.pilot_kind == kind for r in runs)]
        comps = {f"{a}_vs_{b}": comparison(runs, a, b, kind)
                 for a in present for b in ("manual", "continuous", paper)
                 if a != b and b in present}
        out["kinds"][kind] = {
            "modes": {m: mode_summary(runs, m, kind) for m in present},
            "comparisons": comps,
            "targets": [{**asdict(t), "status": t.status}
                        for t in targets(runs, kind, candidate, paper, turns)]
            if candidate is not None and candidate in present else [],
        }
    return out
