"""MAVLink message builders: controller state in, pymavlink message objects out.

Pure: no socket, no clock. Every time stamp is an argument (`time_boot_ms` is the vehicle
clock, the IMU sample time, so a ground station's plots line up with the recording).
Uses pymavlink's generated ardupilotmega dialect (it includes common.xml) for the encoding.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from schemas.common import FailsafeState, Mode, WindowPhase
from services.mavlink.modes import Identity
from services.mavlink.params import ParamSpec

STATUSTEXT_MAX_CHARS = 50
NAMED_VALUE_MAX_CHARS = 10
WINDOW_PHASE_NAME = "WIN_PHASE"
WINDOW_PHASE_VALUE = {WindowPhase.IDLE: 0, WindowPhase.BALANCING: 1, WindowPhase.STABILISING: 2}

# Sensors this vehicle has, as SYS_STATUS bits: the IMU (gyro, accelerometer, fused attitude),
# the pilot's command link (ArduPilot reports a joystick/RC link as RC_RECEIVER) and the motors.
SENSOR_IMU = (mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
              | mavlink.MAV_SYS_STATUS_AHRS)
SENSOR_PILOT = mavlink.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
SENSOR_MOTORS = mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
SENSORS_PRESENT = SENSOR_IMU | SENSOR_PILOT | SENSOR_MOTORS

CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
"""What AUTOPILOT_VERSION claims: MAVLink 2 and C-cast parameter values; no missions, no
offboard setpoints (MISSION_REQUEST_LIST is answered with an empty mission)."""


def time_boot_ms(stamp_s: float) -> int:
    return max(0, int(round(stamp_s * 1000.0))) & 0xFFFFFFFF


@dataclass(frozen=True)
class VehicleState:
    """What a HEARTBEAT and a SYS_STATUS say, from the latest ControllerStatus."""

    flight_mode: Mode
    """The flight mode (disarmed: the one the vehicle arms into)."""
    armed: bool
    """Armed, in failsafe too (then the motors are neutral and the mode says LAND)."""
    failsafe: FailsafeState
    imu_fresh: bool
    status_fresh: bool


def heartbeat(identity: Identity, state: VehicleState) -> mavlink.MAVLink_heartbeat_message:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    in_failsafe = state.armed and state.failsafe is not FailsafeState.OK
    if state.flight_mode is not Mode.MANUAL and not in_failsafe:  # assisted modes
        base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if state.armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if state.failsafe is not FailsafeState.OK or not state.status_fresh:
        system_status = mavlink.MAV_STATE_CRITICAL
    elif state.armed:
        system_status = mavlink.MAV_STATE_ACTIVE
    else:
        system_status = mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        identity.vehicle_type, identity.autopilot, base,
        identity.custom_mode(state.flight_mode, in_failsafe), system_status, 3)


def sys_status(state: VehicleState) -> mavlink.MAVLink_sys_status_message:
    healthy = 0
    if state.imu_fresh and state.failsafe is not FailsafeState.IMU_LOST:
        healthy |= SENSOR_IMU
    if state.failsafe is not FailsafeState.PILOT_LOST:
        healthy |= SENSOR_PILOT
    if state.status_fresh:
        healthy |= SENSOR_MOTORS
    # No battery telemetry: voltage UINT16_MAX, current -1, remaining -1 mean "unknown".
    return mavlink.MAVLink_sys_status_message(
        SENSORS_PRESENT, SENSORS_PRESENT, healthy, 0, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0)


def attitude(stamp_s: float, roll_rad: float, pitch_rad: float, yaw_rad: float,
             rates_rad_s: tuple[float, float, float]) -> mavlink.MAVLink_attitude_message:
    return mavlink.MAVLink_attitude_message(
        time_boot_ms(stamp_s), roll_rad, pitch_rad, yaw_rad, *rates_rad_s)


def statustext(severity: int, text: str) -> mavlink.MAVLink_statustext_message:
    """One STATUSTEXT; text past 50 characters is cut (use `statustexts` for long ones)."""
    return mavlink.MAVLink_statustext_message(
        severity, text[:STATUSTEXT_MAX_CHARS].encode("ascii", "replace"))


def statustexts(severity: int, text: str, text_id: int) -> list[mavlink.MAVLink_statustext_message]:
    """A long text as MAVLink 2 chunks (same id, chunk_seq 0, 1, ...); a ground station that
    knows chunks (MAVProxy, QGC) joins them, one that does not shows the pieces in order."""
    raw = text.encode("ascii", "replace")
    if len(raw) <= STATUSTEXT_MAX_CHARS:
        return [mavlink.MAVLink_statustext_message(severity, raw)]
    chunks = [raw[i:i + STATUSTEXT_MAX_CHARS] for i in range(0, len(raw), STATUSTEXT_MAX_CHARS)]
    if len(chunks[-1]) == STATUSTEXT_MAX_CHARS:
        chunks.append(b"")  # the last chunk must be shorter than 50 to end the text
    text_id = 1 + (text_id - 1) % 0xFFFF  # id 0 means "not chunked"
    return [mavlink.MAVLink_statustext_message(severity, c, text_id, seq)
            for seq, c in enumerate(chunks)]


def window_phase(stamp_s: float, phase: WindowPhase) -> mavlink.MAVLink_named_value_int_message:
    return mavlink.MAVLink_named_value_int_message(
        time_boot_ms(stamp_s), WINDOW_PHASE_NAME.encode(), WINDOW_PHASE_VALUE[phase])


def autopilot_version(system_id: int) -> mavlink.MAVLink_autopilot_version_message:
    # flight_sw_version 0.1.0 (major.minor.patch.type in 4 bytes, type 255 = release)
    version = (0 << 24) | (1 << 16) | (0 << 8) | 255
    return mavlink.MAVLink_autopilot_version_message(
        CAPABILITIES, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, system_id)


def param_value(spec: ParamSpec, value: object, index: int,
                count: int) -> mavlink.MAVLink_param_value_message:
    return mavlink.MAVLink_param_value_message(
        spec.short_name.encode(), spec.to_mavlink(value), spec.param_type, count, index)


def param_error(target_system: int, target_component: int, param_id: str, index: int,
                error: int) -> mavlink.MAVLink_param_error_message:
    return mavlink.MAVLink_param_error_message(
        target_system, target_component, param_id[:16].encode(), index, error)


def command_ack(command: int, result: int, target_system: int,
                target_component: int) -> mavlink.MAVLink_command_ack_message:
    return mavlink.MAVLink_command_ack_message(command, result, 0, 0, target_system,
                                               target_component)


def mission_count(target_system: int, target_component: int,
                  mission_type: int) -> mavlink.MAVLink_mission_count_message:
    return mavlink.MAVLink_mission_count_message(target_system, target_component, 0, mission_type)


def mode_text(flight_mode: Mode, armed: bool, failsafe: FailsafeState,
              gcs_name: str) -> tuple[int, str]:
    """The STATUSTEXT (severity, text) for a change of arming, flight mode or failsafe."""
    if failsafe is not FailsafeState.OK and armed:
        return mavlink.MAV_SEVERITY_CRITICAL, f"FAILSAFE {failsafe.value}: armed, motors neutral"
    if failsafe is not FailsafeState.OK:
        return mavlink.MAV_SEVERITY_CRITICAL, f"disarmed ({failsafe.value})"
    name = flight_mode.value.upper()
    if not armed:
        return mavlink.MAV_SEVERITY_NOTICE, f"disarmed (mode {name})"
    return mavlink.MAV_SEVERITY_NOTICE, f"mode {name} ({gcs_name}), armed"
