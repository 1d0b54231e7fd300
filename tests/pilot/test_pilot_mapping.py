"""Stick mapping: deadband without a jump, expo, scale, invert, rate limit on explicit time."""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from schemas.common import Header, Mode
from schemas.pilot import PilotCommand
from services.pilot.inputs import Sticks
from services.pilot.mapping import AxisMapping, StickMapper, StickMapping

axis_configs = st.builds(
    AxisMapping,
    deadband_norm=st.floats(0.0, 0.5),
    expo=st.floats(0.0, 1.0),
    scale=st.floats(0.0, 1.0),
    invert=st.booleans(),
)
any_float = st.floats(allow_nan=True, allow_infinity=True)
stick = st.floats(-1.0, 1.0)


class TestStaticShape:
    def test_defaults_follow_ardupilot_deadbands(self) -> None:
        m = StickMapping()
        assert m.surge.deadband_norm == m.sway.deadband_norm == m.yaw.deadband_norm == 0.05
        assert m.heave.deadband_norm == 0.06
        assert m.surge.rate_limit_norm_s is None

    @pytest.mark.parametrize("x", [0.0, 0.01, -0.03, 0.05, -0.05])
    def test_inside_deadband_reads_zero(self, x: float) -> None:
        assert AxisMapping(deadband_norm=0.05).shape(x) == 0.0

    def test_deadband_edge_is_continuous(self) -> None:
        cfg = AxisMapping(deadband_norm=0.05)
        assert cfg.shape(0.05 + 1e-9) == pytest.approx(0.0, abs=1e-7)
        assert cfg.shape(0.05 + 0.0095) == pytest.approx(0.01, rel=1e-6)

    @pytest.mark.parametrize("x", [1.0, 7.0])
    def test_full_stick_gives_scale(self, x: float) -> None:
        assert AxisMapping(scale=0.8, expo=0.5).shape(x) == pytest.approx(0.8)
        assert AxisMapping(scale=0.8, expo=0.5).shape(-x) == pytest.approx(-0.8)

    def test_expo_softens_the_middle_only(self) -> None:
        linear, curved = AxisMapping(deadband_norm=0.0), AxisMapping(deadband_norm=0.0, expo=1.0)
        assert curved.shape(0.5) == pytest.approx(0.125)
        assert linear.shape(0.5) == pytest.approx(0.5)
        assert curved.shape(1.0) == linear.shape(1.0) == 1.0

    def test_invert_flips_sign(self) -> None:
        assert AxisMapping(deadband_norm=0.0, invert=True).shape(0.4) == pytest.approx(-0.4)

    @pytest.mark.parametrize("x", [math.nan, math.inf, -math.inf])
    def test_non_finite_reads_neutral(self, x: float) -> None:
        assert AxisMapping().shape(x) == 0.0

    @pytest.mark.parametrize("bad", [{"deadband_norm": 1.0}, {"expo": 1.5}, {"scale": -0.1}])
    def test_invalid_config_rejected(self, bad: dict[str, float]) -> None:
        with pytest.raises(ValueError):
            AxisMapping(**bad)

    @given(axis_configs, any_float)
    def test_output_always_in_unit_range(self, cfg: AxisMapping, x: float) -> None:
        assert -1.0 <= cfg.shape(x) <= 1.0

    @given(axis_configs, stick, stick)
    def test_monotonic(self, cfg: AxisMapping, a: float, b: float) -> None:
        lo, hi = sorted((a, b))
        if cfg.invert:
            assert cfg.shape(lo) >= cfg.shape(hi)
        else:
            assert cfg.shape(lo) <= cfg.shape(hi)

    @given(axis_configs, stick)
    def test_odd_symmetry(self, cfg: AxisMapping, x: float) -> None:
        assert cfg.shape(-x) == pytest.approx(-cfg.shape(x), abs=1e-12)

    @given(axis_configs, stick, stick)
    def test_no_jump_anywhere(self, cfg: AxisMapping, a: float, b: float) -> None:
        # Lipschitz bound of rescaled deadband + expo: the map is continuous, edges included.
        lipschitz = cfg.scale * (1.0 + 2.0 * cfg.expo) / (1.0 - cfg.deadband_norm)
        assert abs(cfg.shape(a) - cfg.shape(b)) <= lipschitz * abs(a - b) + 1e-12


