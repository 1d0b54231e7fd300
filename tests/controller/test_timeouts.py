"""The order of the safety timeouts across services, from one place, checked where they are set."""

from __future__ import annotations

from dataclasses import fields, replace

import pytest

from services.common.timeouts import DOCUMENTED, ORDER, Timeouts, check_order, order_violations
from services.controller.params import ControllerParams, apply_param_update, controller_timeouts
from services.controller.service import ControllerConfig
from services.driver.config import ClockMode, DriverConfig


def test_the_documented_values_are_in_order():
    assert order_violations(DOCUMENTED) == []
    assert (DOCUMENTED.max_step_dt_s, DOCUMENTED.imu_timeout_s, DOCUMENTED.motor_timeout_s,
            DOCUMENTED.pilot_timeout_s, DOCUMENTED.failsafe_disarm_s) == (0.25, 0.3, 0.25, 0.5,
                                                                          5.0)


def test_the_order_is_one_chain_over_every_timeout():
    names = [f.name for f in fields(Timeouts)]
    assert [r.lower for r in ORDER] == names[:-1] and [r.upper for r in ORDER] == names[1:]


def test_every_configuration_takes_its_default_from_the_one_place():
    params = ControllerParams()
    assert controller_timeouts(params, ControllerConfig().imu_timeout_s) == DOCUMENTED
    assert DriverConfig().timeouts() == DOCUMENTED


@pytest.mark.parametrize("rule", ORDER, ids=lambda r: f"{r.lower}-{r.upper}")
def test_each_rule_refuses_its_pair_out_of_order_with_its_reason(rule):
    high = getattr(DOCUMENTED, rule.upper)

    def refused(lower: float) -> bool:
        reasons = order_violations(replace(DOCUMENTED, **{rule.lower: lower}))
        return any(r.endswith(rule.why) for r in reasons)

    assert refused(high + 0.01)
    assert refused(high) is rule.strict  # equal: allowed only where the rule says "at most"
    assert not refused(high - 0.001)


def test_a_refusal_names_both_values_and_why():
    with pytest.raises(ValueError) as err:
        check_order(replace(DOCUMENTED, max_step_dt_s=0.28))
    assert str(err.value).startswith(
        "safety.max_step_dt_s (0.28 s) must be at most the driver's motor_timeout_s (0.25 s): "
        "the controller integrates a step as if the motors held")


def test_a_controller_set_that_breaks_the_order_is_caught():
    imu_timeout = ControllerConfig().imu_timeout_s
    for values, starts in (
        ({"safety.pilot_timeout_s": 0.3}, "the controller's imu_timeout_s (0.3 s) must be below "
                                          "safety.pilot_timeout_s (0.3 s)"),
        ({"safety.failsafe_disarm_s": 0.4}, "safety.pilot_timeout_s (0.5 s) must be below "
                                            "safety.failsafe_disarm_s (0.4 s)"),
        ({"safety.max_step_dt_s": 0.005}, "the driver's IMU period (1 / imu_rate_hz) (0.01 s) "
                                          "must be below safety.max_step_dt_s (0.005 s)"),
    ):
        new = apply_param_update(ControllerParams(), values)  # each value is within its bounds
        with pytest.raises(ValueError) as err:
            check_order(controller_timeouts(new, imu_timeout))
        assert str(err.value).startswith(starts), values
    check_order(controller_timeouts(
        apply_param_update(ControllerParams(), {"safety.pilot_timeout_s": 0.8}), imu_timeout))


def test_the_driver_refuses_a_motor_timeout_out_of_order_in_real_time_only():
    with pytest.raises(ValueError, match="motor_timeout_s \\(0.5 s\\) must be at most the "
                                         "controller's imu_timeout_s"):
        DriverConfig(motor_timeout_s=0.5)
    assert DriverConfig(motor_timeout_s=0.3).motor_timeout_s == 0.3  # equal: allowed
    assert DriverConfig(motor_timeout_s=0.5, clock=ClockMode.LOCKSTEP).motor_timeout_s == 0.5
