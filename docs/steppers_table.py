"""The measured table of docs/MODEL.md, "Steppers": rkf45, rodas and auto at rtol 1e-4 .. 1e-8.

    PYTHONPATH=. python docs/steppers_table.py [--quick]

Stick-slip case (Table 4) over 1500 s, window [1400, 1500) s, and the non-stiff Table 7 point at
l_dp = 300 m (preset length-sweep), same span and window. Observable error: the largest relative
deviation of x_max, x_min, phidot_max and twist_mean from an rkf45 run at rtol 1e-11 (atol
1e-13). atol = rtol / 100 throughout; max_step is the default 0.01 s for every method. Time: the
CPU time of the simulate call (thread time, steadier than wall time on a shared machine), best of
seven rounds, each running the three methods in turn (one process, kernel loaded first). A quick
script, not a benchmark suite.
"""

from __future__ import annotations

import sys
import time

from drillsweep import simulate

KEYS = ("x_max", "x_min", "phidot_max", "twist_mean")
METHODS = ("rkf45", "rodas", "auto")
CASES = [("stick-slip", {}), ("length-sweep", {"l_dp": 300.0})]


def run(name, changes, method, rtol):
    """(result, CPU seconds of this thread for the simulate call)."""
    start = time.thread_time()
    r = simulate(name, t_end=1500.0, transient=1400.0, method=method, rtol=rtol, atol=rtol * 1e-2,
                 **changes)
    cpu = time.thread_time() - start
    assert r.ok, r.status.message
    return r, cpu


def best_of(name, changes, rtol, rounds):
    """{method: the fastest of `rounds` runs}, the methods interleaved in each round so that a
    change in background load hits all three alike."""
    best = {}
    for _ in range(rounds):
        for method in METHODS:
            r, cpu = run(name, changes, method, rtol)
            if method not in best or cpu < best[method][1]:
                best[method] = (r, cpu)
    return best


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    quick = "--quick" in argv
    rtols = (1e-4, 1e-6) if quick else (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
    rounds = 2 if quick else 7
    simulate("normal", t_end=0.01, transient=0.0, method="auto")
    for name, changes in CASES:
        ref, ref_cpu = run(name, changes, "rkf45", 1e-11)
        label = name + "".join(f", {k}={v:g}" for k, v in changes.items())
        print(f"\n{label}: reference rkf45 rtol 1e-11, {ref.steps} steps, {ref_cpu:.2f} s")
        print("| method | rtol | steps | rejected | Rosenbrock steps | switches | CPU [s] "
              "| observable error | speed-up vs rkf45 at this rtol |")
        print("|---|---|---|---|---|---|---|---|---|")
        rows = []
        for rtol in rtols:
            runs = best_of(name, changes, rtol, rounds)
            for method, (r, cpu) in runs.items():
                err = max(abs(getattr(r, k) - getattr(ref, k)) / abs(getattr(ref, k)) for k in KEYS)
                rows.append((method, rtol, err, cpu))
                print(f"| {method} | {rtol:.0e} | {r.steps} | {r.rejected_steps} | "
                      f"{r.rosenbrock_steps} | {r.switches} | {cpu:.3f} | {err:.1e} | "
                      f"{runs['rkf45'][1] / cpu:.2f}x |", flush=True)
        print(f"\n{label}, at equal error (the cheapest run of each method within the bound):")
        for bound in (1e-4, 1e-5, 1e-6, 2e-7):
            cheapest = {}
            for method, rtol, err, wall in rows:
                if err <= bound and (method not in cheapest or wall < cheapest[method][1]):
                    cheapest[method] = (rtol, wall)
            if "rkf45" not in cheapest:
                continue
            base = cheapest["rkf45"][1]
            print(f"  error <= {bound:.0e}: " + ", ".join(
                f"{m} {w:.3f} s (rtol {rt:.0e}, {base / w:.1f}x)" for m, (rt, w) in cheapest.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
