"""ControllerParams: sections, the paper's defaults, validation, dotted and nested live updates."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from services.controller.params import (
    LEGACY_NAMES,
    SECTIONS,
    ControllerParams,
    apply_param_update,
    dotted_names,
    param_values,
)


def test_defaults_are_the_papers_window():
    p = ControllerParams()
    assert (p.window.window_s, p.window.balancing_s, p.window.stabilising_s) == (0.2, 0.1, 0.1)
    assert p.safety.pilot_timeout_s == 0.5
    # ASSIST is the paper, literally: one window per event, the PID in the balancing phase.
    assert p.window.hand_back == "literal"
    assert p.window.pid_in_stabilising_phase is False
    assert p.window.protected_s == p.window.balancing_s  # preempts outside the balancing phase


def test_every_field_has_a_description():
    for section in SECTIONS:
        model = ControllerParams.model_fields[section].annotation
        for name, field in model.model_fields.items():  # type: ignore[union-attr]
            assert field.description, f"{section}.{name}"


def test_continuous_has_its_own_limits():
    p = apply_param_update(ControllerParams(), {"balancing.planar_authority_fraction": 0.5})
    assert p.continuous.planar_authority_fraction == 0.85


def test_phases_must_fill_the_window():
    with pytest.raises(ValueError, match="must equal window_s"):
        apply_param_update(ControllerParams(), {"window.window_s": 0.2,
                                                "window.balancing_s": 0.15,
                                                "window.stabilising_s": 0.1})
    p = apply_param_update(
        ControllerParams(),
        {"window.window_s": 0.3, "window.balancing_s": 0.15, "window.stabilising_s": 0.15},
    )
    assert p.window.window_s == 0.3


def test_frozen():
    p = ControllerParams()
    with pytest.raises(ValidationError):
        p.window = p.window  # type: ignore[misc]
    with pytest.raises(ValidationError):
        p.window.window_s = 0.3  # type: ignore[misc]


def test_dotted_nested_and_legacy_names_are_one_update():
    p = ControllerParams()
    dotted = apply_param_update(p, {"balancing.kp_n_per_rad": 0.4, "window.hand_back": "literal"})
    nested = apply_param_update(
        p, {"balancing": {"kp_n_per_rad": 0.4}, "window": {"hand_back": "literal"}}
    )
    assert dotted == nested
    assert dotted.balancing.kp_n_per_rad == 0.4 and dotted.window.hand_back == "literal"
    assert p.balancing.kp_n_per_rad != 0.4  # the original is untouched
    legacy = apply_param_update(p, {"pitch_kp_n_per_rad": 0.4})
    assert legacy.balancing.kp_n_per_rad == 0.4
    assert legacy.pitch_kp_n_per_rad == 0.4  # read through the legacy alias


def test_every_legacy_name_maps_to_a_real_parameter():
    names = set(dotted_names())
    p = ControllerParams()
    for flat, dotted in LEGACY_NAMES.items():
        assert dotted in names, flat
        assert getattr(p, flat) == p.get(dotted)


@pytest.mark.parametrize(
    ("values", "reason"),
    [
        ({"no_such_gain": 1.0}, "unknown parameter(s): no_such_gain"),
        ({"window.nope": 1.0}, "unknown parameter(s): window.nope"),
        ({"nope": {"x": 1}}, "unknown parameter(s): nope"),
        (
            {"balancing.kp_n_per_rad": -1.0},
            "balancing.kp_n_per_rad: Input should be greater than or equal to 0",
        ),
        ({"window.window_s": "fast"}, "window.window_s: Input should be a valid number"),
        (
            {"window.window_s": 0.2, "window.balancing_s": 0.05, "window.stabilising_s": 0.1},
            "window: balancing_s + stabilising_s (0.15) must equal window_s (0.2)",
        ),
        ({"safety.pilot_timeout_s": float("nan")}, "safety.pilot_timeout_s:"),
        ({"window.hand_back": "sometimes"}, "window.hand_back:"),
        ({"turn.tail_fade_s": 3.0}, "turn: tail_fade_s (3) must not exceed release_tail_s"),
    ],
)
def test_invalid_set_is_refused_with_a_one_line_reason(values, reason):
    with pytest.raises(ValueError) as err:
        apply_param_update(ControllerParams(), values)
    msg = str(err.value)
    assert msg.startswith(reason)
    assert "\n" not in msg


def test_param_values_lists_every_dotted_name_and_round_trips():
    p = apply_param_update(ControllerParams(), {"stabiliser.u_fraction": 0.5})
    values = param_values(p)
    assert list(values) == list(dotted_names())
    assert values["stabiliser.u_fraction"] == 0.5
    assert apply_param_update(ControllerParams(), values) == p


@pytest.mark.parametrize(
    "values",
    [
        {"window.window_s": "0.2"},
        {"window.pid_in_stabilising_phase": "on"},
        {"window.pid_in_stabilising_phase": 1},
        {"safety.pilot_timeout_s": "5"},
    ],
)
def test_strings_and_numbers_are_never_coerced(values):
    with pytest.raises(ValueError, match="Input should be a valid"):
        apply_param_update(ControllerParams(), values)


def test_integers_are_numbers():
    assert (
        apply_param_update(ControllerParams(), {"turn.release_tail_s": 2}).turn.release_tail_s == 2
    )
