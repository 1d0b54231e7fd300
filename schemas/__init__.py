"""Typed messages of the blimp system (pydantic v2), their key-expression table and codec."""

from schemas.common import (
    SCHEMA_VERSION,
    ArmingState,
    FailsafeState,
    Header,
    Mode,
    WindowPhase,
)
from schemas.controller import ControllerStatus
from schemas.health import Heartbeat, ServiceState
from schemas.imu import ImuSample
from schemas.motors import MotorCommand
from schemas.params import ParamReply, ParamRequest
from schemas.pilot import PilotCommand
from schemas.stop import StopAction, StopCommand
from schemas.truth import VehicleTruth

MESSAGE_MODELS = (
    PilotCommand, ImuSample, MotorCommand, ControllerStatus, VehicleTruth, Heartbeat,
    ParamRequest, ParamReply, StopCommand,
)

__all__ = [
    "SCHEMA_VERSION", "ArmingState", "ControllerStatus", "FailsafeState", "Header", "Heartbeat",
    "ImuSample",
    "MESSAGE_MODELS", "Mode", "MotorCommand", "ParamReply", "ParamRequest", "PilotCommand",
    "ServiceState", "StopAction", "StopCommand", "VehicleTruth", "WindowPhase",
]
