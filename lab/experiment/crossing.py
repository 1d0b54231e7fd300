"""The paper's ring-crossing experiment in simulation: synthetic participants fly through a ring.

One flight = one participant, one flight mode, one seed. The same synthetic pilot flies every
mode (it arms and never requests a mode; the controller's initial mode is the mode under test),
so differences between modes come from the controller alone.

Two transports give the same flight:
- `run_flight_in_process`: the plant, pilot and controller called in the order the Zenoh
  lockstep session runs them, per sample k at t = plant.time_s: truth -> pilot observes ->
  pilot polled at t -> mapped -> PilotCommand stamped t -> IMU sample -> controller step (pilot
  age 0) -> plant.apply(throttle or neutral) -> plant.advance().
- `run_flight_zenoh` (crossing_zenoh.py): `blimp sim --lockstep` as a subprocess, recorded by
  a Zenoh subscriber.
  It raises `LockstepDivergence` rather than return a flight that may differ from the
  deterministic one: a sample missing up to the stop index, or a controller heartbeat reporting
  `lockstep_pilot_waits` > 0 (it stepped on a stale pilot command).

The plant seed is the run's seed; the pilot's seed is `pilot_seed(participant, seed)`, the
same in both transports. A flight stops `stop_after_pass_s` after the truth trajectory passed
through the ring, or at `max_flight_s` (the Zenoh flight runs to `max_flight_s` and is cut by
the same rule). The default 6 s leaves the sticks centred for >= 5 s after the pilot lets go
(it lets go at its first decision that sees the pass, <= 0.76 s after it): the release.

What is flown is a *variant* (lab/experiment/variants.py): a label, a flight mode and
parameters on top of `controller_params`, so one law flies under several settings.

Besides the controller's own outputs each flight records two shadow controllers fed the same
pilot stream: a MANUAL one, and one of the same variant whose IMU reads a vehicle at rest
(level, no rotation): its output is what the law does with the sticks alone, so the difference
is the action that depends on the measured state (lab/experiment/metrics.py). And the
pilot's own intention events (its decisions that meant something new, and its release): the
in-process flight takes them from its pilot; the Zenoh flight replays the deterministic pilot
on the recorded truth and checks that it gives the recorded sticks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from lab.closed_loop import closed_loop
from lab.experiment.flightlog import (  # noqa: F401  (re-exported: the flying code's type)
    PHASE_CODE,
    PHASE_NAMES,
    FlightLog,
    participant_name,
)
from lab.experiment.variants import DEFAULT_VARIANTS, VARIANTS
from lab.pilots.kinds import DEFAULT_PILOT_KIND, PILOT_KINDS
from lab.pilots.synthetic import DEFAULT_PARTICIPANTS, TargetRing
from lab.pilots.synthetic_source import SyntheticSettings, make_synthetic_source
from schemas.common import Mode, Vec3, WindowPhase
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from schemas.truth import VehicleTruth
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams, apply_param_update
from services.driver.plant import PlantConfig, SimPlant
from services.pilot.inputs import Sticks
from services.pilot.mapping import StickMapper
from services.pilot.service import PilotConfig, to_command

REPO_ROOT = Path(__file__).resolve().parents[2]
HARD_RINGS: tuple[tuple[float, float], ...] = (
    (4.0, 35.0), (5.5, -60.0), (7.0, 90.0), (4.5, -110.0), (6.0, 120.0), (8.0, -45.0))
"""The harder ring set: (distance from the start m, bearing from the start heading deg). Each
asks for 35-120 deg of heading change within 4-8 m, both ways, where the single ring asks 29 deg
at 5.1 m; a short ring far to the side is where a capped turn rate lines up late. Flight `seed`
flies ring `seed % 6`, so 6 seeds fly every ring once and 12 fly each twice with other noise."""


def hard_ring(index: int, start_ned_m: tuple[float, float, float], start_yaw_rad: float,
              radius_m: float) -> TargetRing:
    """Ring `index % 6` of HARD_RINGS, at the start's altitude, passed away from the start."""
    distance_m, bearing_deg = HARD_RINGS[index % len(HARD_RINGS)]
    b = start_yaw_rad + math.radians(bearing_deg)
    north, east = distance_m * math.cos(b), distance_m * math.sin(b)
    return TargetRing(centre_ned_m=(start_ned_m[0] + north, start_ned_m[1] + east,
                                    start_ned_m[2]),
                      radius_m=radius_m, normal_ned=(north, east, 0.0))
FLIGHT_MODES: tuple[str, ...] = DEFAULT_VARIANTS
"""The default variants of the experiment (the paper's comparison plus the peer)."""


