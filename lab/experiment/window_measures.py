"""Window and automatic-action measures of the crossing experiment: pure functions of arrays.

Two kinds (metrics.py says which measure uses which):
- *human windows*, the same for every variant: `windows_after` (the HUMAN_WINDOW_S after each
  event time) and the experiment's own stick detector `stick_events`;
- the controller's own window labels (`window_*`, the stabiliser shares): claims about its
  mechanism, read from its phase labels;
and the automatic action against a reference throttle (`automatic_action*`).
"""

from __future__ import annotations

import math

import numpy as np

from lab.experiment.flightlog import PHASE_CODE
from lab.experiment.signals import running_median
from schemas.common import WindowPhase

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
IDLE = PHASE_CODE[WindowPhase.IDLE]
STABILISING = PHASE_CODE[WindowPhase.STABILISING]
_TIME_EPS_S = 1e-9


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


def share_outside(mask_outside: np.ndarray, weights: np.ndarray | None = None) -> float | None:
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
