"""ASSIST_RATE: ASSIST's windows with the yaw stick read as a turn-rate request inside them.

Run with `pytest -s` to print the closed-loop figures docs/controller.md quotes.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from lab.closed_loop import LoopResult, StickAxes, constant, run_closed_loop
from schemas.common import Mode, WindowPhase
from services.common.vehicle import VehicleParams
from services.controller.laws.assist_rate import balancing_yaw_torque_n_m, rate_command_rad_s
from services.controller.mixer import Mixer
from services.controller.modes import FLIGHT_MODES
from services.controller.params import ControllerParams, apply_param_update
from services.controller.presets import preset_values
from services.driver.physics.state import BlimpState
from services.pilot.inputs import PILOT_MODES
from services.pilot.script import parse_maneuver
from tests.helpers.vehicle_state import flying

P = ControllerParams()
R_MAX = P.assist_rate.max_yaw_rate_rad_s
MIXER = Mixer(VehicleParams())


HELD = apply_param_update(ControllerParams(), preset_values("held-repeat"))
"""ASSIST under the held-repeat preset: the window policy ASSIST_RATE declares (the paper's
literal ASSIST hands a held stick back after one window), so the two compare like for like."""


def pilot_schedule(t: float) -> StickAxes:
    """A busy pilot: surge steps, held and reversed yaw, neutral spells (events and repeats)."""
    if t < 0.5:
        return (0.0, 0.0, 0.0, 0.0)
    if t < 2.0:
        return (0.6, 0.0, 0.0, 0.8)
    if t < 3.0:
        return (0.6, 0.2, 0.0, 0.0)
    if t < 4.5:
        return (0.3, 0.0, 0.1, -1.0)
    if t < 5.0:
        return (0.0, 0.0, 0.0, 0.0)
    return (1.0, 0.0, 0.0, 0.4)


def test_mode_is_a_requestable_flight_mode():
    assert Mode.ASSIST_RATE.value == "assist_rate"
    assert Mode.ASSIST_RATE in FLIGHT_MODES and Mode.ASSIST_RATE in PILOT_MODES
    m = parse_maneuver("0 0 0 0 0 arm mode=assist_rate\n1 end\n")
    assert m.keyframes[0].sticks.mode_request is Mode.ASSIST_RATE


def test_params_range_is_validated():
    assert 0.0 < R_MAX <= 1.0
    for bad in (0.0, -0.1, 1.5):
        with pytest.raises(ValueError, match=r"assist_rate\.max_yaw_rate_rad_s"):
            apply_param_update(P, {"assist_rate.max_yaw_rate_rad_s": bad})
    assert apply_param_update(P, {"assist_rate.max_yaw_rate_rad_s": 0.3}) is not P


def test_balancing_torque_is_clamped_to_the_stick_torque():
    mz = MIXER.mz_max_n_m
    kp = P.assist_rate.yaw_kp_n_m_s_per_rad
    assert rate_command_rad_s(-0.5, 0.2) == pytest.approx(-0.1)
    # Far below the requested rate: the stick's own torque, never more.
    assert balancing_yaw_torque_n_m(0.0, R_MAX, 1.0, mz, kp) == pytest.approx(min(mz, kp * R_MAX))
    assert balancing_yaw_torque_n_m(-1.0, 0.5 * R_MAX, 0.5, mz, kp) == pytest.approx(0.5 * mz)
    # Above it: pushes back, still bounded by the stick magnitude.
    assert balancing_yaw_torque_n_m(1.0, R_MAX, 1.0, mz, kp) == pytest.approx(-mz)
    # Yaw stick centred: no automatic yaw torque at all in the balancing phase.
    assert balancing_yaw_torque_n_m(0.3, 0.0, 0.0, mz, kp) == 0.0


def test_windows_and_events_are_those_of_assist():
    a = run_closed_loop(pilot_schedule, 7.0, mode=Mode.ASSIST, params=HELD)
    r = run_closed_loop(pilot_schedule, 7.0, mode=Mode.ASSIST_RATE)
    assert [s.window_phase for s in r.steps] == [s.window_phase for s in a.steps]
    assert [s.window_count for s in r.steps] == [s.window_count for s in a.steps]
    assert [s.command_event for s in r.steps] == [s.command_event for s in a.steps]
    assert {s.window_phase for s in r.steps} == set(WindowPhase)


@pytest.mark.parametrize("noisy", [False, True])
def test_no_automatic_action_outside_the_window(noisy):
    r = run_closed_loop(pilot_schedule, 7.0, mode=Mode.ASSIST_RATE, noisy_imu=noisy)
    idle = 0
    for k, s in enumerate(r.steps):
        assert flying(s, Mode.ASSIST_RATE)
        if s.window_phase is not WindowPhase.STABILISING:
            assert not s.stabiliser_active and s.stabiliser_torque_n_m == 0.0
        if s.window_phase is WindowPhase.IDLE and k > 0:
            idle += 1
            surge, sway, _, yaw = pilot_schedule(r.t_s[k])
            # IDLE: the sticks straight at MANUAL's authority, nothing automatic.
            assert s.demand_fx_n == surge * MIXER.fx_max_n
            assert s.demand_fy_n == sway * MIXER.fy_max_n
            assert s.demand_mz_n_m == yaw * MIXER.mz_max_n_m
    assert idle > 20


def rate_turn(
    yaw: float, surge: float = 0.0, noisy: bool = False, duration_s: float = 10.0
) -> LoopResult:
    return run_closed_loop(
        constant((surge, 0.0, 0.0, yaw), 0.5), duration_s, mode=Mode.ASSIST_RATE, noisy_imu=noisy
    )


@pytest.mark.parametrize(
    ("yaw", "surge", "noisy"), [(1.0, 0.0, False), (-1.0, 0.0, True), (1.0, 0.6, True)]
)
def test_held_full_yaw_stick_gives_a_bounded_turn_rate(yaw, surge, noisy):
    r = rate_turn(yaw, surge, noisy)
    wz = r.omega_z_rad_s
    late = wz[r.t_s >= 3.0]
    heading = r.yaw_rad[-1] - r.yaw_rad[50]
    print(
        f"\nASSIST_RATE yaw {yaw:+.0f} surge {surge} noisy {noisy}: max |omega_z| "
        f"{np.abs(wz).max():.3f} rad/s (r_max {R_MAX}), mean after 3 s {late.mean():+.3f}, "
        f"{math.degrees(heading):+.0f} deg in 9.5 s"
    )
    assert np.abs(wz).max() < R_MAX + 0.05  # bounded near the requested rate
    assert np.sign(late.mean()) == np.sign(yaw)
    assert abs(late.mean()) > 0.5 * R_MAX  # and it really turns at about that rate
    # ASSIST at the same stick turns far more slowly (steps under 1 degree per window).
    if surge == 0.0 and not noisy:
        a = run_closed_loop(constant((0.0, 0.0, 0.0, yaw), 0.5), 10.0, mode=Mode.ASSIST,
                            params=HELD)
        assert abs(heading) > 2.0 * abs(a.yaw_rad[-1] - a.yaw_rad[50])


def test_releasing_the_yaw_stick_stops_the_turn():
    def f(t: float) -> StickAxes:
        return (0.0, 0.0, 0.0, 1.0 if 0.5 <= t < 5.0 else 0.0)

    r = run_closed_loop(f, 6.0, mode=Mode.ASSIST_RATE)
    wz = r.omega_z_rad_s
    # The release is an event; its window ends the turn within the perception threshold.
    assert np.abs(wz[r.window(5.3, 6.0)]).max() < 0.05


def test_sticks_with_yaw_centred_behave_exactly_like_assist():
    def f(t: float) -> StickAxes:
        return (0.6 if 1.0 <= t < 4.0 else 0.0, 0.0, 0.0, 0.0)

    state0 = BlimpState.make(w_rad_s=(0.0, 0.0, 0.1))
    a = run_closed_loop(f, 5.0, mode=Mode.ASSIST, state0=state0, noisy_imu=True, params=HELD)
    r = run_closed_loop(f, 5.0, mode=Mode.ASSIST_RATE, state0=state0, noisy_imu=True)
    assert [s.throttle_norm for s in r.steps] == [s.throttle_norm for s in a.steps]
    band = P.stabiliser.deadband_rad_s + P.stabiliser.hysteresis_rad_s
    assert np.abs(r.omega_z_rad_s[r.window(0.6, 5.0)]).max() < band  # the spin is killed
    assert any(s.stabiliser_torque_n_m != 0.0 for s in r.steps)  # reported as in ASSIST
