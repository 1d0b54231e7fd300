"""No silent internal fault: whatever the laws or the mixer produce, no exception leaves `step`,
no non-finite or out-of-range value reaches a motor, and a bad value is a failsafe `internal`
(counted, reported at once), never a missing status.

Property tests (hypothesis): random parameters within their declared bounds, random sticks,
attitudes and rates, random mode switches; then faults injected between the law and the mixer.
"""

from __future__ import annotations

import math
import typing

import pytest
from annotated_types import Ge, Gt, Le, Lt
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from schemas.common import FailsafeState, Header, Mode
from schemas.controller import ControllerStatus
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.laws import Demand
from services.controller.params import ControllerParams, apply_param_update

V = VehicleParams()
DT = 0.01
FIELDS = [(section, name, info)
          for section, s_info in ControllerParams.model_fields.items()
          for name, info in s_info.annotation.model_fields.items()]  # type: ignore[union-attr]


@st.composite
def values_within_bounds(draw) -> dict:
    """A few parameters set to values inside their declared bounds."""
    picked = draw(st.lists(st.sampled_from(range(len(FIELDS))), min_size=1, max_size=6,
                           unique=True))
    out = {}
    for i in picked:
        section, name, info = FIELDS[i]
        ann = info.annotation
        if ann is bool:
            value = draw(st.booleans())
        elif typing.get_origin(ann) is typing.Literal:
            value = draw(st.sampled_from(typing.get_args(ann)))
        elif ann in (float, int):
            lo, hi, lo_open, hi_open = 0.0, 10.0, False, False
            for m in info.metadata:
                if isinstance(m, Ge):
                    lo = float(m.ge)
                elif isinstance(m, Gt):
                    lo, lo_open = float(m.gt), True
                elif isinstance(m, Le):
                    hi = float(m.le)
                elif isinstance(m, Lt):
                    hi, hi_open = float(m.lt), True
            if ann is int:
                value = draw(st.integers(math.ceil(lo), math.floor(hi)))
            else:
                value = draw(st.floats(lo, hi, exclude_min=lo_open, exclude_max=hi_open,
                                       allow_nan=False))
        else:
            continue
        out[f"{section}.{name}"] = value
    return out


def quaternion(roll: float, pitch: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    return (cr * cp, sr * cp, cr * sp, -sr * sp)


def sample(k: int, roll: float, pitch: float, gyro: tuple[float, float, float]) -> ImuSample:
    return ImuSample(header=Header(source="driver", seq=k, stamp_s=k * DT), gyro_rad_s=gyro,
                     accel_m_s2=(0.0, 0.0, -9.81), attitude=quaternion(roll, pitch))


stick = st.floats(-1.0, 1.0, allow_nan=False)
rate = st.floats(-3.0, 3.0, allow_nan=False)
angle = st.floats(-0.8, 0.8, allow_nan=False)
step_input = st.tuples(stick, stick, stick, stick, angle, angle, rate, rate, rate,
                       st.one_of(st.none(), st.sampled_from(list(Mode))))


def _check(s, c: HybridController) -> None:
    assert all(math.isfinite(x) for x in s.throttle_norm)
    assert all(0.0 <= x <= 1.0 for x in s.throttle_norm[:4])
    assert all(-1.0 <= x <= 1.0 for x in s.throttle_norm[4:])
    if not s.motors_live:
        assert s.throttle_norm == (0.0,) * 6
    # Every step's status is publishable (the schema validates what reaches the wire).
    ControllerStatus(header=Header(source="controller", seq=0, stamp_s=0.0),
                     throttle_norm=s.throttle_norm, **s.status_fields())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values_within_bounds(), st.sampled_from(list(Mode)),
       st.lists(step_input, min_size=1, max_size=40))
