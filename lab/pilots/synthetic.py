"""The synthetic human pilot: flies at a target ring through a perception-reaction delay.

A fair human model for comparing flight modes: it sees only what a person watching the blimp
sees (position, velocity, heading, turn rate), late by its reaction delay, and moves the sticks
only at discrete decision events spaced by that reaction time. It knows nothing of the
controller and behaves the same in every mode (the mode only decides which button it presses
at the start).

Decision k at time t_k draws a reaction delay d_k (mean, jitter, clipped to +-2 jitter and to
`DELAY_FLOOR_S`), perceives the newest observation stamped at or before t_k - d_k, chooses a
command, and schedules decision k+1 at t_k + d_k. So a change in the state at t reaches the
sticks no sooner than t + d_min, and commands change at most once per d_min.

Steering, per decision, with the ring's centre c, radius R and passage direction n:
- aim point: the ring's centre while farther than `lookahead_m` from its plane, then a carrot
  `lookahead_m` ahead along the ring's axis (the pilot looks through the ring); past the plane
  without having passed through, a staging point 2 `lookahead_m` before the ring, until it is
  more than `lookahead_m` before the plane again, then it retries;
- yaw: heading error to the aim point times a gain, minus a turn-rate damping term;
- surge: only when roughly aligned (falls to 0 at `align_threshold_rad`), slower near the ring
  (down to `approach_speed_fraction` of cruise within `slow_distance_m`), with feedforward from
  the pilot's belief of speed per stick plus speed feedback;
- yaw persistence: an extra push that grows while a heading error persists and the blimp is
  not visibly turning toward the aim (people push further when nothing happens), dropped when
  the error changes sign;
- sway: against a perceived sideways slide (the blimp has little side drag and slides in
  turns), plus an optional small correction toward the aim point;
- heave: height error to the ring centre, damped by climb rate;
- noise on the sticks, quantisation to `command_step_norm` (people do not hold stick positions
  more finely), and neutral sticks after the ring is passed.

Options (the defaults are the discrete pilot, unchanged): `perception` adds a watcher's noise
to the perceived turn rate and velocity (lab/pilots/perception.py); `analog=True` returns
the clean intention (no stick noise, no quantisation) for a hand model to execute
(lab/pilots/kinds.py puts lab/pilots/neuromuscular.py after it).

Intention events (`intention_events_t_s`): the decision times at which the pilot's decided
sticks moved at least `INTENTION_CHANGE_NORM` on some axis from those of its last event, plus
the arm press at the start and the release after the pass. The pilot knows when it meant
something new: this is the experiment's ground truth of intention, independent of any
controller's definition of a command event.

The scene (what the pilot perceives, the ring) is `lab/pilots/scene.py`, the participants
`lab/pilots/participants.py`; both are re-exported here, where callers have found them.
"""

from __future__ import annotations

import math
import random
from collections import deque
from typing import Generic, TypeVar

from lab.pilots.participants import DEFAULT_PARTICIPANTS, DELAY_FLOOR_S, ParticipantTraits
from lab.pilots.perception import PerceptionNoise, perceive
from lab.pilots.scene import PerceivedState, TargetRing, Vector
from schemas.common import Mode
from schemas.truth import VehicleTruth
from services.pilot.inputs import Sticks

TURN_PERCEPTION_RAD_S = 0.05
"""Slowest rotation a person reliably notices (the perception threshold of controller.md)."""
INTENTION_CHANGE_NORM = 0.1
"""A decision is a new intention when some axis moved this far from the last intention's (the
discrete pilot's stick resolution, so every stick change of the discrete pilot is one)."""

T = TypeVar("T")

__all__ = [
    "DEFAULT_PARTICIPANTS", "DELAY_FLOOR_S", "INTENTION_CHANGE_NORM", "TURN_PERCEPTION_RAD_S",
    "DelayLine", "ParticipantTraits", "PerceivedState", "SyntheticPilot", "SyntheticSource",
    "TargetRing", "Vector",
]


