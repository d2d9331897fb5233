"""planar_biped: online adaptation of reference trajectories for planar bipeds.

Reproduces Wieber & Chevallereau, "Online adaptation of reference trajectories for the
control of walking systems", on a Pinocchio model built from the robot's URDF, with
CasADi/IPOPT for the offline optimal gaits and ProxSuite for the per-tick QP.

The public API is re-exported here (``__all__``); each name is imported on first use, so
``import planar_biped`` is cheap and only the gait optimiser needs CasADi. The layout, in
the order data flows::

    model/        URDF -> Pinocchio; stance models (7)-(8); rows (9)-(11); impact (6)
    reference/    gaits (section 4.2), the family q1d(p) (12): evaluate, fit, save, load
    control/      computed torque (13)-(14), regulation (16), the QP (17)
    sim/          the Plant seam, the built-in rigid plant, MuJoCo's, the closed loop and its log
    experiments/  walk, push, hole protocols; verdicts; sweeps
    viz/          meshcat playback, figures

Example:
    >>> from planar_biped import push_run
    >>> push_run(300.0, "both").recovered
    True
"""

from __future__ import annotations

from importlib import import_module
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_EXPORTS = {
    # configuration and errors
    "Config": "config", "ContactConfig": "config", "GaitConfig": "config", "ControlConfig": "config",
    "SimConfig": "config", "PushProtocol": "config", "MuJoCoConfig": "config", "PhysicalVerdict": "config",
    "RandomPushes": "config", "DEFAULT": "config",
    "PlanarBipedError": "errors", "RobotModelError": "errors", "StateError": "errors",
    "ParameterError": "errors", "FamilyError": "errors", "OptimisationError": "errors",
    "ConfigError": "errors", "FamilySettingsError": "errors",
    # the robot
    "Biped": "model", "StanceModel": "model", "ReducedDynamics": "model", "State": "model",
    "ImpactResult": "model", "impact": "model", "Q1_NAMES": "model", "BIPED7_URDF": "robots",
    "BIPED7_FAMILY": "robots", "RobotSpec": "model", "load_spec": "model", "BUILTIN_ROBOTS": "robots",
    # the reference
    "Family": "reference", "ReferenceFamily": "reference", "Gait": "reference", "load_family": "reference",
    "save_family": "reference", "build_family": "reference.fitting", "optimize_family": "reference.optimize",
    "optimize_preferred": "reference.optimize", "optimize_fixed": "reference.optimize",
    "GaitOptimiser": "reference.optimiser",
    # control
    "AdaptiveController": "control", "AccelerationQP": "control", "QPResult": "control", "QPStatus": "control",
    "TickInfo": "control", "STRATEGIES": "control",
    # simulation
    "Plant": "sim", "PlantStep": "sim", "RigidPlant": "sim", "Simulator": "sim", "simulate": "sim",
    "Controller": "sim", "ConstantTorque": "sim", "Push": "sim", "Event": "sim", "Touchdown": "sim",
    "SimLog": "sim", "MuJoCoPlant": "sim.mujoco",
    # experiments
    "load_setup": "experiments", "steady_walk": "experiments", "push_run": "experiments",
    "pushes_run": "experiments", "push_sweep": "experiments", "hole_run": "experiments",
    "run_closed_loop": "experiments", "WalkResult": "experiments", "PushResult": "experiments",
    "HoleResult": "experiments", "MaxPush": "experiments", "PAPER_MAX_PUSH": "experiments",
    "VERDICTS": "experiments", "PLANTS": "experiments", "make_plant": "experiments",
    "robustness_map": "experiments", "MapSettings": "experiments", "RobustnessMap": "experiments",
}

__all__ = [
    "AccelerationQP",
    "AdaptiveController",
    "BIPED7_FAMILY",
    "BIPED7_URDF",
    "BUILTIN_ROBOTS",
    "Biped",
    "Config",
    "ConfigError",
    "ConstantTorque",
    "ContactConfig",
    "ControlConfig",
    "Controller",
    "DEFAULT",
    "Event",
    "Family",
    "FamilyError",
    "FamilySettingsError",
    "Gait",
    "GaitConfig",
    "GaitOptimiser",
    "HoleResult",
    "ImpactResult",
    "MapSettings",
    "MaxPush",
    "MuJoCoConfig",
    "MuJoCoPlant",
    "OptimisationError",
    "PAPER_MAX_PUSH",
    "PLANTS",
    "ParameterError",
    "PhysicalVerdict",
    "PlanarBipedError",
    "Plant",
    "PlantStep",
    "Push",
    "PushProtocol",
    "PushResult",
    "Q1_NAMES",
    "QPResult",
    "QPStatus",
    "RandomPushes",
    "ReducedDynamics",
    "ReferenceFamily",
    "RigidPlant",
    "RobotModelError",
    "RobotSpec",
    "RobustnessMap",
    "STRATEGIES",
    "SimConfig",
    "SimLog",
    "Simulator",
    "StanceModel",
    "State",
    "StateError",
    "TickInfo",
    "Touchdown",
    "VERDICTS",
    "WalkResult",
    "build_family",
    "hole_run",
    "impact",
    "load_family",
    "load_setup",
    "load_spec",
    "make_plant",
    "optimize_family",
    "optimize_fixed",
    "optimize_preferred",
    "push_run",
    "push_sweep",
    "pushes_run",
    "robustness_map",
    "run_closed_loop",
    "save_family",
    "simulate",
    "steady_walk",
]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(import_module(f".{_EXPORTS[name]}", __name__), name)
        globals()[name] = value  # later look-ups skip this function
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])


if TYPE_CHECKING:  # what the lazy look-up returns, for type checkers and IDEs
    from .config import (
        DEFAULT,
        Config,
        ContactConfig,
        ControlConfig,
        GaitConfig,
        MuJoCoConfig,
        PhysicalVerdict,
        PushProtocol,
        RandomPushes,
        SimConfig,
    )
    from .control import STRATEGIES, AccelerationQP, AdaptiveController, QPResult, QPStatus, TickInfo
    from .errors import (
        ConfigError,
        FamilyError,
        FamilySettingsError,
        OptimisationError,
        ParameterError,
        PlanarBipedError,
        RobotModelError,
        StateError,
    )
    from .experiments import (
        PAPER_MAX_PUSH,
        PLANTS,
        VERDICTS,
        HoleResult,
        MapSettings,
        MaxPush,
        PushResult,
        RobustnessMap,
        WalkResult,
        hole_run,
        load_setup,
        make_plant,
        push_run,
        push_sweep,
        pushes_run,
        robustness_map,
        run_closed_loop,
        steady_walk,
    )
    from .model import Q1_NAMES, Biped, ImpactResult, ReducedDynamics, RobotSpec, StanceModel, State, impact, load_spec
    from .reference import Family, Gait, ReferenceFamily, load_family, save_family
    from .reference.fitting import build_family
    from .reference.optimiser import GaitOptimiser
    from .reference.optimize import optimize_family, optimize_fixed, optimize_preferred
    from .robots import BIPED7_FAMILY, BIPED7_URDF, BUILTIN_ROBOTS
    from .sim import (
        ConstantTorque,
        Controller,
        Event,
        Plant,
        PlantStep,
        Push,
        RigidPlant,
        SimLog,
        Simulator,
        Touchdown,
        simulate,
    )
    from .sim.mujoco import MuJoCoPlant
