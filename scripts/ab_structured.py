#!/usr/bin/env python3
"""A/B benchmark of two builds of the structured solver: alternate runs of their `structured`
bench binaries in profile mode (STRUCTURED_PROFILE=K,N), the order swapped every round, and print
the medians and the median of the per-round new/old ratios.

    cargo bench --bench structured --no-run          # in each checkout; note the binary's path
    python3 scripts/ab_structured.py OLD_BIN NEW_BIN [--k 380] [--solves 40] [--rounds 12] [--threads 0]

`--threads 0` is the automatic choice, 1 one thread. Alternating rounds let a burst of load on the
shared machine hit both builds alike; quote the ratio, not the absolute times.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess


def median_ms(binary: str, k: int, solves: int, threads: int) -> float:
    env = {**os.environ, "STRUCTURED_PROFILE": f"{k},{solves}", "STRUCTURED_THREADS": str(threads)}
    out = subprocess.run([binary, "--bench"], env=env, capture_output=True, text=True, check=True).stdout
    found = re.search(r"median ([0-9.]+) ms", out)
    if not found:
        raise SystemExit(f"{binary}: no profile line in its output:\n{out}")
    return float(found.group(1))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old")
    parser.add_argument("new")
    parser.add_argument("--k", type=int, default=380)
    parser.add_argument("--solves", type=int, default=40, help="solves per run (its median is the run's time)")
    parser.add_argument("--rounds", type=int, default=12)
    parser.add_argument("--threads", type=int, default=0)
    args = parser.parse_args()
    old, new, ratios = [], [], []
    for r in range(args.rounds):
        order = ("old", "new") if r % 2 == 0 else ("new", "old")
        times = {name: median_ms(getattr(args, name), args.k, args.solves, args.threads) for name in order}
        old.append(times["old"])
        new.append(times["new"])
        ratios.append(times["new"] / times["old"])
        print(f"round {r + 1}/{args.rounds}: old {times['old']:.3f} ms, new {times['new']:.3f} ms, new/old {ratios[-1]:.3f}",
              flush=True)
    print(f"K = {args.k}, threads {args.threads or 'auto'}, {args.rounds} rounds: median old {statistics.median(old):.3f} ms, "
          f"new {statistics.median(new):.3f} ms; median new/old {statistics.median(ratios):.3f} "
          f"(min {min(ratios):.3f}, max {max(ratios):.3f})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
