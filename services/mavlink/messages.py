"""MAVLink message builders: controller state in, pymavlink message objects out.

Pure: no socket, no clock. Every time stamp is an argument (`time_boot_ms` is the vehicle
clock, the IMU sample time, so a ground station's plots line up with the recording).
Uses pymavlink's generated ardupilotmega dialect (it includes common.xml) for the encoding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import ardupilotmega as mavlink
from pymavlink.dialects.v20 import development as mavlink_dev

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
SENSOR_TRUTH = mavlink.MAV_SYS_STATUS_SENSOR_EXTERNAL_GROUND_TRUTH
"""The sim's truth is this vehicle's only position source: present only while it arrives, so
a ground station with no position (the hardware backend has no estimate) sees why."""
SENSORS_PRESENT = SENSOR_IMU | SENSOR_PILOT | SENSOR_MOTORS
GEOFENCE_OK = mavlink.MAV_SYS_STATUS_GEOFENCE
"""No geofence: not present, not enabled, and healthy (not breached), as ArduPilot reports it;
a clear health bit is how MAVProxy detects a breach ("fence breach" on connect otherwise)."""
EARTH_RADIUS_M = 6378137.0

CAPABILITIES = (mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_C_CAST)
"""What AUTOPILOT_VERSION claims: MAVLink 2 and C-cast parameter values; no missions, no
offboard setpoints (MISSION_REQUEST_LIST is answered with an empty mission)."""


def time_boot_ms(stamp_s: float) -> int:
    return max(0, int(round(stamp_s * 1000.0))) & 0xFFFFFFFF


@dataclass(frozen=True)
class VehicleState:
    """What a HEARTBEAT and a SYS_STATUS say, from the latest ControllerStatus."""

    mode: Mode
    """The flight mode (disarmed: the one the vehicle arms into)."""
    armed: bool
    """Armed, in failsafe too (then the motors are neutral and the mode says LAND)."""
    failsafe: FailsafeState
    selected: Mode
    """The flight mode the vehicle will arm into (reported while disarmed)."""

    @property
    def in_failsafe(self) -> bool:
        return self.armed and self.failsafe is not FailsafeState.OK
    imu_fresh: bool
    status_fresh: bool
    position_fresh: bool = False
    lost: bool = False
    """No status and no IMU for the vehicle timeout: the session ended or the link is down."""


def heartbeat(identity: Identity, state: VehicleState) -> mavlink.MAVLink_heartbeat_message:
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
    if state.mode is not Mode.MANUAL and not state.in_failsafe:  # assisted modes
        base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
    if state.armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    if state.lost:
        # The bridge runs, the vehicle does not answer: "state is unknown" is the truth (not
        # FLIGHT_TERMINATION: nothing terminated it; ground stations show the STATUSTEXT why).
        base &= ~mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        system_status = mavlink.MAV_STATE_UNINIT
    elif state.failsafe is not FailsafeState.OK or not state.status_fresh:
        system_status = mavlink.MAV_STATE_CRITICAL
    elif state.armed:
        system_status = mavlink.MAV_STATE_ACTIVE
    else:
        system_status = mavlink.MAV_STATE_STANDBY
    return mavlink.MAVLink_heartbeat_message(
        identity.vehicle_type, identity.autopilot, base,
        identity.custom_mode(state.mode, state.in_failsafe), system_status, 3)


def sys_status(state: VehicleState) -> mavlink.MAVLink_sys_status_message:
    healthy = 0
    if state.imu_fresh and state.failsafe is not FailsafeState.IMU_LOST:
        healthy |= SENSOR_IMU
    if state.failsafe is not FailsafeState.PILOT_LOST:
        healthy |= SENSOR_PILOT
    if state.status_fresh:
        healthy |= SENSOR_MOTORS
    present = SENSORS_PRESENT
    if state.position_fresh:
        present |= SENSOR_TRUTH
        healthy |= SENSOR_TRUTH
    # No battery telemetry: voltage UINT16_MAX, current -1, remaining -1 mean "unknown".
    return mavlink.MAVLink_sys_status_message(
        present, present, healthy | GEOFENCE_OK, 0, 0xFFFF, -1, -1, 0, 0, 0, 0, 0, 0)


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


def mode_text(mode: Mode, armed: bool, failsafe: FailsafeState, gcs_name: str) -> tuple[int, str]:
    """The STATUSTEXT (severity, text) for a change of arming, flight mode or failsafe."""
    if failsafe is not FailsafeState.OK and armed:
        return mavlink.MAV_SEVERITY_CRITICAL, f"FAILSAFE {failsafe.value}: armed, motors neutral"
    if failsafe is not FailsafeState.OK:
        return mavlink.MAV_SEVERITY_CRITICAL, f"disarmed ({failsafe.value})"
    name = mode.value.upper()
    if not armed:
        return mavlink.MAV_SEVERITY_NOTICE, f"disarmed (mode {name})"
    return mavlink.MAV_SEVERITY_NOTICE, f"mode {name} ({gcs_name}), armed"


# --- position, HUD, battery, extended state (for maps and HUDs) --------------------------------
@dataclass(frozen=True)
class Origin:
    """Where the local NED frame's origin is on the Earth (the sim's world origin), and home."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    """Above mean sea level, m."""

    def to_global(self, north_m: float, east_m: float, down_m: float) -> tuple[int, int, int]:
        """(lat 1e-7 deg, lon 1e-7 deg, alt mm): a flat Earth around the origin (an indoor
        flight spans metres; the error is far below the 1e-7 deg (1 cm) resolution)."""
        lat = self.lat_deg + math.degrees(north_m / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(
            east_m / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return round(lat * 1e7), round(lon * 1e7), round((self.alt_m - down_m) * 1000)


def heading_cdeg(yaw_rad: float) -> int:
    return round(math.degrees(yaw_rad) * 100) % 36000


def local_position_ned(stamp_s: float, position_m: tuple[float, float, float],
                       velocity_m_s: tuple[float, float, float]
                       ) -> mavlink.MAVLink_local_position_ned_message:
    return mavlink.MAVLink_local_position_ned_message(time_boot_ms(stamp_s), *position_m,
                                                      *velocity_m_s)


def global_position_int(stamp_s: float, origin: Origin, position_m: tuple[float, float, float],
                        velocity_m_s: tuple[float, float, float], yaw_rad: float
                        ) -> mavlink.MAVLink_global_position_int_message:
    lat, lon, alt = origin.to_global(*position_m)
    vx, vy, vz = (max(-32767, min(32767, round(v * 100))) for v in velocity_m_s)
    return mavlink.MAVLink_global_position_int_message(
        time_boot_ms(stamp_s), lat, lon, alt, round(-position_m[2] * 1000), vx, vy, vz,
        heading_cdeg(yaw_rad))


def home_position(origin: Origin, stamp_s: float) -> mavlink.MAVLink_home_position_message:
    lat, lon, alt = origin.to_global(0.0, 0.0, 0.0)
    return mavlink.MAVLink_home_position_message(lat, lon, alt, 0.0, 0.0, 0.0, [1.0, 0, 0, 0],
                                                 0.0, 0.0, 0.0, round(max(stamp_s, 0.0) * 1e6))


def vfr_hud(yaw_rad: float, throttle_pct: int, velocity_m_s: tuple[float, float, float] | None,
            alt_m: float | None) -> mavlink.MAVLink_vfr_hud_message:
    """Speeds and altitude NaN when there is no position source (ground stations show "--");
    airspeed is the ground speed: indoors, with no air-data sensor, still air is assumed."""
    nan = float("nan")
    if velocity_m_s is None:
        speed = climb = nan
    else:
        speed, climb = math.hypot(velocity_m_s[0], velocity_m_s[1]), -velocity_m_s[2]
    return mavlink.MAVLink_vfr_hud_message(speed, speed, heading_cdeg(yaw_rad) // 100,
                                           throttle_pct, nan if alt_m is None else alt_m, climb)


def battery_status_unknown() -> mavlink.MAVLink_battery_status_message:
    """No battery telemetry on this vehicle: every field says "unknown" (common.xml's values)."""
    return mavlink.MAVLink_battery_status_message(
        0, mavlink.MAV_BATTERY_FUNCTION_UNKNOWN, mavlink.MAV_BATTERY_TYPE_UNKNOWN, 32767,
        [0xFFFF] * 10, -1, -1, -1, -1, 0, mavlink.MAV_BATTERY_CHARGE_STATE_UNDEFINED,
        [0] * 4, 0, 0)


def extended_sys_state() -> mavlink.MAVLink_extended_sys_state_message:
    """Landed state undefined: a neutrally buoyant blimp has no landed/in-air sensor."""
    return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED,
                                                      mavlink.MAV_LANDED_STATE_UNDEFINED)


