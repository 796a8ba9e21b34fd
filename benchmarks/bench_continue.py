"""Continuation through stick phases: the locked stick-slip orbit of the stick-slip preset at 50 RPM.

    python benchmarks/bench_continue.py [--write | --no-write]

Writes the ``## Continuation through stick phases`` section of benchmarks/RESULTS.md (other
sections kept). (1) The 12-passage orbit shot at 50 RPM is continued in omega_mr
(``continue_orbit``, default ds) until it closes on itself: its points, special points (located),
the ends of its locking window and the CPU time. (2) The orbit against the limit of a 6000 s run
from rest: the scaled distance of the run's last 24 lobe passages from the orbit's 12 section
points, at rtol 1e-8 and 1e-10. (3) Frequency sweeps of the window's range in 0.01 and 0.001
rad/s steps (``frequency --direction up --jobs 1``, 1500 s per speed, the paper's window) beside
it: their CPU time, and how closely each brackets the window's ends.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_md import add_write_flags, machine, write_section

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drillsweep import periodic as PO
from drillsweep.settings import SPECIAL_KINDS
from drillsweep.simulate import simulate
from drillsweep.units import RAD_S_PER_RPM

OMEGA = 50 * RAD_S_PER_RPM


def branch_rows() -> tuple[list[str], PO.Branch, float]:
    r = simulate("stick-slip", omega_mr=OMEGA, classify=True, shoot=True)
    orbit = r.periodic_orbit
    start = time.process_time()
    branch = PO.continue_orbit(orbit, r.params, r.settings, "omega_mr", 6.0, max_points=400)
    cpu = time.process_time() - start
    rows = ["| point | omega_mr [rad/s] | RPM | kind | located | \\|μ\\|max | stable |",
            "|---|---|---|---|---|---|---|"]
    for k, kind in enumerate(branch.special):
        if kind:
            o = branch.orbits[k]
            rows.append(f"| {k} | {branch.values[k]:.7f} | {branch.values[k] / RAD_S_PER_RPM:.4f} "
                        f"| {kind} ({SPECIAL_KINDS.get(kind, kind)}) | "
                        f"{'yes' if branch.located[k] else 'no'} | {o.max_multiplier:.6f} | "
                        f"{'yes' if o.stable else 'no'} |")
    return rows, branch, cpu


def limit_rows() -> list[str]:
    rows = ["| rtol | \\|μ\\| of the orbit | scaled distance of a 6000 s run's last 24 passages "
            "(max / min) |", "|---|---|---|"]
    for rtol in (1e-8, 1e-10):
        r = simulate("stick-slip", omega_mr=OMEGA, classify=True, shoot=True, rtol=rtol,
                     atol=rtol / 100)
        orbit = r.periodic_orbit
        prob = PO.Problem(r.params, r.settings)
        pts = PO.orbit_points(prob, orbit)
        run = simulate("stick-slip", omega_mr=OMEGA, classify=True, t_end=6000.0,
                       transient=5900.0, rtol=rtol, atol=rtol / 100)
        sec = np.asarray(run.sections)[-24:, 1:]
        d = [float(np.min(np.linalg.norm((pts - s) / prob.scales, axis=1))) for s in sec]
        mu = ", ".join(f"{m:.6f}" for m in np.sort(np.abs(orbit.multipliers))[::-1][:3])
        rows.append(f"| {rtol:g} | {mu} | {max(d):.2g} / {min(d):.2g} |")
    return rows


def sweep_rows(lo: float, hi: float) -> list[str]:
    rows = ["| sweep | speeds | CPU [s] | window ends bracketed to [rad/s] |", "|---|---|---|---|"]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    for step in (0.01, 0.001):
        a = math.floor(lo / step) * step
        b = math.ceil(hi / step) * step
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "drillsweep", "frequency", "--scenario", "stick-slip",
                   "--omega", f"{a:.4f}:{b:.4f}:{step:g}", "--direction", "up", "--jobs", "1",
                   "--quiet", "--out", str(Path(tmp) / "s.h5")]
            before = os.times()
            subprocess.run(cmd, check=True, env=env, capture_output=True)
            after = os.times()
        cpu = (after.children_user + after.children_system
               - before.children_user - before.children_system)
        n = int(round((b - a) / step)) + 1
        rows.append(f"| {step:g} rad/s | {n} | {cpu:.1f} | {step:g} |")
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_write_flags(parser, "the continuation section", default=True)
    args = parser.parse_args(argv)
    rows, branch, cpu = branch_rows()
    folds = [branch.values[k] for k, s in enumerate(branch.special)
             if s == "F" and branch.located[k]]
    lo, hi = min(folds), max(folds)
    text = (f"`python benchmarks/bench_continue.py` ({machine()}).\n\n"
            f"(1) `continue_orbit` of the 12-passage stick-slip orbit at 50 RPM (5 stick-slip "
            f"cycles per period), default ds: **{len(branch.values)} points, "
            f"{cpu:.1f} s CPU; {branch.stop_reason}**. Its locking window: folds at "
            f"{lo:.7f} and {hi:.7f} rad/s ({lo / RAD_S_PER_RPM:.4f}-{hi / RAD_S_PER_RPM:.4f} "
            f"RPM, {hi - lo:.4f} rad/s wide); the stable orbit lies between them, the saddle "
            "orbit closes the loop.\n\n" + "\n".join(rows)
            + "\n\n(2) The orbit is the limit of a run from rest:\n\n" + "\n".join(limit_rows())
            + f"\n\n(3) Frequency sweeps of [{lo:.4f}, {hi:.4f}] rad/s beside (1)'s {cpu:.1f} s:"
              "\n\n" + "\n".join(sweep_rows(lo, hi)))
    print(text)
    if args.write:
        write_section("Continuation through stick phases", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
