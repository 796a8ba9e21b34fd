"""Floquet multipliers of real orbits: explicit monodromy, periodic QR of the segment factors and
finite differences of the return map.

    python benchmarks/bench_floquet.py [--write | --no-write]

Writes the ``## Floquet multipliers`` section of benchmarks/RESULTS.md (other sections kept).
For each orbit (shot with the command's settings, rtol 1e-8): the multipliers from (i) eigvals of
the explicit DP^p, (ii) drillsweep.floquet.periodic_schur of the p one-passage factors, (iii)
eigvals of a central-difference Jacobian of P^p in the scaled variables (u +- h scales_j e_j),
for h = 1e-3, 1e-4, 1e-5 and the returns integrated at rtol 1e-8 and 1e-10 (atol = rtol / 100);
the differences |mu - mu_FD| matched by modulus; and the time of (i) against (ii), best of 5.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_md import add_write_flags, machine, write_section

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drillsweep import periodic as PO
from drillsweep.floquet import periodic_schur, segment_factors
from drillsweep.periodic import Problem
from drillsweep.simulate import Settings, simulate
from drillsweep.units import N_PER_LBF, RAD_S_PER_RPM

ORBITS = {
    "(a) stick-slip, 50 RPM": ("stick-slip", {"omega_mr": 50 * RAD_S_PER_RPM}, "rkf45"),
    "(a) stick-slip, 50 RPM, auto": ("stick-slip", {"omega_mr": 50 * RAD_S_PER_RPM}, "auto"),
    "(a) stick-slip, 50 RPM, rodas": ("stick-slip", {"omega_mr": 50 * RAD_S_PER_RPM}, "rodas"),
    "(b) normal (in contact, no stick)": ("normal", {}, "rkf45"),
    "(c) bit-bounce, 4000 m, 5000 lbf, 120 RPM": (
        "bit-bounce", {"l_dp": 4000.0, "F_b": 5000 * N_PER_LBF, "omega_mr": 120 * RAD_S_PER_RPM},
        "rkf45"),
}
STEPS = (1e-3, 1e-4, 1e-5)
RTOLS = (1e-8, 1e-10)
#: Lobe passages of the window tried as period-1 seeds when ``--shoot`` finds no orbit.
SEEDS = 30


def by_modulus(mu) -> np.ndarray:
    mu = np.asarray(mu, dtype=complex)
    return mu[np.lexsort((-mu.imag, -np.abs(mu)))]


def best_of(fn, n: int = 5) -> tuple[float, object]:
    best, out = math.inf, None
    for _ in range(n):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def seeded_from_sections(run):
    """The first period-1 orbit Newton reaches from the window's last SEEDS lobe passages."""
    for row in np.asarray(run.sections)[::-1][:SEEDS]:
        o = PO.shoot(run.params, run.settings, row[1:], 1)
        if o.converged:
            return o
    return None


def fd_multipliers(prob: Problem, u: np.ndarray, p: int, h: float) -> np.ndarray:
    """eigvals of the central-difference DP^p in the scaled variables (scales of ``prob``)."""
    sc = prob.scales
    jac = np.empty((4, 4))
    for j in range(4):
        du = np.zeros(4)
        du[j] = h * sc[j]
        plus, minus = prob.evaluate(u + du, p, False), prob.evaluate(u - du, p, False)
        if not (plus.ok and minus.ok):
            return np.full(4, np.nan, dtype=complex)
        jac[:, j] = (plus.point - minus.point) / (2.0 * h) / sc
    return by_modulus(np.linalg.eigvals(jac))


def fmt(mu: np.ndarray) -> str:
    return ", ".join(f"{m.real:.6f}" if abs(m.imag) == 0.0 else f"{m.real:.6f}{m.imag:+.6f}i"
                     if abs(m) > 1e-6 else f"{abs(m):.1e}" for m in mu)


