"""Cluster overhead: the same small sweep locally and on a 2-worker dask LocalCluster.

    python benchmarks/bench_cluster.py [--points N]

Writes the ``## Cluster`` section of benchmarks/RESULTS.md. Both runs are whole command lines;
the LocalCluster is started before the timed run (its start-up is reported separately), so the
difference is what the dask path costs per point: task serialisation, scheduler round trips and
the wave synchronisation of followed lines.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_md import machine, write_section  # noqa: E402

PY = sys.executable


def timed(args: list[str], cwd: str) -> float:
    start = time.perf_counter()
    proc = subprocess.run([PY, "-m", "drillsweep", *args], cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"failed: drillsweep {' '.join(args)}\n{proc.stderr}")
    return time.perf_counter() - start


def main() -> None:
    from distributed import LocalCluster

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", type=int, default=64, help="restarted points (64)")
    opts = ap.parse_args()
    stop = 100 + 20 * (opts.points - 1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        timed(["simulate", "--scenario", "normal", "--t-end", "1", "--transient", "0"], tmp)
        for ic, label in (("restarted", f"{opts.points} restarted points"),
                          ("followed", f"{opts.points} followed points (one chain)")):
            sweep = ["length", "--wob", "5000", "--ldp", f"100:{stop}:20", "--ic", ic,
                     "--t-end", "300", "--transient", "250", "--quiet"]
            local = timed([*sweep, "--jobs", "2", "--out", f"local_{ic}.h5"], tmp)
            t0 = time.perf_counter()
            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                startup = time.perf_counter() - t0
                dask = timed([*sweep, "--backend", "dask", "--scheduler",
                              cluster.scheduler_address, "--out", f"dask_{ic}.h5"], tmp)
            per_point = (dask - local) / opts.points * 1e3
            rows.append(f"| {label}, 300 s each | {local:.1f} s | {dask:.1f} s | "
                        f"{per_point:+.0f} ms | {startup:.1f} s |")
    table = ("| sweep | local `--jobs 2` | dask, 2-worker LocalCluster | overhead per point | "
             "cluster start-up (not in the dask column) |\n|---|---|---|---|---|\n" + "\n".join(rows))
    text = (f"Machine: {machine()}.\nCommand: `python benchmarks/bench_cluster.py --points "
            f"{opts.points}`.\n\n{table}\n\n"
            "How throughput should scale: restarted points are independent tasks, so throughput "
            "grows with the number of workers until the client's per-point cost (receiving a "
            "result of ~2 kB, writing and flushing it: about 1 ms) or the scheduler's (a few ms "
            "per task) is comparable to a point's compute time divided by the workers — with "
            "points of 0.1-0.5 s, that is a few hundred workers. A followed line is a chain: its "
            "points run one after another on one worker whatever the cluster size, so a sweep "
            "with L followed lines uses at most L workers for them (spread the other lines — "
            "restarted points, other WOBs and directions — over the rest), and its wall time is "
            "at least the longest chain's.")
    write_section("Cluster", text)
    print(text)


if __name__ == "__main__":
    main()