def _wrap_pi(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def _clamp(x: float, lo: float = -1.0, hi: float = 1.0) -> float:
    return min(hi, max(lo, x))


class DelayLine(Generic[T]):
    """Time-stamped samples; `at(t)` is the newest sample stamped at or before t."""

    def __init__(self, horizon_s: float) -> None:
        self.horizon_s = horizon_s
        self._items: deque[tuple[float, T]] = deque()

    def push(self, t_s: float, item: T) -> None:
        """Append a sample; stamps must not decrease."""
        if self._items and t_s < self._items[-1][0]:
            raise ValueError(f"sample at {t_s} s is older than the last at {self._items[-1][0]} s")
        self._items.append((t_s, item))
        # keep one sample older than the horizon so `at(now - horizon)` still has an answer
        while len(self._items) >= 2 and self._items[1][0] <= t_s - self.horizon_s:
            self._items.popleft()

    def at(self, t_s: float) -> tuple[float, T] | None:
        """(stamp, sample) of the newest sample with stamp <= t_s, or None if there is none."""
        found: tuple[float, T] | None = None
        for entry in self._items:
            if entry[0] > t_s:
                break
            found = entry
        return found


class SyntheticPilot:
    """A participant flying at a ring; `command(t_s, state)` each control step, explicit time."""

    def __init__(
        self,
        traits: ParticipantTraits,
        ring: TargetRing,
        seed: int | None = None,
        *,
        mode: Mode | None = None,
        arm: bool = True,
        start_buttons_s: float = 1.0,
        perception: PerceptionNoise | None = None,
        analog: bool = False,
    ) -> None:
        self.traits = traits
        self.ring = ring
        self.mode = mode
        self.arm = arm
        self.start_buttons_s = start_buttons_s if (arm or mode is not None) else 0.0
        own_seed = traits.seed if seed is None else seed
        self._rng = random.Random(own_seed)
        self.perception = perception
        self.analog = analog
        # a stream of its own, so perception noise leaves the other draws of a seed unchanged
        self._perception_rng = random.Random(f"perception:{own_seed}")
        self._observed: DelayLine[PerceivedState] = DelayLine(
            horizon_s=traits.delay_bounds_s[1] + 0.5
        )
        self._start_t_s: float | None = None
        self._next_decision_t_s = 0.0
        self._sticks = Sticks()
        self._last_perceived: tuple[float, PerceivedState] | None = None
        self._last_decision_t_s: float | None = None
        self._yaw_push_norm = 0.0
        self._retrying = False
        self.passed_t_s: float | None = None
        """Decision time at which the pilot saw itself pass through the ring, if it has."""
        self.decision_times_s: list[float] = []
        self.intention_events_t_s: list[float] = []
        """Decision times of new intentions (see the module docstring), the arm press first."""
        self._intention: Sticks | None = None

    @property
    def passed(self) -> bool:
        """True once the pilot has perceived passing through the ring."""
        return self.passed_t_s is not None

    def observe(self, t_s: float, state: PerceivedState) -> None:
        """Show the pilot the blimp as it is at `t_s`; it will perceive it one delay later."""
        self._observed.push(t_s, state)

    def command(self, t_s: float, observed_state: PerceivedState) -> Sticks:
        """Observe the state at `t_s`, then return the sticks the pilot holds at `t_s`."""
        self.observe(t_s, observed_state)
        return self.decide(t_s)

    def holding_sticks(self, t_s: float) -> bool:
        """True while the pilot's hand is on the sticks: after the start buttons, before the
        pass (then it lets go)."""
        return (self._start_t_s is not None and t_s >= self._start_t_s + self.start_buttons_s
                and self.passed_t_s is None)

    def decide(self, t_s: float) -> Sticks:
        """The sticks at `t_s`; changes only at decision events."""
        if self._start_t_s is None:
            self._start_t_s = t_s
            self._next_decision_t_s = t_s + self.start_buttons_s
            if self.arm or self.mode is not None:
                self.intention_events_t_s.append(t_s)  # the button press
        if t_s < self._start_t_s + self.start_buttons_s:
            return Sticks(arm=self.arm, mode_request=self.mode)
        if t_s >= self._next_decision_t_s:
            delay_s = self._draw_delay_s()
            self.decision_times_s.append(t_s)
            self._next_decision_t_s = t_s + delay_s
            perceived = self._observed.at(t_s - delay_s)
            if perceived is not None:
                was_passed = self.passed_t_s is not None
                self._sticks = self._decide(t_s, perceived)
                self._note_intention(t_s, released=self.passed_t_s is not None and not was_passed)
        return self._sticks

    def _note_intention(self, t_s: float, released: bool) -> None:
        s, last = self._sticks, self._intention or Sticks()
        moved = max(abs(a - b) for a, b in zip(
            (s.surge_norm, s.sway_norm, s.heave_norm, s.yaw_norm),
            (last.surge_norm, last.sway_norm, last.heave_norm, last.yaw_norm), strict=True))
        if moved >= INTENTION_CHANGE_NORM - 1e-9 or released:
            self.intention_events_t_s.append(t_s)
            self._intention = s

    def _draw_delay_s(self) -> float:
        lo, hi = self.traits.delay_bounds_s
        return _clamp(self._rng.gauss(self.traits.delay_mean_s, self.traits.delay_jitter_s), lo, hi)

    def _decide(self, t_s: float, perceived: tuple[float, PerceivedState]) -> Sticks:
        stamp_s, state = perceived
        previous, self._last_perceived = self._last_perceived, perceived
        if (
            self.passed_t_s is None
            and previous is not None
            and previous[0] < stamp_s
            and self.ring.crossed(previous[1].position_ned_m, state.position_ned_m)
        ):
            self.passed_t_s = t_s
        if self.passed_t_s is not None:
            return Sticks()
        if self.perception is not None:
            state = perceive(state, self.perception, self._perception_rng)
        tr, ring = self.traits, self.ring
        p, n, c = state.position_ned_m, ring.normal_ned, ring.centre_ned_m

        # Aim at a carrot on the ring's axis (the line c + s n): the centre while farther than
        # `lookahead_m` from the ring's plane, then a point `lookahead_m` ahead along the axis,
        # so the pilot looks through the ring instead of chasing a bearing that swings wildly at
        # close range. Past the plane without having passed: back to a staging point, and only
        # once clear of the ring (more than `lookahead_m` before its plane) try again, so that a
        # near miss does not turn into dithering to and fro across the plane.
        s_p_m = ring.signed_distance_m(p)
        if s_p_m >= 0.0:
            self._retrying = True
        elif s_p_m < -tr.lookahead_m:
            self._retrying = False
        s_aim_m = -2.0 * tr.lookahead_m if self._retrying else max(s_p_m + tr.lookahead_m, 0.0)
        aim = (c[0] + n[0] * s_aim_m, c[1] + n[1] * s_aim_m, c[2] + n[2] * s_aim_m)

        dn, de = aim[0] - p[0], aim[1] - p[1]
        distance_h_m = math.hypot(dn, de)
        bearing_rad = math.atan2(de, dn)
        yaw_seen_rad = state.yaw_rad + self._rng.gauss(0.0, tr.heading_noise_rad)
        heading_error_rad = _wrap_pi(bearing_rad - yaw_seen_rad)
        # Persistence: when the blimp visibly does not turn toward the aim (slower than the
        # perception threshold, or the wrong way), a person pushes further; the push is held
        # while it turns and dropped as soon as the error changes sign. Perception only: no
        # knowledge of the vehicle or of the flight mode is involved.
        dt_s = 0.0 if self._last_decision_t_s is None else t_s - self._last_decision_t_s
        self._last_decision_t_s = t_s
        if heading_error_rad * self._yaw_push_norm < 0.0:
            self._yaw_push_norm = 0.0
        turning_toward_rad_s = math.copysign(state.yaw_rate_rad_s, heading_error_rad)
        if turning_toward_rad_s < TURN_PERCEPTION_RAD_S:
            self._yaw_push_norm = _clamp(
                self._yaw_push_norm + tr.yaw_persistence_norm_per_rad_s * heading_error_rad * dt_s,
                -tr.yaw_persistence_max_norm,
                tr.yaw_persistence_max_norm,
            )
        yaw = (
            tr.yaw_gain_norm_per_rad * heading_error_rad
            - tr.yaw_rate_gain_norm_per_rad_s * state.yaw_rate_rad_s
            + self._yaw_push_norm
        )

        align = max(0.0, 1.0 - abs(heading_error_rad) / tr.align_threshold_rad)
        range_m = math.hypot(c[0] - p[0], c[1] - p[1])
        slow = _clamp(range_m / tr.slow_distance_m, tr.approach_speed_fraction, 1.0)
        want_speed_m_s = tr.cruise_speed_m_s * align * slow
        cos_yaw, sin_yaw = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
        v = state.velocity_ned_m_s
        forward_speed_m_s = v[0] * cos_yaw + v[1] * sin_yaw
        right_speed_m_s = -v[0] * sin_yaw + v[1] * cos_yaw
        surge = (
            tr.cruise_surge_norm * want_speed_m_s / tr.cruise_speed_m_s
            + tr.speed_gain_norm_per_m_s * (want_speed_m_s - forward_speed_m_s)
        )

        height_error_m = p[2] - c[2]  # > 0: the ring is higher (NED z down)
        heave = tr.height_gain_norm_per_m * height_error_m + tr.climb_rate_gain_norm_per_m_s * v[2]

        right_error_m = -sin_yaw * dn + cos_yaw * de if distance_h_m > 1e-9 else 0.0
        sway = _clamp(
            tr.sway_gain_norm_per_m * right_error_m
            - tr.sway_damping_norm_per_m_s * right_speed_m_s,
            -0.5,
            0.5,
        )

        return Sticks(
            surge_norm=self._shape(surge),
            sway_norm=self._shape(sway),
            heave_norm=self._shape(heave),
            yaw_norm=self._shape(yaw),
        )

    def _shape(self, value_norm: float) -> float:
        """Add stick noise, clamp, and quantise to the participant's stick resolution (analog:
        the clean intention, clamped; the hand adds its own errors)."""
        if self.analog:
            return _clamp(value_norm) + 0.0
        step = self.traits.command_step_norm
        noisy = _clamp(value_norm + self._rng.gauss(0.0, self.traits.command_noise_norm))
        return _clamp(round(noisy / step) * step) + 0.0


class SyntheticSource:
    """The synthetic pilot as a `PilotSource`: feed it states with `observe`, poll it for sticks.

    Explicit `observe` times must be on the poll clock. With `end_after_pass_s`
    the source ends that long after the pilot saw itself pass the ring; otherwise it holds
    neutral sticks for ever. With `give_up_s` it ends at that time whatever happened (the pilot
    has had its chance).
    """

    def __init__(self, pilot: SyntheticPilot, end_after_pass_s: float | None = None,
                 give_up_s: float | None = None) -> None:
        self.pilot = pilot
        self.end_after_pass_s = end_after_pass_s
        self.give_up_s = give_up_s
        self._closed = False
        self._pending: PerceivedState | None = None

    @property
    def passed_t_s(self) -> float | None:
        """When the pilot saw itself pass the ring (s, the poll clock), or None."""
        return self.pilot.passed_t_s

    def observe(self, state: PerceivedState | VehicleTruth, t_s: float | None = None) -> None:
        """Show the pilot the blimp's state (ground truth or an already perceived state).

        With `t_s` (s, on the poll clock) the state is stamped at that time. Without it, it is
        stamped at the next `poll` (the moment the pilot service receives it, on its own clock),
        so a sim truth stamped on another clock cannot skew the reaction delay; transport
        latency then adds to the delay, as a video link would for a person.
        """
        seen = PerceivedState.from_truth(state) if isinstance(state, VehicleTruth) else state
        if t_s is None:
            self._pending = seen
        else:
            self.pilot.observe(t_s, seen)

    def poll(self, t_s: float) -> Sticks | None:
        """The pilot's sticks at `t_s`, or None when closed or done."""
        if self._closed:
            return None
        if self._pending is not None:
            self.pilot.observe(t_s, self._pending)
            self._pending = None
        passed_t_s = self.pilot.passed_t_s
        if (
            self.end_after_pass_s is not None
            and passed_t_s is not None
            and t_s >= passed_t_s + self.end_after_pass_s
        ):
            return None
        if self.give_up_s is not None and t_s >= self.give_up_s:
            return None
        return self.pilot.decide(t_s)

    def close(self) -> None:
        """Stop the source."""
        self._closed = True
