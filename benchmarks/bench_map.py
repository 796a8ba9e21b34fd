"""How long a WOB x rotary-speed map takes: the recommended settings beside rkf45, same grid.

    python benchmarks/bench_map.py [--size N] [--configs NAME,...] [--write | --no-write]

A script, not a test. Each configuration runs the real command in a fresh process,

    python -m drillsweep map --axis wob=5000:30000:S --axis rpm=10:200:R --ldp 4000 ...

(the Fig 15 setup, frequency-sweep preset, 1500 s per point with [1400, 1500] s analysed, every
point restarted from rest, classified as every map point is) on an N x N grid (``--size``,
default 100: 5000-29997.5 lbf x 10-199.98 RPM, the spec sweeps/map_wob_rpm_100.toml) with all
cores, and reports the wall time of the whole command (start-up, compile cache load, workers,
writing) and the CPU time of the process and its children. Configurations:

* **recommended**: ``--method auto --backend threads`` (README, "Speed");
* **rkf45-threads**: ``--method rkf45 --backend threads`` (the paper's stepper, same backend);
* **auto-rtol1e-6**: the recommended settings at a looser tolerance (what 100x less accuracy buys);
* **rkf45-loky**: ``--method rkf45`` on the default backend (today's defaults; the reference the
  others are compared with).

The maps of the configurations are compared point by point (regime and class agreement). A full
run writes the ``## Maps`` section of benchmarks/RESULTS.md (other sections are kept); a smaller
``--size`` only prints unless ``--write``. The files go to a temporary directory.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_md import RESULTS, ROOT, add_write_flags, machine_info, write_section  # noqa: E402

SECTION = "Maps"
CONFIGS = {
    "recommended": ["--method", "auto", "--backend", "threads"],
    "rkf45-threads": ["--method", "rkf45", "--backend", "threads"],
    "auto-rtol1e-6": ["--method", "auto", "--backend", "threads", "--rtol", "1e-6"],
    "rkf45-loky": ["--method", "rkf45", "--backend", "local"],
}
TARGET_S = 180.0


def grid_args(n: int) -> list[str]:
    wob_step = 25000.0 / (n - 1) if n > 1 else 25000.0
    rpm_step = 190.0 / (n - 1) if n > 1 else 190.0
    if n == 100:                       # the spec's steps (sweeps/map_wob_rpm_100.toml)
        wob_step, rpm_step = 252.5, 1.919
    return ["--axis", f"wob=5000:30000:{wob_step:.12g}", "--axis", f"rpm=10:200:{rpm_step:.12g}",
            "--ldp", "4000", "--t-end", "1500", "--transient", "1400", "--quiet"]


def run(config: str, n: int, out: Path) -> dict:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "drillsweep", "map", *grid_args(n),
                           *CONFIGS[config], "--out", str(out)], capture_output=True, text=True,
                          cwd=ROOT, check=False)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{config} failed (exit {proc.returncode}):\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    with h5py.File(out, "r") as f:
        g = f["map"]
        regime, kind = g["regime"][()], g["attractor_class"][()]
        steps, failed = int(g["steps"][()].sum()), int(np.count_nonzero(g["status"][()] > 0))
    return {"config": config, "wall": wall, "cpu": cpu, "points": n * n, "regime": regime,
            "class": kind, "steps": steps, "failed": failed, "load": os.getloadavg()[0]}


def render(rows: list[dict], n: int, info: dict) -> str:
    ref = rows[-1]
    lines = [
        f"`python benchmarks/bench_map.py --size {n}` — a {n} × {n} WOB × RPM map at 4000 m "
        "(frequency-sweep preset, 5000–30000 lbf × 10–200 RPM, 1500 s per point, the last 100 s "
        "analysed and classified), the whole command in a fresh process on all cores.",
        "",
        f"Machine: {info['cpu']}, {info['cores']} cores; Python {info['python']}, numba "
        f"{info['numba']}; commit {info['commit']}{' (dirty)' if info['dirty'] else ''}, "
        f"{info['date']}.",
        "",
        "| configuration | options | wall | CPU | per point (CPU) | steps per point | "
        f"regime as {ref['config']} | class as {ref['config']} | load after |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['config']} | `{' '.join(CONFIGS[r['config']])}` | {r['wall']:.0f} s | "
            f"{r['cpu']:.0f} s | {1e3 * r['cpu'] / r['points']:.1f} ms | "
            f"{r['steps'] / r['points']:.3g} | "
            f"{100 * np.mean(r['regime'] == ref['regime']):.1f} % | "
            f"{100 * np.mean(r['class'] == ref['class']):.1f} % | {r['load']:.1f} |")
    best = rows[0]
    verdict = "met" if best["wall"] <= TARGET_S else "not met"
    lines += ["", f"Target: the {n} × {n} map in ≤ {TARGET_S:.0f} s on 2 cores with the "
              f"recommended settings — {best['wall']:.0f} s, **{verdict}**."]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", type=int, default=100, help="points per axis (100)")
    ap.add_argument("--configs", default=",".join(CONFIGS),
                    help=f"comma-separated, of {', '.join(CONFIGS)} (all)")
    add_write_flags(ap, "the Maps section of RESULTS.md")
    args = ap.parse_args(argv)
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    unknown = sorted(set(configs) - set(CONFIGS))
    if unknown or args.size < 2:
        ap.error(f"unknown configuration(s) {unknown}" if unknown else "--size must be >= 2")
    write = (args.size == 100 and len(configs) == len(CONFIGS)) if args.write is None else args.write
    info = machine_info()
    with tempfile.TemporaryDirectory() as d:
        rows = []
        for c in configs:
            rows.append(run(c, args.size, Path(d) / f"{c}.h5"))
            print(f"{c}: {rows[-1]['wall']:.1f} s wall, {rows[-1]['cpu']:.1f} s CPU", flush=True)
    text = render(rows, args.size, info)
    print("\n" + text)
    if write:
        write_section(SECTION, text)
        print(f"\nwrote the '## {SECTION}' section of {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
