"""Seeded environment disturbances (trim error, helium loss, gusts, battery sag), advanced by dt."""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]


class DisturbanceParams(BaseModel):
    """What the world does to the blimp beyond VehicleParams; every default is 'off'."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    buoyancy_offset_n: Finite = Field(
        0.0, description="Extra buoyancy on top of VehicleParams.buoyancy_trim_n, N (+ = climbs)."
    )
    helium_loss_n_s: NonNegative = Field(
        0.0, description="Buoyancy lost per second of sim time through the envelope, N/s."
    )
    gust_sigma_n: NonNegative = Field(
        0.0, description="Stationary std of each horizontal world gust force component, N."
    )
    gust_tau_s: Positive = Field(3.0, description="Correlation time of the gust process, s.")
    thrust_scale: float = Field(
        1.0, ge=0.0, le=1.0, description="Battery sag: every motor gives this fraction of thrust."
    )

    @property
    def active(self) -> bool:
        """True when any disturbance differs from 'off'."""
        return self != DisturbanceParams()


class DisturbanceProcess:
    """State of the disturbances for n vehicles; values are held constant over one physics step.

    Gusts are an Ornstein-Uhlenbeck force in the world horizontal plane, applied at the CB, drawn
    with the exact discretisation so the statistics do not depend on dt. They start calm (zero).
    """

    def __init__(self, params: DisturbanceParams | None = None, seed: int = 0, n: int = 1) -> None:
        self.params = params if params is not None else DisturbanceParams()
        self._rng = np.random.default_rng(seed)
        self.elapsed_s = 0.0
        self.gust_world_n = np.zeros((n, 2))

    @property
    def buoyancy_delta_n(self) -> float:
        """Buoyancy change from the disturbances now (offset minus helium lost so far), N."""
        return self.params.buoyancy_offset_n - self.params.helium_loss_n_s * self.elapsed_s

    @property
    def thrust_scale(self) -> float:
        return self.params.thrust_scale

    @property
    def has_gusts(self) -> bool:
        return self.params.gust_sigma_n > 0.0

    def advance(self, dt_s: float) -> None:
        """Move the processes forward by dt_s of sim time."""
        self.elapsed_s += dt_s
        sigma = self.params.gust_sigma_n
        if sigma > 0.0:
            a = math.exp(-dt_s / self.params.gust_tau_s)
            noise = self._rng.standard_normal(self.gust_world_n.shape)
            self.gust_world_n = a * self.gust_world_n + sigma * math.sqrt(1.0 - a * a) * noise
