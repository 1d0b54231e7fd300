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

Where the measures live: signals.py (RMS, spectra, the oscillating part, the release),
window_measures.py (human windows, the controller's window labels, automatic action), this module
(one flight's RunMetrics), targets.py (aggregates over flights and the issue's targets).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from lab.experiment.flightlog import FlightLog, participant_name
from lab.experiment.hand_measures import (
    LIGHT_YAW_NORM,
    idle_while_steady_share,
    opposing_torque_share,
)
from lab.experiment.signals import (  # noqa: F401  (re-exported: the measures' one entry)
    DISTINCT_PEAK_RATIO,
    PEAK_BAND_HZ,
    PEAK_SMOOTHING_BINS,
    RELEASE_SETTLE_S,
    SWING_BAND_HZ,
    SWING_PERIOD_S,
    band_power_share,
    centred_mean,
    dominant_frequency_hz,
    heading_change_rad,
    oscillating_part,
    path_length_m,
    peak_abs,
    power_spectrum,
    release_measures,
    rms,
    running_median,
    settled_slow,
    trailing_mean,
    wrap_pi,
)
from lab.experiment.variants import VARIANTS
from lab.experiment.window_measures import (  # noqa: F401  (re-exported)
    AUTO_ACTION_TOL,
    HUMAN_WINDOW_S,
    IDLE,
    PERCEPTION_THRESHOLD_RAD_S,
    STABILISING,
    STICK_EVENT_NORM,
    STICK_SMOOTHING_S,
    automatic_action,
    automatic_action_amount,
    delivered_impulse_shares,
    lagged_torque_impulse,
    share_outside,
    stabiliser_outside_share,
    stick_events,
    window_end_rate_errors,
    window_end_rates,
    window_stats,
    windows_after,
)
from schemas.common import Mode
from services.common.vehicle import VehicleParams
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams

FAST_TURN_RAD_S = 0.25
"""The peak |omega_z| target's exception: samples where the stick asks for a faster turn."""
STOP_ALLOWANCE_S = 0.4
"""A diagnostic beside that target (not the target): the time a turn the stick just asked for
needs to slow below FAST_TURN_RAD_S, from the physics alone: from 0.5 rad/s (the fastest full-stick
rate of any variant) at the 0.71 rad/s^2 yaw authority of surge 0.4 (docs/controller.md) that is
0.35 s, plus the 50 ms motor lag. A sample counts as 'settled slow' when the stick has asked for
< FAST_TURN_RAD_S over the whole preceding STOP_ALLOWANCE_S."""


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
    # the hand's view, from the motor commands alone (hand_measures.py)
    opposing_torque_share: float | None = None
    """Piloted span: share of the clearly deflected yaw-stick samples whose commanded yaw torque
    (motor commands through the thruster geometry) points against the stick."""
    opposing_torque_light_share: float | None = None
    """The same over every yaw stick beyond hand_measures.LIGHT_YAW_NORM (sensitivity: the
    default law's floor shares the clear-deflection threshold)."""
    idle_while_steady_share: float | None = None
    """Whole span: share of the steady-stick, calm-vehicle samples whose motor commands equal
    MANUAL's mixing of the same sticks."""
    idle_while_steady_own_map_share: float | None = None
    """The same against the variant's own stick map at rest (the rest shadow), for reference."""
    steady_calm_samples: int = 0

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
    opposing = opposing_torque_share(vehicle, log.throttle[span], log.sticks[span, 3],
                                     armed[span])
    opposing_light = opposing_torque_share(vehicle, log.throttle[span], log.sticks[span, 3],
                                           armed[span], LIGHT_YAW_NORM)
    idle_manual, steady_n = idle_while_steady_share(t[whole], log.sticks[whole], log.rate[whole],
                                                    armed[whole], log.throttle[whole],
                                                    log.manual_throttle[whole])
    idle_own, _ = idle_while_steady_share(t[whole], log.sticks[whole], log.rate[whole],
                                          armed[whole], log.throttle[whole], rest[whole])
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
        auto_outside_pilot_window_share=share_outside(~inp, amount),
        auto_outside_pilot_window_steps_share=share_outside(~inp[auto]) if np.any(auto) else None,
        auto_outside_stick_window_share=share_outside(~ins, amount),
        auto_outside_stick_window_steps_share=share_outside(~ins[auto]) if np.any(auto) else None,
        differs_from_manual_outside_stick_window_steps_share=(
            share_outside(~ins[differs]) if np.any(differs) else None),
        self_reported_auto_outside_pilot_window_share=(
            share_outside(~inp, np.asarray(log.self_reported_auto)[whole])
            if log.self_reported_auto is not None else None),
        mean_surge_norm=mean_surge,
        yaw_limit_zero_surge_rad_s=yaw_authority_limit_rad_s(vehicle, params, 0.0, log.mode),
        yaw_limit_mean_surge_rad_s=yaw_authority_limit_rad_s(vehicle, params, mean_surge,
                                                             log.mode),
        opposing_torque_share=opposing,
        opposing_torque_light_share=opposing_light,
        idle_while_steady_share=idle_manual,
        idle_while_steady_own_map_share=idle_own,
        steady_calm_samples=steady_n,
    )
