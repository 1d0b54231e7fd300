"""The pilot service: polls an input source, maps it, publishes PilotCommand at 50 Hz and on change.

Safety: a neutral command (sticks centred, no buttons) is published when the source ends, when
a joystick is unplugged (the source returns neutral), and when the service exits for any reason.
In lockstep it answers each sim truth sample with the command for that sample's time, so a
scripted or synthetic flight is deterministic over the real Zenoh path.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator
from pydantic_core import InitErrorDetails, PydanticCustomError

from schemas.common import Header, VehicleId
from schemas.health import ServiceState
from schemas.pilot import PilotCommand
from schemas.stop import StopAction, StopCommand
from schemas.topics import CONTROLLER_STATUS, PILOT_COMMAND, SIM_TRUTH, STOP
from schemas.truth import VehicleTruth
from services.common.bus import Bus
from services.common.config import ConfigError
from services.common.runtime import (
    DeadlineLoop,
    SequenceCounter,
    ServiceRuntime,
    WaitTimeout,
    wait_until_seen,
)
from services.pilot.inputs import (
    FliesThroughARing,
    PilotSource,
    SeesTheVehicle,
    ShowsStatus,
    Sticks,
)
from services.pilot.mapping import StickMapper, StickMapping
from services.pilot.ring import TargetRing
from services.pilot.script import SHIPPED_MANEUVERS_DIR
from services.plugins import input_usage, pilot_inputs

log = logging.getLogger("pilot")


class PilotConfig(BaseModel):
    # extra="allow" only for a plugin input kind's own table (`[synthetic]`, `--set
    # synthetic.seed=7`), which `_input_tables` validates with the kind's `settings` model; every
    # other unknown key it refuses, as extra="forbid" would.
    model_config = ConfigDict(frozen=True, extra="allow")

    vehicle_id: VehicleId = "blimp1"
    input: str = Field(f"script:{SHIPPED_MANEUVERS_DIR / 'default.txt'}",
                       description="script:FILE, keyboard, joystick[:DEVICE], or a plugin's "
                                   "kind (the lab's synthetic[:N]).")
    rate_hz: float = Field(50.0, ge=10, le=500, description="Fixed publish rate.")
    poll_rate_hz: float = Field(200.0, ge=10, le=1000, description="Input poll rate.")
    lockstep: bool = False
    wait_for_vehicle: bool = Field(
        False, description="Start the input's clock at the controller's first status (sim)."
    )
    mapping: StickMapping = StickMapping()
    ring: TargetRing = Field(
        TargetRing(centre_ned_m=(4.5, 2.5, -1.5), radius_m=0.5,
                   normal_ned=(4.5, 2.5, 0.0)),
        description="The pilot's target ring (centre NED, radius, passage direction): the lab's "
                    "synthetic pilot flies to it.")
    exit_when_done: bool = Field(
        False, description="Exit (code 0) once the input ended: the sim ends the session then.")
    done_grace_s: float = Field(
        1.0, ge=0, le=10, description="Neutral sticks published this long before exiting, s.")

    @model_validator(mode="before")
    @classmethod
    def _input_tables(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        unknown = [key for key in data if key not in cls.model_fields]
        if not unknown:
            return data
        settings_of = {name: kind.settings for name, kind in pilot_inputs().items()
                       if getattr(kind, "settings", None) is not None}
        tables = dict(data)
        errors: list[InitErrorDetails] = []
        for key in unknown:
            model = settings_of.get(key)
            if model is not None:
                try:
                    tables[key] = model.model_validate(data[key])
                except ValidationError as exc:
                    errors += [_error(str(e["type"]), e["msg"], (key, *e["loc"]), e["input"])
                               for e in exc.errors()]
                continue
            moved = _moved_setting(key, settings_of)
            if moved is None:
                errors.append(InitErrorDetails(type="extra_forbidden", loc=(key,),
                                               input=data[key]))
            else:
                errors.append(_error("moved_setting", moved, (key,), data[key]))
        if errors:
            raise ValidationError.from_exception_data(cls.__name__, errors)
        return tables

    def input_settings(self, kind: str) -> Any:
        """The `[kind]` table of a plugin input kind, as its `settings` model validated it;
        None when the config has none (the kind then uses its model's defaults)."""
        return (self.model_extra or {}).get(kind)


def _error(kind: str, message: str, loc: tuple[str | int, ...], value: Any) -> InitErrorDetails:
    # no context given, so the message is kept as it is (braces included), not formatted
    return InitErrorDetails(type=PydanticCustomError(kind, message), loc=loc, input=value)


def _moved_setting(key: str, settings_of: dict[str, type[BaseModel]]) -> str | None:
    """Where a `KIND_NAME` key went once a kind's settings became its own table (the synthetic
    pilot's `synthetic_seed` is `synthetic.seed`), for a one-line error; None if nowhere."""
    for kind, model in settings_of.items():
        name = key.removeprefix(f"{kind}_")
        if name != key and name in model.model_fields:
            return (f"moved to the {kind} input's own settings: --set {kind}.{name}=VALUE "
                    f"(`{name}` in a [{kind}] table of a config file)")
    return None


def make_source(config: PilotConfig) -> PilotSource:
    kind, _, arg = config.input.partition(":")
    if kind == "script":
        from services.pilot.script import ScriptSource, load_maneuver

        return ScriptSource(load_maneuver(Path(arg)), start_t_s=0.0 if config.lockstep else None)
    if kind == "keyboard":
        from services.pilot.keyboard import KEY_HELP, KeyboardSource

        source = KeyboardSource()
        log.info("keyboard pilot (latching sticks): %s", " ".join(KEY_HELP.split()))
        return source
    if kind == "joystick":
        from services.pilot.joystick import JoystickSource

        return JoystickSource(device=arg or None)
    plugin = pilot_inputs().get(kind)
    if plugin is not None:  # a kind an installed plugin adds (the lab's synthetic pilots)
        return plugin.make_source(arg, config)
    raise ConfigError(f"--input {config.input!r}: use {input_usage()}")


TASK_DONE = "task done: "
"""Prefix of the log line that tells `blimp sim` the pilot's task ended (services.sim reads it)."""


def task_summary(source: PilotSource, t_s: float) -> str:
    """What ended the input, for the one-line session summary."""
    if isinstance(source, FliesThroughARing):
        passed = source.passed_t_s
        if passed is not None:
            return f"ring passed at t={passed:.1f} s"
        return f"ring not passed; gave up at t={t_s:.1f} s"
    kind = type(source).__name__.removesuffix("Source").lower() or "input"
    return f"{kind} ended at t={t_s:.1f} s"


def to_command(mapped: Sticks, seq: int, stamp_s: float) -> PilotCommand:
    return PilotCommand(
        header=Header(source="pilot", seq=seq, stamp_s=stamp_s),
        surge_norm=mapped.surge_norm, sway_norm=mapped.sway_norm, heave_norm=mapped.heave_norm,
        yaw_norm=mapped.yaw_norm, arm=mapped.arm, disarm=mapped.disarm,
        mode_request=mapped.mode_request,
    )


def run(config: PilotConfig, bus: Bus, runtime: ServiceRuntime, source: PilotSource) -> int:
    publisher = bus.publisher(PILOT_COMMAND)
    stop_publisher = bus.publisher(STOP)
    stop_seq = SequenceCounter()
    seq = SequenceCounter()
    mapper = StickMapper(config.mapping)
    runtime.counters.update(published=0, source_ended=0, stops_sent=0)
    ended = threading.Event()
    lock = threading.Lock()
    last: dict[str, Any] = {"stamp": -1.0, "command": None}

    def publish(mapped: Sticks, stamp_s: float) -> PilotCommand:
        if mapped.disarm and not last.get("disarm"):
            # The disarm (and emergency-stop) button goes out as a stop first: the controller
            # honours it whoever holds the vehicle, at its arrival.
            stop_publisher.put(StopCommand(
                header=Header(source="pilot", seq=stop_seq(), stamp_s=stamp_s),
                action=StopAction.DISARM, reason="pilot's disarm / emergency-stop button"))
            runtime.counters["stops_sent"] += 1
        last["disarm"] = mapped.disarm
        command = to_command(mapped, seq(), stamp_s)
        publisher.put(command)
        runtime.counters["published"] += 1
        return command

    done: dict[str, float | str] = {}

    def sample(t_s: float) -> Sticks:
        raw = None if ended.is_set() else source.poll(t_s)
        if raw is None:
            if not ended.is_set():
                ended.set()
                runtime.counters["source_ended"] = 1
                done.update(t_s=t_s, what=task_summary(source, t_s))
                log.info("input ended; holding neutral")
            raw = Sticks.neutral()
        return mapper.apply(t_s, raw)

    quits = getattr(source, "quits_when_input_ends", False)

    def finished(now_s: float) -> bool:
        """With exit_when_done: the input ended and neutral was held for the grace time. A
        source whose end is the user quitting (Ctrl-D at the keyboard) finishes at once."""
        if quits and ended.is_set():
            log.info("%s%s", TASK_DONE, done.get("what", "input ended"))
            return True
        if not (config.exit_when_done and ended.is_set()):
            return False
        if now_s - float(done.get("t_s", now_s)) < config.done_grace_s:
            return False
        log.info("%s%s", TASK_DONE, done.get("what", "input ended"))
        return True

    observe = source.observe if isinstance(source, SeesTheVehicle) else None

    def on_truth(truth: VehicleTruth, _key: str) -> None:
        if runtime.stop.is_set():
            return  # after the final neutral command nothing may be published
        with lock:
            stamp = truth.header.stamp_s
            if config.lockstep and stamp <= last["stamp"] + 1e-12:
                if last["command"] is not None:  # a repeated sample: answer again
                    publisher.put(last["command"])
                return
            if observe is not None:
                observe(truth)
            if config.lockstep:
                last["stamp"] = stamp
                last["command"] = publish(sample(stamp), stamp)

    if config.lockstep or observe is not None:
        bus.subscribe(SIM_TRUTH, on_truth)
    if isinstance(source, ShowsStatus):  # the keyboard UI shows the vehicle's mode and window
        bus.subscribe(CONTROLLER_STATUS, lambda status, _key: source.observe_status(status))
    runtime.start()
    runtime.set_state(ServiceState.RUNNING)
    start = time.monotonic()
    try:
        if config.wait_for_vehicle and not config.lockstep:
            # A scripted arm press at t=0 must not pass before the controller is stepping.
            try:
                if not wait_until_seen(bus, CONTROLLER_STATUS, bool, lambda m: "controller",
                                       60.0, runtime.stop, "the controller's status"):
                    return 0
            except WaitTimeout as exc:
                log.error("%s", exc)
                return 3
            start = time.monotonic()
        if config.lockstep:
            while not runtime.stop.wait(0.1):
                with lock:
                    if finished(max(last["stamp"], 0.0)):
                        break
            return 0
        poll = DeadlineLoop(1.0 / config.poll_rate_hz)
        publish_period = 1.0 / config.rate_hz
        previous: Sticks | None = None
        last_publish = -1.0
        while poll.wait(runtime.stop):
            now = time.monotonic() - start
            with lock:
                mapped = sample(now)
            if mapped != previous or now - last_publish >= publish_period - 1e-4:
                publish(mapped, now)
                previous, last_publish = mapped, now
            if finished(now):
                break
        return 0
    finally:
        try:
            runtime.stop.set()
            with lock:
                # Lockstep stamps are sim time: a wall-clock stamp would lie in the sim's future.
                final_stamp = (max(last["stamp"], 0.0) if config.lockstep
                               else time.monotonic() - start)
                publish(Sticks(), final_stamp)
        finally:
            source.close()
            runtime.shutdown()
