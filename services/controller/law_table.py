"""Which flight law flies which mode: `build_law` and the parameter sections each law is built
from (`LAW_SECTIONS`; a change to one of them rebuilds the law). Adding a flight mode is a law
in services/controller/laws/ and one entry in each here."""

from __future__ import annotations

from schemas.common import Mode
from services.common.vehicle import VehicleParams
from services.controller.laws import FlightLaw
from services.controller.laws.assist import AssistLaw
from services.controller.laws.assist_rate import AssistRateLaw
from services.controller.laws.assist_turn import AssistTurnLaw
from services.controller.laws.continuous import ContinuousLaw
from services.controller.laws.manual import ManualLaw
from services.controller.mixer import Mixer
from services.controller.params import ControllerParams

LAW_SECTIONS: dict[Mode, tuple[str, ...]] = {
    Mode.MANUAL: ("balancing",),
    Mode.ASSIST: ("balancing", "stabiliser"),
    Mode.ASSIST_RATE: ("assist_rate", "balancing", "stabiliser"),
    Mode.ASSIST_TURN: ("turn", "balancing", "stabiliser"),
    Mode.CONTINUOUS: ("continuous",),
}
"""The parameter sections each flight law is built from (a change rebuilds the law)."""


def build_law(mode: Mode, p: ControllerParams, mixer: Mixer, vehicle: VehicleParams) -> FlightLaw:
    """The flight law of `mode`, built from its own parameter sections."""
    if mode is Mode.MANUAL:
        return ManualLaw(p.balancing, mixer)
    if mode is Mode.ASSIST:
        return AssistLaw(p.balancing, p.stabiliser, mixer)
    if mode is Mode.ASSIST_RATE:
        return AssistRateLaw(p.assist_rate, p.balancing, p.stabiliser, mixer)
    if mode is Mode.ASSIST_TURN:
        return AssistTurnLaw(p.turn, p.balancing, p.stabiliser, mixer, vehicle)
    if mode is Mode.CONTINUOUS:
        return ContinuousLaw(p.continuous, mixer)
    raise ValueError(f"{mode} is not a flight mode")
