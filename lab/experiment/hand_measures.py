"""Does the controller fight the hand, and does it give control back? Two measures read from the
motor commands alone (never from the law's own labels or window flags). Pure numpy.

Opposing torque: the yaw torque the six motor commands ask for, through the thruster geometry
(services.common.vehicle.allocation_matrix on command_to_thrust_n: with the corners at 45 deg,
Mz is proportional to (u1 + u3) - (u0 + u2), nose right positive, the yaw stick's sign), set
against the yaw stick. Over the armed samples with the stick clearly deflected
(|yaw| > DEFLECTED_YAW_NORM), the share where Mz points against the stick by more than
OPPOSING_TOL_FRACTION of the full yaw couple. A law that brakes a turn the pilot still asks for,
or that lets a stabiliser push against the stick, is counted; a law that merely gives less
torque than MANUAL (a rate map holding its rate) is not. Limits: it reads commands, not the
lagging thrust (a command the motors never reach still counts), and a pilot who holds the
stick against a turn the blimp is making too fast is asking for that torque, so MANUAL's share
is 0 by construction and the laws' share includes braking that a person might want.

Idle while steady: over the armed samples where the pilot holds the sticks still (every axis
moved less than STEADY_MOVE_NORM over the last STEADY_WINDOW_S) and the vehicle is calm
(|omega_x|, |omega_y|, |omega_z| all below CALM_RATE_RAD_S, true rates), the share where the
motor commands equal what the same sticks give through MANUAL's mixing (sum over the motors of
|throttle - manual| <= IDLE_TOL): the controller is not doing anything the hand alone would not
do. Limits: a law whose own fixed stick map differs from MANUAL's (less planar authority, a
turn-rate map) counts as acting whenever a stick is held, although nothing in it depends on the
measured state, so this is stricter than "no feedback"; the same share against the law's own
map at rest (the experiment's rest shadow) is reported beside it. The calm test uses the true
rates, which the controller does not have.
"""

from __future__ import annotations

import numpy as np

from services.common.vehicle import VehicleParams, allocation_matrix, command_to_thrust_n

DEFLECTED_YAW_NORM = 0.15
"""A yaw stick beyond this is a clear request (twice the pilot's tremor and drift)."""
LIGHT_YAW_NORM = 0.05
"""The same share over every yaw stick beyond this (just past the tremor): a sensitivity
figure. ASSIST_TURN's floor uses DEFLECTED_YAW_NORM as its own threshold by default, so the
share at DEFLECTED_YAW_NORM is met by the law's design; this one also counts the light sticks
the floor leaves to the feedback."""
OPPOSING_TOL_FRACTION = 0.02
"""A yaw torque against the stick counts beyond this fraction of the full yaw couple (below it,
the mixer's rounding and a corner at its floor)."""
STEADY_MOVE_NORM = 0.05
STEADY_WINDOW_S = 0.3
CALM_RATE_RAD_S = 0.05
"""Calm: every body rate below this (the perception threshold of the window measures; a swing of
0.65 deg at the 0.70 Hz pendulum frequency peaks at this pitch rate)."""
IDLE_TOL = 1e-3
"""Sum over the six motors of |throttle - manual| below this is no action (a thousandth of one
motor's range: numerical noise of the mixers, not something a motor or a person would feel)."""

_MZ_ROW = 5


def yaw_torque_n_m(vehicle: VehicleParams, throttle: np.ndarray) -> np.ndarray:
    """Per sample: the yaw torque the motor commands ask for, N m (nose right positive)."""
    thrust = command_to_thrust_n(vehicle, np.asarray(throttle, dtype=float))
    return thrust @ allocation_matrix(vehicle)[_MZ_ROW]


def full_yaw_couple_n_m(vehicle: VehicleParams) -> float:
    """Two corners at full thrust in a pure couple: the largest |Mz| the motors can ask for."""
    row = allocation_matrix(vehicle)[_MZ_ROW, :4]
    return float(np.sum(np.abs(row)) / 2.0 * vehicle.tmax_h_n)


def opposing_torque_mask(vehicle: VehicleParams, throttle: np.ndarray, yaw_stick: np.ndarray,
                         armed: np.ndarray, deflected_norm: float = DEFLECTED_YAW_NORM,
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(deflected, opposing): per sample, the stick is deflected beyond `deflected_norm`
    (armed), and the commanded yaw torque points against it."""
    yaw = np.asarray(yaw_stick, dtype=float)
    deflected = np.asarray(armed, dtype=bool) & (np.abs(yaw) > deflected_norm)
    mz = yaw_torque_n_m(vehicle, throttle)
    against = mz * np.sign(yaw) < -OPPOSING_TOL_FRACTION * full_yaw_couple_n_m(vehicle)
    return deflected, deflected & against


def opposing_torque_share(vehicle: VehicleParams, throttle: np.ndarray, yaw_stick: np.ndarray,
                          armed: np.ndarray, deflected_norm: float = DEFLECTED_YAW_NORM,
                          ) -> float | None:
    deflected, opposing = opposing_torque_mask(vehicle, throttle, yaw_stick, armed,
                                               deflected_norm)
    n = int(np.sum(deflected))
    return float(np.sum(opposing)) / n if n else None


def steady_sticks(t: np.ndarray, sticks: np.ndarray, window_s: float = STEADY_WINDOW_S,
                  move_norm: float = STEADY_MOVE_NORM) -> np.ndarray:
    """Per sample: over the last `window_s` (a full window of history), no axis moved by
    `move_norm` or more (max - min of each axis below it)."""
    t = np.asarray(t, dtype=float)
    s = np.asarray(sticks, dtype=float)
    out = np.zeros(t.size, dtype=bool)
    start = np.searchsorted(t, t - window_s + 1e-9, side="left")
    for k in range(t.size):
        j = int(start[k])
        if t[k] - t[0] + 1e-9 < window_s:
            continue  # not yet a full window of history
        seg = s[j:k + 1]
        out[k] = bool(np.all(seg.max(axis=0) - seg.min(axis=0) < move_norm))
    return out


def calm(rate_body_rad_s: np.ndarray, limit_rad_s: float = CALM_RATE_RAD_S) -> np.ndarray:
    return np.all(np.abs(np.asarray(rate_body_rad_s, dtype=float)) < limit_rad_s, axis=1)


def idle_while_steady_share(t: np.ndarray, sticks: np.ndarray, rate_body_rad_s: np.ndarray,
                            armed: np.ndarray, throttle: np.ndarray,
                            reference_throttle: np.ndarray) -> tuple[float | None, int]:
    """(share of the steady-and-calm armed samples whose motor commands equal the reference's,
    how many such samples)."""
    mask = (np.asarray(armed, dtype=bool) & steady_sticks(t, sticks) & calm(rate_body_rad_s))
    n = int(np.sum(mask))
    if not n:
        return None, 0
    diff = np.sum(np.abs(np.asarray(throttle) - np.asarray(reference_throttle)), axis=1)
    return float(np.sum(diff[mask] <= IDLE_TOL)) / n, n
