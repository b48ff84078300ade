"""The perfect-foresight bound's place in the benchmark.

The bound is the whole-window optimum with the true inflow, an offline convex program solved by
the `lario bound` command (another part of lario). The benchmark asks the `lario` binary whether
it has that command; until it does, the report lists the bound as not run and why. When it
does, `bound_task` is where its per-case objectives enter the campaign, as one more run of each
case (the report already draws every run in the Pareto plot and the tables).
"""

from __future__ import annotations

import subprocess

from .. import paths

#: The run name of the bound in the benchmark's tables.
BOUND = "perfect-foresight"
#: The `lario` subcommand that computes it.
COMMAND = "bound"


def unavailable() -> str | None:
    """None when the `lario` binary has the bound command, else why the bound is not run."""
    try:
        binary = paths.lario_binary()
    except paths.MissingBuild as missing:
        return f"no lario binary to compute it ({missing})"
    done = subprocess.run([str(binary), COMMAND, "--help"], capture_output=True, text=True)
    if done.returncode != 0:
        return f"this lario binary ({binary}) has no `{COMMAND}` command"
    return ("`lario bound` exists, but this benchmark does not read its results yet "
            "(lario_cosim.benchmark.bound is where they join the runs)")
