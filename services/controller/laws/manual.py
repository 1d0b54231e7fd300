"""MANUAL: the sticks straight to the mixer at full authority (the paper's unassisted baseline).

Stateless: entering it is bumpless by construction (the command is the sticks' at once), and
there is nothing to configure but the pitch target it reports.
"""

from __future__ import annotations

from services.common.vehicle import VehicleParams
from services.controller.laws import Demand, EntryState, LawContext
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams


class ManualLaw:
    windowed = False
    release_tail_s = 0.0
    tail_fade_s = 0.0
    protect_window = False
    hand_back = None
    pid_in_stabilising = None

    def __init__(self, params: ControllerParams, mixer: Mixer, vehicle: VehicleParams) -> None:
        self._fx_n, self._fy_n, self._mz_n_m = mixer.fx_max_n, mixer.fy_max_n, mixer.mz_max_n_m
        self.configure(params)

    def configure(self, params: ControllerParams) -> None:
        self._theta0_per_surge_rad = params.balancing.theta0_per_surge_rad  # reported only

    def enter(self, entry: EntryState) -> str | None:
        return None

    def exit(self) -> None:
        pass

    def integrators(self) -> dict[str, float]:
        return {}

    def demand(self, ctx: LawContext) -> Demand:
        surge, sway, _, yaw = ctx.sticks
        target = surge * self._theta0_per_surge_rad
        return Demand(
            fx_n=surge * self._fx_n,
            fy_n=sway * self._fy_n,
            fz_n=ctx.fz_n,
            mz_n_m=yaw * self._mz_n_m,
            pitch_target_rad=target,
            pitch_error_rad=ctx.pitch_rad - target,
        )


LAW = ManualLaw
