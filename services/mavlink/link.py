"""One vehicle as a MAVLink system: state kept from the bus, and what MAVLink input means.

Pure: no zenoh, no socket, no wall clock; every method takes `now_s` (the bridge's monotonic
clock). The service shell feeds it bus messages and decoded MAVLink messages, publishes the
PilotCommands it returns and sends the MAVLink messages it returns.

Pilot input rules (the pilot service's, so a ground station is one more pilot source):
- MANUAL_CONTROL goes through the pilot service's StickMapper (deadband, expo, rate limit) and
  is published as PilotCommand at `rate_hz` while the latest MANUAL_CONTROL is younger than
  `manual_control_hold_s` (ground stations send 5-25 Hz). After that the bridge publishes
  nothing, so the controller's own pilot-loss failsafe (pilot_timeout_s) fires: the bridge
  never holds a stale stick.
- Arm and mode changes are button presses: `button_pulse_s` of commands with the button held,
  then released (the controller arms on the rising edge, sticks centred). A mode command never
  arms: disarmed, it only selects the mode the vehicle arms into.
- Disarm, force disarm (param2 21196) and DO_FLIGHTTERMINATION are a StopCommand on the stop
  topic, which the controller honours whoever holds the vehicle (another pilot, or nobody).
- Every COMMAND_ACK tells the truth: ACCEPTED only once the controller's status shows the
  change; an arm of an armed vehicle changes nothing and is DENIED; FAILED after
  `ack_timeout_s` without the change.
- Only one ground station flies: MANUAL_CONTROL from a second sender is ignored while the first
  one's input is fresh.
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
from services.mavlink import messages
from services.mavlink.modes import Identity
from services.mavlink.sticks import ManualControl, ManualControlError, to_raw_sticks
from services.pilot.inputs import RawSticks, Sticks
from services.pilot.mapping import StickMapper, StickMapping

PILOT_SOURCE = "mavlink"
MAV_CMD_COMPONENT_ARM_DISARM = 400
MAV_CMD_DO_SET_MODE = 176
MAV_CMD_DO_FLIGHTTERMINATION = 185
FORCE_DISARM_MAGIC = 21196
"""MAV_CMD_COMPONENT_ARM_DISARM param2 that forces a disarm (ArduPilot's)."""
MAVLINK_MSG_ID_SET_MODE = 11
MAV_RESULT_ACCEPTED, MAV_RESULT_DENIED, MAV_RESULT_FAILED = 0, 2, 4


class LinkConfig(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    rate_hz: float = Field(50.0, ge=10, le=200, description="PilotCommand rate while flying.")
    manual_control_hold_s: float = Field(
        0.3, gt=0, le=1.0,
        description="Republish the latest MANUAL_CONTROL for this long, s; QGC sends ~5 Hz with "
        "the sticks still, so this spans its gaps; after it the bridge falls silent.")
    button_pulse_s: float = Field(0.1, gt=0, le=1.0, description="Arm/disarm/mode press, s.")
    ack_timeout_s: float = Field(
        1.5, gt=0, le=10, description="Wait this long for the controller to confirm, s.")
    attitude_rate_hz: float = Field(10.0, ge=1, le=50, description="ATTITUDE rate.")
    heartbeat_rate_hz: float = Field(1.0, ge=0.5, le=5, description="HEARTBEAT/SYS_STATUS rate.")
    status_timeout_s: float = Field(0.5, gt=0, le=5, description="Controller status is stale.")
    imu_timeout_s: float = Field(0.3, gt=0, le=5, description="IMU is stale.")
    vehicle_timeout_s: float = Field(
        3.0, gt=0, le=60,
        description="No status or IMU for this long: stop the HEARTBEAT (the ground station "
        "then says the link is lost, which is the truth).")
    attitude_source: str = Field("imu", pattern=r"^(imu|truth)$",
                                 description="IMU fused attitude, or the sim's truth.")
    neutral_tolerance_norm: float = Field(
        0.05, ge=0, le=0.5, description="Sticks count as centred for arming (the controller's).")
    mapping: StickMapping = StickMapping()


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
    """What one call produced: MAVLink messages to send and PilotCommands to publish."""

    mavlink: list[object] = field(default_factory=list)
    pilot: list[PilotCommand] = field(default_factory=list)
    stop: list[StopCommand] = field(default_factory=list)


def _next_deadline(deadline_s: float, now_s: float, period_s: float) -> float:
    """The next deadline on a fixed grid (no drift from late ticks); skips missed ones."""
    deadline_s += period_s
    if deadline_s <= now_s:
        deadline_s = now_s + period_s
    return deadline_s


class VehicleLink:
    """One vehicle id, one MAVLink system id."""

    def __init__(self, vehicle_id: str, system_id: int, identity: Identity,
                 config: LinkConfig | None = None,
                 initial_mode: Mode = DEFAULT_FLIGHT_MODE) -> None:
        self.vehicle_id, self.system_id, self.identity = vehicle_id, system_id, identity
        self.config = config or LinkConfig()
        self.mapper = StickMapper(self.config.mapping)
        self.status: ControllerStatus | None = None
        self.status_arrival_s = -1e9
        self.imu: ImuSample | None = None
        self.imu_arrival_s = -1e9
        self.truth: VehicleTruth | None = None
        self.selected = initial_mode
        self.sticks = RawSticks()
        self.manual_arrival_s = -1e9
        self.manual_sender: tuple[int, int] | None = None
        self.buttons: dict[str, object] = {}
        self.button_until_s = -1e9
        self.button_release_s = -1e9
        self.pending: list[PendingAck] = []
        self.seq = 0
        self.stop_seq = 0
        self.last_publish_s = -1e9
        self.flying_on_input = False
        self.next_heartbeat_s = 0.0
        self.next_attitude_s = 0.0
        self._reported: tuple[object, ...] | None = None
        self.counters = {"manual_control": 0, "manual_control_refused": 0,
                         "manual_control_other_sender": 0, "pilot_published": 0,
                         "commands": 0, "commands_refused": 0}

    # --- bus input -------------------------------------------------------------------------
    def on_status(self, status: ControllerStatus, now_s: float) -> Outbox:
        out = Outbox()
        previous = self.status
        self.status, self.status_arrival_s = status, now_s
        self.selected = status.flight_mode
        key = (status.flight_mode, status.arming, status.failsafe)
        if key != self._reported:
            self._reported = key
            severity, text = messages.mode_text(
                status.flight_mode, status.armed, status.failsafe,
                self.identity.gcs_name(status.flight_mode,
                                       status.armed and not status.motors_live))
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
        self.truth = truth

    # --- what the vehicle looks like ------------------------------------------------------
    def seen(self, now_s: float) -> bool:
        last = max(self.status_arrival_s, self.imu_arrival_s)
        return now_s - last <= self.config.vehicle_timeout_s

    def state(self, now_s: float) -> messages.VehicleState:
        status = self.status
        return messages.VehicleState(
            flight_mode=status.flight_mode if status else self.selected,
            armed=bool(status and status.armed),
            failsafe=status.failsafe if status else FailsafeState.OK,
            imu_fresh=now_s - self.imu_arrival_s <= self.config.imu_timeout_s,
            status_fresh=now_s - self.status_arrival_s <= self.config.status_timeout_s,
        )

    def attitude_message(self) -> object | None:
        imu, truth = self.imu, self.truth
        if self.config.attitude_source == "imu" and imu is not None and imu.attitude is not None:
            roll, pitch, yaw = euler_from_quaternion(imu.attitude)
            return messages.attitude(imu.header.stamp_s, roll, pitch, yaw, imu.gyro_rad_s)
        if truth is not None:
            return messages.attitude(truth.header.stamp_s, truth.roll_rad, truth.pitch_rad,
                                     truth.yaw_rad, truth.rate_body_rad_s)
        return None

    def periodic(self, now_s: float) -> Outbox:
        """Heartbeat, SYS_STATUS, ATTITUDE when due; expired acknowledgements; pilot commands."""
        out = Outbox()
        if self.seen(now_s):
            if now_s >= self.next_heartbeat_s:
                self.next_heartbeat_s = _next_deadline(self.next_heartbeat_s, now_s,
                                                       1.0 / self.config.heartbeat_rate_hz)
                state = self.state(now_s)
                out.mavlink += [messages.heartbeat(self.identity, state),
                                messages.sys_status(state)]
                if self.status is not None:
                    out.mavlink.append(messages.window_phase(self.status.header.stamp_s,
                                                             self.status.window_phase))
            if now_s >= self.next_attitude_s:
                self.next_attitude_s = _next_deadline(self.next_attitude_s, now_s,
                                                      1.0 / self.config.attitude_rate_hz)
                message = self.attitude_message()
                if message is not None:
                    out.mavlink.append(message)
        for ack in list(self.pending):
            if now_s > ack.deadline_s:
                self.pending.remove(ack)
                self.counters["commands_refused"] += 1
                out.mavlink += [
                    messages.command_ack(ack.command, MAV_RESULT_FAILED, ack.target_system,
                                         ack.target_component),
                    messages.statustext(messages.mavlink.MAV_SEVERITY_WARNING, ack.fail_text)]
        command = self._pilot_command(now_s)
        if command is not None:
            out.pilot.append(command)
        return out

    # --- MAVLink input ----------------------------------------------------------------------
    def on_manual_control(self, message: ManualControl, sender: tuple[int, int],
                          now_s: float) -> str | None:
        """Take a MANUAL_CONTROL; returns why it was refused, or None."""
        if message.target != self.system_id:
            return f"MANUAL_CONTROL for system {message.target}, not {self.system_id}"
        fresh = now_s - self.manual_arrival_s <= self.config.manual_control_hold_s
        if fresh and self.manual_sender is not None and sender != self.manual_sender:
            self.counters["manual_control_other_sender"] += 1
            return f"MANUAL_CONTROL from {sender}: {self.manual_sender} is flying"
        try:
            sticks = to_raw_sticks(message, self.identity.z_centre_500)
        except ManualControlError as exc:
            self.counters["manual_control_refused"] += 1
            return str(exc)
        self.counters["manual_control"] += 1
        if not fresh:
            self.mapper.reset()  # a new stream starts from neutral (rate limit)
        self.sticks, self.manual_arrival_s, self.manual_sender = sticks, now_s, sender
        return None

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

    def _mapped_now_neutral(self) -> bool:
        shaped = self.mapper.mapping
        probe = Sticks(
            surge_norm=shaped.surge.shape(self.sticks.surge_norm),
            sway_norm=shaped.sway.shape(self.sticks.sway_norm),
            heave_norm=shaped.heave.shape(self.sticks.heave_norm),
            yaw_norm=shaped.yaw.shape(self.sticks.yaw_norm))
        return sticks_neutral(probe, self.config.neutral_tolerance_norm)  # type: ignore[arg-type]

    def on_arm(self, arm: bool, target: tuple[int, int], now_s: float,
               command: int = MAV_CMD_COMPONENT_ARM_DISARM, force: bool = False) -> Outbox:
        out = Outbox()
        self.counters["commands"] += 1
        if not arm:
            # A disarm is always sent, status or not: a stop must never wait for a check.
            kind = "force disarm" if force else "disarm"
            out.stop.append(self._stop(StopAction.DISARM, f"MAVLink {kind} from "
                                       f"{target[0]}/{target[1]}", now_s))
            self._expect(command, target, now_s, lambda s: not s.armed, f"{kind} not confirmed")
            return out
        if now_s - self.status_arrival_s > self.config.status_timeout_s:
            return self._refuse(out, command, target, MAV_RESULT_FAILED,
                                "no controller status: cannot arm")
        if self.status is not None and self.status.armed:
            return self._refuse(out, command, target, MAV_RESULT_DENIED,
                                "already armed: nothing changed")
        fresh = now_s - self.manual_arrival_s <= self.config.manual_control_hold_s
        if fresh and not self._mapped_now_neutral():
            return self._refuse(out, command, target, MAV_RESULT_DENIED,
                                "arm refused: centre the sticks")
        self._press(now_s, arm=True)
        self._expect(command, target, now_s, lambda s: s.armed,
                     "arm refused by the controller (another pilot? terminated?)")
        return out

    def on_terminate(self, terminate: bool, target: tuple[int, int], now_s: float) -> Outbox:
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
        self._expect(command, target, now_s, lambda s: not s.armed,
                     "termination not confirmed")
        return out

    def _stop(self, action: StopAction, reason: str, now_s: float) -> StopCommand:
        seq, self.stop_seq = self.stop_seq, self.stop_seq + 1
        return StopCommand(header=Header(source=PILOT_SOURCE, seq=seq, stamp_s=max(now_s, 0.0)),
                           action=action, reason=reason)

    def on_mode(self, custom_mode: int, target: tuple[int, int], now_s: float,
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
        self._expect(command, target, now_s, lambda s: s.flight_mode is mode,
                     f"mode {mode.value} not confirmed")
        return out

    def _refuse(self, out: Outbox, command: int, target: tuple[int, int], result: int,
                text: str) -> Outbox:
        self.counters["commands_refused"] += 1
        out.mavlink += [messages.command_ack(command, result, *target),
                        messages.statustext(messages.mavlink.MAV_SEVERITY_WARNING, text)]
        return out

    def _expect(self, command: int, target: tuple[int, int], now_s: float, done: object,
                fail_text: str) -> None:
        self.pending = [p for p in self.pending if p.command != command]
        self.pending.append(PendingAck(command, target[0], target[1],
                                       now_s + self.config.ack_timeout_s, done, fail_text))

    # --- PilotCommand out -------------------------------------------------------------------
    def _pilot_command(self, now_s: float) -> PilotCommand | None:
        flying = now_s - self.manual_arrival_s <= self.config.manual_control_hold_s
        pressing = now_s < self.button_until_s
        if not flying and not pressing:
            self.flying_on_input = False
            return None  # silence: the controller's pilot-loss failsafe is the judge
        if now_s - self.last_publish_s < 1.0 / self.config.rate_hz - 1e-4:
            return None
        raw = self.sticks if flying else RawSticks()
        if now_s >= self.button_release_s:
            self.buttons = {}
        mapped = self.mapper.apply(now_s, RawSticks(
            surge_norm=raw.surge_norm, sway_norm=raw.sway_norm, heave_norm=raw.heave_norm,
            yaw_norm=raw.yaw_norm, arm=bool(self.buttons.get("arm")),
            disarm=bool(self.buttons.get("disarm")),
            mode_request=self.buttons.get("mode_request")))  # type: ignore[arg-type]
        self.last_publish_s, self.flying_on_input = now_s, flying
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
