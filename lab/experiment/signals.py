"""Signal measures of the crossing experiment: pure functions of sampled arrays.

RMS and peak, the dominant frequency and the swing band's power share, path length and heading
change, centred and trailing means, the oscillating part of omega_z (omega_z minus its centred
one-swing-period moving average), the release measures and the 'settled slow stick' mask. They
know nothing of the controller; metrics.py applies them to a flight.
"""

from __future__ import annotations

import math

import numpy as np

_TIME_EPS_S = 1e-9

SWING_PERIOD_S = 1.43
"""The gondola's free swing period (0.70 Hz, docs/controller.md): the moving-average length that
separates the oscillating part of omega_z from the commanded turn, and the interval over which
the swing after a release is measured."""
RELEASE_SETTLE_S = 3.0
"""The release measures are taken this long after the pilot lets go (the issue's 3 s)."""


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
