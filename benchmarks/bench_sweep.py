"""Sweep scaling on Dask: a 40-run planar2 sweep on 1 and 2 local workers, in one run.

Reports each run's wall time (cluster start included), the speed-up of 2 workers over 1,
and the engine's per-run overhead: ``(wall x workers - sum of the runs' own times) / runs``
against the mean run time (the runs' own times come from the results rows), with the
cluster's start and stop in it, and without (a LocalCluster of the same size started
and stopped on its own, in the same run).

Run: ``python benchmarks/bench_sweep.py [--json OUT] [--runs 40]``.
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
import time
from pathlib import Path

from pathtrack.sweep import run_sweep, sweep_from_dict


def _sweep(runs: int):
    return sweep_from_dict({
        "name": "bench", "experiment": "paper", "seed": 11, "draws": runs // 2,
        "axes": {
            "controller.kind": ["proposed", "conventional"],
            "plant.mass_scale": {"distribution": "uniform", "low": 0.8, "high": 1.3},
            "plant.paper_friction": [True],
        },
    })


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--json", default=None)
    parser.add_argument("--runs", type=int, default=40)
    args = parser.parse_args(argv)
    from distributed import Client, LocalCluster

    spec = _sweep(args.runs)
    rows = {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                          host="127.0.0.1", dashboard_address=None) as cluster, \
                Client(cluster):
            pass
        startup = time.perf_counter() - t0
        with tempfile.TemporaryDirectory() as folder:
            start = time.perf_counter()
            report = run_sweep(spec, folder, workers=workers)
            wall = time.perf_counter() - start
            own = sum(float(r["run_time_s"]) for r in csv.DictReader(
                (Path(folder) / "results.csv").open()))
        overhead = (wall * workers - own) / report.ran
        steady = ((wall - startup) * workers - own) / report.ran
        rows[workers] = {"workers": workers, "runs": report.ran, "failed": report.failed,
                         "wall_s": wall, "runs_per_s": report.ran / wall,
                         "mean_run_s": own / report.ran, "overhead_per_run_s": overhead,
                         "overhead_fraction": overhead / (own / report.ran),
                         "cluster_start_stop_s": startup,
                         "overhead_fraction_without_start": steady / (own / report.ran)}
    speedup = rows[1]["wall_s"] / rows[2]["wall_s"]
    print(f"{'workers':>7s} {'runs':>5s} {'wall s':>8s} {'runs/s':>7s} {'run s':>7s} "
          f"{'start s':>8s} {'overhead/run':>12s} {'w/o start':>10s}")
    for row in rows.values():
        print(f"{row['workers']:7d} {row['runs']:5d} {row['wall_s']:8.2f} "
              f"{row['runs_per_s']:7.2f} {row['mean_run_s']:7.3f} "
              f"{row['cluster_start_stop_s']:8.2f} {100 * row['overhead_fraction']:11.1f}% "
              f"{100 * row['overhead_fraction_without_start']:9.1f}%")
    print(f"speed-up of 2 workers over 1: {speedup:.2f}x")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": list(rows.values()),
                                               "speedup_2_over_1": speedup}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
