"""Synthetic message streams of a swinging, turning blimp, for telemetry tests, demos and benches.

Pure: messages are built from explicit sample times, with no bus, clock or randomness. The
attitude is a known function of time (`attitude_at`) so a test can check what was recorded.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

from pydantic import BaseModel

from dashboards.frames import quat_from_euler
from schemas.common import ArmingState, FailsafeState, Header, Mode, WindowPhase
from schemas.controller import ControllerStatus
from schemas.health import Heartbeat, ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.pilot import PilotCommand
from schemas.topics import (
    CONTROLLER_STATUS,
    HEARTBEAT,
    IMU,
    MOTOR_COMMAND,
    PILOT_COMMAND,
    SIM_TRUTH,
    Topic,
)
from schemas.truth import VehicleTruth

SERVICES = ("driver", "controller", "pilot", "telemetry")

# The window cycle of the synthetic controller: (phase, duration s).
WINDOW_CYCLE: tuple[tuple[WindowPhase, float], ...] = (
    (WindowPhase.IDLE, 0.3),
    (WindowPhase.BALANCING, 0.2),
    (WindowPhase.STABILISING, 0.1),
)
_CYCLE_S = sum(d for _, d in WINDOW_CYCLE)


def attitude_at(t_s: float) -> tuple[float, float, float]:
    """(roll, pitch, yaw), rad, of the synthetic blimp at time t: a pitch swing while turning."""
    return (0.05 * math.sin(2.1 * t_s), 0.15 * math.sin(1.3 * t_s), 0.4 * t_s)


def rates_at(t_s: float) -> tuple[float, float, float]:
    """Body rates (approximately the Euler-angle rates for small roll and pitch), rad/s."""
    return (0.105 * math.cos(2.1 * t_s), 0.195 * math.cos(1.3 * t_s), 0.4)


def position_at(t_s: float, lane: int = 0) -> tuple[float, float, float]:
    """CB position, world NED, m: a circle of 1.5 m at 1.2 m height; each lane 1 m further east."""
    return (1.5 * math.cos(0.4 * t_s), 1.5 * math.sin(0.4 * t_s) + lane,
            -1.2 + 0.05 * math.sin(t_s))


def window_phase_at(t_s: float) -> tuple[WindowPhase, float, int]:
    """(phase, time in window, windows opened) of the synthetic controller at time t."""
    cycle, offset = divmod(t_s, _CYCLE_S)
    elapsed = 0.0
    for phase, duration in WINDOW_CYCLE:
        if offset < elapsed + duration:
            window_count = int(cycle) + (1 if phase is not WindowPhase.IDLE else 0)
            start = elapsed if phase is not WindowPhase.IDLE else 0.0
            return phase, max(offset - start, 0.0), window_count
        elapsed += duration
    return WINDOW_CYCLE[-1][0], 0.0, int(cycle) + 1  # pragma: no cover - float edge


def mode_at(t_s: float) -> Mode:
    return Mode.ASSIST


@dataclass
class SyntheticVehicle:
    """Builds the messages one vehicle's services would publish at a given sample time."""

    vehicle_id: str = "blimp1"
    lane: int = 0
    """Offsets this vehicle's position (so several synthetic blimps do not overlap)."""
    _seq: int = 0

    def _header(self, source: str, stamp_s: float) -> Header:
        self._seq += 1
        return Header(source=source, seq=self._seq, stamp_s=stamp_s)

    def imu(self, t: float) -> ImuSample:
        return ImuSample(header=self._header("driver", t), gyro_rad_s=rates_at(t),
                         accel_m_s2=(0.0, 0.0, -9.81), attitude=quat_from_euler(*attitude_at(t)))

    def truth(self, t: float) -> VehicleTruth:
        roll, pitch, yaw = attitude_at(t)
        return VehicleTruth(
            header=self._header("driver", t), position_m=position_at(t, self.lane),
            attitude=quat_from_euler(roll, pitch, yaw), velocity_body_m_s=(0.6, 0.0, 0.0),
            rate_body_rad_s=rates_at(t), roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
            thrust_n=(0.02, 0.02, 0.0, 0.0, 0.01, 0.01),
        )

    def throttle(self, t: float) -> tuple[float, float, float, float, float, float]:
        s = 0.5 + 0.4 * math.sin(3.0 * t)
        return (s, 1.0 - s, 0.2, 0.1, 0.3 * math.sin(t), -0.2)

    def status(self, t: float) -> ControllerStatus:
        phase, in_window, count = window_phase_at(t)
        _, pitch, _ = attitude_at(t)
        armed = t >= 0.5
        return ControllerStatus(
            header=self._header("controller", t), flight_mode=mode_at(t),
            arming=ArmingState.ARMED if armed else ArmingState.DISARMED,
            window_phase=phase, time_in_window_s=in_window, window_count=count,
            command_surge_norm=0.5, command_yaw_norm=0.1, pitch_rad=pitch, pitch_target_rad=0.05,
            pitch_error_rad=pitch - 0.05, omega_z_rad_s=0.4, omega_y_rad_s=rates_at(t)[1],
            stabiliser_torque_n_m=-0.001 if phase is WindowPhase.STABILISING else 0.0,
            stabiliser_u_n_m=0.002, balance_force_n=0.01 * math.sin(t),
            throttle_norm=self.throttle(t), saturated=False, failsafe=FailsafeState.OK,
            pilot_age_s=0.01, step_latency_s=0.0004,
        )

    def motors(self, t: float) -> MotorCommand:
        return MotorCommand(header=self._header("controller", t), armed=t >= 0.5,
                            throttle_norm=self.throttle(t))

    def pilot(self, t: float) -> PilotCommand:
        return PilotCommand(header=self._header("pilot", 1000.0 + t), surge_norm=0.5,
                            yaw_norm=0.2 * math.sin(0.5 * t), arm=0.4 <= t < 0.6,
                            mode_request=Mode.ASSIST if t >= 0.4 else None)

    def heartbeat(self, service: str, t: float) -> Heartbeat:
        return Heartbeat(header=self._header(service, t), service=service,
                         state=ServiceState.RUNNING if t >= 0.5 else ServiceState.STARTING,
                         uptime_s=t, counters={"imu.received": int(t * 200), "overruns": 0})


