"""Closed loop: the controller flying the physics model (100 Hz control, 200 Hz RK4), fixed seeds.

These are the paper's claims, in simulation: the balancing controller holds the balanced pitch
instead of ringing, the stabilising phases remove yaw rotation, and a held yaw stick turns the
blimp in steps instead of spinning it up. The numbers they print are the ones the report quotes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.closed_loop import LoopResult, constant, run_closed_loop, swing_amplitude_rad
from schemas.common import Mode, WindowPhase
from services.controller.params import ControllerParams, apply_param_update
from services.controller.presets import preset_values
from services.driver.physics.state import BlimpState

SURGE = 0.5


HELD_REPEAT = apply_param_update(ControllerParams(), preset_values("held-repeat"))
"""ASSIST with windows back to back while a stick is held: the reading that damps a held
stick (the paper's literal reading hands the vehicle back after one window; test_windows)."""


def forward_step(mode: Mode, noisy: bool = False, **kw: object) -> LoopResult:
    if mode is Mode.ASSIST:
        kw.setdefault("params", HELD_REPEAT)
    return run_closed_loop(
        constant((SURGE, 0.0, 0.0, 0.0), 0.5), 10.0, mode=mode, noisy_imu=noisy, seed=3, **kw
    )


@pytest.mark.parametrize("noisy", [False, True])
def test_assist_holds_the_balanced_pitch_with_far_less_swing_than_manual(noisy):
    manual = forward_step(Mode.MANUAL, noisy)
    assist = forward_step(Mode.ASSIST, noisy)
    a_manual = swing_amplitude_rad(manual, 3.0, 10.0)
    a_assist = swing_amplitude_rad(assist, 3.0, 10.0)
    print(
        f"\nswing amplitude 3-10 s after a {SURGE} surge step (noisy IMU={noisy}): "
        f"MANUAL {math.degrees(a_manual):.2f} deg, ASSIST {math.degrees(a_assist):.3f} deg"
    )
    assert a_manual > math.radians(2.0)  # MANUAL rings (damping ratio ~0.02)
    assert a_assist < 0.1 * a_manual
    # ...around the balanced pitch the stick asked for.
    target = SURGE * ControllerParams().balancing.theta0_per_surge_rad
    mean = float(np.mean(assist.pitch_rad[assist.window(5.0, 10.0)]))
    assert mean == pytest.approx(target, rel=0.1)
    # The assistance acted only inside windows: the held stick keeps them back to back.
    phases = {s.window_phase for s in assist.steps[60:]}
    assert WindowPhase.IDLE not in phases


@pytest.mark.parametrize("pid_in_stab", [True, False])
def test_pid_in_stabilising_phase_both_ways_damp(pid_in_stab):
    params = apply_param_update(HELD_REPEAT, {"window.pid_in_stabilising_phase": pid_in_stab})
    r = forward_step(Mode.ASSIST, params=params)
    amp = swing_amplitude_rad(r, 3.0, 10.0)
    print(f"\npid_in_stabilising_phase={pid_in_stab}: swing {math.degrees(amp):.3f} deg")
    assert amp < math.radians(0.3)


def test_continuous_damps_too():
    r = forward_step(Mode.CONTINUOUS)
    assert swing_amplitude_rad(r, 3.0, 10.0) < math.radians(0.3)


def spin(mode: Mode, surge: float, omega0: float = 0.1, duration_s: float = 3.0) -> LoopResult:
    return run_closed_loop(
        constant((surge, 0.0, 0.0, 0.0), 0.01),
        duration_s,
        mode=mode,
        state0=BlimpState.make(w_rad_s=(0.0, 0.0, omega0)),
    )


@pytest.mark.parametrize("surge", [0.0, 0.3])
def test_initial_yaw_spin_is_brought_under_the_deadband(surge):
    p = ControllerParams()
    band = p.stabiliser.deadband_rad_s + p.stabiliser.hysteresis_rad_s
    assist = spin(Mode.ASSIST, surge)
    manual = spin(Mode.MANUAL, surge)
    wz = assist.omega_z_rad_s
    inside = np.abs(wz) < band
    first = int(np.argmax(inside))
    print(
        f"\nyaw spin 0.1 rad/s, surge {surge}: under {band} rad/s after {assist.t_s[first]:.2f} s "
        f"({assist.steps[first].window_count} windows); "
        f"MANUAL still at {manual.omega_z_rad_s[-1]:.3f}"
    )
    assert inside.any() and assist.t_s[first] < 0.6
    assert np.all(inside[first:])  # and it stays there
    assert manual.omega_z_rad_s[-1] > 0.05
    # The stabiliser acted only in stabilising phases.
    for s in assist.steps:
        if s.window_phase is not WindowPhase.STABILISING:
            assert s.stabiliser_torque_n_m == 0.0


def test_held_yaw_stick_turns_in_steps_instead_of_spinning_up():
    duration = 10.0
    assist = run_closed_loop(constant((0.0, 0.0, 0.0, 1.0), 0.5), duration, mode=Mode.ASSIST,
                             params=HELD_REPEAT)
    manual = run_closed_loop(constant((0.0, 0.0, 0.0, 1.0), 0.5), duration, mode=Mode.MANUAL)
    k0 = 50
    windows = assist.steps[-1].window_count - assist.steps[k0].window_count + 1
    heading = assist.yaw_rad[-1] - assist.yaw_rad[k0]
    per_window_deg = math.degrees(heading) / windows
    wz = assist.omega_z_rad_s
    ends = [
        k
        for k in range(1, len(assist.steps))
        if assist.steps[k].window_count != assist.steps[k - 1].window_count and k > k0
    ]
    wz_end = np.abs(wz[ends])
    print(
        f"\nfull yaw stick held {duration - 0.5:.1f} s: ASSIST {math.degrees(heading):.1f} deg in "
        f"{windows} windows = {per_window_deg:.2f} deg/window, max |omega_z| "
        f"{np.abs(wz).max():.3f} rad/s, |omega_z| at window ends median {np.median(wz_end):.3f}; "
        f"MANUAL {math.degrees(manual.yaw_rad[-1] - manual.yaw_rad[k0]):.0f} deg, omega_z "
        f"{manual.omega_z_rad_s[-1]:.2f} rad/s"
    )
    assert 0.1 < per_window_deg < 1.0  # it turns, slowly (physics.md: under 1 degree/window)
    assert np.abs(wz).max() < 0.1  # and does not spin up
    assert np.abs(wz[-200:]).max() < 0.1  # not even after 10 s
    assert manual.omega_z_rad_s[-1] > 3.0  # MANUAL spins up towards ~6 rad/s


def test_accelerometer_only_attitude_still_damps():
    r = forward_step(Mode.ASSIST, noisy=True, fused_attitude=False)
    assert swing_amplitude_rad(r, 3.0, 10.0) < math.radians(0.3)
