"""The paper's experiments (section 5) and beyond, returning plain data.

* ``steady_walk``: the nominal walk, p1 = p1*, p2_dot = 1, from the preferred gait.
* ``push_run`` / ``pushes_run``: one protocol push, or any pushes, and the verdict.
* ``push_sweep``: the maximum recoverable push per strategy, through any executor.
* ``robustness_map``: the same over push phase x direction x strategy, resumable, on any
  executor (a Dask cluster: ``cluster_executor``); ``random_pushes``: pushes far outside
  the protocol, each ending in a verdict.
* ``hole_run``: the reference of (16) moves from p1* to p1* + delta (section 5.2).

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
    make_plant,
    rigid_plant,
    run_closed_loop,
)
from .hole import HoleResult, hole_run
from .push import DIRECTIONS, PushResult, check_push_args, protocol_push, push_run, pushes_run
from .robustness import (
    CellResult,
    MapSettings,
    RandomReport,
    RobustnessMap,
    cluster_executor,
    random_pushes,
    random_specs,
    robustness_map,
)
from .setup import load_setup
from .sweep import PAPER_MAX_PUSH, MaxPush, Trial, TrialSpec, max_push_search, push_sweep, run_trial
from .verdict import VERDICTS, PushMonitor, is_nominal
from .walk import WalkResult, steady_walk

__all__ = [
    "COMPLIANCE_TOL", "DIRECTIONS", "PAPER_MAX_PUSH", "PLANTS", "VERDICTS", "CellResult", "ControllerFactory",
    "HoleResult", "MapSettings", "MaxPush", "PlantFactory", "PushMonitor", "PushResult", "RandomReport",
    "RobustnessMap", "Run", "Trial", "TrialSpec", "WalkResult", "adaptive_controller", "check_push_args",
    "cluster_executor", "commanded", "commanded_violation", "hole_run", "initial_state", "is_nominal", "load_setup",
    "make_plant", "max_push_search", "protocol_push", "push_run", "push_sweep", "pushes_run", "random_pushes",
    "random_specs", "rigid_plant", "robustness_map", "run_closed_loop", "run_trial", "simulated_violation",
    "steady_walk", "tracking_error",
]
