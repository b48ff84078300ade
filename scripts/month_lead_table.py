"""The month x lead table of docs/scenarios.md from a `lario verify` folder's daily_leads.csv.

Each cell: coverage of the 10-90 % band (below p10 / above p90, %), CRPS skill against the
climatology and against persistence of the last observed day (1 - CRPS / CRPS of the reference,
both over the same cases), origins at 00:00 (no hour of the day observed).

    .venv/bin/python scripts/month_lead_table.py out/verify [--model prophet-daily-ar]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

from lario_cosim.verify import pooled, read_daily  # noqa: E402

MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")


def cell(rows: list[dict], model: str, months: list[int], lead: int, quantity: str) -> str:
    m = pooled(rows, model, "00:00", months, lead, quantity)
    c = pooled(rows, "climatology", "00:00", months, lead, quantity)
    p = pooled(rows, "persistence", "00:00", months, lead, quantity)
    if m is None or c is None or p is None:
        return "-"
    return (f"{100 * m['coverage']:.1f} ({100 * m['below_p10']:.0f}/{100 * m['above_p90']:.0f}), "
            f"{1 - m['crps'] / c['crps']:.2f}, {1 - m['crps'] / p['crps']:.2f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("dir", type=Path)
    parser.add_argument("--model", default="prophet-daily-ar")
    args = parser.parse_args()
    path = args.dir / "daily_leads.csv"
    if not path.is_file():
        parser.error(f"{path}: no such file (a `lario verify --dir` folder with leads of days)")
    rows = read_daily(path)
    leads = sorted({r["lead_days"] for r in rows if r["source"] == args.model})
    if not leads:
        parser.error(f"{path}: no leads of days for {args.model}")
    for quantity, title in (("day", "the mean inflow of the lead's day"),
                            ("cumulative", "the mean inflow over the lead's days (cumulative volume)")):
        print(f"{args.model}, {title}, origins at 00:00. Cell: coverage % (below p10 / above p90), "
              "CRPS skill vs climatology, vs persistence.\n")
        print("| month | " + " | ".join(f"{lead} d" for lead in leads) + " |")
        print("|---|" + "---|" * len(leads))
        months = sorted({r["month"] for r in rows if r["source"] == args.model})
        for month in months:
            print(f"| {MONTHS[month - 1]} | " + " | ".join(cell(rows, args.model, [month], lead, quantity)
                                                          for lead in leads) + " |")
        print("| all | " + " | ".join(cell(rows, args.model, months, lead, quantity) for lead in leads) + " |\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
