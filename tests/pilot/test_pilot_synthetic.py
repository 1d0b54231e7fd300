"""Synthetic human pilot: reaction delay, decision spacing, fairness, and reaching a ring."""

from __future__ import annotations

import dataclasses
import math

import pytest

from lab.pilots.participants import DEFAULT_PARTICIPANTS, ParticipantTraits
from lab.pilots.scene import PerceivedState, TargetRing, Vector
from lab.pilots.synthetic import DelayLine, SyntheticPilot, SyntheticSource
from schemas.common import Header, Mode
from schemas.truth import VehicleTruth
from services.pilot.inputs import PilotSource, Sticks
from tests.pilot.pointmass import DT_S, RING_AHEAD, PointMass, fly, still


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
            state = still() if t_s < step_s else still(yaw_rad=math.pi / 2)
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
            state = still() if t_s < 1.0 else still(yaw_rad=math.pi / 2)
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
        assert fly(SyntheticPilot(traits, ring), ring) is not None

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
            assert pilot.command(t_s, body.state()) == Sticks()

    def test_corrects_height_with_heave(self) -> None:
        ring = TargetRing(centre_ned_m=(10.0, 0.0, -1.0), radius_m=0.4)  # 1 m above
        pilot = SyntheticPilot(DEFAULT_PARTICIPANTS[0], ring, arm=False)
        heaves = [pilot.command(k * DT_S, still()).heave_norm for k in range(50)]
        assert max(heaves) > 0.5


class TestFairnessAndDeterminism:
    def _trace(self, pilot: SyntheticPilot) -> list[Sticks]:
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
        n = len(DEFAULT_PARTICIPANTS)
        assert n >= 5
        assert delays[:3] == [0.20, 0.25, 0.30]
        assert all(0.2 <= d <= 0.3 for d in delays)  # the model's 0.20-0.30 s eyes
        assert len({(p.delay_mean_s, p.delay_jitter_s) for p in DEFAULT_PARTICIPANTS}) == n
        assert len({p.yaw_gain_norm_per_rad for p in DEFAULT_PARTICIPANTS}) == n
        assert len({p.command_noise_norm for p in DEFAULT_PARTICIPANTS}) == n
        assert len({p.seed for p in DEFAULT_PARTICIPANTS}) == n

    def test_start_presses_arm_and_mode_then_releases(self) -> None:
        pilot = SyntheticPilot(DEFAULT_PARTICIPANTS[0], RING_AHEAD, mode=Mode.ASSIST)
        assert pilot.command(5.0, still()) == Sticks(arm=True, mode_request=Mode.ASSIST)
        assert pilot.command(5.99, still()).arm
        assert not pilot.command(6.0, still()).arm


class TestSource:
    def test_is_a_pilot_source_fed_with_states(self) -> None:
        ring = TargetRing(centre_ned_m=(1.0, 0.0, 0.0), radius_m=0.5)
        source = SyntheticSource(SyntheticPilot(DEFAULT_PARTICIPANTS[0], ring, arm=False), 0.5)
        assert isinstance(source, PilotSource)
        assert source.poll(0.0) == Sticks()  # nothing seen yet: hands off
        t_s, x_m = 0.0, 0.0
        while t_s < 30.0:
            source.observe(still(x_m), t_s)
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
