"""What the maximum step buys: results and speed with max_step = 0.01 s, a twentieth of the
lobe-passage period, and no cap.

    python benchmarks/bench_step_cap.py [--quick] [--write | --no-write]

A script, not a test. It prints a table and writes the ``## Step cap`` section of
benchmarks/RESULTS.md (other sections are kept); ``--quick`` (300 s spans, about 1 min) only
prints unless ``--write``.

What is run
-----------
RKF45 at the default tolerances (rtol 1e-8, atol 1e-10), zero initial state, 1500 s with
[1400, 1500) s analysed (``--quick``: 300 s, [250, 300)), on

* the four scenario presets (normal, stick-slip, bit-bounce, stick-slip-bit-bounce);
* the ``length-sweep`` preset (Table 7, n_b = 3, 30 RPM, its own WOB of 22.3815 kN = 5000 lb)
  at l_dp = 300, 400, 780, 2690, 4000 m;
* the ``frequency-sweep`` preset (Table 8, 4000 m) at WOB 15000 lbf (the exact factor, as
  ``wob = ["15000lbf"]`` in sweeps/fig15.toml) and 30, 60, 120, 180 RPM,

each with three caps: **0.01 s** (the default so far), **lobe/20** = 2π/(20 n_b ω_mr), a twentieth
of the time between two lobe passages at the table speed, and **none** (max_step = t_end, so
the controller alone sets the step).

*Reference*: the same point at rtol 1e-11, atol 1e-14, max_step 0.01 s. A second one at
rtol 1e-10, atol 1e-13 tells regular points from chaotic ones: a point is *regular* when the two
references agree on x_max, x_min, phidot_max and twist_mean to 1e-6 of their scale; only there
are errors against the reference meaningful (on a chaotic point or a long chaotic transient any
change of the step sequence moves the trajectory to another one, MODEL-NOTES §6). A regular
point is *fragile* when a run at the default tolerance lands on another state than the reference
(a flag differs, or an observable is off by more than 1e-3 of its scale): coexisting attractors,
as at 2690 m in MODEL-NOTES §4; its errors are shown but left out of the summary. *err*: absolute
difference from the reference of x_max and x_min [µm], phidot_max [rad/s] and twist_mean [rad].
*flags*: S = stick-slip, B = bit-bounce, - = neither; a flag that differs from the reference's is
marked with `!`. *wall*: one run of the kernel (loaded before), on a possibly shared machine.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_md import add_write_flags, machine, RESULTS, write_section  # noqa: E402

from drillsweep.presets import scenario  # noqa: E402
from drillsweep.simulate import Settings, simulate, warm_up  # noqa: E402
from drillsweep.units import parse_force, rpm_to_rad_s  # noqa: E402

SECTION = "Step cap"
ROOT = Path(__file__).resolve().parent.parent
OBSERVABLES = ("x_max", "x_min", "phidot_max", "twist_mean")
CAPS = ("0.01 s", "lobe/20", "none")

#: the decision, written after looking at the numbers (kept in the section on every rerun)
DECISION = """\
**Decision: the default stays max_step = 0.01 s** (docs/MODEL.md, "The step cap"). Without a cap
the controller's own steps at rtol 1e-8 reach 0.016-0.066 s (h_max), yet all points together take
only about 8 % fewer steps and 3-5 % less time: most steps go to sticking (stability-bound, far
below any cap) or are accuracy-bound below 0.01 s anyway (normal: 127 steps per simulated second
with the cap, 124 without); the cap only trims the rare long steps. lobe/20 lies in between, and is
tighter than 0.01 s at 120 and 180 RPM, where it costs steps. On the regular points the three caps
agree with the rtol 1e-11 reference equally well (within 5e-3 µm in x_max and x_min, 1e-6 rad/s in
phidot_max, 1e-7 rad in twist_mean; no cap is systematically closer). Flags differ from the
reference only on chaotic points and on a fragile one (30 RPM: both references stick-slip, all
three rtol 1e-8 runs reach a bouncing state without sticking); there any change of the step
sequence leads to another trajectory, so the uncapped run merely disagrees with the capped one that
sweeps/*.toml, docs/REPRODUCTION.md and the presets' verdicts were computed with. Now that the
observers are exact between steps, the cap no longer guards against missed events; what is left is
a few per cent of speed against changed outcomes on chaotic points, so the cap stays and the specs
need no explicit setting. Any positive finite max_step is accepted (`--max-step`); one of t_end or
more means no cap."""

FRAGILE = 1e-3   # a run more than this fraction of the scale off the reference is on another state


@dataclass(frozen=True)
class Point:
    label: str
    preset: str
    changes: dict


def points() -> list[Point]:
    out = [Point(name, name, {}) for name in
           ("normal", "stick-slip", "bit-bounce", "stick-slip-bit-bounce")]
    out += [Point(f"length {l:g} m", "length-sweep", {"l_dp": float(l)})
            for l in (300, 400, 780, 2690, 4000)]
    wob = parse_force("15000lbf")
    out += [Point(f"freq. {rpm:g} RPM", "frequency-sweep",
                  {"F_b": wob, "omega_mr": rpm_to_rad_s(rpm)}) for rpm in (30, 60, 120, 180)]
    return out


def cap_value(cap: str, params, t_end: float) -> float:
    if cap == "0.01 s":
        return 0.01
    if cap == "lobe/20":
        return 2.0 * math.pi / (20.0 * params.n_b * params.omega_mr)
    return t_end                                   # none: no step is longer than the span


def run(point: Point, t_end: float, transient: float, **settings):
    params = scenario(point.preset).params.replace(**point.changes)
    return simulate(params, settings=Settings(t_end=t_end, transient=transient, **settings))


def flags(r) -> str:
    return ("S" if r.stick_slip else "") + ("B" if r.bit_bounce else "") or "-"


def scale(name: str, r) -> float:
    if name.startswith("x_"):
        return max(abs(r.x_max - r.x_min), 1e-9)
    if name == "phidot_max":
        return max(abs(r.phidot_max), 1e-3)
    return max(abs(r.twist_mean), 1e-3)


def measure(t_end: float, transient: float) -> list[dict]:
    rows = []
    for pt in points():
        print(f"  {pt.label} ...", flush=True)
        ref = run(pt, t_end, transient, rtol=1e-11, atol=1e-14, max_step=0.01)
        ref2 = run(pt, t_end, transient, rtol=1e-10, atol=1e-13, max_step=0.01)
        regular = all(abs(getattr(ref, n) - getattr(ref2, n)) <= 1e-6 * scale(n, ref)
                      for n in OBSERVABLES)
        runs = {}
        for cap in CAPS:
            r = run(pt, t_end, transient, max_step=cap_value(cap, ref.params, t_end))
            if not r.ok:
                raise SystemExit(f"{pt.label}, cap {cap}: {r.status.message}")
            runs[cap] = r
        # regular at tight tolerance, but a run at the default tolerance lands elsewhere: fragile
        off = regular and any(abs(getattr(r, n) - getattr(ref, n)) > FRAGILE * scale(n, ref)
                              or flags(r) != flags(ref) for r in runs.values() for n in OBSERVABLES)
        kind = "fragile" if off else "regular" if regular else "chaotic"
        rows.append({"point": pt, "ref": ref, "regular": regular, "kind": kind, "runs": runs,
                     "lobe": cap_value("lobe/20", ref.params, t_end)})
    return rows


def render(rows: list[dict], t_end: float, transient: float, quick: bool) -> str:
    out = [f"{machine()}; load average {os.getloadavg()[0]:.1f} at the end.",
           f"Command: `python benchmarks/bench_step_cap.py{' --quick' if quick else ''}`. "
           f"{t_end:g} s per run, window [{transient:g}, {t_end:g}) s, RKF45 rtol 1e-8, "
           "atol 1e-10, zero start. What each column means: the script's docstring.", "",
           "| point | lobe/20 [s] | kind | ref flags | cap | steps | h_max [s] | wall [s] "
           "| flags | err x_max [µm] | err x_min [µm] | err phidot_max [rad/s] "
           "| err twist_mean [rad] |",
           "|---|---:|---|---|---|---:|---:|---:|---|---:|---:|---:|---:|"]
    totals = {cap: 0.0 for cap in CAPS}
    steps = {cap: 0 for cap in CAPS}
    flips = {cap: [] for cap in CAPS}
    worst = {cap: {n: 0.0 for n in OBSERVABLES} for cap in CAPS}
    for row in rows:
        ref, pt = row["ref"], row["point"]
        for i, cap in enumerate(CAPS):
            r = row["runs"][cap]
            totals[cap] += r.wall_time
            steps[cap] += r.steps
            f = flags(r)
            if f != flags(ref):
                flips[cap].append(pt.label)
                f += " !"
            errs = {n: abs(getattr(r, n) - getattr(ref, n)) for n in OBSERVABLES}
            if row["regular"]:
                if row["kind"] == "regular":
                    for n in OBSERVABLES:
                        worst[cap][n] = max(worst[cap][n], errs[n])
                cells = [f"{1e6 * errs['x_max']:.2g}", f"{1e6 * errs['x_min']:.2g}",
                         f"{errs['phidot_max']:.2g}", f"{errs['twist_mean']:.2g}"]
            else:
                cells = ["(chaotic)"] + [""] * 3
            head = ([pt.label, f"{row['lobe']:.4f}", row["kind"], flags(ref)] if i == 0
                    else ["", "", "", ""])
            out.append("| " + " | ".join(head + [cap, f"{r.steps:,}", f"{r.h_max:.3g}",
                                                 f"{r.wall_time:.3f}", f] + cells) + " |")
    out += ["", "| cap | steps, all points | wall, all points [s] | speed-up vs 0.01 s "
                "| flags differing from the reference "
                "| worst err on regular points, fragile excluded "
                "(x_max, x_min [µm]; phidot_max [rad/s]; twist_mean [rad]) |",
            "|---|---:|---:|---:|---|---|"]
    for cap in CAPS:
        w = worst[cap]
        out.append(f"| {cap} | {steps[cap]:,} | {totals[cap]:.2f} "
                   f"| {totals['0.01 s'] / totals[cap]:.2f}x "
                   f"| {len(flips[cap])}: {', '.join(flips[cap]) or '-'} "
                   f"| {1e6 * w['x_max']:.2g}, {1e6 * w['x_min']:.2g}; {w['phidot_max']:.2g}; "
                   f"{w['twist_mean']:.2g} |")
    out += ["", DECISION]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="300 s spans, window [250, 300) s")
    add_write_flags(ap, "the Step cap section of RESULTS.md")
    args = ap.parse_args(argv)
    t_end, transient = (300.0, 250.0) if args.quick else (1500.0, 1400.0)
    write = (not args.quick) if args.write is None else args.write
    warm_up()
    start = time.perf_counter()
    rows = measure(t_end, transient)
    text = render(rows, t_end, transient, args.quick)
    print("\n" + text + f"\n\n(measured in {time.perf_counter() - start:.0f} s)")
    if write:
        write_section(SECTION, text)
        print(f"\nwrote the '## {SECTION}' section of {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
