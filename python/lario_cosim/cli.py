"""`lario-cosim`: co-simulation commands."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import DIST, lake_data


def _replay(args: argparse.Namespace) -> int:
    from . import replay

    fmu = Path(args.fmu)
    if not fmu.is_file():
        print(f"lario-cosim: {fmu} does not exist; run `make fmus` first", file=sys.stderr)
        return 2
    out = Path(args.out)
    if lake_data.data_available():
        result = replay.replay_2000(fmu, days=args.days)
    else:
        print(f"No Lake Como data at {lake_data.data_dir()} (set LARIO_DATA): running the synthetic default instead.")
        result = replay.synthetic_case(fmu, days=min(args.days, 30))
    text = replay.summary(result)
    print(text)
    out.mkdir(parents=True, exist_ok=True)
    (out / "replay_summary.txt").write_text(text + "\n")
    replay.plot(result, out / "replay_level.png")
    print(f"wrote {out / 'replay_level.png'} and {out / 'replay_summary.txt'}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="lario-cosim", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    replay = commands.add_parser("replay", help="replay observed Jan-Mar 2000 through the Reservoir FMU")
    replay.add_argument("--fmu", default=str(DIST / "Reservoir.fmu"))
    replay.add_argument("--days", type=int, default=91)
    replay.add_argument("--out", default="out/replay")
    replay.set_defaults(run=_replay)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
