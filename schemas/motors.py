"""Motor commands from the controller to the driver."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from schemas.common import Frozen, Header, Norm, UnitInterval

HorizontalThrottle = Annotated[UnitInterval, Field(description="One-way thruster, 0..1 of Tmax_h.")]


class MotorCommand(Frozen):
    """Six normalised motor commands, in the motor order of services.common.vehicle.

    Motors 0-3 (front_right, front_left, rear_left, rear_right) are one-way horizontal
    thrusters: 0..1 of Tmax_h. Motors 4-5 (vert_left, vert_right) are reversible vertical
    thrusters: +1 is Tmax_v_up upwards, -1 is Tmax_v_dn reversed. When `armed` is false the
    driver holds every motor at zero whatever the values say.
    """

    header: Header
    armed: bool = Field(description="False: the driver holds all motors neutral.")
    throttle_norm: tuple[
        HorizontalThrottle, HorizontalThrottle, HorizontalThrottle, HorizontalThrottle, Norm, Norm
    ] = Field(description="Normalised commands, motor order 0..5.")

    @classmethod
    def neutral(cls, header: Header) -> MotorCommand:
        """All motors stopped, disarmed."""
        return cls(header=header, armed=False, throttle_norm=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
