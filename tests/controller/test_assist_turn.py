"""ASSIST_TURN, the default law: a turn-rate stick map the pilot owns, feedback only in windows.

Run with `pytest -s` to print the closed-loop figures docs/controller.md quotes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.closed_loop import StickAxes, run_closed_loop, swing_amplitude_rad
from schemas.common import Mode, WindowPhase
from services.common.vehicle import VehicleParams
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams, apply_param_update
from services.controller.presets import preset_values
from services.driver.physics.state import BlimpState

P = ControllerParams()
MIXER = Mixer(VehicleParams())
FX_MAP = P.balancing.planar_authority_fraction * MIXER.fx_max_n
TURN = Mode.ASSIST_TURN


def held_then_released(surge: float, yaw: float, until_s: float = 4.5) -> callable:
    def f(t: float) -> StickAxes:
        return (surge, 0.0, 0.0, yaw) if 0.5 <= t < until_s else (0.0, 0.0, 0.0, 0.0)

    return f


@pytest.mark.parametrize(("surge", "seed"), [(0.0, 0), (0.4, 1), (0.4, 2), (0.8, 3)])
def test_full_yaw_stick_turns_at_a_useful_steady_rate(surge, seed):
    r = run_closed_loop(
        held_then_released(surge, 1.0, 8.0), 8.0, mode=TURN, noisy_imu=True, seed=seed
    )
    steady = float(np.mean(r.omega_z_rad_s[r.window(4.0, 8.0)]))
    print(f"\nASSIST_TURN full yaw, surge {surge}: steady {steady:.3f} rad/s")
    assert steady >= 0.25  # the bar; ArduPilot Blimp: 0.5
    assert abs(steady - P.turn.max_yaw_rate_rad_s) < 0.05  # and about what the stick asks
    assert np.abs(r.omega_z_rad_s).max() < P.turn.max_yaw_rate_rad_s + 0.1  # no overshoot spin


@pytest.mark.parametrize("seed", range(3))
def test_release_stops_the_turn_and_the_swing(seed):
    r = run_closed_loop(held_then_released(0.4, 1.0), 8.0, mode=TURN, noisy_imu=True, seed=seed)
    wz = float(np.abs(r.omega_z_rad_s[r.window(7.4, 7.6)]).max())
    swing = math.degrees(swing_amplitude_rad(r, 7.0, 8.0))
    print(f"\nrelease at 4.5 s: 3 s later |omega_z| {wz:.4f} rad/s, pitch swing {swing:.3f} deg")
    assert wz <= 0.02 and swing <= 0.2


def test_idle_demand_depends_on_the_sticks_alone():
    """Outside windows nothing measured enters the demand: two blimps in different states,
    flown by the same sticks, get identical demands in every IDLE step."""

    def sticks(t: float) -> StickAxes:
        return (0.5, 0.0, 0.0, 0.6) if 0.5 <= t < 2.0 else (0.0, 0.0, 0.0, 0.0)

    params = apply_param_update(
        P, {"window.hand_back": "literal", "turn.release_tail_s": 0.0, "turn.tail_fade_s": 0.0}
    )
    a = run_closed_loop(sticks, 5.0, mode=TURN, params=params)
    b = run_closed_loop(
        sticks, 5.0, mode=TURN, params=params, state0=BlimpState.make(w_rad_s=(0.0, 0.1, 0.3))
    )
    idle = 0
    for sa, sb in zip(a.steps[1:], b.steps[1:], strict=True):
        assert sa.window_phase is sb.window_phase  # windows come from the sticks alone
        if sa.window_phase is WindowPhase.IDLE:
            idle += 1
            assert (sa.demand_fx_n, sa.demand_fy_n, sa.demand_mz_n_m) == (
                sb.demand_fx_n,
                sb.demand_fy_n,
                sb.demand_mz_n_m,
            )
            assert sa.automatic_mz_n_m == sa.automatic_fx_n == 0.0
            assert sa.stabiliser_torque_n_m == 0.0 and not sa.stabiliser_active
    assert idle > 100


def test_commanded_thrust_follows_the_stick_at_once_in_every_phase():
    def sticks(t: float) -> StickAxes:
        return (0.3 + 0.5 * math.sin(3.0 * t), 0.0, 0.0, 0.4 * math.sin(1.7 * t))

    r = run_closed_loop(sticks, 6.0, mode=TURN, noisy_imu=True, seed=4)
    phases = set()
    for k, s in enumerate(r.steps[1:], start=1):
        surge = sticks(r.t_s[k])[0]
        phases.add(s.window_phase)
        # The pilot's part of the force is the stick's, this very step; feedback comes on top.
        assert s.demand_fx_n - s.automatic_fx_n == pytest.approx(surge * FX_MAP, abs=1e-12)
    assert {WindowPhase.BALANCING, WindowPhase.STABILISING} <= phases


def test_the_tail_continues_windows_after_the_sticks_centre_and_fades_out():
    r = run_closed_loop(held_then_released(0.4, 1.0, 3.0), 6.0, mode=TURN)
    after = [(t, s) for t, s in zip(r.t_s, r.steps, strict=True) if t >= 3.0]
    tail = [s for t, s in after if t < 3.0 + P.turn.release_tail_s - 1e-9]
    assert all(s.in_tail and s.window_phase is not WindowPhase.IDLE for s in tail)
    fades = [s.window_fade for s in tail]
    assert fades[0] == 1.0 and fades == sorted(fades, reverse=True) and fades[-1] < 0.05
    late = [s for t, s in after if t > 3.0 + P.turn.release_tail_s + P.window.window_s]
    assert late and all(s.window_phase is WindowPhase.IDLE for s in late)


def test_turn_authority_beats_the_papers_assist():
    def held(mode: Mode) -> float:
        # The paper's literal ASSIST hands a held stick back after one window (it then turns
        # as MANUAL does); the stepped turn this compares with is its held-repeat reading.
        params = (apply_param_update(ControllerParams(), preset_values("held-repeat"))
                  if mode is Mode.ASSIST else None)
        r = run_closed_loop(held_then_released(0.4, 0.6, 4.5), 4.5, mode=mode, params=params)
        return math.degrees(r.yaw_rad[-1] - r.yaw_rad[50])

    turn, assist = held(TURN), held(Mode.ASSIST)  # ASSIST: the held-repeat preset (held())
    print(f"\nyaw 0.6 held 4 s at surge 0.4: ASSIST_TURN {turn:.0f} deg, ASSIST {assist:.0f} deg")
    assert turn > 3.0 * assist


def eased_stick(t: float) -> StickAxes:
    """Full yaw, then eased to a still clearly deflected 0.3 (the turn now too fast)."""
    if t < 0.5:
        return (0.0, 0.0, 0.0, 0.0)
    return (0.4, 0.0, 0.0, 1.0 if t < 3.5 else 0.3)


def against_stick_n_m(r, sticks_at) -> list[float]:
    """Per step with the yaw stick clearly deflected: the delivered yaw torque against it."""
    out = []
    for t, s in zip(r.t_s[1:], r.steps[1:], strict=True):
        yaw = sticks_at(t)[3]
        if abs(yaw) > P.turn.deflected_yaw_norm:
            out.append(-math.copysign(1.0, yaw) * s.delivered_mz_n_m)
    return out


@pytest.mark.parametrize("seed", range(2))
def test_a_held_stick_is_never_fought_and_the_drag_slows_the_overshoot(seed):
    r = run_closed_loop(eased_stick, 7.0, mode=TURN, noisy_imu=True, seed=seed)
    assert max(against_stick_n_m(r, eased_stick)) <= 1e-12  # opposing_torque_fraction = 0
    rate_at = {t: float(np.mean(r.omega_z_rad_s[r.window(t - 0.2, t)])) for t in (3.5, 7.0)}
    # The yaw drag alone slows it (a time constant of Iz / D_z ~ 5.7 s), never reversing it.
    assert 0.0 < rate_at[7.0] < rate_at[3.5] - 0.05


def test_without_the_floor_the_feedback_brakes_against_the_held_stick():
    """The same flight with opposing_torque_fraction = 1: the rate feedback and the map's
    reference push against the stick to stop the overshoot sooner (what the floor removes)."""
    free = apply_param_update(P, {"turn.opposing_torque_fraction": 1.0})
    r = run_closed_loop(eased_stick, 7.0, mode=TURN, params=free, noisy_imu=True, seed=0)
    floor = run_closed_loop(eased_stick, 7.0, mode=TURN, noisy_imu=True, seed=0)
    assert max(against_stick_n_m(r, eased_stick)) > 0.1 * MIXER.mz_max_n_m
    settled = r.window(5.0, 7.0)
    assert float(np.mean(np.abs(r.omega_z_rad_s[settled] - 0.3 * P.turn.max_yaw_rate_rad_s))) < \
        float(np.mean(np.abs(floor.omega_z_rad_s[settled] - 0.3 * P.turn.max_yaw_rate_rad_s)))


def test_a_partial_floor_bounds_the_torque_against_the_stick():
    fraction = 0.2
    params = apply_param_update(P, {"turn.opposing_torque_fraction": fraction})
    r = run_closed_loop(eased_stick, 7.0, mode=TURN, params=params, noisy_imu=True, seed=1)
    against = against_stick_n_m(r, eased_stick)
    assert max(against) <= fraction * MIXER.mz_max_n_m + 1e-12
    assert max(against) > 0.5 * fraction * MIXER.mz_max_n_m  # it is used, to brake


def test_a_stick_under_the_threshold_keeps_the_full_braking():
    """Spinning faster than a small stick asks: below deflected_yaw_norm the feedback brakes
    against it as before (the pilot eases the stick to get the brake)."""
    small = 0.5 * P.turn.deflected_yaw_norm
    r = run_closed_loop(lambda t: (0.0, 0.0, 0.0, small if t >= 0.5 else 0.0), 3.0, mode=TURN,
                        state0=BlimpState.make(w_rad_s=(0.0, 0.0, 0.5)))
    assert min(s.delivered_mz_n_m for s in r.steps[60:]) < -0.1 * MIXER.mz_max_n_m


def swing_3s_after(r, release_s: float) -> float:
    """Half the pitch's peak-to-peak over one swing period from 3 s after the release, deg."""
    return math.degrees(0.5 * float(np.ptp(r.euler_rad[r.window(release_s + 3.0,
                                                                release_s + 4.43), 1])))


