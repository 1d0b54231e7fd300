"""The safety timeouts of the vehicle's services: their documented values, in one place, and the
order they must keep, checked by one function.

Pure: no transport, no clock. The values live in three configurations run by different
processes (the controller's runtime parameters `safety.*`, the controller service's
`imu_timeout_s`, the driver's `motor_timeout_s` and IMU rate); their defaults are taken from
`DOCUMENTED` below, and each process checks its own values against the others' documented ones
at start, and the controller at each parameter set (a set that breaks the order is refused with
the rule's reason). `blimp sim`, which configures both, checks the values it actually passes.

The order, with why (the README's fault table measures the outcomes):

    imu_period_s < max_step_dt_s <= motor_timeout_s <= imu_timeout_s < pilot_timeout_s
                                                                      < failsafe_disarm_s
"""

from __future__ import annotations

from dataclasses import dataclass

IMU_RATE_HZ = 100.0
"""The driver's IMU rate: one control step, and one motor command, per sample."""


@dataclass(frozen=True)
class Timeouts:
    """One value per timeout, s, with the configuration that holds it."""

    imu_period_s: float = 1.0 / IMU_RATE_HZ
    """Driver: 1 / imu_rate_hz, the spacing of IMU samples, control steps and motor commands."""
    max_step_dt_s: float = 0.25
    """Controller parameter safety.max_step_dt_s: a longer step is a gap, integrated as 0."""
    motor_timeout_s: float = 0.25
    """Driver config motor_timeout_s: no valid motor command for this long, motors neutral."""
    imu_timeout_s: float = 0.3
    """Controller config imu_timeout_s: no valid IMU sample for this long, FAILSAFE (IMU_LOST)."""
    pilot_timeout_s: float = 0.5
    """Controller parameter safety.pilot_timeout_s: pilot command older, FAILSAFE (PILOT_LOST)."""
    failsafe_disarm_s: float = 5.0
    """Controller parameter safety.failsafe_disarm_s: this long in FAILSAFE, disarmed."""


DOCUMENTED = Timeouts()
"""The shipped values; every configuration's default is read from here."""

LABELS: dict[str, str] = {
    "imu_period_s": "the driver's IMU period (1 / imu_rate_hz)",
    "max_step_dt_s": "safety.max_step_dt_s",
    "motor_timeout_s": "the driver's motor_timeout_s",
    "imu_timeout_s": "the controller's imu_timeout_s",
    "pilot_timeout_s": "safety.pilot_timeout_s",
    "failsafe_disarm_s": "safety.failsafe_disarm_s",
}
"""How a refusal names each value (the name the user sets it by)."""


@dataclass(frozen=True)
class OrderRule:
    lower: str
    upper: str
    strict: bool
    why: str


ORDER: tuple[OrderRule, ...] = (
    OrderRule("imu_period_s", "max_step_dt_s", True,
              "a step as long as the IMU period would be a gap: every step would integrate "
              "nothing and re-seed the attitude, so no PID would ever act"),
    OrderRule("max_step_dt_s", "motor_timeout_s", False,
              "the controller integrates a step as if the motors held its previous command; "
              "after motor_timeout_s without one the driver has put them neutral, so a longer "
              "step would integrate thrust that was never applied"),
    OrderRule("motor_timeout_s", "imu_timeout_s", False,
              "the driver is the backstop when the controller or its link is lost: it must "
              "neutralise no later than the controller's own IMU watchdog would, so no fault "
              "holds thrust on an attitude older than imu_timeout_s"),
    OrderRule("imu_timeout_s", "pilot_timeout_s", True,
              "pilot age is judged at control steps (one per IMU sample) and at a command's "
              "arrival; when both inputs stall (a router restart) only the IMU watchdog runs, "
              "so a shorter pilot timeout is a promise the controller cannot keep"),
    OrderRule("pilot_timeout_s", "failsafe_disarm_s", True,
              "disarming ends the chance to recover: the pilot gets at least as long to come "
              "back with centred sticks as the vehicle waited before declaring the loss"),
)
"""Each adjacent pair of the order, with the reason it must hold."""


def order_violations(t: Timeouts) -> list[str]:
    """Why `t` breaks the order, one line per broken rule (empty when it holds)."""
    out: list[str] = []
    for rule in ORDER:
        low, high = getattr(t, rule.lower), getattr(t, rule.upper)
        broken = low >= high if rule.strict else low > high
        if broken:
            op = "below" if rule.strict else "at most"
            out.append(f"{LABELS[rule.lower]} ({low:g} s) must be {op} {LABELS[rule.upper]} "
                       f"({high:g} s): {rule.why}")
    return out


def check_order(t: Timeouts) -> None:
    """ValueError with the first broken rule's one-line reason, if any."""
    broken = order_violations(t)
    if broken:
        raise ValueError(broken[0])

