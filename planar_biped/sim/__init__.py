"""Simulation: the ``Plant`` seam, the built-in rigid plant, the closed loop and its log."""

from ..model.state import State
from .loop import ConstantTorque, Controller, Simulator, simulate
from .plant import Plant
from .rigid import RigidPlant
from .types import Event, PlantStep, Push, SimLog, Touchdown, push_at

__all__ = ["ConstantTorque", "Controller", "Event", "Plant", "PlantStep", "Push", "RigidPlant", "SimLog",
           "Simulator", "State", "Touchdown", "push_at", "simulate"]
