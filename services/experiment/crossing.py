"""The paper's ring-crossing experiment in simulation: synthetic participants fly through a ring.

One flight = one participant, one flight mode, one seed. The same synthetic pilot flies every
mode (it arms and never requests a mode; the controller's initial mode is the mode under test),
so differences between modes come from the controller alone.

Two transports give the same flight:
- `run_flight_in_process`: the plant, pilot and controller called in the order the Zenoh
  lockstep session runs them, per sample k at t = plant.time_s: truth -> pilot observes ->
  pilot polled at t -> mapped -> PilotCommand stamped t -> IMU sample -> controller step (pilot
  age 0) -> plant.apply(throttle or neutral) -> plant.advance().
- `run_flight_zenoh`: `blimp sim --lockstep` as a subprocess, recorded by a Zenoh subscriber.
  It raises `LockstepDivergence` rather than return a flight that may differ from the
  deterministic one: a sample missing up to the stop index, or a controller heartbeat reporting
  `lockstep_pilot_waits` > 0 (it stepped on a stale pilot command).

The plant seed is the run's seed; the pilot's seed is `pilot_seed(participant, seed)`, the
same in both transports. A flight stops `stop_after_pass_s` after the truth trajectory passed
through the ring, or at `max_flight_s` (the Zenoh flight runs to `max_flight_s` and is cut by
the same rule).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from schemas.common import Header, Mode, Vec3, WindowPhase
from schemas.controller import ControllerStatus
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from schemas.truth import VehicleTruth
from services.common.vehicle import VehicleParams
from services.controller.core import HybridController
from services.controller.params import ControllerParams, apply_param_update
from services.driver.plant import PlantConfig, SimPlant
from services.pilot.inputs import RawSticks
from services.pilot.kinds import DEFAULT_PILOT_KIND, PILOT_KINDS
from services.pilot.mapping import StickMapper
from services.pilot.service import PilotConfig, to_command
from services.pilot.synthetic import DEFAULT_PARTICIPANTS, TargetRing
from services.pilot.synthetic_source import make_synthetic_source

REPO_ROOT = Path(__file__).resolve().parents[2]
FLIGHT_MODES: tuple[Mode, ...] = (Mode.MANUAL, Mode.ASSIST, Mode.CONTINUOUS)
"""The default modes of the experiment (the paper's comparison plus the peer)."""
ALLOWED_MODES: tuple[Mode, ...] = (*FLIGHT_MODES, Mode.ASSIST_RATE)
"""Modes `--modes` accepts: the defaults and the ASSIST_RATE variant."""
PHASE_CODE = {WindowPhase.IDLE: 0, WindowPhase.BALANCING: 1, WindowPhase.STABILISING: 2}
PHASE_NAMES = {v: k.value for k, v in PHASE_CODE.items()}


class CrossingConfig(BaseModel):
    """The experiment: lab, ring, start, participants, modes, seeds and stop rule."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    ring_centre_ned_m: Vec3 = Field(
        (4.5, 2.5, -1.5), description="Ring centre, world NED, m: bearing ~29 deg from the start."
    )
    ring_radius_m: float = Field(0.5, gt=0)
    ring_normal_ned: Vec3 = Field(
        (4.5, 2.5, 0.0), description="Passage direction (start -> ring), normalised by the ring."
    )
    start_ned_m: Vec3 = Field((0.0, 0.0, -1.5), description="Start position (the sim's default).")
    start_yaw_rad: float = 0.0
    max_flight_s: float = Field(60.0, gt=0, le=600)
    stop_after_pass_s: float = Field(2.0, ge=0)
    participants: tuple[int, ...] = (1, 2, 3)
    modes: tuple[Mode, ...] = FLIGHT_MODES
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
    def _modes(cls, v: tuple[Mode, ...]) -> tuple[Mode, ...]:
        if not v:
            raise ValueError("at least one mode")
        for m in v:
            if m not in ALLOWED_MODES:
                raise ValueError(f"mode {m}: use manual, assist, assist_rate or continuous")
        return v

    def ring(self) -> TargetRing:
        return TargetRing(centre_ned_m=self.ring_centre_ned_m, radius_m=self.ring_radius_m,
                          normal_ned=self.ring_normal_ned)

    def pilot_config(self, participant: int, seed: int, *, lockstep: bool = True,
                     pilot_kind: str = DEFAULT_PILOT_KIND) -> PilotConfig:
        return PilotConfig(input=synthetic_input(participant, pilot_kind), lockstep=lockstep,
                           ring=self.ring(), synthetic_seed=pilot_seed(participant, seed))

    def plant_config(self, seed: int) -> PlantConfig:
        return PlantConfig(imu_rate_hz=self.imu_rate_hz, physics_rate_hz=self.physics_rate_hz,
                           seed=seed, initial_position_m=tuple(self.start_ned_m),
                           initial_yaw_rad=self.start_yaw_rad)

    def controller_params_obj(self) -> ControllerParams:
        return apply_param_update(ControllerParams(), self.controller_params)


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


def participant_name(participant: int) -> str:
    return DEFAULT_PARTICIPANTS[participant - 1].name


@dataclass
class FlightLog:
    """One flight's samples, one row per IMU sample k (time t[k])."""

    participant: int
    mode: Mode
    seed: int
    transport: str
    t: np.ndarray
    position: np.ndarray  # (N, 3) truth, world NED, m
    yaw: np.ndarray  # (N,) truth yaw, rad
    rate: np.ndarray  # (N, 3) truth body rates p, q, r, rad/s
    velocity_body: np.ndarray  # (N, 3) truth, m/s
    sticks: np.ndarray  # (N, 4) mapped surge, sway, heave, yaw the controller used
    armed: np.ndarray  # (N,) bool
    phase: np.ndarray  # (N,) int, PHASE_CODE
    window_count: np.ndarray  # (N,) int
    command_yaw: np.ndarray  # (N,) yaw stick of the command that opened the current window
    stabiliser_torque: np.ndarray  # (N,) N m (delivered)
    throttle: np.ndarray  # (N, 6)
    manual_throttle: np.ndarray  # (N, 6) a MANUAL controller's output for the same inputs
    gyro: np.ndarray  # (N, 3) IMU gyro, rad/s
    passed_t_s: float | None
    ring: TargetRing
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return f"p{self.participant}-{self.mode.value}-{self.seed}"

    def __len__(self) -> int:
        return int(self.t.shape[0])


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


def shadow_manual(vehicle: VehicleParams, params: ControllerParams,
                  samples: list[tuple[float, ImuSample, PilotCommand]]) -> np.ndarray:
    """The throttle a MANUAL controller gives for the same IMU and pilot stream, (N, 6)."""
    shadow = HybridController(vehicle, params, initial_mode=Mode.MANUAL)
    out = np.zeros((len(samples), 6))
    for k, (t, imu, pilot) in enumerate(samples):
        step = shadow.step(t, imu, pilot, 0.0)
        if step.armed:
            out[k] = step.throttle_norm
    return out


def _assemble(config: CrossingConfig, participant: int, mode: Mode, seed: int, transport: str,
              truths: list[VehicleTruth], imus: list[ImuSample], pilots: list[PilotCommand],
              statuses: list[Any], vehicle: VehicleParams) -> FlightLog:
    ring = config.ring()
    t = np.array([x.header.stamp_s for x in truths])
    position = np.array([x.position_m for x in truths])
    pass_k = find_pass(ring, t, position)
    end = _stop_index(config, t, pass_k) + 1
    truths, imus, pilots, statuses = truths[:end], imus[:end], pilots[:end], statuses[:end]
    t, position = t[:end], position[:end]
    params = config.controller_params_obj()
    manual = shadow_manual(vehicle, params, [(x.header.stamp_s, i, p)
                                             for x, i, p in zip(truths, imus, pilots, strict=True)])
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


def run_flight_in_process(config: CrossingConfig, participant: int, mode: Mode,
                          seed: int, pilot_kind: str = DEFAULT_PILOT_KIND) -> FlightLog:
    """One flight with every service's pure core called in lockstep order in this process."""
    vehicle = VehicleParams()
    plant = SimPlant(vehicle, config.plant_config(seed))
    pilot_cfg = config.pilot_config(participant, seed, pilot_kind=pilot_kind)
    source = make_synthetic_source(pilot_cfg.input.partition(":")[2], pilot_cfg)
    mapper = StickMapper(pilot_cfg.mapping)
    controller = HybridController(vehicle, config.controller_params_obj(), initial_mode=mode)
    ring = config.ring()
    truths: list[VehicleTruth] = []
    imus: list[ImuSample] = []
    pilots: list[PilotCommand] = []
    statuses: list[_Status] = []
    ended = False
    pass_t: float | None = None
    k = 0
    while True:
        t = plant.time_s
        truth = VehicleTruth(header=Header(source="driver", seq=k, stamp_s=t), **plant.truth())
        source.observe(truth)
        raw = None if ended else source.poll(t)
        if raw is None:
            ended = True
            raw = RawSticks.neutral()
        mapped = mapper.apply(t, raw)
        pilot_cmd = to_command(mapped, k, t)
        reading = plant.imu_reading()
        imu = ImuSample(header=Header(source="driver", seq=k, stamp_s=t),
                        gyro_rad_s=reading.gyro_rad_s, accel_m_s2=reading.accel_m_s2,
                        attitude=reading.attitude)
        step = controller.step(t, imu, pilot_cmd, 0.0)
        truths.append(truth)
        imus.append(imu)
        pilots.append(pilot_cmd)
        statuses.append(_Status(step.armed, step.window_phase, step.window_count,
                                step.command_yaw_norm, step.stabiliser_torque_n_m,
                                tuple(step.throttle_norm)))
        if pass_t is None and k > 0 and ring.crossed(tuple(truths[-2].position_m),
                                                     tuple(truth.position_m)):
            pass_t = t
        if t >= config.max_flight_s - 1e-9 or (
                pass_t is not None and t >= pass_t + config.stop_after_pass_s - 1e-9):
            break
        plant.apply(step.throttle_norm if step.armed else (0.0,) * 6)
        plant.advance()
        k += 1
    return _assemble(config, participant, mode, seed, "inprocess", truths, imus, pilots, statuses,
                     vehicle)


# --- over Zenoh ------------------------------------------------------------------------------
def sim_argv(config: CrossingConfig, participant: int, mode: Mode, seed: int, duration_s: float,
             vehicle_id: str, connect: str) -> list[str]:
    """`blimp sim --lockstep` for one flight (pilot ring, seed and controller params via --set)."""
    ring = config.ring()
    pilot_sets = [
        f"ring.centre_ned_m={json.dumps(list(ring.centre_ned_m))}",
        f"ring.radius_m={json.dumps(ring.radius_m)}",
        f"ring.normal_ned={json.dumps(list(ring.normal_ned))}",
        f"synthetic_seed={pilot_seed(participant, seed)}",
    ]
    argv = [sys.executable, "-m", "services.cli", "sim", "--lockstep", "--no-telemetry",
            "--duration", repr(duration_s), "--mode", mode.value,
            "--pilot", f"synthetic:{participant}", "--seed", str(seed),
            "--vehicle-id", vehicle_id, "--connect", connect]
    for s in pilot_sets:
        argv += ["--pilot-set", s]
    for key, value in config.controller_params.items():
        argv += ["--controller-set", f"params.{key}={json.dumps(value)}"]
    argv += ["--driver-set", f"imu_rate_hz={json.dumps(config.imu_rate_hz)}",
             "--driver-set", f"physics_rate_hz={json.dumps(config.physics_rate_hz)}"]
    return argv


class _Recorder:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.by_topic: dict[str, dict[float, Any]] = {"truth": {}, "imu": {}, "pilot": {},
                                                      "status": {}}

        self.controller_heartbeats = 0
        self.lockstep_pilot_waits = 0

    def on(self, name: str):  # noqa: ANN202
        def callback(message: Any, _key: str) -> None:
            with self.lock:  # a lockstep retry repeats a stamp with the same content: keep first
                self.by_topic[name].setdefault(message.header.stamp_s, message)
        return callback

    def on_controller_heartbeat(self, message: Any, _key: str) -> None:
        with self.lock:  # the counter only grows: keep the largest value seen
            self.controller_heartbeats += 1
            waits = int(message.counters.get("lockstep_pilot_waits", 0))
            self.lockstep_pilot_waits = max(self.lockstep_pilot_waits, waits)


class LockstepDivergence(RuntimeError):
    """A Zenoh lockstep flight is not the deterministic flight (missing samples, stale pilot)."""


def run_flight_zenoh(config: CrossingConfig, participant: int, mode: Mode, seed: int,
                     log_path: Path | None = None) -> FlightLog:
    """The same flight over real Zenoh processes (`blimp sim --lockstep`), recorded and cut."""
    from schemas.topics import CONTROLLER_STATUS, HEARTBEAT, IMU, PILOT_COMMAND, SIM_TRUTH
    from services.common.bus import ZenohBus
    from services.common.zenoh_config import ZenohSettings, build_config
    from services.sim import free_tcp_port

    if tuple(config.start_ned_m) != PlantConfig().initial_position_m or config.start_yaw_rad != 0.0:
        raise ValueError("the Zenoh sim starts at the driver's default pose; keep start_* default")
    port = free_tcp_port()
    vehicle_id = f"xing{os.getpid() % 10000}"
    # a few samples past the limit so the last kept sample's status is surely recorded
    duration = config.max_flight_s + 0.1
    argv = sim_argv(config, participant, mode, seed, duration, vehicle_id,
                    f"tcp/127.0.0.1:{port}")
    rec = _Recorder()
    settings = ZenohSettings(listen=(f"tcp/127.0.0.1:{port}",))
    with ZenohBus(build_config(settings), vehicle_id) as bus:
        for topic, name in ((SIM_TRUTH, "truth"), (IMU, "imu"), (PILOT_COMMAND, "pilot"),
                            (CONTROLLER_STATUS, "status")):
            bus.subscribe(topic, rec.on(name))
        bus.subscribe(HEARTBEAT, rec.on_controller_heartbeat, service="controller")
        proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                cwd=REPO_ROOT, start_new_session=True, stdin=subprocess.DEVNULL,
                                env={**os.environ, "PYTHONUNBUFFERED": "1",
                                     "RERUN_ANALYTICS": "0"})
        try:
            out, _ = proc.communicate(timeout=config.zenoh_timeout_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate(timeout=5)
            raise RuntimeError(f"zenoh flight {participant}/{mode.value}/{seed} timed out "
                               f"after {config.zenoh_timeout_s:.0f} s") from None
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
        if log_path is not None:
            log_path.write_text(out)
        if proc.returncode != 0:
            tail = "\n".join(out.strip().splitlines()[-5:])
            raise RuntimeError(f"blimp sim exited {proc.returncode}: {tail}")
        time.sleep(0.2)
    with rec.lock:
        topics = {k: dict(v) for k, v in rec.by_topic.items()}
        heartbeats, waits = rec.controller_heartbeats, rec.lockstep_pilot_waits
    name = f"zenoh flight {participant}/{mode.value}/{seed}"
    stamps = sorted(set(topics["truth"]) & set(topics["imu"]) & set(topics["pilot"])
                    & set(topics["status"]))
    check_zenoh_recording(name, config, stamps, heartbeats, waits)
    n_expected = int(round(duration * config.imu_rate_hz)) + 1
    first = stamps[0]
    log = _assemble(config, participant, mode, seed, "zenoh",
                    [topics["truth"][s] for s in stamps], [topics["imu"][s] for s in stamps],
                    [topics["pilot"][s] for s in stamps],
                    [topics["status"][s] for s in stamps], VehicleParams())
    check_zenoh_recording(name, config, stamps, heartbeats, waits, log.t, log.passed_t_s)
    log.extra.update(first_stamp_s=first, complete_samples=len(stamps),
                     expected_samples=n_expected, kept_samples=len(log),
                     controller_heartbeats=heartbeats, lockstep_pilot_waits=waits)
    return log


def check_zenoh_recording(name: str, config: CrossingConfig, stamps: list[float],
                          heartbeats: int, waits: int, t: np.ndarray | None = None,
                          passed_t_s: float | None = None) -> None:
    """Raise LockstepDivergence unless a Zenoh flight is the deterministic one, complete.

    Complete: the controller reported (a heartbeat) that it never stepped on a stale pilot
    command, and every sample from t = 0 up to the stop rule's end is there (`t`: the kept
    sample times, once assembled).
    """
    if not stamps:
        raise LockstepDivergence(f"{name}: the recorder saw no complete sample")
    if heartbeats == 0:
        raise LockstepDivergence(f"{name}: no controller heartbeat seen, so its "
                                 "lockstep_pilot_waits counter could not be checked")
    if waits:
        raise LockstepDivergence(
            f"{name}: the controller stepped {waits} time(s) with a stale pilot command "
            "(lockstep_pilot_waits > 0: the pilot missed the lockstep wait); the flight is not "
            "the deterministic one")
    if t is None:
        return
    period = 1.0 / config.imu_rate_hz
    grid = np.round(t / period).astype(int)
    if stamps[0] != 0.0 or not np.array_equal(grid, np.arange(len(t))):
        missing = sorted(set(range(int(grid[-1]) + 1)) - set(grid.tolist()))
        raise LockstepDivergence(
            f"{name}: {len(missing)} sample(s) missing before the stop index (first at "
            f"t = {missing[0] * period if missing else stamps[0]:.2f} s); the recording is "
            "incomplete")
    limit = config.max_flight_s
    if passed_t_s is not None:
        limit = min(limit, passed_t_s + config.stop_after_pass_s)
    if t[-1] < limit - 1e-9 - 0.5 * period:
        raise LockstepDivergence(
            f"{name}: the recording ends at t = {t[-1]:.2f} s, before the stop rule's "
            f"{limit:.2f} s; the samples after it are missing")


def run_flight(config: CrossingConfig, participant: int, mode: Mode, seed: int,
               transport: str = "inprocess") -> FlightLog:
    if transport == "inprocess":
        return run_flight_in_process(config, participant, mode, seed)
    if transport == "zenoh":
        return run_flight_zenoh(config, participant, mode, seed)
    raise ValueError(f"transport {transport!r}: use inprocess or zenoh")


_ = ControllerStatus  # the Zenoh path records ControllerStatus; in process uses _Status
