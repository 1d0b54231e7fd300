"""Synthetic human pilot: reaction delay, decision spacing, fairness, and reaching a ring."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import pytest

from schemas.common import Header, Mode
from schemas.truth import VehicleTruth
from services.pilot.inputs import PilotSource, RawSticks
from services.pilot.synthetic import (
    DEFAULT_PARTICIPANTS,
    DelayLine,
    ParticipantTraits,
    PerceivedState,
    SyntheticPilot,
    SyntheticSource,
    TargetRing,
    Vector,
)

DT_S = 0.02
RING_AHEAD = TargetRing(centre_ned_m=(5.0, 0.0, 0.0), radius_m=0.4)


def _still(x_m: float = 0.0, yaw_rad: float = 0.0) -> PerceivedState:
    return PerceivedState((x_m, 0.0, 0.0), (0.0, 0.0, 0.0), yaw_rad)


@dataclass
class PointMass:
    """A trivial kinematic blimp: first-order speed and turn-rate responses to the sticks."""

    speed_max_m_s: float = 0.5
    yaw_rate_max_rad_s: float = 0.5
    tau_s: float = 1.5
    position_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    yaw_rad: float = 0.0
    u_m_s: float = 0.0
    v_m_s: float = 0.0
    w_m_s: float = 0.0
    r_rad_s: float = 0.0

    def state(self) -> PerceivedState:
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        vel = (self.u_m_s * c - self.v_m_s * s, self.u_m_s * s + self.v_m_s * c, self.w_m_s)
        p = self.position_m
        return PerceivedState((p[0], p[1], p[2]), vel, self.yaw_rad, self.r_rad_s)

    def step(self, sticks: RawSticks, dt_s: float) -> None:
        k = dt_s / self.tau_s
        self.u_m_s += (self.speed_max_m_s * sticks.surge_norm - self.u_m_s) * k
        self.v_m_s += (0.6 * self.speed_max_m_s * sticks.sway_norm - self.v_m_s) * k
        self.w_m_s += (-0.6 * self.speed_max_m_s * sticks.heave_norm - self.w_m_s) * k
        self.r_rad_s += (self.yaw_rate_max_rad_s * sticks.yaw_norm - self.r_rad_s) * k
        vel = self.state().velocity_ned_m_s
        self.yaw_rad += self.r_rad_s * dt_s
        for i in range(3):
            self.position_m[i] += vel[i] * dt_s


def _fly(pilot: SyntheticPilot, ring: TargetRing, limit_s: float = 90.0) -> float | None:
    """Time at which the point mass passes through the ring, or None."""
    body = PointMass()
    t_s = 0.0
    while t_s < limit_s:
        before = body.state().position_ned_m
        body.step(pilot.command(t_s, body.state()), DT_S)
        if ring.crossed(before, body.state().position_ned_m):
            return t_s
        t_s += DT_S
    return None


class TestReactionDelay:
    @pytest.mark.parametrize("traits", DEFAULT_PARTICIPANTS, ids=lambda t: t.name)
    def test_step_in_state_changes_sticks_no_sooner_than_the_delay(
        self, traits: ParticipantTraits
    ) -> None:
        # Hovering, pointing at the ring's centre ... then, at t_step, the blimp appears turned
        # 90 degrees away; the yaw stick may react only after a reaction delay.
        quiet = traits.model_copy(update={"command_noise_norm": 0.0, "heading_noise_rad": 0.0})
        ring = TargetRing(centre_ned_m=(20.0, 0.0, 0.0), radius_m=0.5)
        pilot = SyntheticPilot(quiet, ring, mode=None, arm=False)
        step_s, t_s, changed_s = 3.0, 0.0, None
        while t_s < 6.0:
            state = _still() if t_s < step_s else _still(yaw_rad=math.pi / 2)
            yaw = pilot.command(t_s, state).yaw_norm
            if t_s >= step_s and changed_s is None and yaw < -0.5:
                changed_s = t_s
            t_s = round(t_s + 0.005, 9)
        assert changed_s is not None
        lo_s, hi_s = quiet.delay_bounds_s
        assert changed_s - step_s >= lo_s - 1e-9
        assert changed_s - step_s <= 2 * hi_s + 0.005  # perceived at the first decision after

    def test_without_jitter_the_delay_is_exact(self) -> None:
        traits = ParticipantTraits(
            delay_mean_s=0.25, delay_jitter_s=0.0, command_noise_norm=0.0, heading_noise_rad=0.0
        )
        ring = TargetRing(centre_ned_m=(20.0, 0.0, 0.0), radius_m=0.5)
        pilot = SyntheticPilot(traits, ring, arm=False)
        changes = []
        last = None
        for k in range(2000):
            t_s = k * 0.001
            state = _still() if t_s < 1.0 else _still(yaw_rad=math.pi / 2)
            yaw = pilot.command(t_s, state).yaw_norm
            if last is not None and yaw != last:
                changes.append(t_s)
            last = yaw
        assert changes, "the pilot never reacted"
        # decisions every 0.25 s from t = 0: the one at 1.25 s is the first to see t >= 1.0
        assert changes[0] == pytest.approx(1.25)

    @pytest.mark.parametrize("traits", DEFAULT_PARTICIPANTS, ids=lambda t: t.name)
    def test_commands_change_no_faster_than_the_reaction_time(
        self, traits: ParticipantTraits
    ) -> None:
        pilot = SyntheticPilot(traits, TargetRing(centre_ned_m=(3.0, 3.0, -0.5), radius_m=0.3))
        body, t_s, last, change_times = PointMass(), 0.0, None, []
        while t_s < 30.0:
            sticks = pilot.command(t_s, body.state())
            if last is not None and sticks != last:
                change_times.append(t_s)
            last = sticks
            body.step(sticks, DT_S)
            t_s += DT_S
        lo_s, _ = traits.delay_bounds_s
        gaps = [b - a for a, b in zip(change_times, change_times[1:], strict=False)]
        assert len(change_times) > 10
        assert min(gaps) >= lo_s - DT_S  # decisions land on the caller's 20 ms grid
        decision_gaps = [
            b - a for a, b in zip(pilot.decision_times_s, pilot.decision_times_s[1:], strict=False)
        ]
        assert min(decision_gaps) >= lo_s - 1e-9


class TestSteering:
    @pytest.mark.parametrize("traits", DEFAULT_PARTICIPANTS, ids=lambda t: t.name)
    @pytest.mark.parametrize(
        "ring",
        [
            RING_AHEAD,
            TargetRing(centre_ned_m=(5.0, 2.0, -0.5), radius_m=0.4),
            TargetRing(centre_ned_m=(0.0, 4.0, 0.0), radius_m=0.4, normal_ned=(0.0, 1.0, 0.0)),
            TargetRing(centre_ned_m=(-4.0, 0.0, 0.3), radius_m=0.4, normal_ned=(-1.0, 0.0, 0.0)),
        ],
        ids=["ahead", "ahead-left-high", "90-degrees-right", "behind"],
    )
    def test_point_mass_following_the_sticks_reaches_the_ring(
        self, traits: ParticipantTraits, ring: TargetRing
    ) -> None:
        assert _fly(SyntheticPilot(traits, ring), ring) is not None

    def test_slows_near_the_ring_and_lets_go_after_passing(self) -> None:
        pilot = SyntheticPilot(DEFAULT_PARTICIPANTS[0], RING_AHEAD)
        body, t_s = PointMass(), 0.0
        far: list[float] = []
        near: list[float] = []
        while t_s < 60.0 and not pilot.passed:
            sticks = pilot.command(t_s, body.state())
            x_m = body.position_m[0]
            if x_m < 2.5:
                far.append(sticks.surge_norm)
            elif 4.0 < x_m < 5.0:
                near.append(sticks.surge_norm)
            body.step(sticks, DT_S)
            t_s += DT_S
        assert pilot.passed
        assert sum(near) / len(near) < 0.8 * (sum(far) / len(far))
        for _ in range(100):
            t_s += DT_S
            assert pilot.command(t_s, body.state()) == RawSticks()

    def test_corrects_height_with_heave(self) -> None:
        ring = TargetRing(centre_ned_m=(10.0, 0.0, -1.0), radius_m=0.4)  # 1 m above
        pilot = SyntheticPilot(DEFAULT_PARTICIPANTS[0], ring, arm=False)
        heaves = [pilot.command(k * DT_S, _still()).heave_norm for k in range(50)]
        assert max(heaves) > 0.5


class TestFairnessAndDeterminism:
    def _trace(self, pilot: SyntheticPilot) -> list[RawSticks]:
        body, out = PointMass(), []
        for k in range(1500):
            sticks = pilot.command(k * DT_S, body.state())
            out.append(sticks)
            body.step(sticks, DT_S)
        return out

    def test_same_flight_in_every_mode_apart_from_the_mode_button(self) -> None:
        traces = [
            self._trace(SyntheticPilot(DEFAULT_PARTICIPANTS[1], RING_AHEAD, mode=mode))
            for mode in (Mode.MANUAL, Mode.ASSIST, Mode.CONTINUOUS)
        ]
        assert traces[0][0].mode_request is Mode.MANUAL and traces[1][0].mode_request is Mode.ASSIST
        assert traces[0][0].arm
        without_mode = [[dataclasses.replace(s, mode_request=None) for s in tr] for tr in traces]
        assert without_mode[0] == without_mode[1] == without_mode[2]

    def test_seeded_and_repeatable(self) -> None:
        a = self._trace(SyntheticPilot(DEFAULT_PARTICIPANTS[2], RING_AHEAD))
        b = self._trace(SyntheticPilot(DEFAULT_PARTICIPANTS[2], RING_AHEAD))
        c = self._trace(SyntheticPilot(DEFAULT_PARTICIPANTS[2], RING_AHEAD, seed=99))
        assert a == b and a != c

    def test_participants_differ(self) -> None:
        delays = [p.delay_mean_s for p in DEFAULT_PARTICIPANTS]
        assert delays == [0.20, 0.25, 0.30]
        assert len({p.yaw_gain_norm_per_rad for p in DEFAULT_PARTICIPANTS}) == 3
        assert len({p.command_noise_norm for p in DEFAULT_PARTICIPANTS}) == 3
        assert len({p.seed for p in DEFAULT_PARTICIPANTS}) == 3

    def test_start_presses_arm_and_mode_then_releases(self) -> None:
        pilot = SyntheticPilot(DEFAULT_PARTICIPANTS[0], RING_AHEAD, mode=Mode.ASSIST)
        assert pilot.command(5.0, _still()) == RawSticks(arm=True, mode_request=Mode.ASSIST)
        assert pilot.command(5.99, _still()).arm
        assert not pilot.command(6.0, _still()).arm


class TestSource:
    def test_is_a_pilot_source_fed_with_states(self) -> None:
        ring = TargetRing(centre_ned_m=(1.0, 0.0, 0.0), radius_m=0.5)
        source = SyntheticSource(SyntheticPilot(DEFAULT_PARTICIPANTS[0], ring, arm=False), 0.5)
        assert isinstance(source, PilotSource)
        assert source.poll(0.0) == RawSticks()  # nothing seen yet: hands off
        t_s, x_m = 0.0, 0.0
        while t_s < 30.0:
            source.observe(_still(x_m), t_s)
            out = source.poll(t_s)
            if out is None:
                break
            x_m += 0.01  # the blimp drifts through the ring
            t_s += DT_S
        assert out is None and source.pilot.passed
        source.close()
        assert source.poll(t_s) is None

    def test_truth_without_a_time_is_stamped_on_the_poll_clock(self) -> None:
        # Sim truth is stamped on sim time; the poll runs on the service's clock (1000 s later).
        ring = TargetRing(centre_ned_m=(0.0, 5.0, 0.0), radius_m=0.5)  # due east
        traits = DEFAULT_PARTICIPANTS[0].model_copy(update={"delay_jitter_s": 0.0})
        source = SyntheticSource(SyntheticPilot(traits, ring, arm=False))
        t_s, yaws = 1000.0, []
        for k in range(100):
            source.observe(_truth(stamp_s=k * DT_S, yaw_rad=0.0))
            out = source.poll(t_s)
            assert out is not None
            yaws.append(out.yaw_norm)
            t_s += DT_S
        assert yaws[0] == 0.0 and max(yaws) > 0.5  # saw the blimp, turns right toward the ring


def _truth(stamp_s: float = 0.0, yaw_rad: float = math.pi / 2) -> VehicleTruth:
    half = yaw_rad / 2
    return VehicleTruth(
        header=Header(source="sim", seq=0, stamp_s=stamp_s),
        position_m=(1.0, 2.0, -3.0),
        attitude=(math.cos(half), 0.0, 0.0, math.sin(half)),
        velocity_body_m_s=(0.4, 0.0, 0.0),
        rate_body_rad_s=(0.0, 0.0, 0.1),
        roll_rad=0.0,
        pitch_rad=0.0,
        yaw_rad=yaw_rad,
        thrust_n=(0.0,) * 6,
    )


class TestPerceptionAndGeometry:
    def test_from_truth_rotates_body_velocity_into_ned(self) -> None:
        seen = PerceivedState.from_truth(_truth())  # nose east
        assert seen.position_ned_m == (1.0, 2.0, -3.0)
        assert seen.velocity_ned_m_s == pytest.approx((0.0, 0.4, 0.0), abs=1e-12)
        assert seen.yaw_rate_rad_s == pytest.approx(0.1)

    @pytest.mark.parametrize(
        ("p0", "p1", "through"),
        [
            ((4.0, 0.0, 0.0), (6.0, 0.1, 0.0), True),
            ((4.0, 1.0, 0.0), (6.0, 1.0, 0.0), False),  # outside the radius
            ((6.0, 0.0, 0.0), (4.0, 0.0, 0.0), False),  # wrong way
            ((3.0, 0.0, 0.0), (4.5, 0.0, 0.0), False),  # not there yet
        ],
    )
    def test_ring_crossing(self, p0: Vector, p1: Vector, through: bool) -> None:
        assert RING_AHEAD.crossed(p0, p1) is through

    def test_ring_normal_is_normalised_and_nonzero(self) -> None:
        ring = TargetRing(centre_ned_m=(0, 0, 0), radius_m=1, normal_ned=(0, 3, 0))
        assert ring.normal_ned == (0, 1, 0)
        with pytest.raises(ValueError):
            TargetRing(centre_ned_m=(0, 0, 0), radius_m=1, normal_ned=(0, 0, 0))

    def test_delay_line_returns_newest_at_or_before(self) -> None:
        line: DelayLine[str] = DelayLine(horizon_s=1.0)
        assert line.at(5.0) is None
        for k in range(100):
            line.push(k * 0.1, f"s{k}")
        assert line.at(9.0) == (9.0, "s90")
        assert line.at(9.05) == (9.0, "s90")
        assert line.at(8.95) == (8.9, "s89")
        with pytest.raises(ValueError):
            line.push(1.0, "late")


# --- the hand, perception noise and the pilot kinds ---------------------------------------------
from services.pilot.kinds import PILOT_KINDS, AnalogPilot, make_pilot  # noqa: E402
from services.pilot.neuromuscular import NeuromuscularParams, NeuromuscularStick  # noqa: E402
from services.pilot.perception import PerceptionNoise, perceive  # noqa: E402
from services.pilot.synthetic import INTENTION_CHANGE_NORM  # noqa: E402
from services.pilot.synthetic_source import parse_synthetic_arg  # noqa: E402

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
        assert _fly(make_pilot(kind, traits, RING_AHEAD, 11), RING_AHEAD) is not None

    def test_analog_pilot_arms_hands_off_and_lets_go_after_the_pass(self) -> None:
        pilot = make_pilot("analog", DEFAULT_PARTICIPANTS[0], RING_AHEAD, 3, mode=Mode.ASSIST)
        first = pilot.command(0.0, _still())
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
