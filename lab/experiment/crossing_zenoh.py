"""The crossing flight over real Zenoh processes: `blimp sim --lockstep`, recorded and checked.

`run_flight_zenoh` flies the same flight as crossing.py's in-process one over the real services
and raises `LockstepDivergence` rather than return a flight that may differ from the
deterministic one (crossing.py's docstring says how both transports agree); `replay_pilot`
replays the deterministic pilot on the recorded truth for its intention events and checks
that it gives the recorded sticks.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from lab.experiment.crossing import (
    REPO_ROOT,
    CrossingConfig,
    _assemble,
    pilot_seed,
    synthetic_input,
)
from lab.experiment.flightlog import FlightLog
from lab.experiment.variants import VARIANTS
from lab.pilots.kinds import DEFAULT_PILOT_KIND
from lab.pilots.synthetic_source import make_synthetic_source
from schemas.common import Mode
from schemas.controller import ControllerStatus
from schemas.pilot import PilotCommand
from schemas.truth import VehicleTruth
from services.common.vehicle import VehicleParams
from services.driver.plant import PlantConfig
from services.pilot.inputs import Sticks
from services.pilot.mapping import StickMapper
from services.pilot.service import to_command


def replay_pilot(config: CrossingConfig, participant: int, seed: int, pilot_kind: str,
                 truths: list[VehicleTruth]) -> tuple[list[PilotCommand], list[float],
                                                      float | None]:
    """The deterministic pilot fed the recorded truth as the pilot service feeds it: its mapped
    commands, intention events and release time."""
    pilot_cfg = config.pilot_config(participant, seed, pilot_kind=pilot_kind)
    source = make_synthetic_source(pilot_cfg.input.partition(":")[2], pilot_cfg)
    mapper = StickMapper(pilot_cfg.mapping)
    commands = []
    for k, truth in enumerate(truths):
        t = truth.header.stamp_s
        source.observe(truth)
        raw = source.poll(t) or Sticks.neutral()
        commands.append(to_command(mapper.apply(t, raw), k, t))
    return commands, list(source.pilot.intention_events_t_s), source.pilot.passed_t_s


# --- over Zenoh ------------------------------------------------------------------------------
def sim_argv(config: CrossingConfig, participant: int, mode: Mode | str, seed: int,
             duration_s: float, vehicle_id: str, connect: str,
             pilot_kind: str = DEFAULT_PILOT_KIND) -> list[str]:
    """`blimp sim --lockstep` for one flight (pilot ring, seed and controller params via --set)."""
    label = mode.value if isinstance(mode, Mode) else mode
    variant = VARIANTS[label]
    ring = config.ring(seed)
    pilot_sets = [
        f"ring.centre_ned_m={json.dumps(list(ring.centre_ned_m))}",
        f"ring.radius_m={json.dumps(ring.radius_m)}",
        f"ring.normal_ned={json.dumps(list(ring.normal_ned))}",
        f"synthetic.seed={pilot_seed(participant, seed)}",
        "exit_when_done=false",  # the flight lasts --duration, as in process
    ]
    argv = [sys.executable, "-m", "services.cli", "sim", "--lockstep", "--no-telemetry",
            "--duration", repr(duration_s), "--flight-mode", variant.mode.value,
            "--pilot", synthetic_input(participant, pilot_kind), "--seed", str(seed),
            "--vehicle-id", vehicle_id, "--connect", connect]
    for s in pilot_sets:
        argv += ["--pilot-set", s]
    for key, value in {**config.controller_params, **variant.params}.items():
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


def run_flight_zenoh(config: CrossingConfig, participant: int, mode: Mode | str, seed: int,
                     log_path: Path | None = None,
                     pilot_kind: str = DEFAULT_PILOT_KIND) -> FlightLog:
    """The same flight over real Zenoh processes (`blimp sim --lockstep`), recorded and cut."""
    label = mode.value if isinstance(mode, Mode) else mode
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
    argv = sim_argv(config, participant, label, seed, duration, vehicle_id,
                    f"tcp/127.0.0.1:{port}", pilot_kind)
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
            raise RuntimeError(f"zenoh flight {participant}/{label}/{seed} timed out "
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
    name = f"zenoh flight {participant}/{label}/{seed} ({pilot_kind} pilot)"
    stamps = sorted(set(topics["truth"]) & set(topics["imu"]) & set(topics["pilot"])
                    & set(topics["status"]))
    check_zenoh_recording(name, config, stamps, heartbeats, waits)
    n_expected = int(round(duration * config.imu_rate_hz)) + 1
    first = stamps[0]
    truths = [topics["truth"][s] for s in stamps]
    pilots = [topics["pilot"][s] for s in stamps]
    replayed, events, release = replay_pilot(config, participant, seed, pilot_kind, truths)
    if any(_axes(a) != _axes(b) for a, b in zip(replayed, pilots, strict=True)):
        raise LockstepDivergence(f"{name}: the pilot replayed on the recorded truth does not give "
                                 "the recorded sticks; its intention events would not be its own")
    log = _assemble(config, participant, label, seed, "zenoh", truths,
                    [topics["imu"][s] for s in stamps], pilots,
                    [topics["status"][s] for s in stamps], VehicleParams(), pilot_kind,
                    events, release)
    check_zenoh_recording(name, config, stamps, heartbeats, waits, log.t, log.passed_t_s)
    log.extra.update(first_stamp_s=first, complete_samples=len(stamps),
                     expected_samples=n_expected, kept_samples=len(log),
                     controller_heartbeats=heartbeats, lockstep_pilot_waits=waits)
    return log


def _axes(cmd: PilotCommand) -> tuple[float, float, float, float, bool, bool]:
    return (cmd.surge_norm, cmd.sway_norm, cmd.heave_norm, cmd.yaw_norm, cmd.arm, cmd.disarm)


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


_ = ControllerStatus  # the Zenoh path records ControllerStatus
