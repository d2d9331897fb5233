"""The nine optimal gaits of section 4.2 and the family fitted to them.

* ``optimize_preferred``: the preferred motion, free duration T at ``GaitConfig.speed``;
* ``optimize_fixed``: a step of given length and duration (the eight other gaits);
* ``optimize_family``: all nine, then the family (12) (``fitting.build_family``).

Every solve starts from deterministic initial guesses, so the same settings give the same
gaits.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..config import DEFAULT, GaitConfig
from ..errors import ParameterError
from ..model.biped import Biped
from .family import Family
from .fitting import build_family
from .gait import NCOEF, Gait
from .optimiser import DURATION_BOUNDS, GaitOptimiser

#: Deterministic initial durations [s] of the preferred gait's restarts.
PREFERRED_STARTS = (0.45, 0.40, 0.55)


def _path_of(gait: Gait) -> np.ndarray:
    """A gait's path in powers of s = t / T, as an initial guess for another step."""
    return gait.coefficients * gait.duration ** np.arange(NCOEF)


def optimize_preferred(biped: Biped, config: GaitConfig = DEFAULT.gait,
                       optimiser: GaitOptimiser | None = None) -> Gait:
    """The preferred motion: free duration T at average speed ``config.speed``, L = speed T.

    Tries a few deterministic initial durations and keeps the cheapest converged gait.

    Returns:
        The gait with p1* = ``step_length`` [m] and T* = ``duration`` [s].

    Raises:
        OptimisationError: no start converged to a gait meeting every constraint.
    """
    opt = optimiser or GaitOptimiser(biped, config)
    starts = [(T0, opt.initial_coefficients(config.speed * T0)) for T0 in PREFERRED_STARTS]
    return opt.solve("preferred", float("nan"), starts, "preferred gait")


def optimize_fixed(biped: Biped, step_length: float, duration: float, config: GaitConfig = DEFAULT.gait,
                   init: Gait | None = None, optimiser: GaitOptimiser | None = None) -> Gait:
    """An optimal step of given length [m] and duration [s] (the eight gaits of section 4.2).

    Args:
        biped: the robot.
        step_length: step length L [m], in (0, 2).
        duration: step duration T [s], within ``optimiser.DURATION_BOUNDS``.
        config: the optimisation settings (constraints, nodes, tolerance).
        init: a gait whose path seeds the NLP (e.g. the neighbouring step length's); the
            deterministic symmetric guess is tried as well and the cheaper result kept.
        optimiser: a ``GaitOptimiser`` of ``biped`` and ``config`` to reuse its compiled
            solvers (default: a new one).

    Raises:
        ParameterError: non-physical step length or duration.
        OptimisationError: no start converged to a gait meeting every constraint.
    """
    if not (np.isfinite(step_length) and 0.0 < step_length < 2.0):
        raise ParameterError(f"step length {step_length} m must be in (0, 2) m")
    if not (np.isfinite(duration) and DURATION_BOUNDS[0] <= duration <= DURATION_BOUNDS[1]):
        raise ParameterError(f"duration {duration} s must be in [{DURATION_BOUNDS[0]}, {DURATION_BOUNDS[1]}] s")
    opt = optimiser or GaitOptimiser(biped, config)
    starts = [] if init is None else [(duration, _path_of(init))]
    starts.append((duration, opt.initial_coefficients(step_length)))
    return opt.solve("fixed", step_length, starts, f"gait L = {step_length} m, T = {duration} s")


def _branch(biped: Biped | tuple, config: GaitConfig, preferred: Gait, lengths: Sequence[float]) -> list[Gait]:
    """The fixed-duration gaits of ``lengths`` in order, each seeded with the previous one (continuation).

    ``biped`` may be ``(spec, contact)``, rebuilt here: a worker process's own robot.
    """
    if isinstance(biped, tuple):
        biped = Biped(*biped)
    optimiser = GaitOptimiser(biped, config)
    seed, out = preferred, []
    for L in lengths:
        seed = optimize_fixed(biped, L, preferred.duration, config, init=seed, optimiser=optimiser)
        out.append(seed)
    return out


def optimize_family(biped: Biped, config: GaitConfig = DEFAULT.gait,
                    progress: Callable[[str], None] | None = None, workers: int = 1) -> Family:
    """Optimise the nine gaits of section 4.2 and fit the family (12) to them.

    The preferred gait comes first (free duration); the eight fixed-duration gaits are
    solved outward from p1*, each seeded with its neighbour's path (continuation) as well
    as the symmetric default guess. The two branches, above and below p1*, depend only on
    the preferred gait: with ``workers`` > 1 they are solved at once in two processes, with
    the same results (each solve is deterministic).

    Args:
        biped: the robot.
        config: the optimisation settings; ``config.step_lengths`` are the eight fixed-duration
            gaits' step lengths [m].
        progress: optional callable ``progress(label)`` called after each gait (e.g. a
            tqdm bar's update), or each branch with ``workers`` > 1.
        workers: processes for the two branches (1: both here, in turn).

    Raises:
        OptimisationError: a gait could not be optimised.
        ParameterError: ``workers`` < 1.
    """
    if not (isinstance(workers, int) and workers >= 1):
        raise ParameterError(f"workers must be a positive integer, got {workers!r}")
    optimiser = GaitOptimiser(biped, config)
    preferred = optimize_preferred(biped, config, optimiser=optimiser)
    if progress:
        progress(f"preferred L = {preferred.step_length:.3f} m")
    lengths = sorted(config.step_lengths)
    above = [L for L in lengths if L >= preferred.step_length]
    below = [L for L in reversed(lengths) if L < preferred.step_length]
    solved: dict[float, Gait] = {}
    if workers > 1 and above and below:
        with ProcessPoolExecutor(max_workers=2) as pool:
            futures = [pool.submit(_branch, (biped.spec, biped.contact), config, preferred, branch)
                       for branch in (above, below)]
            for branch, future in zip((above, below), futures, strict=True):
                solved.update(zip(branch, future.result(), strict=True))
                if progress:
                    progress(f"L = {', '.join(f'{L:.3f}' for L in branch)} m")
    else:
        for branch in (above, below):
            seed = preferred
            for L in branch:
                seed = optimize_fixed(biped, L, preferred.duration, config, init=seed, optimiser=optimiser)
                solved[L] = seed
                if progress:
                    progress(f"L = {L:.3f} m")
    return build_family(biped, preferred, [solved[L] for L in lengths], config)
