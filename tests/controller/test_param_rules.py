"""What each parameter declares (unit, bounds, may it change while armed), the lock of `safety.*`
while armed, and the one window rule every caller of a set goes through."""

from __future__ import annotations

import json

import pytest

from services.controller.params import (
    PARAM_INFO,
    ControllerParams,
    apply_param_update,
    dotted_names,
)


def test_every_parameter_declares_unit_bounds_and_its_armed_rule():
    assert list(PARAM_INFO) == list(dotted_names())
    for name, info in PARAM_INFO.items():
        assert info.meaning, name
        if info.choices or info.is_bool:
            assert info.unit == "", name  # a switch or a named choice has no unit
            continue
        assert info.unit, name
        # every number is bounded on both sides: nothing unbounded reaches a law or a timer
        assert info.lower is not None and info.upper is not None, name
        assert info.lower <= info.default <= info.upper, name


def test_the_safety_section_and_nothing_else_is_locked_while_armed():
    locked = {n for n, i in PARAM_INFO.items() if not i.changeable_while_armed}
    assert locked == {n for n in dotted_names() if n.startswith("safety.")}
    assert locked >= {"safety.pilot_timeout_s", "safety.failsafe_disarm_s",
                      "safety.neutral_tolerance_norm", "safety.max_step_dt_s"}


def test_the_json_schema_carries_the_same_declarations():
    schema = ControllerParams.model_json_schema()
    safety = schema["$defs"]["SafetyParams"]["properties"]["pilot_timeout_s"]
    assert safety["unit"] == "s" and safety["changeable_while_armed"] is False
    assert safety["exclusiveMinimum"] == 0.0 and safety["maximum"] == 5.0
    kp = schema["$defs"]["BalancingParams"]["properties"]["kp_n_per_rad"]
    assert kp["unit"] == "N/rad" and kp["changeable_while_armed"] is True
    json.dumps(schema)  # exportable as it is


def test_bounds_text():
    assert PARAM_INFO["safety.pilot_timeout_s"].bounds == "(0, 5]"
    assert PARAM_INFO["balancing.kp_n_per_rad"].bounds == "[0, 10]"
    assert PARAM_INFO["window.hand_back"].bounds == "repeat|literal"
    assert PARAM_INFO["turn.protect_window"].bounds == "true|false"


# --- locked while armed ---------------------------------------------------------------------
def test_a_safety_set_while_armed_is_refused_with_the_reason():
    with pytest.raises(ValueError) as err:
        apply_param_update(ControllerParams(), {"safety.pilot_timeout_s": 0.6}, armed=True)
    assert str(err.value) == "safety.pilot_timeout_s cannot change while armed: disarm first"


def test_legacy_and_nested_names_are_locked_too():
    for values in ({"pilot_timeout_s": 0.6}, {"safety": {"failsafe_disarm_s": 600.0}}):
        with pytest.raises(ValueError, match="cannot change while armed"):
            apply_param_update(ControllerParams(), values, armed=True)


def test_a_mixed_set_while_armed_changes_nothing():
    p = ControllerParams()
    with pytest.raises(ValueError) as err:
        apply_param_update(p, {"balancing.kp_n_per_rad": 0.61,
                               "safety.neutral_tolerance_norm": 0.5,
                               "safety.max_step_dt_s": 0.2}, armed=True)
    assert str(err.value).startswith(
        "safety.max_step_dt_s, safety.neutral_tolerance_norm cannot change while armed")


def test_disarmed_the_same_set_is_accepted_and_armed_a_gain_is():
    p = apply_param_update(ControllerParams(), {"safety.pilot_timeout_s": 0.6}, armed=False)
    assert p.safety.pilot_timeout_s == 0.6
    armed = apply_param_update(p, {"balancing.kp_n_per_rad": 0.61}, armed=True)
    assert armed.balancing.kp_n_per_rad == 0.61


def test_setting_a_locked_parameter_to_its_value_is_not_a_change():
    p = ControllerParams()
    same = apply_param_update(p, {"safety.pilot_timeout_s": p.safety.pilot_timeout_s,
                                  "balancing.kp_n_per_rad": 0.5}, armed=True)
    assert same.balancing.kp_n_per_rad == 0.5


# --- the one window rule --------------------------------------------------------------------
def window(values: dict, base: ControllerParams | None = None) -> tuple[float, float, float]:
    w = apply_param_update(base or ControllerParams(), values).window
    return (w.window_s, w.balancing_s, w.stabilising_s)


def test_one_phase_alone_keeps_the_window_and_gives_the_other_the_rest():
    assert window({"window.balancing_s": 0.12}) == (0.2, 0.12, 0.08)  # exact decimals
    assert window({"window.stabilising_s": 0.15}) == (0.2, 0.05, 0.15)
    assert window({"balancing_s": 0.12}) == (0.2, 0.12, 0.08)  # the legacy flat name
    assert window({"window": {"stabilising_s": 0.0}}) == (0.2, 0.2, 0.0)


def test_the_window_alone_keeps_the_balancing_phase():
    assert window({"window.window_s": 0.3}) == (0.3, 0.1, 0.2)
    assert window({"window_s": 0.1}) == (0.1, 0.1, 0.0)


def test_two_named_give_the_third_and_three_must_add_up():
    assert window({"window.window_s": 0.3, "window.balancing_s": 0.2}) == (0.3, 0.2, 0.1)
    assert window({"window_s": 0.3, "stabilising_s": 0.1}) == (0.3, 0.2, 0.1)
    assert window({"balancing_s": 0.12, "stabilising_s": 0.08}) == (0.2, 0.12, 0.08)
    assert window({"balancing_s": 0.15, "stabilising_s": 0.15}) == (0.3, 0.15, 0.15)
    assert window({"window_s": 0.4, "balancing_s": 0.1, "stabilising_s": 0.3}) == (0.4, 0.1, 0.3)
    with pytest.raises(ValueError, match="must equal window_s"):
        apply_param_update(ControllerParams(), {"window_s": 0.4, "balancing_s": 0.1,
                                                "stabilising_s": 0.1})


def test_a_phase_longer_than_the_window_is_refused_saying_what_to_do():
    with pytest.raises(ValueError) as err:
        apply_param_update(ControllerParams(), {"window.balancing_s": 0.3})
    assert str(err.value) == ("window.balancing_s=0.3 leaves window.stabilising_s -0.1 "
                              "(window_s 0.2, balancing_s 0.1): set window_s and both phases "
                              "together")
    with pytest.raises(ValueError, match="leaves window.balancing_s -0.1"):
        apply_param_update(ControllerParams(), {"window_s": 0.2, "stabilising_s": 0.3})
    with pytest.raises(ValueError, match="leaves window.stabilising_s"):
        apply_param_update(ControllerParams(), {"window.window_s": 0.05})


def test_the_stabiliser_release_still_fits_the_shortened_phase():
    p = apply_param_update(ControllerParams(), {"window.stabiliser_release_before_end_s": 0.05})
    with pytest.raises(ValueError, match="must not exceed stabilising_s"):
        apply_param_update(p, {"window.balancing_s": 0.17})
    assert window({"window.balancing_s": 0.15}, p) == (0.2, 0.15, 0.05)