@pytest.mark.parametrize("seed", range(2))
def test_the_tail_damps_without_holding_so_its_end_leaves_no_swing(seed):
    """Released while coasting: a tail that holds the pitch target releases a steady force at
    its end and the pendulum swings towards the coasting balance; the damping tail does not."""
    hold = apply_param_update(P, {"turn.tail_balance": "hold"})
    sticks = held_then_released(0.6, 0.5, 4.0)
    damped = run_closed_loop(sticks, 8.5, mode=TURN, noisy_imu=True, seed=seed)
    held = run_closed_loop(sticks, 8.5, mode=TURN, params=hold, noisy_imu=True, seed=seed)
    assert swing_3s_after(damped, 4.0) < 0.8 * swing_3s_after(held, 4.0)
    tail = [s for t, s in zip(damped.t_s, damped.steps, strict=True)
            if 4.0 < t < 4.0 + P.turn.release_tail_s and s.in_tail]
    assert tail
    # Damping only: the planar feedback pushes against the measured pitch rate (the gyro's
    # bias, <= 0.0087 rad/s, aside), within the PID's output limit.
    swinging = [s for s in tail if abs(s.omega_y_rad_s) > 0.03 and s.window_fade > 0.5]
    assert swinging and all(s.automatic_fx_n * s.omega_y_rad_s < 0.0 for s in swinging)
    assert max(abs(s.automatic_fx_n) for s in tail) <= P.balancing.output_limit_n + 1e-12
