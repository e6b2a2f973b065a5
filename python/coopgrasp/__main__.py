"""``python -m coopgrasp``: the seed's figures from a log, and parameter sweeps.

- ``plot RUN.mcap --out DIR``: the seed's Figures 8–14 as PNG files.
- ``sweep SCENARIO --param PATH=VALUES ... --out DIR``: a sweep on Dask (``coopgrasp[sweep]``);
  VALUES is ``lo:hi:count``, ``a,b,c``, ``U(lo,hi)`` or ``N(mean,std)`` (with ``--samples``).
- ``plot-sweep DIR``: the sweep's maps as PNG files.

Exit codes: 0 done, 2 bad input (or a missing extra), 130 interrupted.
"""

from __future__ import annotations

import argparse
import sys
from typing import List, Optional


def _plot(args: argparse.Namespace) -> int:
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


def _sweep(args: argparse.Namespace) -> int:
    from . import CoopgraspError
    from .sweeps import parse_param, sweep

    try:
        params = dict(parse_param(p) for p in args.param)
        df = sweep(
            args.scenario,
            params,
            n=args.samples,
            seed=args.seed,
            plant=args.plant,
            duration=args.duration,
            client=args.scheduler,
            workers=args.workers,
            chunk=args.chunk,
            out=args.out,
            progress=not args.quiet,
            check=not args.no_check,
        )
    except (CoopgraspError, ValueError, ImportError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are in {args.out}; run the same command again to resume", file=sys.stderr)
        return 130
    counts = df["status"].value_counts()
    print(f"{len(df)} runs in {args.out}")
    for status, count in counts.items():
        print(f"  {status:16s} {count}")
    known = df[df["plan_carries"].notna() & df["carried"].notna()]
    if len(known):
        agree = int((known["plan_carries"] == known["carried"]).sum())
        print(f"  planner verdict matches the plant on {agree}/{len(known)} runs")
    errors = df[df["status"] == "error"]
    for _, row in errors.head(5).iterrows():
        print(f"  run {row['index']}: {row['reason']}")
    return 0


def _plot_sweep(args: argparse.Namespace) -> int:
    from .sweeps import read
    from .sweeps.plots import save_maps

    try:
        df = read(args.dir)
        if len(df) == 0:
            print(f"error: {args.dir}: no finished runs", file=sys.stderr)
            return 2
        paths = save_maps(df, args.out or f"{args.dir.rstrip('/')}/maps", args.x, args.y, dpi=args.dpi)
    except (ValueError, ImportError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    return 0


def main(argv: Optional[List[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m coopgrasp", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    plot = sub.add_parser("plot", help="draw the paper's figures from an MCAP log")
    plot.add_argument("log", help="run.mcap written by `coopgrasp run` or coopgrasp.run(..., mcap=...)")
    plot.add_argument("--out", default="figures", help="output directory (default: figures)")
    plot.add_argument("--dpi", type=int, default=110)
    plot.set_defaults(func=_plot)

    sw = sub.add_parser("sweep", help="run a parameter sweep on Dask (needs coopgrasp[sweep])")
    sw.add_argument("scenario", help="scenario TOML file")
    sw.add_argument("--param", action="append", required=True, metavar="PATH=VALUES", help="e.g. robots.0.contact.mu=0.02:0.2:10, plant.object_mass_scale=1,1.3, object.mass=U(1,3)")
    sw.add_argument("--samples", type=int, default=None, help="draws of the distributions per grid point")
    sw.add_argument("--seed", type=int, default=0)
    sw.add_argument("--plant", choices=["model", "rapier"], default="model")
    sw.add_argument("--duration", type=float, default=None, help="override the scenario's duration (s)")
    where = sw.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    where.add_argument("--scheduler", default=None, metavar="ADDR", help="a running Dask scheduler, e.g. tcp://host:8786")
    sw.add_argument("--chunk", type=int, default=None, help="runs per task (default: tasks of ≥ 50 ms)")
    sw.add_argument("--out", required=True, help="directory of the Parquet dataset (resumed when it exists)")
    sw.add_argument("--no-check", action="store_true", help="skip check per run (no margins or planner verdict)")
    sw.add_argument("--quiet", action="store_true", help="no progress line")
    sw.set_defaults(func=_sweep)

    ps = sub.add_parser("plot-sweep", help="draw a sweep's maps")
    ps.add_argument("dir", help="the sweep's --out directory")
    ps.add_argument("--x", default=None, help="parameter on the x axis (default: the first)")
    ps.add_argument("--y", default=None, help="parameter on the y axis (default: the second)")
    ps.add_argument("--out", default=None, help="output directory (default: DIR/maps)")
    ps.add_argument("--dpi", type=int, default=110)
    ps.set_defaults(func=_plot_sweep)

    args = parser.parse_args(argv)
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