def _limited(rate: float = 2.0) -> StickMapper:
    axis = AxisMapping(deadband_norm=0.0, rate_limit_norm_s=rate)
    return StickMapper(StickMapping(surge=axis, sway=axis, heave=axis, yaw=axis))


class TestRateLimit:
    def test_step_ramps_at_the_limit(self) -> None:
        mapper = _limited(rate=2.0)
        outputs = [mapper.apply(k * 0.02, Sticks(surge_norm=1.0)).surge_norm for k in range(40)]
        assert outputs[0] == 0.0  # starts from neutral: no jump at start-up
        assert outputs[10] == pytest.approx(0.4)
        assert outputs[25] == pytest.approx(1.0)

    def test_release_is_immediate(self) -> None:
        mapper = _limited(rate=2.0)
        for k in range(60):
            mapper.apply(k * 0.02, Sticks(yaw_norm=-1.0))
        assert mapper.apply(1.22, Sticks(yaw_norm=-1.0)).yaw_norm == pytest.approx(-1.0)
        assert mapper.apply(1.24, Sticks()).yaw_norm == 0.0

    def test_reversal_releases_then_ramps_from_zero(self) -> None:
        mapper = _limited(rate=2.0)
        for k in range(60):
            mapper.apply(k * 0.02, Sticks(surge_norm=1.0))
        assert mapper.apply(1.28, Sticks(surge_norm=-1.0)).surge_norm == pytest.approx(-0.2)

    def test_time_going_backwards_is_an_error(self) -> None:
        mapper = _limited()
        mapper.apply(1.0, Sticks())
        with pytest.raises(ValueError, match="backwards"):
            mapper.apply(0.5, Sticks())

    def test_reset_restarts_from_neutral(self) -> None:
        mapper = _limited(rate=1.0)
        for k in range(100):
            mapper.apply(k * 0.02, Sticks(heave_norm=1.0))
        mapper.reset()
        assert mapper.apply(5.0, Sticks(heave_norm=1.0)).heave_norm == 0.0

    @given(
        st.floats(0.1, 20.0),
        st.lists(st.tuples(st.floats(0.0, 0.5), stick), min_size=1, max_size=50),
    )
    def test_moves_away_from_neutral_never_exceed_rate(
        self, rate: float, steps: list[tuple[float, float]]
    ) -> None:
        mapper = _limited(rate=rate)
        t_s, previous = 0.0, mapper.apply(0.0, Sticks()).surge_norm
        for dt_s, target in steps:
            t_s += dt_s
            out = mapper.apply(t_s, Sticks(surge_norm=target)).surge_norm
            assert -1.0 <= out <= 1.0
            if abs(out) > abs(previous) or out * previous < 0:
                start = previous if out * previous >= 0 else 0.0
                assert abs(out - start) <= rate * dt_s + 1e-9
            previous = out


class TestButtonsAndSchema:
    def test_disarm_wins_over_arm(self) -> None:
        out = StickMapper().apply(0.0, Sticks(arm=True, disarm=True))
        assert out.disarm and not out.arm

    def test_buttons_pass_through(self) -> None:
        out = StickMapper().apply(0.0, Sticks(arm=True, mode_request=Mode.ASSIST))
        assert out.arm and out.mode_request is Mode.ASSIST

    @given(stick, stick, stick, stick)
    def test_mapped_sticks_build_a_valid_pilot_command(
        self, surge: float, sway: float, heave: float, yaw: float
    ) -> None:
        mapped = StickMapper().apply(0.0, Sticks(surge, sway, heave, yaw))
        cmd = PilotCommand(
            header=Header(source="pilot", seq=0, stamp_s=0.0), **dataclasses.asdict(mapped)
        )
        assert cmd.surge_norm == mapped.surge_norm

    def test_field_names_match_pilot_command(self) -> None:
        names = {f.name for f in dataclasses.fields(Sticks)}
        # `takeover` (safety) is not mapped from any input yet: it stays False.
        assert names == set(PilotCommand.model_fields) - {"header", "takeover"}
