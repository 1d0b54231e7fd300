"""The synthetic pilot's hand (neuromuscular stick), its perception noise and the pilot kinds
(discrete, analog, analog without persistence)."""

from __future__ import annotations

import math

import pytest

from lab.pilots.kinds import PILOT_KINDS, AnalogPilot, make_pilot
from lab.pilots.neuromuscular import NeuromuscularParams, NeuromuscularStick
from lab.pilots.participants import DEFAULT_PARTICIPANTS
from lab.pilots.perception import PerceptionNoise, perceive
from lab.pilots.scene import PerceivedState
from lab.pilots.synthetic import INTENTION_CHANGE_NORM, SyntheticPilot
from lab.pilots.synthetic_source import parse_synthetic_arg
from schemas.common import Mode
from tests.pilot.pointmass import DT_S, RING_AHEAD, PointMass, fly, still

STILL_HAND = NeuromuscularParams(tremor_rms_norm=0.0, drift_rms_norm=0.0)


def _hand_trace(params: NeuromuscularParams, seed: int, duration_s: float, target=(0.5, 0, 0, 0),
                dt_s: float = 0.01, contact=lambda t: True):
    import random

    import numpy as np

    hand = NeuromuscularStick(params, random.Random(seed))
    t = np.round(np.arange(0.0, duration_s, dt_s), 9)
    out = np.array([hand.sample(float(tk), target(tk) if callable(target) else target,
                                contact(tk)) for tk in t])
    return t, out


class TestNeuromuscularStick:
    def test_step_response_reaches_the_new_position_in_150_to_300_ms(self) -> None:
        import numpy as np

        t, x = _hand_trace(STILL_HAND, 0, 3.0, target=lambda tk: (0.8, 0, 0, 0) if tk >= 1.0
                           else (0.0, 0, 0, 0), dt_s=0.002)
        s = x[:, 0] / 0.8
        after = t >= 1.0

        def first(level: float) -> float:
            return float(t[after][np.argmax(s[after] >= level)] - 1.0)

        assert s[t < 1.0].max() == 0.0  # nothing moves before the decision
        assert 0.12 <= first(0.5) <= 0.22  # half way after ~170 ms (a 20 ms tick included)
        assert 0.22 <= first(0.9) <= 0.34  # there (90 %) after ~300 ms
        assert 1.0 < s.max() < 1.05  # damping 0.75: a few % overshoot
        assert abs(s[-1] - 1.0) < 1e-3
        assert np.all(x[:, 1:] == 0.0)  # other axes untouched

    def test_published_on_the_50_hz_grid(self) -> None:
        import numpy as np

        t, x = _hand_trace(NeuromuscularParams(), 1, 2.0, dt_s=0.005)
        changed = t[1:][np.any(np.diff(x, axis=0) != 0.0, axis=1)]
        assert changed.size > 50
        ticks = changed / 0.02
        np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)

    def test_tremor_spectrum_and_size(self) -> None:
        import numpy as np

        params = NeuromuscularParams(drift_rms_norm=0.0)
        _, x = _hand_trace(params, 2, 120.0, dt_s=0.02)
        y = x[100:, 0] - 0.5
        assert np.std(y) == pytest.approx(0.02, rel=0.15)
        f = np.fft.rfftfreq(y.size, 0.02)
        power = np.abs(np.fft.rfft(y)) ** 2
        assert 8.0 <= f[np.argmax(power)] <= 12.0
        # most of the tremor's power lies around its band, little below 4 Hz
        assert power[(f >= 6.0) & (f <= 14.0)].sum() > 0.6 * power.sum()
        assert power[f < 4.0].sum() < 0.15 * power.sum()

    def test_drift_is_slow(self) -> None:
        import numpy as np

        params = NeuromuscularParams(tremor_rms_norm=0.0)
        _, x = _hand_trace(params, 3, 400.0, dt_s=0.02)
        y = x[100:, 0] - 0.5  # after the stick reached the target
        assert np.std(y) == pytest.approx(0.02, rel=0.35)
        f = np.fft.rfftfreq(y.size, 0.02)
        power = np.abs(np.fft.rfft(y - y.mean())) ** 2
        assert power[f < 0.5].sum() > 0.9 * power.sum()

    def test_deterministic_per_seed(self) -> None:
        import numpy as np

        a = _hand_trace(NeuromuscularParams(), 7, 5.0)[1]
        b = _hand_trace(NeuromuscularParams(), 7, 5.0)[1]
        c = _hand_trace(NeuromuscularParams(), 8, 5.0)[1]
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, c)

    def test_clipped_to_the_stick_travel(self) -> None:
        import numpy as np

        shaky = NeuromuscularParams(tremor_rms_norm=0.2, drift_rms_norm=0.2)
        _, x = _hand_trace(shaky, 4, 20.0, target=(1.0, -1.0, 3.0, -7.0))
        assert x.max() <= 1.0 and x.min() >= -1.0
        assert np.sum(x[:, 0] == 1.0) > 100 and np.sum(x[:, 1] == -1.0) > 100
        assert np.all(x[200:, 2] > 0.0) and np.all(x[200:, 3] < 0.0)  # targets clipped, not lost

    def test_letting_go_centres_the_stick(self) -> None:
        import numpy as np

        t, x = _hand_trace(NeuromuscularParams(), 5, 4.0,
                           target=lambda tk: (0.6, 0, 0, 0.4) if tk < 2.0 else (0.0, 0, 0, 0),
                           contact=lambda tk: tk < 2.0)
        assert np.max(np.abs(x[t >= 3.0])) < 0.005  # inside any deadband a second later

    def test_time_must_not_go_back(self) -> None:
        import random

        hand = NeuromuscularStick(NeuromuscularParams(), random.Random(0))
        hand.sample(1.0, (0, 0, 0, 0))
        with pytest.raises(ValueError):
            hand.sample(0.5, (0, 0, 0, 0))
        with pytest.raises(ValueError):
            hand.sample(1.5, (0, 0, 0))
        with pytest.raises(ValueError):  # a tremor above the Nyquist rate cannot be published
            NeuromuscularParams(tremor_centre_hz=24.0)