def message_interval(message_id: int, interval_s: float | None
                     ) -> mavlink.MAVLink_message_interval_message:
    return mavlink.MAVLink_message_interval_message(
        message_id, -1 if interval_s is None else round(interval_s * 1e6))


def mission_ack_unsupported(target_system: int, target_component: int,
                            mission_type: int) -> mavlink.MAVLink_mission_ack_message:
    return mavlink.MAVLink_mission_ack_message(target_system, target_component,
                                               mavlink.MAV_MISSION_UNSUPPORTED, mission_type)


# --- modes (AVAILABLE_MODES and CURRENT_MODE are in development.xml, not yet in the
# ardupilotmega dialect pymavlink 2.4.50 generates: MAVLink 2 encodes them all the same) --------
def available_modes(identity: Identity, index: int) -> mavlink_dev.MAVLink_available_modes_message:
    """Mode `index` (1-based) of the modes that exist; the failsafe is listed as not selectable."""
    modes = available_mode_list(identity)
    name, number = modes[index - 1]
    properties = (mavlink_dev.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE if name == "FAILSAFE"
                  else 0)
    return mavlink_dev.MAVLink_available_modes_message(
        len(modes), index, mavlink_dev.MAV_STANDARD_MODE_NON_STANDARD, number, properties,
        name.encode())


def available_mode_list(identity: Identity) -> list[tuple[str, int]]:
    """(name, custom mode) of every flight mode, and the failsafe's (armed, motors neutral)."""
    named = [(m.value.upper(), n) for m, n in identity.mode_numbers.items()]
    return sorted([*named, ("FAILSAFE", identity.failsafe_number)], key=lambda item: item[1])


def current_mode(identity: Identity,
                 state: VehicleState) -> mavlink_dev.MAVLink_current_mode_message:
    number = identity.custom_mode(state.mode, state.in_failsafe)
    intended = identity.custom_mode(state.selected)
    return mavlink_dev.MAVLink_current_mode_message(mavlink_dev.MAV_STANDARD_MODE_NON_STANDARD,
                                                    number, intended)
