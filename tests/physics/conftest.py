"""Fixtures for the physics tests: default parameters and variants with terms switched off."""

from __future__ import annotations

import pytest

from services.common.vehicle import VehicleParams

DT_S = 0.005  # 200 Hz RK4, the rate the driver runs


@pytest.fixture
def params() -> VehicleParams:
    return VehicleParams()


@pytest.fixture
def params_no_descent(params: VehicleParams) -> VehicleParams:
    """k_B = 0: the rigid-body model alone, for the paper's closed-form balances."""
    return params.model_copy(update={"descent_coeff_n_s2_m2": 0.0})


@pytest.fixture
def params_conservative(params: VehicleParams) -> VehicleParams:
    """Every dissipative term off: drag, rotational drag (so also Dvx r3^2) and descent."""
    return params.model_copy(
        update={
            "linear_drag_n_s_m": (0.0, 0.0, 0.0),
            "quadratic_drag_n_s2_m2": (0.0, 0.0, 0.0),
            "rotational_drag_n_m_s": (0.0, 0.0, 0.0),
            "descent_coeff_n_s2_m2": 0.0,
        }
    )
