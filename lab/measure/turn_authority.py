"""How fast may the blimp turn, and how hard may it surge, before the swing grows past the goal?
Measured on the project's physics model with the motors' lag (not a test: prints a table).

    .venv/bin/python -m lab.measure.turn_authority [--swing-rms-rad-s 0.03] [--hold-s 6]

Yaw: for each surge stick (0, 0.4, 0.8 of the full planar force, reached through a ZV shaper and
held SETTLE_S first) and each requested rate r, the turn law's own stick map, open loop: a rate
reference that follows r with `turn.rate_time_constant_s` at most `turn.yaw_accel_rad_s2`, and the
torque that turns the modelled blimp along it (Iz dr/dt + D_z r, the mixer giving what is left
after the surge), held `--hold-s`. Over the hold's last half: the mean yaw rate reached, and the
RMS of the swing rates (omega_x, omega_y with their slow part removed over one swing period: the
oscillation the turn excites, not the steady bank). The largest rate held, per surge: the largest r
reached within 10 % whose swing RMS stays at or below `--swing-rms-rad-s` (the damping goal:
CONTINUOUS's RMS omega_y in the crossing flights is about 0.03 rad/s, so a turn that excites more
than that alone cannot meet it) and whose stop leaves at most `--release-swing-deg` of roll swing 3
s after the stick is centred (the bank of a turn, asin(u r / g), unwinds into the pendulum).
Surge: for each surge stick, a step of force from rest, raw and through a zero-vibration input
shaper on the 1.43 s swing (two steps, T/2 apart, weighted by the damping ratio): the steady
speed, and the pitch swing (half peak-to-peak of pitch minus its moving average) after the step.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from services.common.vehicle import VehicleParams
from services.controller.laws.assist_turn import yaw_drag_n_m_s
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams
from services.driver.physics.model import BlimpModel
from services.driver.physics.state import BlimpState

DT_S = 0.01
SWING_PERIOD_S = 1.43
SWING_DAMPING_RATIO = 0.019
RATES_RAD_S = (0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5, 2.0)
SURGES = (0.0, 0.4, 0.8)
REACHED_FRACTION = 0.9
RELEASE_AFTER_S = 3.0
SETTLE_S = 6.0
"""Straight flight before the turn: the surge through the ZV shaper, so the turn starts from a
steady, unswinging cruise and the swing measured is the turn's own."""


