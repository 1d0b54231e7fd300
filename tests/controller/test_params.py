"""ControllerParams: the paper's defaults, validation, and the run-time set of the queryable."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from services.controller.params import ControllerParams, apply_param_update


def test_defaults_are_the_papers_window():
    p = ControllerParams()
    assert (p.window_s, p.balancing_s, p.stabilising_s) == (0.2, 0.1, 0.1)
    assert p.pilot_timeout_s == 0.5
    assert p.event_threshold_norm == 0.05


def test_every_field_has_a_description():
    for name, field in ControllerParams.model_fields.items():
        assert field.description, name


def test_phases_must_fill_the_window():
    with pytest.raises(ValidationError, match="must equal window_s"):
        ControllerParams(balancing_s=0.15)
    p = ControllerParams(window_s=0.3, balancing_s=0.15, stabilising_s=0.15)
    assert p.window_s == 0.3


def test_frozen():
    p = ControllerParams()
    with pytest.raises(ValidationError):
        p.window_s = 0.3  # type: ignore[misc]


def test_apply_update_validates_and_returns_a_new_model():
    p = ControllerParams()
    q = apply_param_update(p, {"pitch_kp_n_per_rad": 0.4, "pid_in_stabilising_phase": False})
    assert q.pitch_kp_n_per_rad == 0.4 and not q.pid_in_stabilising_phase
    assert p.pitch_kp_n_per_rad != 0.4  # the original is untouched


@pytest.mark.parametrize(
    ("values", "reason"),
    [
        ({"no_such_gain": 1.0}, "unknown parameter(s): no_such_gain"),
        (
            {"pitch_kp_n_per_rad": -1.0},
            "pitch_kp_n_per_rad: Input should be greater than or equal to 0",
        ),
        ({"window_s": "fast"}, "window_s: Input should be a valid number"),
        ({"balancing_s": 0.05}, "balancing_s + stabilising_s (0.15) must equal window_s (0.2)"),
        ({"pilot_timeout_s": float("nan")}, "pilot_timeout_s:"),
    ],
)
def test_invalid_set_is_refused_with_a_one_line_reason(values, reason):
    with pytest.raises(ValueError) as err:
        apply_param_update(ControllerParams(), values)
    msg = str(err.value)
    assert msg.startswith(reason)
    assert "\n" not in msg


def test_consistent_multi_field_update_is_accepted():
    q = apply_param_update(
        ControllerParams(), {"window_s": 0.3, "balancing_s": 0.2, "stabilising_s": 0.1}
    )
    assert q.balancing_s == 0.2


def test_json_round_trip_for_the_queryable():
    p = apply_param_update(ControllerParams(), {"stabiliser_u_fraction": 0.5})
    dumped = p.model_dump(mode="json")
    assert set(dumped) == set(ControllerParams.model_fields)
    assert ControllerParams.model_validate(dumped) == p
