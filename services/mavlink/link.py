"""One vehicle as a MAVLink system: state kept from the bus, and what MAVLink input means.

Pure: no zenoh, no socket, no wall clock; every method takes `now_s` (the bridge's monotonic
clock). The service shell feeds it bus messages and decoded MAVLink messages, publishes the
PilotCommands it returns and sends the MAVLink messages it returns.

Pilot input rules (the pilot service's, so a ground station is one more pilot source):
- MANUAL_CONTROL and RC_CHANNELS_OVERRIDE go through the pilot service's StickMapper (deadband,
  expo, rate limit) and are published as PilotCommand at once, on arrival; the `rate_hz` tick
  only repeats the latest as a keep-alive. MANUAL_CONTROL is held for `manual_control_hold_s`,
  an override for RC_OVERRIDE_TIME (ArduPilot's name: senders repeat overrides at 10 Hz or so).
- After that, the sticks read centred as long as the ground station that flies is alive (its
  HEARTBEATs, within FS_GCS_TIMEOUT): a station that sends no sticks holds centred sticks, as
  ArduPilot's GCS failsafe works. Only when the station itself is lost does the bridge fall
  silent, so the controller's own pilot-loss failsafe (pilot_timeout_s) fires: the bridge
  never holds a stale deflection, and never a pilot it cannot hear.
- Arm, disarm and mode changes are button presses: `button_pulse_s` of commands with the button
  held, then released (the controller arms on the rising edge, sticks centred). The copter
  identity also arms with the throttle stick down (copter pilots' habit): heave is then held
  neutral until the stick first comes up to centre, so the arm never starts a full descent.
- One ground station flies at a time: input from a second sender is ignored while the first
  one's input is fresh; after that, the second takes over only with centred sticks, announced
  (STATUSTEXT and the service's log).
- Disarm, force disarm (param2 21196) and DO_FLIGHTTERMINATION are a StopCommand on the stop
  topic, which the controller honours whoever holds the vehicle (another pilot, or nobody); a
  mode command never arms. Every COMMAND_ACK tells the truth: ACCEPTED only once the
  controller's status shows the change; an arm of an armed vehicle changes nothing: DENIED.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from pydantic import BaseModel, ConfigDict, Field

from schemas.common import FailsafeState, Header, Mode
from schemas.controller import ControllerStatus
from schemas.imu import ImuSample
from schemas.pilot import PilotCommand
from schemas.stop import StopAction, StopCommand
from schemas.truth import VehicleTruth
from services.controller.attitude import euler_from_quaternion
from services.controller.modes import DEFAULT_FLIGHT_MODE, sticks_neutral
from services.mavlink import messages, rates
from services.mavlink.bridge_params import BridgeParams, default_rcmap
from services.mavlink.modes import FLIGHT_MODES, Identity
from services.mavlink.sticks import (
    ManualControl,
    ManualControlError,
    merge_override,
    override_sticks,
    to_raw_sticks,
)
from services.pilot.inputs import Sticks
from services.pilot.mapping import StickMapper, StickMapping

PILOT_SOURCE = "mavlink"
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_FLIGHTTERMINATION = 185
FORCE_DISARM_MAGIC = 21196
"""MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm (ArduPilot's)."""
MAVLINK_MSG_ID_SET_MODE = 11
MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED = 0, 2, 4
THROTTLE_DOWN_NORM = -0.9
"""A throttle stick at or below this (of full travel, below centre) is "down" for arming."""
Sender = tuple[int, int]


def vehicle_state(status: ControllerStatus | None) -> tuple[Mode, bool, FailsafeState]:
    """(flight mode, armed, failsafe) of a controller status: the one place the bridge reads
    them, so a change of how the status carries arming and the mode is one edit."""
    if status is None:
        return DEFAULT_FLIGHT_MODE, False, FailsafeState.OK
    return status.flight_mode, status.armed, status.failsafe


class LinkConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    rate_hz: float = Field(50.0, ge=10, le=200, description="PilotCommand keep-alive rate.")
    manual_control_hold_s: float = Field(
        0.3, gt=0, le=1.0,
        description="Hold the latest MANUAL_CONTROL for this long, s; QGC sends ~5 Hz with "
        "the sticks still, so this spans its gaps; after it the sticks read centred.")
    rc_override_time_s: float = Field(
        1.0, ge=0.2, le=3.0,
        description="RC_OVERRIDE_TIME: hold an RC_CHANNELS_OVERRIDE this long, s (ArduPilot's "
        "default is 3 s; MAVProxy and Mission Planner repeat overrides at 10-20 Hz).")
    gcs_timeout_s: float = Field(
        3.0, ge=1.0, le=10.0,
        description="FS_GCS_TIMEOUT: the flying ground station is lost after this long "
        "without its HEARTBEAT, s (ground stations send 1 Hz; ArduPilot's default is 5 s).")
    rcmap_roll: int = Field(1, ge=1, le=8)
    rcmap_pitch: int = Field(2, ge=1, le=8)
    rcmap_throttle: int = Field(3, ge=1, le=8)
    rcmap_yaw: int = Field(4, ge=1, le=8)
    rc_dz_us: int = Field(0, ge=0, le=200, description="RCn_DZ of every channel, us (the "
                          "stick mapping's own deadband applies after it).")
    origin_lat_deg: float = Field(0.0, ge=-90, le=90, description="Latitude of the local "
                                  "frame's origin (home), deg.")
    origin_lon_deg: float = Field(0.0, ge=-180, le=180, description="Longitude of the origin.")
    origin_alt_m: float = Field(0.0, ge=-500, le=9000, description="Origin altitude AMSL, m.")
    button_pulse_s: float = Field(0.1, gt=0, le=1.0, description="Arm/disarm/mode press, s.")
    ack_timeout_s: float = Field(
        1.5, gt=0, le=10, description="Wait this long for the controller to confirm, s.")
    attitude_rate_hz: float = Field(10.0, ge=1, le=50, description="ATTITUDE default rate.")
    heartbeat_rate_hz: float = Field(1.0, ge=0.5, le=5, description="HEARTBEAT rate.")
    status_timeout_s: float = Field(0.5, gt=0, le=5, description="Controller status is stale.")
    imu_timeout_s: float = Field(0.3, gt=0, le=5, description="IMU is stale.")
    truth_timeout_s: float = Field(0.5, gt=0, le=5, description="Sim truth is stale.")
    vehicle_timeout_s: float = Field(
        3.0, gt=0, le=60,
        description="No status or IMU for this long: the vehicle is lost (HEARTBEAT says "
        "UNINIT, a STATUSTEXT says why).")
    attitude_source: str = Field("imu", pattern=r"^(imu|truth)$",
                                 description="IMU fused attitude, or the sim's truth.")
    neutral_tolerance_norm: float = Field(
        0.05, ge=0, le=0.5, description="Sticks count as centred for arming (the controller's).")
    mapping: StickMapping = StickMapping()

    def rcmap(self):  # noqa: ANN201 - RcMap
        return default_rcmap(self.rcmap_roll, self.rcmap_pitch, self.rcmap_throttle,
                             self.rcmap_yaw, self.rc_dz_us)


@dataclass
class PendingAck:
    command: int
    target_system: int
    target_component: int
    deadline_s: float
    done: object  # Callable[[ControllerStatus], bool]
    fail_text: str


@dataclass
class Outbox:
    """What one call produced: MAVLink messages to send, PilotCommands to publish, lines for
    the service's log, and why an input was refused (None if it was taken)."""

    mavlink: list[object] = field(default_factory=list)
    pilot: list[PilotCommand] = field(default_factory=list)
    log: list[str] = field(default_factory=list)
    refused: str | None = None
    stop: list[StopCommand] = field(default_factory=list)


def _next_deadline(deadline_s: float, now_s: float, period_s: float) -> float:
    """The next deadline on a fixed grid (no drift from late ticks); skips missed ones."""
    deadline_s += period_s
    if deadline_s <= now_s:
        deadline_s = now_s + period_s
    return deadline_s


def _rotate(q: tuple[float, float, float, float],
            v: tuple[float, float, float]) -> tuple[float, float, float]:
    """v (body) in the world frame, for a unit quaternion (w, x, y, z) body -> world."""
    w, x, y, z = q
    vx, vy, vz = v
    # t = 2 q_vec x v; v' = v + w t + q_vec x t
    tx, ty, tz = 2 * (y * vz - z * vy), 2 * (z * vx - x * vz), 2 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


class VehicleLink:
    """One vehicle id, one MAVLink system id."""

    def __init__(self, vehicle_id: str, system_id: int, identity: Identity,
                 config: LinkConfig | None = None,
                 initial_mode: Mode = DEFAULT_FLIGHT_MODE,
                 signing_required: bool = False) -> None:
        self.vehicle_id, self.system_id, self.identity = vehicle_id, system_id, identity
        self.config = config or LinkConfig()
        self.mapper = StickMapper(self.config.mapping)
        self.status: ControllerStatus | None = None
        self.status_arrival_s = -1e9
        self.imu: ImuSample | None = None
        self.imu_arrival_s = -1e9
        self.truth: VehicleTruth | None = None
        self.truth_arrival_s = -1e9
        self.selected = initial_mode
        self.origin = messages.Origin(self.config.origin_lat_deg, self.config.origin_lon_deg,
                                      self.config.origin_alt_m)
        stream_rates = rates.Rates()
        stream_rates.intervals_s[rates.MSG_ATTITUDE] = 1.0 / self.config.attitude_rate_hz
        self.params = BridgeParams(system_id, self.config.rcmap(),
                                   self.config.rc_override_time_s, self.config.gcs_timeout_s,
                                   signing_required, stream_rates)
        self.sticks = Sticks()
        self.input_arrival_s = -1e9
        self.input_hold_s = self.config.manual_control_hold_s
        self.pilot_sender: Sender | None = None
        self.overrides: dict[Sender, tuple[tuple[int | None, ...], float]] = {}
        self.station_beats: dict[int, float] = {}
        self.heave_caught = False
        """Armed with the throttle down (copter identity): heave neutral until it is centred."""
        self.buttons: dict[str, object] = {}
        self.button_until_s = -1e9
        self.button_release_s = -1e9
        self.pending: list[PendingAck] = []
        self.seq = 0
        self.stop_seq = 0
        self.last_publish_s = -1e9
        self.next_heartbeat_s = 0.0
        self.ever_seen = False
        self.lost_reported = False
        self.handover_text_s = -1e9
        self._reported: tuple[object, ...] | None = None
        self.counters = {"manual_control": 0, "manual_control_refused": 0,
                         "manual_control_other_sender": 0, "rc_override": 0,
                         "rc_override_refused": 0, "handover_refused": 0, "handovers": 0,
                         "pilot_published": 0, "commands": 0, "commands_refused": 0}

    # --- bus input -------------------------------------------------------------------------
    def on_status(self, status: ControllerStatus, now_s: float) -> Outbox:
        out = Outbox()
        previous = self.status
        self.status, self.status_arrival_s = status, now_s
        mode, armed, failsafe = vehicle_state(status)
        if mode in FLIGHT_MODES:
            self.selected = mode
        if not armed and vehicle_state(previous)[1]:
            self.heave_caught = False  # disarmed: the catch ends with the flight it protected
        key = (mode, armed, failsafe)
        if key != self._reported:
            self._reported = key
            severity, text = messages.mode_text(
                mode, armed, failsafe,
                self.identity.gcs_name(mode, armed and failsafe is not FailsafeState.OK))
            out.mavlink.append(messages.statustext(severity, text))
        if previous is None or previous.window_phase != status.window_phase:
            out.mavlink.append(messages.window_phase(status.header.stamp_s, status.window_phase))
        for ack in list(self.pending):
            if ack.done(status):  # type: ignore[operator]
                self.pending.remove(ack)
                out.mavlink.append(messages.command_ack(
                    ack.command, MAV_RESULT_ACCEPTED, ack.target_system, ack.target_component))
        return out

    def on_imu(self, imu: ImuSample, now_s: float) -> None:
        self.imu, self.imu_arrival_s = imu, now_s

    def on_truth(self, truth: VehicleTruth, now_s: float) -> None:
        self.truth, self.truth_arrival_s = truth, now_s

    def on_station_heartbeat(self, system_id: int, now_s: float) -> None:
        """A ground station's HEARTBEAT: it is alive (whether it sends sticks or not)."""
        self.station_beats[system_id] = now_s

    # --- what the vehicle looks like ------------------------------------------------------
    def seen(self, now_s: float) -> bool:
        last = max(self.status_arrival_s, self.imu_arrival_s)
        return now_s - last <= self.config.vehicle_timeout_s

    def position_fresh(self, now_s: float) -> bool:
        return self.truth is not None and \
            now_s - self.truth_arrival_s <= self.config.truth_timeout_s

    def state(self, now_s: float) -> messages.VehicleState:
        mode, armed, failsafe = vehicle_state(self.status)
        return messages.VehicleState(
            mode=mode, armed=armed, failsafe=failsafe, selected=self.selected,
            imu_fresh=now_s - self.imu_arrival_s <= self.config.imu_timeout_s,
            status_fresh=now_s - self.status_arrival_s <= self.config.status_timeout_s,
            position_fresh=self.position_fresh(now_s),
            lost=not self.seen(now_s))

    def yaw_rad(self) -> float | None:
        if self.imu is not None and self.imu.attitude is not None:
            return euler_from_quaternion(self.imu.attitude)[2]
        return None if self.truth is None else self.truth.yaw_rad

    def attitude_message(self) -> object | None:
        imu, truth = self.imu, self.truth
        if self.config.attitude_source == "imu" and imu is not None and imu.attitude is not None:
            roll, pitch, yaw = euler_from_quaternion(imu.attitude)
            return messages.attitude(imu.header.stamp_s, roll, pitch, yaw, imu.gyro_rad_s)
        if truth is not None:
            return messages.attitude(truth.header.stamp_s, truth.roll_rad, truth.pitch_rad,
                                     truth.yaw_rad, truth.rate_body_rad_s)
        return None

    def _velocity_ned(self) -> tuple[float, float, float] | None:
        truth = self.truth
        return None if truth is None else _rotate(truth.attitude, truth.velocity_body_m_s)

    def build(self, message_id: int, now_s: float) -> object | None:
        """One streamed (or requested) message, or None when there is nothing true to say
        (no position source: no position messages; see SYS_STATUS's ground-truth bit)."""
        state = self.state(now_s)
        truth = self.truth if self.position_fresh(now_s) else None
        if message_id == rates.MSG_HEARTBEAT:
            return messages.heartbeat(self.identity, state)
        if message_id == rates.MSG_SYS_STATUS:
            return messages.sys_status(state)
        if message_id == rates.MSG_ATTITUDE:
            return self.attitude_message()
        if message_id == rates.MSG_EXTENDED_SYS_STATE:
            return messages.extended_sys_state()
        if message_id == rates.MSG_BATTERY_STATUS:
            return messages.battery_status_unknown()
        if message_id == rates.MSG_CURRENT_MODE:
            return messages.current_mode(self.identity, state)
        if message_id == rates.MSG_HOME_POSITION:
            return messages.home_position(self.origin, max(self.status_arrival_s, 0.0))
        if message_id == rates.MSG_VFR_HUD:
            yaw = self.yaw_rad()
            if yaw is None:
                return None
            throttle = 0 if self.status is None else round(
                100 * max(abs(t) for t in self.status.throttle_norm))
            alt = None if truth is None else self.origin.alt_m - truth.position_m[2]
            return messages.vfr_hud(yaw, throttle,
                                    None if truth is None else self._velocity_ned(), alt)
        if truth is None:
            return None
        velocity = self._velocity_ned()
        assert velocity is not None
        if message_id == rates.MSG_LOCAL_POSITION_NED:
            return messages.local_position_ned(truth.header.stamp_s, truth.position_m, velocity)
        if message_id == rates.MSG_GLOBAL_POSITION_INT:
            return messages.global_position_int(truth.header.stamp_s, self.origin,
                                                truth.position_m, velocity, truth.yaw_rad)
        return None

    def periodic(self, now_s: float) -> Outbox:
        """Heartbeat and the streams when due; expired acknowledgements; the keep-alive."""
        out = Outbox()
        seen = self.seen(now_s)
        if seen and not self.ever_seen:
            self.ever_seen = True
        if self.ever_seen:
            if not seen and not self.lost_reported:
                self.lost_reported = True
                text = (f"vehicle {self.vehicle_id} lost: no status or IMU for "
                        f"{self.config.vehicle_timeout_s:g} s")
                out.mavlink.append(messages.statustext(messages.mavlink.MAV_SEVERITY_CRITICAL,
                                                       text))
                out.log.append(text)
            elif seen and self.lost_reported:
                self.lost_reported = False
                text = f"vehicle {self.vehicle_id} back"
                out.mavlink.append(messages.statustext(messages.mavlink.MAV_SEVERITY_NOTICE,
                                                       text))
                out.log.append(text)
            if now_s >= self.next_heartbeat_s:
                self.next_heartbeat_s = _next_deadline(self.next_heartbeat_s, now_s,
                                                       1.0 / self.config.heartbeat_rate_hz)
                out.mavlink.append(messages.heartbeat(self.identity, self.state(now_s)))
                if seen and self.status is not None:
                    out.mavlink.append(messages.window_phase(self.status.header.stamp_s,
                                                             self.status.window_phase))
            due = self.params.rates.due(now_s)
            if seen:
                for message_id in due:
                    message = self.build(message_id, now_s)
                    if message is not None:
                        out.mavlink.append(message)
            elif rates.MSG_SYS_STATUS in due:
                out.mavlink.append(self.build(rates.MSG_SYS_STATUS, now_s))
        for ack in list(self.pending):
            if now_s > ack.deadline_s:
                self.pending.remove(ack)
                self.counters["commands_refused"] += 1
                out.mavlink += [
                    messages.command_ack(ack.command, MAV_RESULT_FAILED, ack.target_system,
                                         ack.target_component),
                    messages.statustext(messages.mavlink.MAV_SEVERITY_WARNING, ack.fail_text)]
        if now_s - self.last_publish_s >= 1.0 / self.config.rate_hz - 1e-4:
            command = self._pilot_command(now_s)
            if command is not None:
                out.pilot.append(command)
        return out

    # --- MAVLink input ----------------------------------------------------------------------
    def _station_alive(self, sender: Sender | None, now_s: float) -> bool:
        if sender is None:
            return False
        beat = self.station_beats.get(sender[0])
        return beat is not None and now_s - beat <= self.params.gcs_timeout_s

    def _input_fresh(self, now_s: float) -> bool:
        return now_s - self.input_arrival_s <= self.input_hold_s

    def _take(self, sticks: Sticks, sender: Sender, hold_s: float, now_s: float,
              kind: str) -> Outbox:
        """New sticks from `sender`: refused while another station's input is fresh; a
        hand-over needs centred sticks and is announced; taken ones go out at once."""
        out = Outbox()
        if self.pilot_sender is not None and sender != self.pilot_sender:
            if self._input_fresh(now_s):
                self.counters["manual_control_other_sender"] += 1
                out.refused = f"{kind} from {sender}: {self.pilot_sender} is flying"
                return out
            if not self._neutral(sticks):
                self.counters["handover_refused"] += 1
                out.refused = (f"station {sender[0]}: centre sticks to take over from "
                               f"{self.pilot_sender[0]}")
                if now_s - self.handover_text_s >= 1.0:
                    self.handover_text_s = now_s
                    out.mavlink.append(messages.statustext(
                        messages.mavlink.MAV_SEVERITY_WARNING, out.refused))
                    out.log.append(out.refused)
                return out
            self.counters["handovers"] += 1
            text = f"station {sender[0]} took over from station {self.pilot_sender[0]}"
            out.mavlink.append(messages.statustext(messages.mavlink.MAV_SEVERITY_NOTICE, text))
            out.log.append(text)
        if not self._input_fresh(now_s) or sender != self.pilot_sender:
            self.mapper.reset()  # a new stream starts from neutral (rate limit)
        if self.heave_caught and sticks.heave_norm >= -self.config.neutral_tolerance_norm:
            self.heave_caught = False
            text = "throttle at centre: heave follows the stick"
            out.mavlink.append(messages.statustext(messages.mavlink.MAV_SEVERITY_INFO, text))
        self.sticks, self.input_arrival_s, self.pilot_sender = sticks, now_s, sender
        self.input_hold_s = hold_s
        command = self._pilot_command(now_s)
        if command is not None:
            out.pilot.append(command)
        return out

    def on_manual_control(self, message: ManualControl, sender: Sender,
                          now_s: float) -> Outbox:
        """Take a MANUAL_CONTROL; `refused` says why when it was not."""
        if message.target != self.system_id:
            return Outbox(refused=f"MANUAL_CONTROL for system {message.target}, "
                          f"not {self.system_id}")
        try:
            sticks = to_raw_sticks(message, self.identity.z_centre_500)
        except ManualControlError as exc:
            self.counters["manual_control_refused"] += 1
            return Outbox(refused=str(exc))
        self.counters["manual_control"] += 1
        return self._take(sticks, sender, self.config.manual_control_hold_s, now_s,
                          "MANUAL_CONTROL")

    def on_rc_override(self, channels: tuple[int, ...], sender: Sender, now_s: float) -> Outbox:
        """Take an RC_CHANNELS_OVERRIDE (chan1..chan18 as sent)."""
        hold_s = self.params.rc_override_time_s
        previous, at_s = self.overrides.get(sender, ((), -1e9))
        if now_s - at_s > hold_s:
            previous = ()  # timed out: every channel released, as ArduPilot's override does
        try:
            state = merge_override(previous, channels)
        except ManualControlError as exc:
            self.counters["rc_override_refused"] += 1
            return Outbox(refused=str(exc))
        self.counters["rc_override"] += 1
        self.overrides[sender] = (state, now_s)
        return self._take(override_sticks(state, self.params.rcmap), sender, hold_s, now_s,
                          "RC_CHANNELS_OVERRIDE")

    def _press(self, now_s: float, **buttons: object) -> None:
        # Held for one pulse, then released for one more: the controller arms on the rising
        # edge, so it must also see the release or the next press would not be an edge.
        # A press during another one adds to it (a mode selected just before arming must not
        # be dropped: both go out in the same commands, and the vehicle arms into that mode).
        held = self.buttons if now_s < self.button_release_s else {}
        if "disarm" in buttons:
            held = {}
        elif "arm" in buttons:
            held = {k: v for k, v in held.items() if k != "disarm"}
        self.buttons = {**held, **buttons}
        self.button_release_s = now_s + self.config.button_pulse_s
        self.button_until_s = now_s + 2 * self.config.button_pulse_s

    def _neutral(self, sticks: Sticks) -> bool:
        shaped = self.mapper.mapping
        probe = Sticks(
            surge_norm=shaped.surge.shape(sticks.surge_norm),
            sway_norm=shaped.sway.shape(sticks.sway_norm),
            heave_norm=shaped.heave.shape(sticks.heave_norm),
            yaw_norm=shaped.yaw.shape(sticks.yaw_norm))
        return sticks_neutral(probe, self.config.neutral_tolerance_norm)  # type: ignore[arg-type]

    def _effective_sticks(self, now_s: float) -> Sticks:
        """What the pilot command carries: the held input, else centred; heave neutral while
        caught after a throttle-down arm."""
        raw = self.sticks if self._input_fresh(now_s) else Sticks()
        if self.heave_caught:
            raw = Sticks(surge_norm=raw.surge_norm, sway_norm=raw.sway_norm,
                            yaw_norm=raw.yaw_norm)
        return raw

    def on_arm(self, arm: bool, target: Sender, now_s: float,
               command: int = MAV_CMD_COMPONENT_ARM_DISARM, force: bool = False) -> Outbox:
        out = Outbox()
        self.counters["commands"] += 1
        if not arm:
            # A disarm is a stop, always sent, status or not: it must never wait for a check.
            kind = "force disarm" if force else "disarm"
            out.stop.append(self._stop(StopAction.DISARM,
                                       f"MAVLink {kind} from {target[0]}/{target[1]}", now_s))
            self._expect(command, target, now_s, lambda s: not vehicle_state(s)[1],
                         f"{kind} not confirmed")
            return out
        if now_s - self.status_arrival_s > self.config.status_timeout_s:
            return self._refuse(out, command, target, MAV_RESULT_FAILED,
                                "no controller status: cannot arm")
        if vehicle_state(self.status)[1]:
            return self._refuse(out, command, target, MAV_RESULT_DENIED,
                                "already armed: nothing changed")
        sticks = self.sticks if self._input_fresh(now_s) else Sticks()
        throttle_down = sticks.heave_norm <= THROTTLE_DOWN_NORM and self._neutral(
            Sticks(surge_norm=sticks.surge_norm, sway_norm=sticks.sway_norm,
                      yaw_norm=sticks.yaw_norm))
        if throttle_down and self.identity.name == "copter":
            self.heave_caught = True
            out.mavlink.append(messages.statustext(
                messages.mavlink.MAV_SEVERITY_INFO,
                "throttle down: heave neutral until it is centred"))
        elif throttle_down:
            return self._refuse(out, command, target, MAV_RESULT_DENIED,
                                "arm refused: throttle down (centre is neutral)")
        elif not self._neutral(sticks):
            return self._refuse(out, command, target, MAV_RESULT_DENIED,
                                "arm refused: centre the sticks")
        self._press(now_s, arm=True)
        self._claim(target, now_s)
        self._expect(command, target, now_s, lambda s: vehicle_state(s)[1],
                     "arm refused by the controller (another pilot?)")
        return out

    def _claim(self, sender: Sender, now_s: float) -> None:
        """A station that arms or disarms with no other station flying becomes the pilot (its
        heartbeats then hold centred sticks)."""
        if self.pilot_sender is None or not self._input_fresh(now_s):
            if self.pilot_sender is not None and sender != self.pilot_sender \
                    and self._station_alive(self.pilot_sender, now_s):
                return
            self.pilot_sender = sender

    def on_mode(self, custom_mode: int, target: Sender, now_s: float,
                command: int) -> Outbox:
        out = Outbox()
        self.counters["commands"] += 1
        mode = self.identity.requested_mode(custom_mode)
        if mode is None:
            return self._refuse(out, command, target, MAV_RESULT_DENIED,
                                f"mode {custom_mode} cannot be selected")
        if now_s - self.status_arrival_s > self.config.status_timeout_s:
            return self._refuse(out, command, target, MAV_RESULT_FAILED,
                                "no controller status: cannot change mode")
        # Armed or not, the status shows the flight mode (disarmed: the one it arms into), and
        # a mode command never arms (the controller's rule).
        self._press(now_s, mode_request=mode)
        self._expect(command, target, now_s, lambda s: vehicle_state(s)[0] is mode,
                     f"mode {mode.value} not confirmed")
        return out

    def on_terminate(self, terminate: bool, target: Sender, now_s: float) -> Outbox:
        """DO_FLIGHTTERMINATION: param1 >= 0.5 stops everything and latches until the controller
        restarts; a request to lift it is refused (there is no in-flight way back)."""
        out = Outbox()
        self.counters["commands"] += 1
        command = MAV_CMD_DO_FLIGHTTERMINATION
        if not terminate:
            return self._refuse(out, command, target, MAV_RESULT_DENIED,
                                "termination is lifted only by restarting the controller")
        out.stop.append(self._stop(StopAction.TERMINATE,
                                   f"MAVLink flight termination from {target[0]}/{target[1]}",
                                   now_s))
        self._expect(command, target, now_s, lambda s: not vehicle_state(s)[1],
                     "termination not confirmed")
        return out

    def _stop(self, action: StopAction, reason: str, now_s: float) -> StopCommand:
        seq, self.stop_seq = self.stop_seq, self.stop_seq + 1
        return StopCommand(header=Header(source=PILOT_SOURCE, seq=seq, stamp_s=max(now_s, 0.0)),
                           action=action, reason=reason)

    def _refuse(self, out: Outbox, command: int, target: Sender, result: int,
                text: str) -> Outbox:
        self.counters["commands_refused"] += 1
        out.mavlink += [messages.command_ack(command, result, *target),
                        messages.statustext(messages.mavlink.MAV_SEVERITY_WARNING, text)]
        return out

    def _expect(self, command: int, target: Sender, now_s: float, done: object,
                fail_text: str) -> None:
        self.pending = [p for p in self.pending if p.command != command]
        self.pending.append(PendingAck(command, target[0], target[1],
                                       now_s + self.config.ack_timeout_s, done, fail_text))

    # --- PilotCommand out -------------------------------------------------------------------
    def _pilot_command(self, now_s: float) -> PilotCommand | None:
        """The command for now, or None: silent when no input is held, no button is pressed
        and the flying station is not alive on an armed vehicle."""
        flying = self._input_fresh(now_s)
        pressing = now_s < self.button_until_s
        holding = self._station_alive(self.pilot_sender, now_s) and vehicle_state(
            self.status)[1]
        if not (flying or pressing or holding):
            return None  # silence: the controller's pilot-loss failsafe is the judge
        raw = self._effective_sticks(now_s)
        if now_s >= self.button_release_s:
            self.buttons = {}
        mapped = self.mapper.apply(now_s, Sticks(
            surge_norm=raw.surge_norm, sway_norm=raw.sway_norm, heave_norm=raw.heave_norm,
            yaw_norm=raw.yaw_norm, arm=bool(self.buttons.get("arm")),
            disarm=bool(self.buttons.get("disarm")),
            mode_request=self.buttons.get("mode_request")))  # type: ignore[arg-type]
        self.last_publish_s = now_s
        self.counters["pilot_published"] += 1
        return self.command(mapped, now_s)

    def command(self, mapped: Sticks, now_s: float) -> PilotCommand:
        seq, self.seq = self.seq, self.seq + 1
        return PilotCommand(
            header=Header(source=PILOT_SOURCE, seq=seq, stamp_s=max(now_s, 0.0)),
            surge_norm=mapped.surge_norm, sway_norm=mapped.sway_norm,
            heave_norm=mapped.heave_norm, yaw_norm=mapped.yaw_norm, arm=mapped.arm,
            disarm=mapped.disarm, mode_request=mapped.mode_request)

    def final_command(self, now_s: float) -> PilotCommand | None:
        """A neutral command on exit, if this bridge was the one publishing lately."""
        if now_s - self.last_publish_s > 1.0:
            return None
        return self.command(Sticks(), now_s)
