"""Single against multiple shooting on a saddle orbit, from seeds at growing distances.

The saddle period-4 orbit of Fig 15's down sweep at 15000 lbf, omega_mr = 5.204 rad/s (|mu| =
2.2642; docs/REPRODUCTION.md), taken laps = 1, 2, 3 times round (p = 4, 8, 12 passages, |mu|
2.26, 5.13, 11.6). Each seed is the orbit's first point plus eps x a standard normal draw x the
section scales (numpy default_rng(SEED)); single shooting on P^p starts from it, multiple shooting
from the p passages of the chain it starts (multishoot.nodes_from_point: the same information).
A run counts when it converges onto the saddle (its section point within 1e-4, scaled, of one
of the saddle's points); converging elsewhere (the stable p4 orbit beside it, the p1 orbit) or
not at all does not.

    python benchmarks/bench_multishoot.py [--draws 4] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from drillsweep.multishoot import _multishoot, nodes_from_point
from drillsweep.periodic import Problem, _shoot, orbit_points
from drillsweep.simulate import resolve
from drillsweep.units import parse_force

#: The saddle p4 at 15000 lbf, 5.204 rad/s, as single shooting found it from a followed run.
SADDLE_P4 = (0.0010642858228678653, -0.0397047798603864, 0.2665141947916674, 4.951799818703369)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    params, settings = resolve("frequency-sweep", None, F_b=parse_force("15000lbf"),
                               omega_mr=5.204)
    prob = Problem(params, settings)
    saddle = _shoot(prob, np.array(SADDLE_P4), 4)
    pts = orbit_points(prob, saddle)
    print(f"saddle: {saddle.describe()}\n")
    print("| p | eps | single onto the saddle | multiple onto the saddle | single: elsewhere / "
          "failed | multiple: elsewhere / failed | rhs evals single / multiple |")
    print("|---|---|---|---|---|---|---|")
    rng = np.random.default_rng(args.seed)

    def onto(o) -> bool:
        return o.converged and min(prob.scaled_norm(o.section_point - x) for x in pts) < 1e-4

    start = time.perf_counter()
    for laps in (1, 2, 3):
        p = 4 * laps
        for eps in (0.03, 0.1, 0.3):
            n = [0, 0, 0, 0, 0, 0]
            rhs = [0, 0]
            for _ in range(args.draws):
                u0 = pts[0] + eps * rng.standard_normal(4) * prob.scales
                s = _shoot(prob, u0, p)
                m = _multishoot(prob, nodes_from_point(prob, u0, p))
                for k, o in enumerate((s, m)):
                    n[k] += onto(o)
                    n[2 + 2 * k] += o.converged and not onto(o)
                    n[3 + 2 * k] += not o.converged
                    rhs[k] += o.rhs_evals
            d = args.draws
            print(f"| {p} | {eps:g} | {n[0]}/{d} | {n[1]}/{d} | {n[2]} / {n[3]} | {n[4]} / {n[5]} "
                  f"| {rhs[0] // d} / {rhs[1] // d} |", flush=True)
    print(f"\n{time.perf_counter() - start:.0f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
