"""lario_cosim: drive lario's FMI 2.0 co-simulation FMUs with fmpy.

- `fmu`: a thin FMU2Slave wrapper that addresses variables by name and keeps the FMU's log.
- `lake_data`: the Lake Como record (../shared/data/lake_como, LARIO_DATA overrides).
- `replay`: the observed Jan-Mar 2000 replayed through the Reservoir FMU.
- `cli`: the `lario-cosim` command.
"""

from pathlib import Path

#: The repository root (python/ is one level below it).
REPO_ROOT = Path(__file__).resolve().parents[2]
#: Where `make fmus` writes the FMUs.
DIST = REPO_ROOT / "dist"
