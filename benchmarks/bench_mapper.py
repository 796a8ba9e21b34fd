"""The 50 x 50 basins at l_dp = 2690 m, 5000 lbf: the recurrences mapper against fixed spans.

    python benchmarks/bench_mapper.py [--jobs 2] [--out DIR] [--render]

Runs (or reuses, when complete, from --out, default benchmarks/_build/mapper) the grid of
sweeps/basins_2690.toml (x(0) in [-10, 14.5] mm x x_dot(0) in [-12, 12.5] mm/s, 0.5 steps):

* ``fixed``: 1500 s per start, the last 100 s judged (today's answer, the baseline);
* ``long``: 6000 s per start, the last 100 s judged (the reference: the large attractor is
  absorbing, so a start on it at 6000 s was on its way there);
* ``mapped``: ``--mapper`` at its defaults (the atlas from 16 starts, early stop after 30
  passages in a known attractor's cells, escape of the chaotic attractor with 64 members);
* ``mapped-rtol1e-9`` and ``mapped-tmax6000``: the same at a tighter tolerance, and with a
  maximum span twice the default.

A start is on the large stick-slipping attractor in a fixed run when its last window has
x_max > 12 mm (the exit rule of ``escape``); in a mapped file when its label is the catalogue
entry whose x_max exceeds 12 mm. It prints the seconds simulated (points, learning, escape
members), the CPU time, the shares, the agreement of the mapped labels with the fixed runs, and
the escape statistics of the small state; ``--render`` prints markdown for RESULTS.md.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np

GRID = ["basins", "--scenario", "length-sweep", "--wob", "5000", "--set", "l_dp=2690",
        "--axis", "x=-0.01:0.0145:0.0005", "--axis", "x_dot=-0.012:0.0125:0.0005"]
RUNS = {
    "fixed": ["--t-end", "1500", "--transient", "1400"],
    "long": ["--t-end", "6000", "--transient", "5900"],
    "mapped": ["--mapper"],
    "mapped-rtol1e-9": ["--mapper", "--rtol", "1e-9"],
    "mapped-tmax6000": ["--mapper", "--t-max", "6000"],
}
LARGE_X = 0.012


def run(name: str, jobs: int, out: Path) -> tuple[Path, float]:
    path = out / f"basins_2690_{name}.h5"
    if path.exists():
        with h5py.File(path, "r") as f:
            if int(f.attrs.get("analysed", 0)) == 1:
                return path, float("nan")
    argv = [sys.executable, "-m", "drillsweep", *GRID, *RUNS[name], "--jobs", str(jobs),
            "--quiet", "--out", str(path)] + (["--resume"] if path.exists() else [])
    t0 = os.times()
    proc = subprocess.run(argv, capture_output=True, text=True)
    t1 = os.times()
    if proc.returncode != 0:
        sys.exit(f"{name} failed:\n{proc.stderr}")
    return path, (t1.children_user + t1.children_system) - (t0.children_user + t0.children_system)


def numbers(path: Path) -> dict:
    with h5py.File(path, "r") as f:
        g = f["basins"]
        n = g["done"].size
        out = {"n": n}
        if "mapped" not in g:
            out["large"] = (g["x_max"][()] > LARGE_X).ravel()
            out["simulated"] = n * float(f.attrs["t_end"])
            return out
        c = f["catalogue"]
        k = int(c.attrs["n_attractors"])
        big = np.flatnonzero(c["x_max"][:k] > LARGE_X)
        lab = g["attractor"][()].ravel()
        out["large"] = np.isin(lab, big)
        out["labelled"] = lab >= 0
        out["labels"] = lab
        points = float(np.nansum(g["t_simulated"][()]))
        learn = float(f["atlas"].attrs["learn_simulated"])
        escape = float(np.nansum(f["transients"]["member_simulated"][()])) if "transients" in f else 0.0
        out.update(simulated=points + learn + escape, points=points, learn=learn, escape=escape,
                   median=float(np.median(g["t_simulated"][()])), n_attractors=k,
                   fraction=c["fraction"][:k].copy())
        if "transients" in f and "fraction_asymptotic" in f["transients"]:
            t = f["transients"]
            out["asymptotic"] = t["fraction_asymptotic"][()]
            out["escape_rows"] = [
                {"entry": int(t["entry"][r]), "kappa": float(t["kappa"][r]),
                 "lo": float(t["kappa_lo"][r]), "hi": float(t["kappa_hi"][r]),
                 "lifetime": float(t["lifetime"][r]), "life_lo": float(t["lifetime_lo"][r]),
                 "life_hi": float(t["lifetime_hi"][r]), "escapes": int(t["escapes"][r]),
                 "members": int(t.attrs["members"])} for r in range(t["entry"].shape[0])]
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", type=Path, default=Path(__file__).parent / "_build" / "mapper")
    ap.add_argument("--render", action="store_true")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    res = {}
    for name in RUNS:
        path, cpu = run(name, args.jobs, args.out)
        res[name] = {**numbers(path), "cpu": cpu}
    fixed, long_ = res["fixed"], res["long"]
    lines = ["| run | simulated [s] | ratio to fixed | CPU [s] | on the large attractor |",
             "|---|---:|---:|---:|---|"]
    for name, r in res.items():
        share = f"{r['large'].mean():.1%}"
        if "asymptotic" in r:
            share += " first settling; asymptotic " + ", ".join(f"{a:.1%}" for a in r["asymptotic"])
        lines.append(f"| {name} | {r['simulated']:.3g} | {fixed['simulated'] / r['simulated']:.1f}x"
                     f" | {r['cpu']:.0f} | {share} |")
    print("\n".join(lines))
    for name in ("mapped", "mapped-rtol1e-9", "mapped-tmax6000"):
        r = res[name]
        big = r["large"]
        print(f"\n{name}: points {r['points']:.3g} s (median {r['median']:.3g} s per start), "
              f"learn {r['learn']:.3g} s, escape {r['escape']:.3g} s; {r['n_attractors']} "
              f"attractors, fractions {np.round(r['fraction'], 4).tolist()}")
        print(f"  labelled large: {big.sum()}; of them large at 6000 s: "
              f"{long_['large'][big].mean():.2%} ({int(long_['large'][big].sum())}), at 1500 s: "
              f"{fixed['large'][big].mean():.2%}")
        small = r["labelled"] & ~big
        print(f"  labelled small: {small.sum()}; of them large at 1500 s: "
              f"{fixed['large'][small].mean():.1%}, at 6000 s: {long_['large'][small].mean():.1%}")
        for e in r.get("escape_rows", []):
            print(f"  escape of A{e['entry']}: {e['escapes']}/{e['members']} left; kappa "
                  f"{e['kappa']:.2g} 1/s [{e['lo']:.2g}, {e['hi']:.2g}], lifetime "
                  f"{e['lifetime']:.2g} s [{e['life_lo']:.2g}, {e['life_hi']:.2g}]")
        if name != "mapped":
            same = np.mean(res["mapped"]["large"] == big)
            print(f"  same large / not-large label as 'mapped': {same:.2%}")
    print(f"\nfixed 1500 s vs 6000 s: same large / not-large label at {np.mean(fixed['large'] == long_['large']):.1%} "
          f"of the starts; large at 1500 s and not at 6000 s: {int(np.sum(fixed['large'] & ~long_['large']))}")


if __name__ == "__main__":
    main()
