"""The paper's experiments (section 5) and beyond, returning plain data.

* ``steady_walk``: the nominal walk, p1 = p1*, p2_dot = 1, from the preferred gait.
* ``push_run`` / ``pushes_run``: one protocol push, or any pushes, and the verdict.
* ``push_sweep``: the maximum recoverable push per strategy, through any executor.
* ``robustness_map``: the same over push phase x direction x strategy, resumable, on any
  executor (a Dask cluster: ``cluster_executor``); ``random_pushes``: pushes far outside
  the protocol, each ending in a verdict.
* ``hole_run``: the reference of (16) moves from p1* to p1* + delta (section 5.2).
* ``engine_walk`` / ``PUSH_SWEEPS``: the same controller on the built-in plant and on MuJoCo.

Protocols and verdicts are described in ``docs/protocols.md``. Scripts print and plot;
these functions only compute.
"""

from .analysis import COMPLIANCE_TOL, commanded, commanded_violation, initial_state, simulated_violation, tracking_error
from .closed_loop import (
    PLANTS,
    ControllerFactory,
    PlantFactory,
    Run,
    adaptive_controller,
    check_engine,
    make_plant,
    mujoco_plant,
    rigid_plant,
    run_closed_loop,
)
from .engines import PUSH_SWEEPS, WalkSummary, engine_walk, walk_summary
from .executors import cluster_executor
from .hole import HoleResult, hole_run
from .push import DIRECTIONS, PushResult, check_push_args, protocol_push, push_run, pushes_run
from .random_pushes import RandomReport, random_pushes, random_specs
from .robustness import CellResult, MapSettings, RobustnessMap, robustness_map
from .setup import load_setup
from .sweep import PAPER_MAX_PUSH, MaxPush, Trial, TrialSpec, max_push_search, push_sweep, run_trial
from .verdict import VERDICTS, PhysicalMonitor, PushMonitor, check_verdict, is_nominal
from .walk import WalkResult, steady_walk

__all__ = [
    "COMPLIANCE_TOL", "DIRECTIONS", "PAPER_MAX_PUSH", "PLANTS", "PUSH_SWEEPS", "VERDICTS", "CellResult",
    "ControllerFactory", "HoleResult", "MapSettings", "MaxPush", "PhysicalMonitor", "PlantFactory", "PushMonitor",
    "PushResult", "RandomReport", "RobustnessMap", "Run", "Trial", "TrialSpec", "WalkResult", "WalkSummary",
    "adaptive_controller", "check_engine", "check_push_args", "check_verdict", "cluster_executor", "commanded",
    "commanded_violation", "engine_walk", "hole_run", "initial_state", "is_nominal", "load_setup", "make_plant",
    "max_push_search", "mujoco_plant", "protocol_push", "push_run", "push_sweep", "pushes_run", "random_pushes",
    "random_specs", "rigid_plant", "robustness_map", "run_closed_loop", "run_trial", "simulated_violation",
    "steady_walk", "tracking_error", "walk_summary",
]
