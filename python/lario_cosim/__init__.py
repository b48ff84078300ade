"""lario_cosim: drive lario's FMI 2.0 co-simulation FMUs with fmpy.

- `paths`: where the data folder (LARIO_DATA), the FMUs (dist/) and the `lario` binary (LARIO_BIN) are.
- `defaults`: the paper's case as the FMUs' modelDescription.xml declares it, and the few paper
  numbers the XML does not hold.
- `fmu`: a thin FMU2Slave wrapper that addresses variables by name and keeps the FMU's log.
- `lake_data`: the Lake Como record as numpy arrays.
- `closed_loop`, `scenario_case`: the controller FMU driving the Reservoir FMU; the paper's case.
- `montecarlo`: the Monte Carlo campaign on Dask.
- `replay`: the observed Jan-Mar 2000 replayed through the Reservoir FMU.
- `cli`: the `lario-cosim` command.
"""
