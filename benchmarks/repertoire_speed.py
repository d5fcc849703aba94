"""How fast ``gaitlab repertoire`` evaluates: evaluations per second against workers.

Each row builds a map of ``--evaluations`` policies of ``interp4`` on ``robot=pymunk`` under the
default protocol (a 15 s gait, 3000 physics steps; a map's evaluation plays no rest) in one
world, through the same code as the command (``gaitlab.repertoire.build.build``), with
``repertoire.workers=W`` local worker processes (or, with ``--dask``, a local Dask cluster of
W single-threaded worker processes). The rate is measured from the end of the first batch to
the end of the last, so the workers' start-up (each imports gaitlab and builds its robot once)
is left out; it is printed apart. The machine is shared: the load average is printed with each
row, and a second worker helps only as far as a core is free.

    python benchmarks/repertoire_speed.py [--workers 1 2] [--evaluations 96] [--batch 32] [--dask]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from gaitlab import composition
from gaitlab.registry import Registry
from gaitlab.repertoire.build import build

REGISTRY = Registry.load()


def plan_of(*overrides: str) -> composition.RunPlan:
    """The plan of ``gaitlab repertoire OVERRIDES``, composed and checked as the command does."""
    composition.store_schemas(REGISTRY)
    return composition.plan(composition.compose_jobs(list(overrides), REGISTRY)[0], REGISTRY)


def measure(workers: int, evaluations: int, batch: int, cluster: str) -> dict[str, float]:
    """One build; the steady rate (first batch excluded), the first batch's time and the total."""
    stamps: list[float] = []
    overrides = ["gait=interp4", "robot=pymunk", f"repertoire.evaluations={evaluations}", f"repertoire.batch={batch}",
                 "repertoire.worlds=1", f"repertoire.workers={workers}", f"repertoire.cluster={cluster}"]
    started = time.monotonic()
    with tempfile.TemporaryDirectory() as out:
        summary = build(plan_of(*overrides), Path(out), say=lambda line: stamps.append(time.monotonic()))
    steady = (len(stamps) - 1) * batch / (stamps[-1] - stamps[0]) if len(stamps) > 1 else float("nan")
    return {"rate": steady, "first_s": stamps[0] - started, "total_s": time.monotonic() - started,
            "evaluations": summary.evaluations, "load": os.getloadavg()[0]}


def dask_cluster(workers: int):  # type: ignore[no-untyped-def]
    from distributed import LocalCluster

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--evaluations", type=int, default=96)
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--dask", action="store_true", help="a local Dask cluster of W workers instead of processes")
    args = parser.parse_args()
    engine = "Dask LocalCluster" if args.dask else "local processes"
    print(f"interp4 on pymunk, default protocol (15 s gait), 1 world, batch {args.batch}, {os.cpu_count()} cores, "
          f"{engine}\n")
    print("| workers | evaluations | first batch (s) | total (s) | evaluations/s (after the first batch) "
          "| simulated s per wall s | load avg |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for workers in args.workers:
        if args.dask:
            with dask_cluster(workers) as cluster:
                row = measure(workers, args.evaluations, args.batch, cluster.scheduler_address)
        else:
            row = measure(workers, args.evaluations, args.batch, "")
        print(f"| {workers} | {row['evaluations']:.0f} | {row['first_s']:.1f} | {row['total_s']:.1f} | "
              f"{row['rate']:.2f} | {15.0 * row['rate']:.0f} | {row['load']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
