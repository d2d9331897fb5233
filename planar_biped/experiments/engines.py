"""The same controller on two engines: steady walking and the maximum push, side by side (``docs/engines.md``).

``walk_summary`` reduces a steady walk to the numbers the engine comparison reports (step
time and length, tracking error, QP relaxations, the landing impulse, and on an engine that
measures them the stance foot's tilt and slip). ``PUSH_SWEEPS`` names the three maximum-push
searches ``scripts/compare_engines.py`` runs: the built-in plant judged by the commanded
verdict (the paper's), the built-in plant judged physically, and MuJoCo judged physically.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..config import DEFAULT, Config
from ..model.biped import Biped
from ..reference.protocol import ReferenceFamily
from .closed_loop import make_plant
from .walk import WalkResult, steady_walk

#: The maximum-push searches of the comparison: name -> (engine, verdict).
PUSH_SWEEPS = {"rigid_commanded": ("rigid", "commanded"), "rigid_physical": ("rigid", "physical"),
               "mujoco": ("mujoco", "physical")}


@dataclass(frozen=True)
class WalkSummary:
    """A steady walk, reduced to what the engine comparison reports.

    Attributes:
        engine: the plant's name (``closed_loop.PLANTS``).
        strategy: the controller's strategy.
        steps: touchdowns [-].
        fell: whether the robot fell (or scuffed).
        step_time_s: mean time between touchdowns after the first [s].
        step_length_m: mean step length after the first [m].
        tracking_error_rad: largest |q1 - q1d(p)| over the walk [rad].
        qp_relaxations: ticks where the QP (17) fell back to its least-violating solution [-].
        landing_friction_ratio: mean |Lambda_x| / Lambda_z of the landing impulses [-]: the
            impact law's on the rigid plant, the measured one on a compliant engine.
        landing_slide_m: mean slide of the landing foot during its soft impact [m] (NaN on the rigid plant).
        foot_tilt_rad: the stance foot's largest |pitch| [rad] (NaN on the rigid plant).
        slip_m: the stance foot's largest slide since it landed [m] (NaN on the rigid plant).
    """

    engine: str
    strategy: str
    steps: int
    fell: bool
    step_time_s: float
    step_length_m: float
    tracking_error_rad: float
    qp_relaxations: int
    landing_friction_ratio: float
    landing_slide_m: float
    foot_tilt_rad: float
    slip_m: float

    def as_dict(self) -> dict:
        """The summary as plain data (JSON)."""
        return asdict(self)


def walk_summary(result: WalkResult, engine: str, strategy: str) -> WalkSummary:
    """Reduce a steady walk (``walk.steady_walk``) to a ``WalkSummary``."""
    log = result.log
    touchdowns = log.touchdowns()
    times = np.diff([0.0] + [e.t for e in touchdowns])[1:]
    lengths = [float(e.info["step"]) for e in touchdowns][1:]
    landings = [e for e in log.events if e.kind == "landing"]
    if landings:
        ratio = float(np.mean([e.info["friction_ratio"] for e in landings]))
        slide = float(np.mean([e.info["slide"] for e in landings]))
    else:
        impulses = np.array([e.info["impulse"] for e in touchdowns]).reshape(-1, 2)
        ratio = float(np.mean(np.abs(impulses[:, 0]) / impulses[:, 1])) if len(impulses) else float("nan")
        slide = float("nan")

    def largest(name: str) -> float:
        values = log.plant.get(name)
        return float(np.max(np.abs(values))) if values is not None and len(values) else float("nan")

    return WalkSummary(engine=engine, strategy=strategy, steps=len(touchdowns), fell=log.fell() is not None,
                       step_time_s=float(np.mean(times)) if len(times) else float("nan"),
                       step_length_m=float(np.mean(lengths)) if lengths else float("nan"),
                       tracking_error_rad=result.tracking_error, qp_relaxations=result.relaxed_ticks,
                       landing_friction_ratio=ratio, landing_slide_m=slide, foot_tilt_rad=largest("foot_pitch"),
                       slip_m=largest("slip"))


def engine_walk(engine: str, strategy: str, n_steps: int, biped: Biped, family: ReferenceFamily,
                config: Config = DEFAULT) -> WalkSummary:
    """``n_steps`` of steady walking under ``strategy`` on ``engine``, summarised."""
    result = steady_walk(n_steps, strategy, config, biped, family, plant=make_plant(engine, biped, config))
    return walk_summary(result, engine, strategy)