def _moving_average(x: np.ndarray, n: int) -> np.ndarray:
    kernel = np.ones(n) / n
    return np.convolve(np.pad(x, (n // 2, n - 1 - n // 2), mode="edge"), kernel, mode="valid")


def fly_open_loop(vehicle: VehicleParams, force_mz: list[tuple[float, float]]) -> np.ndarray:
    """(N, 6) per step: (omega_x, omega_y, omega_z, pitch, speed, roll) of the model
    driven by the demanded (fx, mz) of each step through the mixer, with the motors' lag."""
    model, mixer = BlimpModel(vehicle), Mixer(vehicle)
    state = BlimpState.make()
    out = np.zeros((len(force_mz), 6))
    for k, (fx, mz) in enumerate(force_mz):
        throttle = np.asarray(mixer.mix(fx, 0.0, 0.0, mz).throttle_norm, dtype=float)
        for _ in range(2):
            state = model.step(state, throttle, DT_S / 2)
        w = state.w_rad_s
        roll, pitch, _ = state.euler_rad
        out[k] = (w[0], w[1], w[2], pitch, float(np.linalg.norm(state.v_m_s[:2])), roll)
    return out


def yaw_turn(vehicle: VehicleParams, params: ControllerParams, surge: float, rate_rad_s: float,
             hold_s: float) -> tuple[float, float, float]:
    """(mean yaw rate over the hold's last half, swing RMS rad/s, roll swing deg 3 s after the
    stick is centred: half peak-to-peak over one period) of one open-loop turn."""
    mixer = Mixer(vehicle)
    iz, drag = vehicle.inertia_cg_kg_m2[2], yaw_drag_n_m_s(vehicle)
    tau, accel_max = params.turn.rate_time_constant_s, params.turn.yaw_accel_rad_s2
    (_, a1), (t2, _) = zv_shaper()
    fx = surge * mixer.fx_max_n
    settle = round(SETTLE_S / DT_S)
    demand = [(fx * (a1 if k * DT_S < t2 else 1.0), 0.0) for k in range(settle)]
    n = round(hold_s / DT_S)
    r_ref = 0.0
    for _ in range(n):
        accel = max(-accel_max, min(accel_max, (rate_rad_s - r_ref) / max(tau, DT_S)))
        r_ref += accel * DT_S
        demand.append((fx, iz * accel + drag * r_ref))
    stop = round((RELEASE_AFTER_S + SWING_PERIOD_S) / DT_S)
    for _ in range(stop):  # the stick centred: the map brings the reference back to rest
        accel = max(-accel_max, min(accel_max, -r_ref / max(tau, DT_S)))
        r_ref += accel * DT_S
        demand.append((fx, iz * accel + drag * r_ref))
    flown = fly_open_loop(vehicle, demand)[settle:]
    rates = flown[:n]
    half = rates[n // 2:]
    m = round(SWING_PERIOD_S / DT_S)
    swing = [rates[:, i] - _moving_average(rates[:, i], m) for i in (0, 1)]
    swing_rms = math.sqrt(float(np.mean(swing[0][n // 2:] ** 2 + swing[1][n // 2:] ** 2)))
    after = flown[n + round(RELEASE_AFTER_S / DT_S):, 5]
    return float(np.mean(half[:, 2])), swing_rms, math.degrees(
        float(after.max() - after.min()) / 2)


def zv_shaper() -> tuple[tuple[float, float], tuple[float, float]]:
    """Zero-vibration shaper on the swing: ((0, A1), (T_d/2, A2))."""
    z = SWING_DAMPING_RATIO
    k = math.exp(-z * math.pi / math.sqrt(1 - z * z))
    half_period = SWING_PERIOD_S / 2 / math.sqrt(1 - z * z)
    return (0.0, 1 / (1 + k)), (half_period, k / (1 + k))


def surge_step(vehicle: VehicleParams, surge: float, shaped: bool,
               hold_s: float) -> tuple[float, float]:
    """(speed at the end m/s, pitch swing half peak-to-peak deg over the last 3 s) of a step."""
    mixer = Mixer(vehicle)
    fx = surge * mixer.fx_max_n
    (_, a1), (t2, _) = zv_shaper()
    n = round(hold_s / DT_S)
    demand = [((fx * (a1 if k * DT_S < t2 else 1.0)) if shaped else fx, 0.0) for k in range(n)]
    out = fly_open_loop(vehicle, demand)
    pitch = out[:, 3]
    m = round(SWING_PERIOD_S / DT_S)
    osc = (pitch - _moving_average(pitch, m))[-round(3.0 / DT_S):]
    return float(out[-1, 4]), math.degrees(float(osc.max() - osc.min()) / 2)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--swing-rms-rad-s", type=float, default=0.03)
    ap.add_argument("--hold-s", type=float, default=6.0)
    ap.add_argument("--release-swing-deg", type=float, default=0.1)
    a = ap.parse_args()
    vehicle, params = VehicleParams(), ControllerParams()
    print(f"yaw: open-loop turn map (tau {params.turn.rate_time_constant_s:g} s, accel <= "
          f"{params.turn.yaw_accel_rad_s2:g} rad/s^2), hold {a.hold_s:g} s; swing goal "
          f"{a.swing_rms_rad_s:g} rad/s RMS")
    print("| surge | requested rad/s | reached rad/s | swing RMS rad/s | roll swing 3 s after "
          "the stop, deg |")
    print("|---|---|---|---|---|")
    for surge in SURGES:
        best = None
        for r in RATES_RAD_S:
            reached, swing, after = yaw_turn(vehicle, params, surge, r, a.hold_s)
            print(f"| {surge:.1f} | {r:.2f} | {reached:.3f} | {swing:.4f} | {after:.3f} |",
                  flush=True)
            if (reached >= REACHED_FRACTION * r and swing <= a.swing_rms_rad_s
                    and after <= a.release_swing_deg):
                best = r
        print(f"| {surge:.1f} | largest held within the goal | {best} | | |")
    print("\nsurge: step from rest, raw and ZV-shaped (swing over the last 3 s of "
          f"{a.hold_s:g} s)")
    print("| surge | speed m/s | swing raw deg | swing shaped deg |")
    print("|---|---|---|---|")
    for surge in (0.2, 0.4, 0.6, 0.8, 1.0):
        v, raw = surge_step(vehicle, surge, False, a.hold_s)
        _, shaped = surge_step(vehicle, surge, True, a.hold_s)
        print(f"| {surge:.1f} | {v:.3f} | {raw:.3f} | {shaped:.3f} |", flush=True)


if __name__ == "__main__":
    main()
