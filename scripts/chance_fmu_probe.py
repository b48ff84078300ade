"""One step of the ScenarioMPC FMU with dry_constraint none/scenario, and an infeasible start
(below the dry level, no inflow): prints the level-constraint outputs and the degraded log.

    .venv/bin/python scripts/chance_fmu_probe.py
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from lario_cosim import defaults, paths  # noqa: E402
from lario_cosim.slave import open_slave  # noqa: E402

OUTPUTS = ["plan_status", "support_scenarios", "epsilon_posterior", "constraint_excess", "test_violation_frequency",
           "test_violation_upper", "test_time", "predicted_min_level", "scenarios_used"]

step_s = defaults.default_experiment(paths.CONTROLLER_FMU).step_s
for mode, level, inflow in [("scenario", -0.15, 60.0), ("none", -0.15, 60.0), ("scenario", -0.21, 0.0)]:
    with open_slave(paths.CONTROLLER_FMU, "probe", logging_on=True) as ctrl:
        ctrl.initialize(0.0, None, dry_constraint=mode, test_scenarios=10000, level=level, inflow=inflow)
        ctrl.do_step(0.0, step_s)
        print(mode, level, inflow, {name: ctrl.get(name) for name in OUTPUTS})
        print("  log:", [text for _, _, text in ctrl.log if "degraded" in text or "dry" in text][:2])
