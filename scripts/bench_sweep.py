"""Sweep throughput (docs/benchmarks.md, "Sweeps"): N runs of the default scenario on the model
plant, as a plain loop over the same runs in this process, then as a sweep on a LocalCluster of
1 and of 2 worker processes. Prints runs/s, the speed-up from 1 to 2 workers and the overhead
per run of the 1-worker sweep against the plain loop (cluster start included).

    .venv/bin/python scripts/bench_sweep.py [--runs 1000] [--duration 2.0]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import coopgrasp as cg
from coopgrasp.sweeps import plan
from coopgrasp.sweeps.runner import run_one


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--duration", type=float, default=2.0)
    args = parser.parse_args()
    scenario = cg.Scenario.default()
    params = {"plant.object_mass_scale": cg.Uniform(1.0, 1.1), "controller.omega_n": cg.Uniform(15.0, 25.0)}
    print(f"{platform.node()} {os.cpu_count()} cores; {args.runs} runs of {args.duration} s of {scenario.name} on the model plant")

    base = plan.apply(scenario.to_dict(), [("simulation.duration", args.duration)])
    runs = plan.build(base, params, args.runs, 0)
    start = time.perf_counter()
    rows = [run_one(base, spec, "model", None, True) for spec in runs.runs]
    loop = time.perf_counter() - start
    assert all(r["status"] == "ok" for r in rows), {r["status"] for r in rows}
    print(f"plain loop      {loop:8.1f} s  {args.runs / loop:6.2f} runs/s")

    times = {}
    for workers in (1, 2):
        start = time.perf_counter()
        df = cg.sweep(scenario, params, n=args.runs, seed=0, duration=args.duration, workers=workers, progress=False)
        times[workers] = time.perf_counter() - start
        assert len(df) == args.runs and (df["status"] == "ok").all()
        print(f"sweep, {workers} worker{'s' if workers > 1 else ' '} {times[workers]:8.1f} s  {args.runs / times[workers]:6.2f} runs/s")
    print(f"speed-up 1 → 2 workers: {times[1] / times[2]:.2f}×")
    print(f"overhead per run, 1 worker vs plain loop: {(times[1] - loop) / args.runs * 1e3:+.1f} ms ({(times[1] / loop - 1) * 100:+.1f} %)")


if __name__ == "__main__":
    main()
