#!/usr/bin/env python
"""Maximum recoverable push per strategy (section 5.1 of the paper, DESIGN.md's protocol).

Scans the push force upward on a 25 N grid to the first failure, then bisects to 1 N,
for each strategy, and prints the result beside the paper's 55 / 235 / 450 / 750 N.
"""

# ruff: noqa: E402  (the thread settings below must come before numpy is imported)
from __future__ import annotations

import os

# Every matrix of the control loop is tiny: BLAS threads only make the worker processes of
# the sweep fight over the two cores.
# Set before numpy is imported; an explicit setting in the environment wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor

from tqdm import tqdm

from planar_biped.config import DEFAULT, DEFAULT_FAMILY
from planar_biped.control import STRATEGIES
from planar_biped.errors import PlanarBipedError
from planar_biped.experiments import PAPER_MAX_PUSH, push_sweep


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--strategies", default=",".join(STRATEGIES),
                        help="comma-separated subset of none,p1,p2,both (default: all)")
    parser.add_argument("--direction", choices=("forward", "backward"), default="forward")
    parser.add_argument("--phase", type=float, default=DEFAULT.push.phase,
                        help="push start as a fraction of T* into the 3rd step (default 0.5)")
    parser.add_argument("--duration", type=float, default=DEFAULT.push.duration, help="push duration [s]")
    parser.add_argument("--workers", type=int, default=1, help="parallel worker processes (default 1)")
    parser.add_argument("--family", default=str(DEFAULT_FAMILY), help="reference family file")
    parser.add_argument("--json", metavar="PATH", help="write the results as JSON")
    args = parser.parse_args(argv)
    strategies = [s.strip() for s in args.strategies.split(",") if s.strip()]
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    start = time.perf_counter()
    bar = tqdm(desc="push trials", unit="trial")

    def progress(n: int) -> None:
        bar.update(n - bar.n)

    try:
        if args.workers > 1:
            with ProcessPoolExecutor(max_workers=args.workers) as pool:
                results = push_sweep(strategies, args.direction, args.phase, args.duration, executor=pool,
                                     workers=args.workers, family_path=args.family, progress=progress)
        else:
            results = push_sweep(strategies, args.direction, args.phase, args.duration,
                                 family_path=args.family, progress=progress)
    except PlanarBipedError as exc:
        bar.close()
        print(f"error: {exc}", file=sys.stderr)
        return 2
    bar.close()
    wall = time.perf_counter() - start
    print(f"\n{'strategy':<9}{'max push [N]':>14}{'impulse [N s]':>15}{'paper [N]':>11}{'physical':>10}  "
          "first failure")
    for s, r in results.items():
        note = f" (recovers again at {', '.join(f'{f:g}' for f in r.non_monotone)} N)" if r.non_monotone else ""
        print(f"{s:<9}{r.max_push_N:>14.0f}{r.impulse_Ns:>15.3f}{PAPER_MAX_PUSH[s]:>11.0f}"
              f"{r.physical_violation:>10.2f}  {r.first_failure_N:g} N: {r.failure_reason}{note}")
    print("physical: worst violation of (11) by the simulated wrench at the maximum push, push included "
          "(> 0: the real contact would have slipped or tipped during the push) [N or N m]")
    print(f"wall time {wall:.1f} s with {args.workers} worker(s)")
    if args.json:
        payload = {"direction": args.direction, "phase": args.phase, "duration_s": args.duration,
                   "workers": args.workers, "wall_seconds": wall,
                   "strategies": {s: {"max_push_N": r.max_push_N, "impulse_Ns": r.impulse_Ns,
                                      "paper_N": PAPER_MAX_PUSH[s], "first_failure_N": r.first_failure_N,
                                      "failure_reason": r.failure_reason, "non_monotone_N": r.non_monotone,
                                      "physical_violation_at_max": r.physical_violation,
                                      "trials": [t._asdict() for t in r.trials]}
                                  for s, r in results.items()}}
        # Flat keys too, for quick access: max_push_N[strategy], impulse_Ns[strategy].
        payload["max_push_N"] = {s: r.max_push_N for s, r in results.items()}
        payload["impulse_Ns"] = {s: r.impulse_Ns for s, r in results.items()}
        with open(args.json, "w") as fh:
            json.dump(payload, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