Published = tuple[Topic, str, BaseModel]
"""(topic, key, message): what a publisher would put on the bus."""


def synthetic_session(duration_s: float, vehicle_ids: tuple[str, ...] = ("blimp1",),
                      imu_rate_hz: float = 100.0, status_rate_hz: float = 100.0,
                      pilot_rate_hz: float = 50.0, truth: bool = True,
                      heartbeats: bool = True) -> Iterator[Published]:
    """Every message of a session in time order: IMU, truth, status, motors, pilot, heartbeats."""
    for _, topic, key, message in synthetic_events(duration_s, vehicle_ids, imu_rate_hz,
                                                   status_rate_hz, pilot_rate_hz, truth,
                                                   heartbeats):
        yield topic, key, message


def synthetic_events(duration_s: float, vehicle_ids: tuple[str, ...] = ("blimp1",),
                     imu_rate_hz: float = 100.0, status_rate_hz: float = 100.0,
                     pilot_rate_hz: float = 50.0, truth: bool = True,
                     heartbeats: bool = True) -> Iterator[tuple[float, Topic, str, BaseModel]]:
    """As synthetic_session, with the session time t of each message first."""
    vehicles = {vid: SyntheticVehicle(vid, lane) for lane, vid in enumerate(vehicle_ids)}
    streams: list[tuple[float, str]] = [(1.0 / imu_rate_hz, "imu"),
                                        (1.0 / status_rate_hz, "status"),
                                        (1.0 / pilot_rate_hz, "pilot")]
    if heartbeats:
        streams.append((1.0, "heartbeat"))
    events: list[tuple[float, int, str]] = []
    for order, (period, kind) in enumerate(streams):
        n = int(math.floor(duration_s / period + 1e-9)) + 1
        events += [(round(k * period, 9), order, kind) for k in range(n)]
    events.sort()
    for t, _, kind in events:
        for vid, v in vehicles.items():
            if kind == "imu":
                yield t, IMU, IMU.key(vid), v.imu(t)
                if truth:
                    yield t, SIM_TRUTH, SIM_TRUTH.key(vid), v.truth(t)
            elif kind == "status":
                yield t, CONTROLLER_STATUS, CONTROLLER_STATUS.key(vid), v.status(t)
                yield t, MOTOR_COMMAND, MOTOR_COMMAND.key(vid), v.motors(t)
            elif kind == "pilot":
                yield t, PILOT_COMMAND, PILOT_COMMAND.key(vid), v.pilot(t)
            else:
                for service in SERVICES:
                    yield (t, HEARTBEAT, HEARTBEAT.key(vid, service=service),
                           v.heartbeat(service, t))
