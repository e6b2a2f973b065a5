"""``python -m coopgrasp plot RUN.mcap --out DIR``: the seed's Figures 8–14 as PNG files."""

from __future__ import annotations

import argparse
import sys
from typing import List, Optional


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coopgrasp", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    plot = sub.add_parser("plot", help="draw the paper's figures from an MCAP log")
    plot.add_argument("log", help="run.mcap written by `coopgrasp run` or coopgrasp.run(..., mcap=...)")
    plot.add_argument("--out", default="figures", help="output directory (default: figures)")
    plot.add_argument("--dpi", type=int, default=110)
    args = parser.parse_args(argv)
    from . import CoopgraspError, read_mcap
    from .plots import save_figures

    try:
        run = read_mcap(args.log)
    except (CoopgraspError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if len(run) == 0:
        print(f"error: {args.log}: no samples", file=sys.stderr)
        return 2
    for path in save_figures(run, args.out, dpi=args.dpi):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
