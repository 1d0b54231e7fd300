"""MANUAL: the sticks straight to the mixer at full authority (the paper's unassisted baseline)."""

from __future__ import annotations

from services.controller.laws import Demand, LawContext
from services.controller.mixer import Mixer
from services.controller.params import BalancingParams


class ManualLaw:
    windowed = False
    release_tail_s = 0.0
    tail_fade_s = 0.0
    protect_window = False

    def __init__(self, balancing: BalancingParams, mixer: Mixer) -> None:
        self._fx_n, self._fy_n, self._mz_n_m = mixer.fx_max_n, mixer.fy_max_n, mixer.mz_max_n_m
        self._theta0_per_surge_rad = balancing.theta0_per_surge_rad  # reported only

    def reset(self) -> None:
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