def test_random_parameters_sticks_and_attitudes_never_raise_nor_reach_a_motor_unbounded(
        values, mode, inputs):
    try:
        params = apply_param_update(ControllerParams(), values)
    except ValueError:
        assume(False)  # a cross-field rule (e.g. the window's phases) refused the combination
        return
    c = HybridController(V, params, initial_mode=mode)
    c.step(0.0, sample(0, 0.0, 0.0, (0.0, 0.0, 0.0)),
           PilotCommand(header=Header(source="pilot", seq=0, stamp_s=0.0), arm=True), 0.0)
    for k, (su, sw, hv, yw, roll, pitch, p, q, r, request) in enumerate(inputs, start=1):
        pilot = PilotCommand(header=Header(source="pilot", seq=k, stamp_s=k * DT), surge_norm=su,
                             sway_norm=sw, heave_norm=hv, yaw_norm=yw, arm=True,
                             mode_request=request)
        s = c.step(k * DT, sample(k, roll, pitch, (p, q, r)), pilot, 0.0)
        _check(s, c)
    # Parameters within their bounds never make a law produce a fault.
    assert c.internal_faults == 0, c.last_fault


BAD_VALUES = [math.nan, math.inf, -math.inf, 1e6]


def _flying(mode: Mode) -> HybridController:
    c = HybridController(V, ControllerParams(), initial_mode=mode)
    for k in range(20):
        c.step(k * DT, sample(k, 0.0, 0.05, (0.0, 0.02, 0.1)),
               PilotCommand(header=Header(source="pilot", seq=k, stamp_s=k * DT), arm=True,
                            surge_norm=0.5 if k else 0.0), 0.0)
    assert c.motors_live
    return c


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(list(Mode)),
       st.sampled_from(["fx_n", "fy_n", "fz_n", "mz_n_m", "pitch_target_rad",
                        "automatic_fx_n", "rate_setpoint_rad_s"]),
       st.sampled_from(BAD_VALUES))
def test_a_bad_value_from_a_law_is_a_neutral_step_and_a_failsafe_internal(mode, field, bad):
    if bad == 1e6 and field not in ("fx_n", "fy_n", "fz_n", "mz_n_m"):
        bad = math.nan  # out of bounds is judged on the forces; the rest must be finite
    c = _flying(mode)
    law = c.law(mode)
    real = law.demand

    def broken(ctx):
        d = real(ctx)
        values = {f: getattr(d, f) for f in Demand.__dataclass_fields__}
        values[field] = bad
        return Demand(**values)

    law.demand = broken  # type: ignore[method-assign]
    pilot = PilotCommand(header=Header(source="pilot", seq=30, stamp_s=0.3), arm=True,
                         surge_norm=0.5)
    s = c.step(0.3, sample(30, 0.0, 0.05, (0.0, 0.02, 0.1)), pilot, 0.0)
    assert s.throttle_norm == (0.0,) * 6 and s.armed and s.failsafe is FailsafeState.INTERNAL
    assert s.internal_faults == 1 and c.internal_faults == 1
    assert (c.last_fault or "").startswith("InternalFault")  # named, for the service's log
    _check(s, c)
    # The failsafe holds (armed, neutral) until the pilot centres the sticks, as any failsafe.
    s = c.step(0.31, sample(31, 0.0, 0.05, (0.0, 0.02, 0.1)), pilot, 0.0)
    assert s.throttle_norm == (0.0,) * 6 and s.failsafe is FailsafeState.INTERNAL
    law.demand = real  # type: ignore[method-assign]
    centred = PilotCommand(header=Header(source="pilot", seq=32, stamp_s=0.32), arm=True)
    s = c.step(0.32, sample(32, 0.0, 0.05, (0.0, 0.02, 0.1)), centred, 0.0)
    assert s.motors_live and s.internal_faults == 1


@pytest.mark.parametrize("exc", [ZeroDivisionError, RuntimeError, KeyError])
def test_an_exception_in_the_mixer_does_not_escape(monkeypatch, exc):
    c = _flying(Mode.ASSIST)

    def boom(*_args):
        raise exc("mixer broke")

    monkeypatch.setattr(type(c.mixer), "mix", boom)
    pilot = PilotCommand(header=Header(source="pilot", seq=30, stamp_s=0.3), arm=True,
                         surge_norm=0.5)
    s = c.step(0.3, sample(30, 0.0, 0.0, (0.0, 0.0, 0.0)), pilot, 0.0)
    assert s.throttle_norm == (0.0,) * 6 and s.failsafe is FailsafeState.INTERNAL
    assert exc.__name__ in (c.last_fault or "")
