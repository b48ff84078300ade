"""The Monte Carlo validation campaign (paper, Section 4.2 and Fig. 5), on Dask distributed.

The paper draws 50 inflow realizations of 2160 h (the FMUs' default experiment) from the
Prophet model trained on the 1999 inflow, runs every strategy in closed loop on each, and shows
each cost J normalised by the oracle's cost on the same realization as boxplots. Here the
realizations look like Lake Como's inflow and never come from the controller's own scenario
models:

- the record's windows first: January to March of each of the record's test years (13), from
  the day in 1-7 January with the weekday of the controller's time 0 (so the weekly cycle of the
  inflow falls on the controller's weekdays), each with the level observed that day;
- then draws of a stochastic daily generator fitted on the record's training years
  (`inflow_generator.SeasonalLogAR`, a seasonal AR model on the log inflow), for the rest of
  the `--realizations`; without the data folder, fitted on the Reservoir FMU's bundled table;
- one Dask task per (realization, run), each a full closed loop of the two FMUs
  (`closed_loop.run_closed_loop`, FMI 2.0 or FMI 3.0); the strategies that use a scenario model run once per model
  (`scenario@prophet-daily-ar`, `scenario@prophet-hourly`, ...); a LocalCluster of
  single-threaded worker processes by default, or any scheduler;
- each finished task is written at once to DIR/tasks/<realization>__<run>.csv (its time
  series, with a one-line JSON header); a failed task to DIR/tasks/<name>.error.json. A rerun
  skips the tasks whose .csv exists and retries the failed ones;
- the aggregates are DIR/summary.csv, DIR/realization_statistics.csv, DIR/report.md and
  DIR/boxplot.png.

The package, by concern: `realizations` (the record's windows, the generator's draws, their
statistics and files), `campaign` (the settings, the tasks), `aggregation` (summary rows and
comparisons), `report` (report.md and the figures); the folder and the executor are shared with
the benchmark (`lario_cosim.campaigns`).

Layout of DIR:
    campaign.json          the campaign's settings (a rerun must match them)
    realizations/<r>.csv   each realization's true hourly inflow (hour -1 is the hour before t = 0)
    tasks/<r>__<run>.csv   a finished task; tasks/<r>__<run>.error.json a failed one
    runs.jsonl             one line per invocation: tasks run, failed, skipped, wall time
    summary.csv, realization_statistics.csv, report.md, boxplot.png
"""

from __future__ import annotations

from ..campaigns.execution import CampaignRun, FmuSource, fmu_source
from ..campaigns.store import CampaignError, Task, error_file, read_task, record_result, task_file
from .aggregation import NEGLIGIBLE_COST, REFERENCE, SUMMARY_COLUMNS, summary_rows, win_rate
from .campaign import (IDENTITY_KEYS, CampaignConfig, check_controller_parameters, prepare, resolve_defaults,
                       run_campaign, run_task)
from .realizations import (STATISTICS_TOLERANCE, Realization, fit_generator, generator_realizations, load_realization,
                           realization_statistics, record_realizations, record_start, record_statistics,
                           save_realization, statistics_rows)
from .report import _statistics_table, plot_boxplot, plot_statistics, write_aggregates, write_report

__all__ = ["CampaignConfig", "CampaignError", "CampaignRun", "FmuSource", "IDENTITY_KEYS", "NEGLIGIBLE_COST",
           "REFERENCE", "Realization", "STATISTICS_TOLERANCE", "SUMMARY_COLUMNS", "Task", "check_controller_parameters",
           "error_file", "fit_generator", "fmu_source", "generator_realizations", "load_realization", "plot_boxplot",
           "plot_statistics", "prepare", "read_task", "realization_statistics", "record_realizations", "record_result",
           "record_start", "record_statistics", "resolve_defaults", "run_campaign", "run_task", "save_realization",
           "statistics_rows", "summary_rows", "task_file", "win_rate", "write_aggregates", "write_report",
           "_statistics_table"]