class CrossingConfig(BaseModel):
    """The experiment: lab, ring, start, participants, modes, seeds and stop rule."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    ring_centre_ned_m: Vec3 = Field(
        (4.5, 2.5, -1.5), description="Ring centre, world NED, m: bearing ~29 deg from the start."
    )
    ring_radius_m: float = Field(0.5, gt=0)
    ring_set: Literal["single", "hard"] = Field(
        "single", description="'single': the ring above in every flight; 'hard': flight seed s "
        "flies ring s % 6 of HARD_RINGS (35-120 deg of turn from start_yaw_rad at 4-8 m, "
        "ring_radius_m).")
    ring_normal_ned: Vec3 = Field(
        (4.5, 2.5, 0.0), description="Passage direction (start -> ring), normalised by the ring."
    )
    start_ned_m: Vec3 = Field((0.0, 0.0, -1.5), description="Start position (the sim's default).")
    start_yaw_rad: float = 0.0
    max_flight_s: float = Field(60.0, gt=0, le=600)
    stop_after_pass_s: float = Field(6.0, ge=0)
    participants: tuple[int, ...] = (1, 2, 3)
    modes: tuple[str, ...] = Field(FLIGHT_MODES, description="Variant labels (variants.py).")
    pilot_kinds: tuple[str, ...] = (DEFAULT_PILOT_KIND,)
    seeds: int = Field(3, ge=1, le=100)
    imu_rate_hz: float = 100.0
    physics_rate_hz: float = 200.0
    controller_params: dict[str, Any] = Field(default_factory=dict)
    zenoh_timeout_s: float = Field(300.0, gt=0, description="Hard wall-clock limit per flight.")

    @field_validator("participants")
    @classmethod
    def _participants(cls, v: tuple[int, ...]) -> tuple[int, ...]:
        if not v:
            raise ValueError("at least one participant")
        for p in v:
            if not 1 <= p <= len(DEFAULT_PARTICIPANTS):
                raise ValueError(f"participant {p}: use 1..{len(DEFAULT_PARTICIPANTS)}")
        return v

    @field_validator("modes")
    @classmethod
    def _modes(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if not v:
            raise ValueError("at least one mode")
        out = tuple(str(m.value if isinstance(m, Mode) else m) for m in v)
        for m in out:
            if m not in VARIANTS:
                raise ValueError(f"mode {m}: use {', '.join(VARIANTS)}")
        if len(set(out)) != len(out):
            raise ValueError("a mode is listed twice")
        return out

    @field_validator("pilot_kinds")
    @classmethod
    def _kinds(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        if not v:
            raise ValueError("at least one pilot kind")
        for k in v:
            if k not in PILOT_KINDS:
                raise ValueError(f"pilot kind {k!r}: use {', '.join(PILOT_KINDS)}")
        if len(set(v)) != len(v):
            raise ValueError("a pilot kind is listed twice")
        return v

    def ring(self, seed: int = 0) -> TargetRing:
        """The ring flight `seed` flies (the same for every seed with ring_set 'single')."""
        if self.ring_set == "hard":
            return hard_ring(seed, tuple(self.start_ned_m), self.start_yaw_rad,
                             self.ring_radius_m)
        return TargetRing(centre_ned_m=self.ring_centre_ned_m, radius_m=self.ring_radius_m,
                          normal_ned=self.ring_normal_ned)

    def pilot_config(self, participant: int, seed: int, *, lockstep: bool = True,
                     pilot_kind: str = DEFAULT_PILOT_KIND) -> PilotConfig:
        return PilotConfig(input=synthetic_input(participant, pilot_kind), lockstep=lockstep,
                           ring=self.ring(seed),
                           synthetic=SyntheticSettings(seed=pilot_seed(participant, seed)))

    def plant_config(self, seed: int) -> PlantConfig:
        return PlantConfig(imu_rate_hz=self.imu_rate_hz, physics_rate_hz=self.physics_rate_hz,
                           seed=seed, initial_position_m=tuple(self.start_ned_m),
                           initial_yaw_rad=self.start_yaw_rad)

    def controller_params_obj(self, label: str | None = None) -> ControllerParams:
        """The controller parameters of a variant (`controller_params`, then the variant's)."""
        params = apply_param_update(ControllerParams(), self.controller_params)
        if label is not None and VARIANTS[label].params:
            params = apply_param_update(params, dict(VARIANTS[label].params))
        return params


def synthetic_input(participant: int, pilot_kind: str = DEFAULT_PILOT_KIND) -> str:
    """The pilot service's `--input` for a participant of a kind (the discrete kind unnamed, as
    before)."""
    if pilot_kind not in PILOT_KINDS:
        raise ValueError(f"pilot kind {pilot_kind!r}: use {', '.join(PILOT_KINDS)}")
    suffix = "" if pilot_kind == DEFAULT_PILOT_KIND else f":{pilot_kind}"
    return f"synthetic:{participant}{suffix}"


def pilot_seed(participant: int, seed: int) -> int:
    """The synthetic pilot's seed of a run: distinct per participant and seed."""
    return 1000 * participant + seed


def find_pass(ring: TargetRing, t: np.ndarray, position: np.ndarray) -> int | None:
    """Index of the first sample whose segment from the previous one went through the ring."""
    for k in range(1, len(t)):
        if ring.crossed(tuple(position[k - 1]), tuple(position[k])):
            return k
    return None


def _stop_index(config: CrossingConfig, t: np.ndarray, pass_k: int | None) -> int:
    """Last sample index kept by the stop rule (inclusive)."""
    limit = config.max_flight_s - 1e-9
    if pass_k is not None:
        limit = min(limit, t[pass_k] + config.stop_after_pass_s - 1e-9)
    over = np.nonzero(t >= limit)[0]
    return int(over[0]) if over.size else len(t) - 1


def rest_imu(sample: ImuSample, g_m_s2: float) -> ImuSample:
    """`sample` as it would read on a vehicle at rest: level, not rotating (same header)."""
    return ImuSample.model_construct(header=sample.header, gyro_rad_s=(0.0, 0.0, 0.0),
                                     accel_m_s2=(0.0, 0.0, -g_m_s2),
                                     attitude=(1.0, 0.0, 0.0, 0.0)
                                     if sample.attitude is not None else None)


def shadow_throttle(vehicle: VehicleParams, params: ControllerParams, mode: Mode,
                    samples: list[tuple[float, ImuSample, PilotCommand]],
                    at_rest: bool = False) -> np.ndarray:
    """The throttle a controller in `mode` gives for the same pilot stream, (N, 6): on the
    same IMU stream, or (`at_rest`) on an IMU that reads a vehicle at rest throughout."""
    shadow = HybridController(vehicle, params, initial_mode=mode)
    out = np.zeros((len(samples), 6))
    for k, (t, imu, pilot) in enumerate(samples):
        step = shadow.step(t, rest_imu(imu, vehicle.g_m_s2) if at_rest else imu, pilot, 0.0)
        if step.armed:
            out[k] = step.throttle_norm
    return out


def shadow_manual(vehicle: VehicleParams, params: ControllerParams,
                  samples: list[tuple[float, ImuSample, PilotCommand]]) -> np.ndarray:
    """The throttle a MANUAL controller gives for the same IMU and pilot stream, (N, 6)."""
    return shadow_throttle(vehicle, params, Mode.MANUAL, samples)


def _assemble(config: CrossingConfig, participant: int, label: str, seed: int, transport: str,
              truths: list[VehicleTruth], imus: list[ImuSample], pilots: list[PilotCommand],
              statuses: list[Any], vehicle: VehicleParams, pilot_kind: str,
              pilot_events_t_s: list[float], release_t_s: float | None) -> FlightLog:
    ring = config.ring(seed)
    mode = VARIANTS[label].mode
    t = np.array([x.header.stamp_s for x in truths])
    position = np.array([x.position_m for x in truths])
    pass_k = find_pass(ring, t, position)
    end = _stop_index(config, t, pass_k) + 1
    truths, imus, pilots, statuses = truths[:end], imus[:end], pilots[:end], statuses[:end]
    t, position = t[:end], position[:end]
    params = config.controller_params_obj(label)
    samples = [(x.header.stamp_s, i, p) for x, i, p in zip(truths, imus, pilots, strict=True)]
    manual = shadow_manual(vehicle, params, samples)
    rest = shadow_throttle(vehicle, params, mode, samples, at_rest=True)
    t_end = float(t[-1]) if len(t) else 0.0
    return FlightLog(
        participant=participant, mode=mode, seed=seed, transport=transport, t=t,
        position=position,
        yaw=np.array([x.yaw_rad for x in truths]),
        rate=np.array([x.rate_body_rad_s for x in truths]),
        velocity_body=np.array([x.velocity_body_m_s for x in truths]),
        sticks=np.array([(p.surge_norm, p.sway_norm, p.heave_norm, p.yaw_norm) for p in pilots]),
        armed=np.array([bool(s.armed) for s in statuses]),
        phase=np.array([PHASE_CODE[WindowPhase(s.window_phase)] for s in statuses], dtype=int),
        window_count=np.array([int(s.window_count) for s in statuses], dtype=int),
        command_yaw=np.array([float(s.command_yaw_norm) for s in statuses]),
        stabiliser_torque=np.array([float(s.stabiliser_torque_n_m) for s in statuses]),
        throttle=np.array([tuple(s.throttle_norm) if s.armed else (0.0,) * 6 for s in statuses]),
        manual_throttle=manual,
        gyro=np.array([i.gyro_rad_s for i in imus]),
        passed_t_s=float(t[pass_k]) if pass_k is not None and pass_k < end else None,
        ring=ring,
        label=label,
        pilot_kind=pilot_kind,
        pitch=np.array([x.pitch_rad for x in truths]),
        rest_throttle=rest,
        pilot_events_t_s=np.array([e for e in pilot_events_t_s if e <= t_end + 1e-9]),
        release_t_s=release_t_s if release_t_s is not None and release_t_s <= t_end else None,
        self_reported_auto=(np.array([s.self_reported_auto for s in statuses])
                            if statuses and isinstance(statuses[0], _Status) else None),
    )


# --- in process ------------------------------------------------------------------------------
@dataclass
class _Status:
    """The ControllerStep fields a ControllerStatus carries (no pydantic cost per step)."""

    armed: bool
    window_phase: WindowPhase
    window_count: int
    command_yaw_norm: float
    stabiliser_torque_n_m: float
    throttle_norm: tuple[float, ...]
    self_reported_auto: float = 0.0


SticksFn = Callable[[float, VehicleTruth], Sticks | None]
"""The pilot of a flight: the raw sticks at t given the truth at t (None: input ended)."""


@dataclass
class RawFlight:
    """What an in-process flight recorded, before the stop rule and the shadows."""

    truths: list[VehicleTruth]
    imus: list[ImuSample]
    pilots: list[PilotCommand]
    statuses: list[_Status]


def fly_in_process(vehicle: VehicleParams, plant_config: PlantConfig, params: ControllerParams,
                   mode: Mode, sticks: SticksFn, mapper: StickMapper,
                   stop: Callable[[float, list[VehicleTruth]], bool]) -> RawFlight:
    """The plant, a pilot and the controller in the one closed loop (`lab.closed_loop`, the
    Zenoh lockstep session's order), per sample k at t = plant.time_s, until `stop(t, truths)`."""
    controller = HybridController(vehicle, params, initial_mode=mode)
    mixer = Mixer(vehicle)
    flight = RawFlight([], [], [], [])
    ended = False

    def pilot(k: int, t: float, truth: VehicleTruth) -> PilotCommand:
        nonlocal ended
        raw = None if ended else sticks(t, truth)
        if raw is None:
            ended = True
            raw = Sticks.neutral()
        return to_command(mapper.apply(t, raw), k, t)

    for sample in closed_loop(SimPlant(vehicle, plant_config), controller, pilot):
        step = sample.step
        flight.truths.append(sample.truth)
        flight.imus.append(sample.imu)
        flight.pilots.append(sample.pilot)
        flight.statuses.append(_Status(
            step.armed, step.window_phase, step.window_count, step.command_yaw_norm,
            step.stabiliser_torque_n_m, tuple(step.throttle_norm),
            abs(step.automatic_fx_n) / mixer.fx_max_n + abs(step.automatic_fy_n) / mixer.fy_max_n
            + abs(step.automatic_mz_n_m) / mixer.mz_max_n_m if step.armed else 0.0))
        if stop(sample.t_s, flight.truths):
            break
    return flight


def run_flight_in_process(config: CrossingConfig, participant: int, mode: Mode | str,
                          seed: int, pilot_kind: str = DEFAULT_PILOT_KIND) -> FlightLog:
    """One crossing flight of variant `mode` (a label or a Mode) with every service's pure core
    called in lockstep order in this process."""
    label = mode.value if isinstance(mode, Mode) else mode
    vehicle = VehicleParams()
    pilot_cfg = config.pilot_config(participant, seed, pilot_kind=pilot_kind)
    source = make_synthetic_source(pilot_cfg.input.partition(":")[2], pilot_cfg)
    ring = config.ring(seed)
    passed: list[float] = []

    def sticks(t: float, truth: VehicleTruth) -> Sticks | None:
        source.observe(truth)
        return source.poll(t)

    def stop(t: float, truths: list[VehicleTruth]) -> bool:
        if not passed and len(truths) > 1 and ring.crossed(tuple(truths[-2].position_m),
                                                           tuple(truths[-1].position_m)):
            passed.append(t)
        return t >= config.max_flight_s - 1e-9 or bool(
            passed and t >= passed[0] + config.stop_after_pass_s - 1e-9)

    flight = fly_in_process(vehicle, config.plant_config(seed), config.controller_params_obj(label),
                            VARIANTS[label].mode, sticks, StickMapper(pilot_cfg.mapping), stop)
    pilot = source.pilot
    return _assemble(config, participant, label, seed, "inprocess", flight.truths, flight.imus,
                     flight.pilots, flight.statuses, vehicle, pilot_kind,
                     list(pilot.intention_events_t_s), pilot.passed_t_s)
