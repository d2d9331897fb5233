"""One experiment run: build the controller and the plant, run the closed loop, collect touchdowns.

Every protocol (walk, push, hole, sweeps) goes through ``run_closed_loop``. Its two
seams let a user swap parts without private code:

* ``controller_factory(biped, family, strategy, config) -> controller``: any controller
  with ``torque``/``on_impact`` (``sim.loop.Controller``); the default is the paper's
  ``AdaptiveController``. The commanded verdict also reads its ``info()``
  (``control.TickInfo``), ``p`` and ``dp``.
* ``plant``: any ``sim.plant.Plant``; the default is the built-in ``RigidPlant``. Plants are
  also known by name (``PLANTS``), so that picklable trial specs can name their engine.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..config import Config
from ..control.controller import AdaptiveController
from ..errors import ParameterError
from ..model.biped import Biped
from ..model.state import State
from ..reference.protocol import ReferenceFamily
from ..sim.loop import Controller, LoopState, StepHook, StopRule, run_until, simulate
from ..sim.plant import Plant
from ..sim.rigid import RigidPlant
from ..sim.types import Push, SimLog, Touchdown
from .analysis import initial_state

#: Builds the controller of a run from (biped, family, strategy, config).
ControllerFactory = Callable[[Biped, ReferenceFamily, str, Config], Controller]
#: Builds a plant from (biped, config).
PlantFactory = Callable[[Biped, Config], Plant]


def adaptive_controller(biped: Biped, family: ReferenceFamily, strategy: str, config: Config) -> AdaptiveController:
    """The paper's controller (13)-(17) with ``config.control`` gains, at ``config.sim.dt``."""
    return AdaptiveController(biped, family, strategy, config.control, config.sim.dt)


def rigid_plant(biped: Biped, config: Config) -> RigidPlant:
    """The built-in plant at ``config.sim``."""
    return RigidPlant(biped, config.sim)


def mujoco_plant(biped: Biped, config: Config) -> Plant:
    """MuJoCo (``sim.mujoco.MuJoCoPlant``) at ``config.mujoco`` and ``config.sim``; imports ``mujoco`` only now."""
    from ..sim.mujoco import MuJoCoPlant

    return MuJoCoPlant(biped, config.mujoco, config.sim)


#: Plants by engine name.
PLANTS: dict[str, PlantFactory] = {"rigid": rigid_plant, "mujoco": mujoco_plant}


def check_engine(engine: str) -> str:
    """Return ``engine`` if it is one of ``PLANTS``, else raise ``ParameterError``."""
    if engine not in PLANTS:
        raise ParameterError(f"unknown engine {engine!r}: choose one of {', '.join(PLANTS)}")
    return engine


def make_plant(engine: str, biped: Biped, config: Config) -> Plant:
    """The plant of engine ``engine`` (one of ``PLANTS``).

    Raises:
        ParameterError: an unknown engine.
    """
    return PLANTS[check_engine(engine)](biped, config)


@dataclass
class Run:
    """A finished closed-loop run.

    Attributes:
        log: the simulation log.
        controller: the controller, in its final state.
        touchdowns: every touchdown, with the relabelled state right after it.
    """

    log: SimLog
    controller: Controller
    touchdowns: list[tuple[Touchdown, State]]


def run_closed_loop(biped: Biped, family: ReferenceFamily, strategy: str, config: Config, duration: float,
                    pushes: Sequence[Push] = (), stop: Callable[[Controller, float, int], bool] | None = None,
                    on_touchdown: Callable[[Controller, Touchdown, int], None] | None = None,
                    stop_on_fall: bool = False, controller_factory: ControllerFactory | None = None,
                    plant: Plant | None = None, resume: LoopState | None = None,
                    on_step: StepHook | None = None) -> Run:
    """Walk from the preferred gait's initial state under ``strategy`` for at most ``duration`` [s].

    Args:
        biped: the robot.
        family: the reference family; its preferred gait gives the initial state.
        strategy: 'none', 'p1', 'p2' or 'both' (``control.STRATEGIES``).
        config: gains, step size and limits of the run.
        duration: longest simulated time [s].
        pushes: external forces, unknown to the controller.
        stop: called after every period and touchdown with (controller, t, touchdowns so far);
            the run ends when it returns True.
        on_touchdown: called after the controller has handled a touchdown.
        stop_on_fall: end the run at the first fall or scuff.
        controller_factory: builds the controller (default ``adaptive_controller``).
        plant: the physics engine (default the built-in ``RigidPlant``).
        resume: continue from a point of the nominal walk saved by ``walk_until`` (same
            strategy, settings and engine) instead of walking there again.
        on_step: told about every plant step (``sim.loop.StepHook``), e.g. a physical verdict.

    Returns:
        The log, the controller in its final state and the touchdowns.
    """
    controller = (controller_factory or adaptive_controller)(biped, family, strategy, config)
    plant = plant if plant is not None else rigid_plant(biped, config)
    touchdowns: list[tuple[Touchdown, State]] = []

    def touched(td: Touchdown, state: State, n: int) -> None:
        touchdowns.append((td, state))
        if on_touchdown is not None:
            on_touchdown(controller, td, n)

    stop_rule: StopRule | None = (lambda t, n: stop(controller, t, n)) if stop else None
    log = simulate(biped, plant, controller, initial_state(family), duration, pushes,
                   stop_on_fall=stop_on_fall, stop=stop_rule, on_touchdown=touched, resume=resume,
                   on_step=on_step)
    return Run(log, controller, touchdowns)


def walk_until(biped: Biped, family: ReferenceFamily, strategy: str, config: Config, t: float,
               controller_factory: ControllerFactory | None = None, plant: Plant | None = None) -> LoopState:
    """The nominal walk from the preferred gait's initial state, saved at the period containing ``t`` [s].

    A push starting at ``t`` changes nothing before that period, so every trial of a
    maximum-push search (or of a robustness map's cell) can resume from this one walk
    (``run_closed_loop(..., resume=...)``) and give exactly what a run from rest gives.
    """
    controller = (controller_factory or adaptive_controller)(biped, family, strategy, config)
    plant = plant if plant is not None else rigid_plant(biped, config)
    return run_until(plant, controller, initial_state(family), t)
