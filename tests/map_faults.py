"""Trial functions that fail on purpose, importable by worker processes (tests/ is on their sys.path).

Each wraps the real ``run_trial``: the failure is a real exception raised inside a real
worker process, travelling back through the executor like any bug in a trial would.
"""

from __future__ import annotations

from planar_biped.experiments.sweep import Trial, TrialSpec, run_trial

#: The one trial that raises: the paper's cell under p1, at 250 N (on the way up its grid).
FAULTY = {"phase": 0.5, "direction": "forward", "strategy": "p1", "force": 250.0}


class InjectedFault(RuntimeError):
    """The exception the faulty trial raises."""


def raising_trial(spec: TrialSpec) -> Trial:
    """``run_trial``, except that the ``FAULTY`` trial raises ``InjectedFault``."""
    if (spec.phase, spec.direction, spec.strategy, spec.force) == tuple(FAULTY.values()):
        raise InjectedFault(f"injected fault at {spec.force} N")
    return run_trial(spec)
