"""Decided against snapshotted classes on a WOB x RPM map (issue 16, items 1-2).

    python benchmarks/bench_decide.py [--n-wob 19] [--n-rpm 20] [--jobs 2] [--out DIR]

The map of the issue: l_dp = 4000 m, 5000-30000 lbf x 10-200 RPM, the frequency-sweep preset's
defaults otherwise. Six runs of ``python -m drillsweep map``:

* fixed:  the paper's window, [0, 1500] s observed over [1400, 1500] s; at rtol 1e-8 (the
  default), at rtol 1e-9, and over [0, 3000] s observed over [2900, 3000] s;
* decide: ``--horizon decide`` at its default maximum span of 3000 s (pieces of 100 s, a final
  window of 500 s), at rtol 1e-8 and 1e-9, and with a maximum span of 6000 s.

For each it prints the class shares, the undecided share (decide: no early decision and not
chaotic or quasi-periodic at the maximum span; fixed: ``regular`` / ``unclassified``), the
CPU time, and for the pairs (default, tighter tolerance) and (default, twice the span) the share
of points that keep their class, their regime (stick-slip / bit-bounce flags) and, for periodic
points, their period. The files stay in --out (default benchmarks/_build/decide) and are reused
when they are complete, so a rerun only prints; ``--render`` also writes the numbers as
markdown to stdout for RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np

RUNS = {                      # name: (horizon, t_end, transient, rtol)
    "fixed": ("fixed", 1500, 1400, 1e-8),
    "fixed-rtol1e-9": ("fixed", 1500, 1400, 1e-9),
    "fixed-3000s": ("fixed", 3000, 2900, 1e-8),
    "decide": ("decide", 3000, 2900, 1e-8),
    "decide-rtol1e-9": ("decide", 3000, 2900, 1e-9),
    "decide-6000s": ("decide", 6000, 5900, 1e-8),
    "decide-6000s-rtol1e-9": ("decide", 6000, 5900, 1e-9),
}


def run(name: str, args, out: Path) -> float:
    """Run one map unless its file is complete; returns the CPU time [s] (from the file)."""
    horizon, t_end, transient, rtol = RUNS[name]
    path = out / f"{name}.h5"
    if path.exists():
        with h5py.File(path, "r") as f:
            if f["map"]["done"][()].all():
                return float(f["map"]["wall_time"][()].sum())
    cmd = [sys.executable, "-m", "drillsweep", "map", "--ldp", "4000",
           "--axis", f"wob=5000:30000:{25000 / (args.n_wob - 1):.12g}",
           "--axis", f"rpm=10:200:{190 / (args.n_rpm - 1):.12g}",
           "--t-end", str(t_end), "--transient", str(transient), "--rtol", str(rtol),
           "--classify", "--horizon", horizon, "--jobs", str(args.jobs), "--out", str(path),
           "--quiet", "--resume"]
    start = time.perf_counter()
    subprocess.run(cmd, check=True)
    print(f"  {name}: {time.perf_counter() - start:.0f} s wall", file=sys.stderr)
    with h5py.File(path, "r") as f:
        return float(f["map"]["wall_time"][()].sum())


def load(path: Path) -> dict[str, np.ndarray]:
    with h5py.File(path, "r") as f:
        g = f["map"]
        meanings = str(g["attractor_class"].attrs["flag_meanings"]).split()[1:]
        out = {"class": np.array([meanings[c] for c in g["attractor_class"][()].ravel()]),
               "period": g["period"][()].ravel(),
               "regime": g["regime"][()].ravel()}
        if "decision" in g:
            reasons = str(g["decision"].attrs["flag_meanings"]).split()[1:]
            out["reason"] = np.array([reasons[c] for c in g["decision"][()].ravel()])
            out["t_simulated"] = g["t_simulated"][()].ravel()
        return out


def undecided(d: dict[str, np.ndarray]) -> np.ndarray:
    if "reason" in d:
        return np.isin(d["reason"], ("max_span", "failed"))
    return np.isin(d["class"], ("regular", "unclassified"))


def kept(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> tuple[float, float, float]:
    """Shares of points keeping (class, regime, period among periodic in a)."""
    same = a["class"] == b["class"]
    per = a["class"] == "periodic"
    period = (same & (a["period"] == b["period"]))[per].mean() if per.any() else float("nan")
    return float(same.mean()), float((a["regime"] == b["regime"]).mean()), float(period)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-wob", type=int, default=19)
    ap.add_argument("--n-rpm", type=int, default=20)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "_build" / "decide")
    ap.add_argument("--only", nargs="*", default=list(RUNS), choices=list(RUNS))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    cpu = {name: run(name, args, args.out) for name in args.only}
    data = {name: load(args.out / f"{name}.h5") for name in args.only}
    n = args.n_wob * args.n_rpm
    print(f"## {args.n_wob} x {args.n_rpm} map at 4000 m ({n} points)\n")
    print("| run | periodic | chaotic | quasi-periodic | regular | other | undecided | "
          "median t_simulated [s] | CPU [s] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for name, d in data.items():
        share = {k: 100 * float(np.mean(d["class"] == k))
                 for k in ("periodic", "chaotic", "quasi-periodic", "regular")}
        other = 100 - sum(share.values())
        med = f"{np.median(d['t_simulated']):.0f}" if "t_simulated" in d else RUNS[name][1]
        print(f"| {name} | " + " | ".join(f"{v:.0f} %" for v in share.values())
              + f" | {other:.0f} % | {100 * undecided(d).mean():.0f} % | {med} | {cpu[name]:.0f} |")
    print("\n| pair | class kept | regime kept | period kept (periodic) |")
    print("|---|---|---|---|")
    for base in ("fixed", "decide", "decide-6000s"):
        for other in (f"{base}-rtol1e-9", f"{base}-3000s", f"{base}-6000s"):
            if base in data and other in data:
                c, r, p = kept(data[base], data[other])
                print(f"| {base} vs {other} | {100 * c:.0f} % | {100 * r:.0f} % | {100 * p:.0f} % |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