class TestPerceptionNoise:
    def test_unbiased_with_a_floor_and_a_weber_fraction(self) -> None:
        import random

        import numpy as np

        noise = PerceptionNoise()
        rng = random.Random(0)
        still = [perceive(PerceivedState((0, 0, 0), (0, 0, 0), 0.0, 0.0), noise, rng)
                 for _ in range(4000)]
        rates = np.array([s.yaw_rate_rad_s for s in still])
        assert abs(rates.mean()) < 0.002 and np.std(rates) == pytest.approx(0.02, rel=0.1)
        moving = [perceive(PerceivedState((1, 2, 3), (0.3, 0.0, 0.0), 0.5, 0.4), noise, rng)
                  for _ in range(4000)]
        r = np.array([s.yaw_rate_rad_s for s in moving])
        u = np.array([s.velocity_ned_m_s[0] for s in moving])
        assert r.mean() == pytest.approx(0.4, abs=0.005)
        assert np.std(r) == pytest.approx(math.hypot(0.4 * 0.15, 0.02), rel=0.1)
        assert np.std(u) == pytest.approx(math.hypot(0.3 * 0.15, 0.02), rel=0.1)
        assert all(s.position_ned_m == (1, 2, 3) and s.yaw_rad == 0.5 for s in moving)


class TestPilotKinds:
    def _trace(self, pilot, steps: int = 1500):
        body, out = PointMass(), []
        for k in range(steps):
            t_s = round(k * 0.01, 9)
            sticks = pilot.command(t_s, body.state())
            out.append(sticks)
            body.step(sticks, 0.01)
        return out

    def test_kinds_by_name(self) -> None:
        assert PILOT_KINDS == ("discrete", "analog", "analog-no-persistence")
        traits = DEFAULT_PARTICIPANTS[0]
        assert type(make_pilot("discrete", traits, RING_AHEAD)) is SyntheticPilot
        assert isinstance(make_pilot("analog", traits, RING_AHEAD), AnalogPilot)
        calm = make_pilot("analog-no-persistence", traits, RING_AHEAD)
        assert calm.traits.yaw_persistence_norm_per_rad_s == 0.0
        with pytest.raises(ValueError, match="discrete, analog"):
            make_pilot("robot", traits, RING_AHEAD)
        assert parse_synthetic_arg("2:analog")[1] == "analog"
        assert parse_synthetic_arg("")[1] == "discrete"
        from services.common.config import ConfigError

        with pytest.raises(ConfigError, match="pilot kind"):
            parse_synthetic_arg("1:robot")

    def test_discrete_kind_is_the_original_pilot(self) -> None:
        traits = DEFAULT_PARTICIPANTS[1]
        assert self._trace(make_pilot("discrete", traits, RING_AHEAD, 5)) == self._trace(
            SyntheticPilot(traits, RING_AHEAD, 5))

    @pytest.mark.parametrize("kind", ["analog", "analog-no-persistence"])
    def test_analog_kinds_are_seeded_smooth_and_reach_the_ring(self, kind: str) -> None:
        traits = DEFAULT_PARTICIPANTS[2]
        a = self._trace(make_pilot(kind, traits, RING_AHEAD, 11))
        assert a == self._trace(make_pilot(kind, traits, RING_AHEAD, 11))
        assert a != self._trace(make_pilot(kind, traits, RING_AHEAD, 12))
        surge = [s.surge_norm for s in a[150:]]
        # a hand, not a switch: no jump between two 50 Hz samples bigger than a lagged step's
        assert max(abs(x - y) for x, y in zip(surge, surge[1:], strict=False)) < 0.2
        assert len({round(s, 6) for s in surge}) > 200  # not a few quantised positions
        assert fly(make_pilot(kind, traits, RING_AHEAD, 11), RING_AHEAD) is not None

    def test_analog_pilot_arms_hands_off_and_lets_go_after_the_pass(self) -> None:
        pilot = make_pilot("analog", DEFAULT_PARTICIPANTS[0], RING_AHEAD, 3, mode=Mode.ASSIST)
        first = pilot.command(0.0, still())
        assert first.arm and first.mode_request is Mode.ASSIST
        assert (first.surge_norm, first.sway_norm, first.heave_norm, first.yaw_norm) == (0,) * 4
        body, t_s = PointMass(), 0.0
        pilot = make_pilot("analog", DEFAULT_PARTICIPANTS[0], RING_AHEAD, 3)
        while t_s < 60.0 and not pilot.passed:
            sticks = pilot.command(t_s, body.state())
            body.step(sticks, DT_S)
            t_s = round(t_s + DT_S, 9)
        assert pilot.passed
        for _ in range(100):
            t_s = round(t_s + DT_S, 9)
            late = pilot.command(t_s, body.state())
        assert max(abs(late.surge_norm), abs(late.sway_norm), abs(late.heave_norm),
                   abs(late.yaw_norm)) < 0.01
        assert pilot.intention_events_t_s[-1] == pytest.approx(pilot.passed_t_s)

    @pytest.mark.parametrize("kind", PILOT_KINDS)
    def test_intention_events_are_decisions_that_moved(self, kind: str) -> None:
        pilot = make_pilot(kind, DEFAULT_PARTICIPANTS[1], RING_AHEAD, 2)
        self._trace(pilot, 2000)
        events, decisions = pilot.intention_events_t_s, pilot.decision_times_s
        assert events[0] == 0.0  # the arm press
        assert 5 < len(events) - 1 <= len(decisions)
        assert set(events[1:]) <= set(decisions)
        assert INTENTION_CHANGE_NORM == 0.1
