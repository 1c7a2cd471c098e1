"""Operator session: modes, gesture map and the state machine from gestures to fleet commands."""

from swarmpaint.session.formation_control import FormationPose, HandFormationMapper
from swarmpaint.session.modes import Command, GestureMap, Mode
from swarmpaint.session.session import OperatorSession

__all__ = [
    "Command",
    "FormationPose",
    "GestureMap",
    "HandFormationMapper",
    "Mode",
    "OperatorSession",
]
