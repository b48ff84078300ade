"""The paper's case over several sampler seeds (`lario-cosim simulate --seeds N`).

One closed loop of the scenario strategy is one draw of the controller's scenario sampler: its
dry hours and cost change with the seed. The report therefore gives, for the strategies that sample (`metrics.SEEDED_STRATEGIES`), the
spread (min, median, max) over N seeds: the run's seed s (the `--seed` option, or the
controller's declared `seed`) and s+1, ..., s+N-1. The run with seed s is the main run, already
written to DIR/<strategy>/; the others go to DIR/seeds/seed-<n>/<strategy>/ in the same layout.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from .defaults import parse_run
from .metrics import SEEDED_STRATEGIES, seed_spread


def seed_list(base_seed: int, count: int) -> list[int]:
    """The seeds of a spread of `count` runs from `base_seed`; a clear error for count < 1."""
    if count < 1:
        raise ValueError(f"--seeds must be >= 1 (got {count})")
    if base_seed < 0:
        raise ValueError(f"the seed must be >= 0 (got {base_seed})")
    return [base_seed + i for i in range(count)]


def run_seed_spreads(strategies: list[str], seeds: list[int], first_metrics: dict[str, dict], out: Path,
                     run: Callable[[str, int, Path], dict]) -> dict[str, dict]:
    """The seed spread of each seeded run among `strategies` (run names, `scenario@model`). `first_metrics` are the main
    run's metrics (seed `seeds[0]`); `run(strategy, seed, directory)` runs one more closed loop,
    writes it under `directory` and returns its metrics."""
    spreads = {}
    if len(seeds) < 2:
        # One seed is no spread: the report shows none (the default run).
        return spreads
    for strategy in (s for s in strategies if parse_run(s)[0] in SEEDED_STRATEGIES):
        by_seed = {seeds[0]: first_metrics[strategy]}
        for seed in seeds[1:]:
            by_seed[seed] = run(strategy, seed, out / "seeds" / f"seed-{seed}")
        spreads[strategy] = seed_spread(by_seed)
    return spreads
