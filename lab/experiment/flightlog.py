"""One crossing flight's record, the data the metrics read: pure types, no flying.

`FlightLog` (one row per IMU sample), the window phase codes its `phase` column uses, and the
participants' names. lab/experiment/crossing.py flies flights and fills it; the metrics
(metrics.py and the modules beside it) read it without importing the flying code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lab.pilots.kinds import DEFAULT_PILOT_KIND
from lab.pilots.synthetic import DEFAULT_PARTICIPANTS, TargetRing
from schemas.common import Mode, WindowPhase

PHASE_CODE = {WindowPhase.IDLE: 0, WindowPhase.BALANCING: 1, WindowPhase.STABILISING: 2}
PHASE_NAMES = {v: k.value for k, v in PHASE_CODE.items()}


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
    label: str = ""
    """The variant flown (variants.py); the mode's name when empty."""
    pilot_kind: str = DEFAULT_PILOT_KIND
    pitch: np.ndarray | None = None  # (N,) truth pitch, rad
    rest_throttle: np.ndarray | None = None
    """(N, 6) the same variant's output with its IMU reading a vehicle at rest."""
    pilot_events_t_s: np.ndarray | None = None
    """The pilot's intention events (arm press, new intentions, release), s."""
    release_t_s: float | None = None
    """When the pilot let go of the sticks (its decision that saw the pass), s."""
    self_reported_auto: np.ndarray | None = None
    """(N,) the law's own report of its state-dependent demand (|fx|/Fx_max + |fy|/Fy_max +
    |mz|/Mz_max); in process only (not in ControllerStatus). The controller's own definition:
    a cross-check, never the measure."""
    extra: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not self.label:
            self.label = self.mode.value

    @property
    def name(self) -> str:
        kind = "" if self.pilot_kind == DEFAULT_PILOT_KIND else f"{self.pilot_kind}-"
        return f"{kind}p{self.participant}-{self.label}-{self.seed}"

    def __len__(self) -> int:
        return int(self.t.shape[0])
