"""Named presets (every departure from the paper has a name) and the ZV shaper of the pilot's
own command (pure)."""

from __future__ import annotations

import math

import pytest

from services.common.vehicle import VehicleParams
from services.controller.params import ControllerParams, apply_param_update
from services.controller.presets import CUSTOM, PRESETS, active_preset, preset_values
from services.controller.shaping import ZvShaper, swing_of


def test_the_defaults_are_the_paper_preset_and_each_preset_is_reported_by_name():
    assert active_preset(ControllerParams()) == "paper"
    for name in PRESETS:
        p = apply_param_update(ControllerParams(), preset_values(name))
        assert active_preset(p) == name
    odd = apply_param_update(ControllerParams(), {"window.hand_back": "repeat"})
    assert active_preset(odd) == CUSTOM  # repeat without the PID through: no preset


def test_an_unknown_preset_names_the_known_ones():
    with pytest.raises(ValueError, match="paper"):
        preset_values("fast")


def test_the_swing_comes_from_the_vehicle():
    period_s, zeta = swing_of(VehicleParams())
    assert period_s == pytest.approx(1.43, abs=0.01)
    assert 0.015 < zeta < 0.025


def test_a_shaped_step_is_two_steps_half_a_period_apart():
    period_s, zeta = swing_of(VehicleParams())
    z = ZvShaper(period_s, zeta)
    dt = 0.01
    out = [z.update(k * dt, 1.0 if k >= 10 else 0.0) for k in range(300)]
    a1 = out[10]
    assert 0.49 < a1 < 0.52  # the first step: about half
    assert out[10 + math.floor(z.delay_s / dt) - 1] == pytest.approx(a1)
    assert out[-1] == pytest.approx(1.0)  # then all of it
    assert z.delay_s == pytest.approx(period_s / 2)


def test_a_shaper_started_on_a_held_value_gives_it_at_once():
    z = ZvShaper(1.43, 0.02, value=0.6)
    assert z.update(0.0, 0.6) == pytest.approx(0.6)
