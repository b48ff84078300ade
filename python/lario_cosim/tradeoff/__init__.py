"""The trade-off study of the scenario strategy's dry-level chance constraint: closed loops for
each violation level ε and constraint mode (`dry_constraint` none / scenario), on the paper's
case and on the record's test years, with the cost J against how often the lake went below the
dry level.

Why: the paper sizes K from ε and β, but its scenarios only enter an averaged cost, where the
scenario theory says nothing. With `dry_constraint = scenario` the plan keeps the storage above
the dry level in every scenario, and the theory bounds the probability that the plan's own
horizon goes dry. This study measures what that buys (dry hours) and what it costs (J), and
checks the bound against the realized future.

Per run (one case, one ε, one mode) the loop is `closed_loop`'s master (controller first, hourly,
FMI 2.0 or FMI 3.0) with one addition: the controller's `forecast[1..H]` gets the true inflow of
[t_k, t_k + H h) at every step (`feed_true_future`). The scenario strategy does not plan on it (only the oracle does,
src/controller/mod.rs); the controller only evaluates its plan on it and outputs the plan's
lowest level over the horizon, `external_min_level`. The columns measured:

- J, its dry and demand parts, dry hours (any, > 1 mm), degraded and fallback steps:
  `metrics.run_metrics` of the time series (the paper's a-posteriori cost);
- `dry_frequency` = dry hours / hours, `dry_frequency_over_1mm` the same for hours > 1 mm below,
  computed from the time series' `level_m` column (the plant's level at the end of each hour);
- the per-horizon violation frequency: over the steps k of the run, the fraction whose plan,
  applied open loop with the true inflow of the next H hours, takes the level below the dry
  level at some hour of that horizon (`external_min_level` < h_D). This is the event the
  scenario theory bounds by ε (the plan's violation of its H level rows under the true
  uncertainty). Consecutive horizons overlap by H - 1 hours, so violations come in runs and the
  steps are not independent trials. Three intervals are given, from the naive to the robust:
  the two-sided 95 % Clopper-Pearson interval with the steps as independent trials (too narrow
  under clustering, kept for comparison); a moving-block bootstrap interval (circular blocks of
  2H steps, resampled within each run, `BOOTSTRAP_DRAWS` draws), which keeps the runs of
  violations whole; and the Clopper-Pearson interval of the *block* frequency: the run cut into
  consecutive blocks of H steps, a block violating when any of its steps does. Every violating
  step lies in a violating block, so the per-step frequency is at most the block frequency, and
  the block interval's upper end bounds the per-step frequency while counting a run of
  violations once per block, not once per step (blocks are far closer to independent than
  steps; it is conservative, and the only one of the three that says something when no step
  violated). `horizon_violation_events` counts the clusters: runs of violating steps, joined
  when fewer than H steps apart;
- the means over the steps of the controller's `epsilon_posterior` (wait-and-judge level) and
  `test_violation_upper` (Clopper-Pearson upper bound of the plan's violation frequency on
  `test_scenarios` fresh scenarios of its own scenario model), and K (`scenarios_used`).

With `scenario_count = 0` (the study's default) K follows from ε and β in the controller; the
study records the K it used.

The package: `study` (the cases and the runs), `intervals` (the three intervals), `report` (the
tables, the figure, `combine`), `command` (`lario-cosim tradeoff`).
"""


from __future__ import annotations

from .command import add_parser, main
from .errors import TradeoffError
from .intervals import (BOOTSTRAP_BLOCK_HORIZONS, BOOTSTRAP_DRAWS, INTERVAL_CONFIDENCE, block_bootstrap, block_counts,
                        clopper_pearson, horizon_statistics, violation_events)
from .report import (COLUMNS, POOLED_COLUMNS, combine, plot, pooled_rows, read_csv, read_flags, write_csv,
                     write_markdown)
from .study import (OUTPUTS, STUDY_EPSILONS, STUDY_MODES, Case, paper_case, record_cases, run_loop, run_study,
                    study_cases, table_row)

__all__ = ["BOOTSTRAP_BLOCK_HORIZONS", "BOOTSTRAP_DRAWS", "COLUMNS", "Case", "INTERVAL_CONFIDENCE", "OUTPUTS",
           "POOLED_COLUMNS", "STUDY_EPSILONS", "STUDY_MODES", "TradeoffError", "add_parser", "block_bootstrap",
           "block_counts", "clopper_pearson", "combine", "horizon_statistics", "main", "paper_case", "plot",
           "pooled_rows", "read_csv", "read_flags", "record_cases", "run_loop", "run_study", "study_cases",
           "table_row", "violation_events", "write_csv", "write_markdown"]
