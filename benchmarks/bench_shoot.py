"""Shooting benchmarks and cross-checks: periodic orbits found directly (issue 11).

    python benchmarks/bench_shoot.py [--quick] [--write | --no-write]

Writes the ``## Shooting`` section of benchmarks/RESULTS.md (other sections are kept). Measures:

1. speed: shooting the orbit from the window's last lobe passage against the 1500 s simulation
   it replaces (classify on, as the seed needs; and off, a plain sweep point), best of 5;
2. the monodromy DP against central differences of the return map, entrywise (scaled) and in
   the multipliers;
3. the shot section point against the last lobe passage of a long run (5000 s and 8000 s,
   rtol 1e-10), relative in the scaled norm and per component;
4. the branch in omega_mr at 15000 lbf (frequency-sweep preset, l_dp = 4000 m) from 20 rad/s
   down until it loses stability, the loss bracketed by bisection in omega_mr, against where a
   quasi-static down sweep (1 RPM steps, 80 -> 40 RPM, as Fig 15's) leaves the branch;
5. the branch in l_dp over 280-700 m at 5000 lbf (length-sweep preset) with its stability,
   against a restarted length sweep (Fig 9's kind, 20 m steps); and a run started on the orbit
   at 500 m, to see whether it stays (coexistence with what the zero start reaches).

Points: length-sweep at 300 m (5000 lb, 30 RPM) and frequency-sweep at 15000 lbf, 20 rad/s.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_md import add_write_flags, machine, write_section

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drillsweep import periodic as PO
from drillsweep.simulate import Settings, simulate
from drillsweep.units import N_PER_LBF

WOB_15000 = 15000 * N_PER_LBF     # as `--wob 15000` and sweeps/fig15.toml's "15000lbf"
POINTS = {
    "length-sweep, 300 m, 5000 lb": ("length-sweep", {"l_dp": 300.0}),
    "frequency-sweep, 15000 lbf, 20 rad/s": ("frequency-sweep", {"F_b": WOB_15000,
                                                                  "omega_mr": 20.0}),
}
TIGHT = {"rtol": 1e-10, "atol": 1e-12}


def best_of(fn, n: int) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def speed(rows: list[str], n: int) -> None:
    rows += [("| point | simulate 1500 s (classify) | simulate 1500 s (plain) | shoot | "
              "speed-up vs classify / plain | Newton iterations | p |"),
             "|---|---|---|---|---|---|---|"]
    seeds: list[str] = []
    for label, (name, ch) in POINTS.items():
        st = Settings(t_end=1500.0, transient=1400.0, classify=True)
        plain = st.replace(classify=False)
        t_cls, run = best_of(lambda name=name, ch=ch, st=st: simulate(name, settings=st, **ch), n)
        t_plain, _ = best_of(lambda name=name, ch=ch, st=plain: simulate(name, settings=st, **ch),
                             n)
        t_shoot, orbit = best_of(lambda run=run: PO.shoot_from_result(run), n)
        rows.append(f"| {label} | {t_cls * 1e3:.1f} ms | {t_plain * 1e3:.1f} ms | "
                    f"{t_shoot * 1e3:.2f} ms | {t_cls / t_shoot:.0f}x / {t_plain / t_shoot:.0f}x | "
                    f"{orbit.iterations} | {orbit.crossings} |")
        short = Settings(t_end=400.0, transient=380.0, classify=True)
        t_end_to_end, o = best_of(lambda name=name, ch=ch, st=short: PO.shoot_from_result(
            simulate(name, settings=st, **ch)), n)
        gap = PO.Problem(run.params, run.settings).scaled_norm(o.section_point
                                                               - orbit.section_point)
        seeds.append(f"| {label} | {t_end_to_end * 1e3:.1f} ms | {t_plain / t_end_to_end:.1f}x | "
                     f"{o.converged} | {gap:.1e} |")
    rows += ["", ("Shooting needs a seed. End to end, from a zero start: a 400 s run (window "
                  "[380, 400) s) and shooting from it, against the plain 1500 s run:"), "",
             ("| point | 400 s run + shoot | speed-up vs plain 1500 s | converged | "
              "distance to the orbit shot from 1500 s (scaled) |"), "|---|---|---|---|---|", *seeds]


def fd_check(rows: list[str]) -> None:
    rows += ["", ("| point | p | max abs(DP - FD) / max abs(FD), scaled | max abs(mu - mu_FD) | "
                  "abs(mu) |"), "|---|---|---|---|---|"]
    for label, (name, ch) in POINTS.items():
        run = simulate(name, settings=Settings(t_end=1500.0, transient=1400.0, classify=True,
                                               **TIGHT), **ch)
        orbit = PO.shoot_from_result(run)
        prob = PO.Problem(run.params, run.settings)
        for p in (1, 2):
            u = orbit.section_point
            rm = prob.evaluate(u, p)
            fd = np.empty((4, 4))
            for j in range(4):
                du = np.zeros(4)
                du[j] = 1e-6 * prob.scales[j]
                fd[:, j] = (prob.evaluate(u + du, p, False).point
                            - prob.evaluate(u - du, p, False).point) / (2 * du[j])
            sc = prob.scales
            a = rm.jacobian * sc[None, :] / sc[:, None]
            b = fd * sc[None, :] / sc[:, None]
            mu = np.sort_complex(np.linalg.eigvals(rm.jacobian))
            mu_fd = np.sort_complex(np.linalg.eigvals(fd))
            rows.append(f"| {label} | {p} | {np.max(np.abs(a - b)) / np.max(np.abs(b)):.1e} | "
                        f"{np.max(np.abs(mu - mu_fd)):.1e} | "
                        f"{', '.join(f'{v:.6f}' for v in np.abs(mu))} |")


def long_runs(rows: list[str], spans) -> None:
    rows += ["", ("| point | long run | scaled relative difference | largest component "
                  "difference / scale | period difference |"), "|---|---|---|---|---|"]
    for label, (name, ch) in POINTS.items():
        seed = simulate(name, settings=Settings(t_end=1500.0, transient=1400.0, classify=True,
                                                **TIGHT), **ch)
        orbit = PO.shoot_from_result(seed)
        prob = PO.Problem(seed.params, seed.settings)
        for t_end in spans:
            r = simulate(name, settings=seed.settings.replace(t_end=t_end,
                                                              transient=t_end - 10.0), **ch)
            last = r.sections[-1, 1:]
            pts = [orbit.section_point] + [prob.evaluate(orbit.section_point, k, False).point
                                           for k in range(1, orbit.crossings)]
            q = min(pts, key=lambda v: prob.scaled_norm(v - last))
            rel = prob.scaled_norm(q - last) / prob.scaled_norm(q)
            comp = np.max(np.abs(q - last) / prob.scales)
            dt = r.sections[-1, 0] - r.sections[-1 - orbit.crossings, 0] - orbit.period
            rows.append(f"| {label} | {t_end:g} s | {rel:.1e} | {comp:.1e} | {dt:.1e} s |")


def _stability_edge(params, settings, orbit_a, lam_a, lam_b, param="omega_mr", n=30):
    """Bisect in the parameter between a stable orbit at lam_a and an unstable one at lam_b,
    shooting from the last stable orbit: the bracket and the orbits at its ends."""
    good, bad = (lam_a, orbit_a), (lam_b, None)
    for _ in range(n):
        mid = 0.5 * (good[0] + bad[0])
        o = PO.shoot(params.replace(**{param: mid}), settings, good[1].section_point,
                     good[1].crossings)
        if o.converged and o.stable:
            good = (mid, o)
        else:
            bad = (mid, o)
        if abs(good[0] - bad[0]) < 1e-9 * abs(good[0]):
            break
    return good, bad


def frequency_branch(rows: list[str], tmp: Path) -> None:
    name, ch = POINTS["frequency-sweep, 15000 lbf, 20 rad/s"]
    st = Settings(t_end=1500.0, transient=1400.0, classify=True, **TIGHT)
    run = simulate(name, settings=st, **ch)
    orbit = PO.shoot_from_result(run)
    t0 = time.perf_counter()
    branch = PO.continue_orbit(orbit, run.params, run.settings, "omega_mr", 1.0, max_points=400)
    wall = time.perf_counter() - t0
    stable = [o.stable for o in branch.orbits]
    k = stable.index(False) if False in stable else len(stable)
    rows += ["", (f"Branch in omega_mr at 15000 lbf from 20 rad/s down ({len(branch.values)} "
                  f"points, {wall:.2f} s): stop: {branch.stop_reason}.")]
    specials = ", ".join(f"{s} at {v:.5f}" for s, v in zip(branch.special, branch.values) if s)
    if k < len(stable):
        good, bad = _stability_edge(run.params, run.settings, branch.orbits[k - 1],
                                    branch.values[k - 1], branch.values[k])
        eta = run.coefficients.eta
        rows.append(f"Stable from 20 rad/s down to {good[0]:.6f} rad/s (|mu|max "
                    f"{good[1].max_multiplier:.6f}, gap min {good[1].gap_min * 1e6:.4f} um, "
                    f"eta = {eta * 1e6:g} um); unstable below, at {bad[0]:.6f} rad/s "
                    + (f"(|mu|max {bad[1].max_multiplier:.6f}, gap min "
                       f"{bad[1].gap_min * 1e6:.4f} um)" if bad[1] is not None
                       and bad[1].converged else f"(no orbit: {bad[1].reason if bad[1] else ''})")
                    + f". Special points marked on the branch: {specials or 'none'}.")
    out = tmp / "f15down.h5"
    subprocess.run([sys.executable, "-m", "drillsweep", "frequency", "--wob", "15000", "--rpm",
                    "40:80:1", "--direction", "down", "--classify", "--quiet", "--jobs", "1",
                    "--out", str(out)], check=True, cwd=ROOT)
    with h5py.File(out, "r") as f:
        g = f[next(iter(f))]
        om, xmax, gmin = g["omega_mr"][()], g["x_max"][()], g["gap_min"][()]
        bounce = g["bit_bounce"][()]
    lam = np.array(branch.values)
    xb = np.array([o.x_max for o in branch.orbits])
    rows += ["", ("Down sweep 80 -> 40 RPM (1500 s per point, last 100 s, each from the previous "
                  "state) against the branch:"), "",
             ("| omega_mr [rad/s] | sweep x max [mm] | branch x max [mm] | sweep gap min [mm] | "
              "sweep bounces |"), "|---|---|---|---|---|"]
    for o, x, gm, b in zip(om, xmax, gmin, bounce):
        if 4.9 < o < 5.9:
            on = np.interp(o, lam[::-1], xb[::-1]) if lam.min() <= o <= lam.max() else math.nan
            rows.append(f"| {o:.4f} | {x * 1e3:.3f} | {on * 1e3:.3f} | {gm * 1e3:.4f} | "
                        f"{'yes' if b else 'no'} |")


def length_branch(rows: list[str], tmp: Path) -> None:
    name = "length-sweep"
    st = Settings(t_end=1500.0, transient=1400.0, classify=True, **TIGHT)
    run = simulate(name, settings=st, l_dp=280.0)
    orbit = PO.shoot_from_result(run)
    t0 = time.perf_counter()
    branch = PO.continue_orbit(orbit, run.params, run.settings, "l_dp", 700.0, ds=0.01,
                               max_points=400)
    wall = time.perf_counter() - t0
    lam = np.array(branch.values)
    mu = np.array([o.max_multiplier for o in branch.orbits])
    specials = ", ".join(f"{s} at {v:.1f} m" for s, v in zip(branch.special, lam) if s)
    rows += ["", (f"Branch in l_dp at 5000 lb (22.3815 kN) from 280 m to 700 m "
                  f"({len(lam)} points, {wall:.2f} s, ds 0.01): {branch.stop_reason}; stable at "
                  f"{sum(o.stable for o in branch.orbits)} of {len(lam)} points, |mu|max "
                  f"{mu.min():.6f}-{mu.max():.6f}; special points {specials or 'none'}.")]
    out = tmp / "f9.h5"
    subprocess.run([sys.executable, "-m", "drillsweep", "length", "--wob", "5000", "--ldp",
                    "280:700:20", "--ic", "restarted", "--classify", "--quiet", "--jobs", "1",
                    "--out", str(out)], check=True, cwd=ROOT)
    with h5py.File(out, "r") as f:
        g = f[next(iter(f))]
        ldp, xmax = g["l_dp"][()], g["x_max"][()]
        stick, bounce = g["stick_slip"][()], g["bit_bounce"][()]
    xb = np.array([o.x_max for o in branch.orbits])
    rows += ["", ("| l_dp [m] | restarted sweep x max [mm] | sweep flags | branch x max [mm] | "
                  "branch stable | on the branch (1 %) |"), "|---|---|---|---|---|---|"]
    for ld, x, s, b in zip(ldp, xmax, stick, bounce):
        on = float(np.interp(ld, lam, xb))
        k = int(np.argmin(np.abs(lam - ld)))
        flags = ", ".join(n for n, v in (("stick-slip", s), ("bounce", b)) if v) or "-"
        rows.append(f"| {ld:g} | {x * 1e3:.3f} | {flags} | {on * 1e3:.3f} | "
                    f"{'yes' if branch.orbits[k].stable else 'no'} | "
                    f"{'yes' if abs(x - on) < 0.01 * on else 'no'} |")
    # started on the orbit at 500 m: does it stay there?
    k = int(np.argmin(np.abs(lam - 500.0)))
    o = PO.shoot(run.params.replace(l_dp=500.0), run.settings, branch.orbits[k].section_point, 1)
    x, xd, th, pd = o.section_point
    r = simulate(run.params.replace(l_dp=500.0), settings=Settings(t_end=1500.0, transient=1400.0,
                                                                    classify=True),
                 initial_state=(x, xd, 0.0, pd), phi_mr0=th)
    rows += ["", (f"Started on the shot orbit at 500 m, a 1500 s run (rtol 1e-8): x max "
                  f"{r.x_max * 1e3:.4f} mm (orbit {o.x_max * 1e3:.4f} mm), stick-slip "
                  f"{r.stick_slip}, bounce {r.bit_bounce}, class {r.attractor.kind}.")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="speed, FD and 5000 s only, best of 2")
    add_write_flags(ap, "the Shooting section of RESULTS.md")
    args = ap.parse_args()
    write = (not args.quick) if args.write is None else args.write
    rows = [f"Measured by `benchmarks/bench_shoot.py` on {machine()}.", ""]
    speed(rows, 2 if args.quick else 5)
    fd_check(rows)
    long_runs(rows, (5000.0,) if args.quick else (5000.0, 8000.0))
    if not args.quick:
        with tempfile.TemporaryDirectory() as d:
            frequency_branch(rows, Path(d))
            length_branch(rows, Path(d))
    text = "\n".join(rows)
    print(text)
    if write:
        write_section("Shooting", text)


if __name__ == "__main__":
    main()
