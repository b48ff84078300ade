"""The trade-off study's intervals on the per-horizon violation frequency (see the package
documentation): steps as trials, the moving-block bootstrap, blocks of H steps as trials."""

from __future__ import annotations

import numpy as np

from .. import paired
from .errors import TradeoffError

#: The confidence of the intervals on the per-horizon frequency (two-sided).
INTERVAL_CONFIDENCE = 0.95
#: Resamples of the moving-block bootstrap.
BOOTSTRAP_DRAWS = 4000
#: Bootstrap block length in horizons: blocks of 2H steps hold a whole run of violations (a run
#: is at most about H steps long, the horizons that contain one dry stretch of the true future).
BOOTSTRAP_BLOCK_HORIZONS = 2


def clopper_pearson(successes: int, trials: int, confidence: float = INTERVAL_CONFIDENCE) -> tuple[float, float]:
    """The two-sided Clopper-Pearson interval of a binomial proportion (`paired.clopper_pearson`);
    TradeoffError for counts that are not a proportion."""
    try:
        return paired.clopper_pearson(successes, trials, confidence)
    except ValueError as error:
        raise TradeoffError(str(error)) from None


def violation_events(flags: np.ndarray, horizon: int) -> int:
    """The clusters of violating steps: runs of True in `flags`, two runs joined when fewer than
    `horizon` steps apart (their horizons overlap)."""
    steps = np.flatnonzero(np.asarray(flags, dtype=bool))
    if steps.size == 0:
        return 0
    return int(1 + (np.diff(steps) >= horizon).sum())


def block_counts(flags: np.ndarray, block: int) -> tuple[int, int]:
    """(violating blocks, blocks): `flags` cut into consecutive blocks of `block` steps (a last,
    shorter block counts as one), a block violating when any of its steps does."""
    flags = np.asarray(flags, dtype=bool)
    if block < 1:
        raise TradeoffError(f"need a block of at least one step, got {block}")
    starts = range(0, len(flags), block)
    return int(sum(bool(flags[i : i + block].any()) for i in starts)), len(starts)


def block_bootstrap(series: list[np.ndarray], block: int, draws: int = BOOTSTRAP_DRAWS,
                    confidence: float = INTERVAL_CONFIDENCE, seed: int = 20261217) -> tuple[float, float]:
    """The percentile interval of the pooled frequency of True over `series` (one flag array per
    run), by the circular moving-block bootstrap: each run is rebuilt from ceil(n / block)
    blocks of `block` consecutive steps starting at uniform positions (wrapping at its end), runs
    resampled separately and pooled. (0, 0) when nothing violated: the bootstrap cannot see a
    rate it never observed (the block interval can)."""
    rng = np.random.default_rng(seed)
    total_steps = sum(len(f) for f in series)
    if total_steps == 0:
        return 0.0, 1.0
    counts = np.zeros(draws)
    for flags in series:
        flags = np.asarray(flags, dtype=float)
        n = len(flags)
        if n == 0 or not flags.any():
            continue
        length = min(block, n)
        wrapped = np.concatenate([flags, flags[: length - 1]])
        window = np.concatenate([[0.0], np.cumsum(wrapped)])
        block_sums = window[length : length + n] - window[:n]  # the block starting at each step
        blocks = -(-n // length)
        starts = rng.integers(0, n, size=(draws, blocks))
        sums = block_sums[starts]
        # The last block is cut so that each resample has n steps, like the run.
        last = n - (blocks - 1) * length
        if last < length:
            sums[:, -1] = window[starts[:, -1] + last] - window[starts[:, -1]]
        counts += sums.sum(axis=1)
    alpha = 1.0 - confidence
    low, high = np.quantile(counts / total_steps, [alpha / 2, 1 - alpha / 2])
    return float(low), float(high)


def horizon_statistics(flags_by_run: list[np.ndarray], horizon: int) -> dict:
    """The per-horizon violation counts and the three intervals (module doc) of one run or of
    several pooled: steps as trials, the moving-block bootstrap, blocks of H steps as trials."""
    steps = sum(len(f) for f in flags_by_run)
    violations = int(sum(int(np.count_nonzero(f)) for f in flags_by_run))
    low, high = clopper_pearson(violations, steps)
    boot_low, boot_high = block_bootstrap(flags_by_run, BOOTSTRAP_BLOCK_HORIZONS * horizon)
    block_hits, blocks = (sum(x) for x in zip(*(block_counts(f, horizon) for f in flags_by_run)))
    block_low, block_high = clopper_pearson(block_hits, blocks)
    return {"horizon_steps": steps, "horizon_violations": violations,
            "horizon_violation_frequency": violations / steps if steps else float("nan"),
            "horizon_violation_low": low, "horizon_violation_high": high,
            "horizon_violation_events": sum(violation_events(f, horizon) for f in flags_by_run),
            "horizon_bootstrap_low": boot_low, "horizon_bootstrap_high": boot_high,
            "horizon_blocks": blocks, "horizon_block_violations": block_hits,
            "horizon_block_low": block_low, "horizon_block_high": block_high}
