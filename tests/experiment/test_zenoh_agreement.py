"""One short crossing flight over real Zenoh processes agrees with the in-process flight."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import pytest

from lab.experiment.crossing import CrossingConfig, run_flight_in_process
from lab.experiment.crossing_zenoh import run_flight_zenoh
from lab.experiment.metrics import run_metrics
from schemas.common import Mode

pytestmark = [pytest.mark.zenoh]

FIELDS = ("t", "position", "yaw", "rate", "velocity_body", "sticks", "armed", "phase",
          "window_count", "stabiliser_torque", "throttle", "manual_throttle", "gyro", "pitch",
          "rest_throttle", "pilot_events_t_s")


@pytest.mark.timeout(120)
def test_zenoh_flight_is_bit_identical_to_in_process():
    cfg = CrossingConfig(participants=(2,), seeds=1, max_flight_s=6.0, zenoh_timeout_s=90.0)
    local = run_flight_in_process(cfg, 2, Mode.ASSIST, 1)
    remote = run_flight_zenoh(cfg, 2, Mode.ASSIST, 1)
    assert remote.extra["first_stamp_s"] == 0.0
    assert len(remote) == len(local) == 601
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(remote, name), getattr(local, name), err_msg=name)
    a, b = asdict(run_metrics(local)), asdict(run_metrics(remote))
    a.pop("transport"), b.pop("transport")
    # the law's own report of its automatic demand is not in ControllerStatus: in process only
    assert b.pop("self_reported_auto_outside_pilot_window_share") is None
    assert a.pop("self_reported_auto_outside_pilot_window_share") is not None
    assert repr(a) == repr(b)  # repr: a NaN (no distinct omega_y peak) equals itself


@pytest.mark.timeout(120)
def test_zenoh_flight_of_the_analog_pilot_is_bit_identical():
    # the pilot kind travels in `--pilot synthetic:N:KIND`; the pilot's intention events are
    # replayed from the recorded truth and checked against the recorded sticks
    cfg = CrossingConfig(participants=(1,), seeds=1, max_flight_s=4.0, zenoh_timeout_s=90.0)
    local = run_flight_in_process(cfg, 1, Mode.CONTINUOUS, 0, "analog")
    remote = run_flight_zenoh(cfg, 1, Mode.CONTINUOUS, 0, pilot_kind="analog")
    assert remote.pilot_kind == "analog" and len(remote) == len(local) == 401
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(remote, name), getattr(local, name), err_msg=name)


@pytest.mark.timeout(150)
def test_zenoh_flight_with_a_ring_pass_is_cut_identically_and_checked():
    # a near ring: participant 1 passes it in ~8 s, so the stop rule cuts the flight
    cfg = CrossingConfig(ring_centre_ned_m=(1.2, 0.0, -1.5), ring_normal_ned=(1.0, 0.0, 0.0),
                         ring_radius_m=0.5, max_flight_s=12.0, stop_after_pass_s=1.0,
                         participants=(1,), seeds=1, zenoh_timeout_s=120.0)
    local = run_flight_in_process(cfg, 1, Mode.ASSIST, 0)
    remote = run_flight_zenoh(cfg, 1, Mode.ASSIST, 0)
    assert local.passed_t_s is not None and remote.passed_t_s == local.passed_t_s
    assert remote.release_t_s == local.release_t_s is not None
    assert len(remote) == len(local) < 1201
    # the checks run_flight_zenoh makes before returning (it raises otherwise)
    assert remote.extra["lockstep_pilot_waits"] == 0 and remote.extra["controller_heartbeats"] > 0
    assert remote.extra["kept_samples"] == len(local)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(remote, name), getattr(local, name), err_msg=name)


@pytest.mark.timeout(120)
def test_zenoh_flight_of_the_shaped_turn_law_on_a_hard_ring_is_bit_identical():
    # the shaped ASSIST_TURN (its turn.* settings travel by --set), a hard ring (seed 4: 120 deg
    # of turn) and the hand's measures from the motor commands agree as well
    cfg = CrossingConfig(participants=(1,), seeds=1, max_flight_s=4.0, zenoh_timeout_s=90.0,
                         ring_set="hard")
    local = run_flight_in_process(cfg, 1, "assist_turn-shaped", 4, "analog")
    remote = run_flight_zenoh(cfg, 1, "assist_turn-shaped", 4, pilot_kind="analog")
    assert local.ring == remote.ring == cfg.ring(4) and len(remote) == len(local) == 401
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(remote, name), getattr(local, name), err_msg=name)
    params = cfg.controller_params_obj("assist_turn-shaped")
    a = run_metrics(local, params=params)
    b = run_metrics(remote, params=params)
    assert (a.opposing_torque_share, a.idle_while_steady_share) == (
        b.opposing_torque_share, b.idle_while_steady_share)


@pytest.mark.timeout(180)
def test_zenoh_flight_of_the_default_through_its_release_tail_is_bit_identical():
    # the default ASSIST_TURN (the floor against a held stick, the damping release tail) on a
    # near ring passed in ~8 s, flown on through the whole tail after the release
    cfg = CrossingConfig(ring_centre_ned_m=(1.2, 0.0, -1.5), ring_normal_ned=(1.0, 0.0, 0.0),
                         ring_radius_m=0.5, max_flight_s=14.0, stop_after_pass_s=3.5,
                         participants=(1,), seeds=1, zenoh_timeout_s=150.0)
    local = run_flight_in_process(cfg, 1, "assist_turn", 0, "analog")
    remote = run_flight_zenoh(cfg, 1, "assist_turn", 0, pilot_kind="analog")
    assert local.release_t_s is not None and remote.release_t_s == local.release_t_s
    assert len(remote) == len(local)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(remote, name), getattr(local, name), err_msg=name)
    params = cfg.controller_params_obj("assist_turn")
    a, b = run_metrics(local, params=params), run_metrics(remote, params=params)
    assert (a.opposing_torque_share, a.idle_while_steady_share) == (
        b.opposing_torque_share, b.idle_while_steady_share)
