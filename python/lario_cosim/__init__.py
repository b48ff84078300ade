"""lario_cosim: drive lario's FMI 2.0 and FMI 3.0 co-simulation FMUs with fmpy.

- `paths`: where the data folder (LARIO_DATA), the FMUs (dist/) and the `lario` binary (LARIO_BIN) are.
- `defaults`: the paper's case as the FMUs' modelDescription.xml declares it, and the few paper
  numbers the XML does not hold.
- `fmi_base`, `fmu`, `fmu3`, `slave`: the slaves, variables by name, log kept: one base, an FMI
  2.0 and an FMI 3.0 subclass, and `open_slave`, which picks one by the FMU's version.
- `lake_data`, `cases`: the Lake Como record as numpy arrays; the cases every study runs (the
  paper's, any window of the record, a calendar year).
- `closed_loop`: the master, the controller FMU driving the Reservoir FMU (and the plant alone
  on a release schedule: the historical run, the replay); every study runs its loops there.
- `metrics`, `report`, `scenario_case`, `seeds`: what a run measured, the paper-case report.
- `campaigns`: the resumable campaign folder and the Dask execution the campaigns share.
- `montecarlo`: the Monte Carlo campaign; `tradeoff`: the chance-constraint trade-off study.
- `replay`: the observed Jan-Mar 2000 replayed through the Reservoir FMU.
- `cli`: the `lario-cosim` command.
"""