def orbit_rows(label: str, name: str, changes: dict, method: str, rows: list[str],
               notes: list[str]) -> None:
    st = Settings(method=method, classify=True, shoot=True)
    run = simulate(name, settings=st, **changes)
    o = run.periodic_orbit
    if o is None or not o.converged:
        why = o.reason if o else "no seed"
        o = seeded_from_sections(run)
        if o is None:
            notes.append(f"* {label}: shooting did not converge ({why}), nor from any of the "
                         f"last {SEEDS} lobe passages with p = 1.")
            return
        notes.append(f"* {label}: `--shoot` did not converge ({why}); p = 1 from one of the "
                     "window's lobe passages did (an unstable orbit beside the chaotic motion).")
    prob = Problem(run.params, run.settings)
    u, p = o.section_point, o.crossings
    t_explicit, rm = best_of(lambda: prob.evaluate(u, p))
    t_eig, explicit = best_of(lambda: np.linalg.eigvals(rm.jacobian))
    explicit = by_modulus(explicit)
    t_factors, factors = best_of(lambda: segment_factors(prob, u, p))
    t_schur, ps = best_of(lambda: periodic_schur(factors))
    qr = ps.multipliers
    flags = ("stick-slip" if o.stick_slip else "") + (" bit-bounce" if o.bit_bounce else "")
    notes.append(f"* {label}: p = {p}, period {o.period:.6g} s, {flags.strip() or 'smooth'}; "
                 f"time (i) DP^p {t_explicit * 1e3:.1f} ms + eigvals {t_eig * 1e6:.0f} µs, "
                 f"(ii) {p} factors {t_factors * 1e3:.1f} ms + periodic QR {t_schur * 1e3:.2f} ms "
                 f"({ps.cycles} cycles, blocks {ps.blocks}, leak {ps.leak:.0e}); "
                 f"|(i) - (ii)| = {np.max(np.abs(explicit[:3] - qr[:3])):.1e} on the three "
                 "largest.")
    rows.append(f"| {label} | (i) explicit DP^p | | {fmt(explicit)} | |")
    rows.append(f"| | (ii) periodic QR | | {fmt(qr)} | |")
    for rtol in RTOLS:
        fd_prob = Problem(run.params, run.settings.replace(rtol=rtol, atol=rtol / 100))
        for h in STEPS:
            fd = fd_multipliers(fd_prob, u, p, h)
            d_i = np.abs(explicit - fd)
            d_ii = np.abs(qr - fd)
            rows.append(f"| | (iii) FD h = {h:.0e} | {rtol:.0e} | {fmt(fd)} | "
                        f"{', '.join(f'{v:.1e}' for v in d_i)} / "
                        f"{', '.join(f'{v:.1e}' for v in d_ii)} |")
        tight = fd_prob.evaluate(u, p)
        notes.append(f"  * explicit DP^p at rtol {rtol:.0e}: {fmt(by_modulus(np.linalg.eigvals(tight.jacobian)))}; "
                     f"periodic QR of the factors at rtol {rtol:.0e}: "
                     f"{fmt(periodic_schur(segment_factors(fd_prob, u, p)).multipliers)}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_write_flags(parser, "the Floquet multipliers section", default=True)
    args = parser.parse_args(argv)
    rows = ["| orbit | multipliers from | FD rtol | μ (by modulus) | \\|μ − μ_FD\\| (i) / (ii) |",
            "|---|---|---|---|---|"]
    notes: list[str] = []
    for label, (name, changes, method) in ORBITS.items():
        orbit_rows(label, name, changes, method, rows, notes)
    text = (f"`python benchmarks/bench_floquet.py` ({machine()}). Each orbit shot at rtol 1e-8 "
            "with its method (rkf45 unless named); FD central differences of P^p in the scaled "
            "variables, the returns at the FD rtol (atol = rtol / 100).\n\n"
            + "\n".join(rows) + "\n\n" + "\n".join(notes))
    print(text)
    if args.write:
        write_section("Floquet multipliers", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
