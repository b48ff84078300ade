"""One step of the ScenarioMPC FMU with dry_constraint none/scenario, and an infeasible start
(below the dry level, no inflow): prints the level-constraint outputs and the degraded log.

    PYTHONPATH=python /work/main/.venv/bin/python scripts/chance_fmu_probe.py
"""
from lario_cosim.fmu import Slave
from lario_cosim import paths
for mode, level, inflow in [("scenario", -0.15, 60.0), ("none", -0.15, 60.0), ("scenario", -0.21, 0.0)]:
    s = Slave(paths.CONTROLLER_FMU, "probe", logging_on=True)
    s.set(dry_constraint=mode, test_scenarios=10000, level=level, inflow=inflow)
    s.slave.setupExperiment(startTime=0.0)
    s.slave.enterInitializationMode(); s.slave.exitInitializationMode()
    status = s.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=3600.0)
    out = {n: s.get(n) for n in ["plan_status", "support_scenarios", "epsilon_posterior", "constraint_excess",
                                  "test_violation_frequency", "test_violation_upper", "test_time", "predicted_min_level", "scenarios_used"]}
    print(mode, level, inflow, out)
    print("  log:", [t for _, _, t in s.log if "degraded" in t or "dry" in t][:2])
    s.free()
