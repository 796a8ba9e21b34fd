"""The edge state between the coexisting attractors of the restarted Fig 9 sweep (issue 17, item 6).

At 400-700 m (length-sweep preset, 5000 lbf) the zero start reaches a stick-slipping, bouncing
attractor B (x up to 4.8-7.5 mm) while the smooth in-contact orbit A stays stable (|mu|max
0.994; docs/REPRODUCTION.md). This script, at each length given:

1. shoots A (single shooting, seeded from the orbit at 500 m or from the previous length),
2. tracks the edge between A's basin and B's (drillsweep.edge: bisection on the segment from a
   state on A to the zero start, repeated every --dt seconds along the bracketing pair),
3. looks at the edge trajectory's lobe passages: return distances per lag, and shoots from its
   closest returns with single shooting on P^p and with multiple shooting (drillsweep.multishoot),
4. prints a markdown summary.

    python benchmarks/edge_coexistence.py --ldp 480 --rounds 20 --dt 10
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from drillsweep import edge as E
from drillsweep.multishoot import _multishoot
from drillsweep.periodic import Problem, _shoot, orbit_points
from drillsweep.simulate import resolve
from drillsweep.units import parse_force

#: The smooth orbit at 500 m (simulate --scenario length-sweep --wob 5000 --set l_dp=500 --shoot).
SEED_500M = (0.0008876129798780993, 0.012946809666441527, 0.010462981482384524, 3.0899944503171777)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ldp", type=float, nargs="+", default=[480.0])
    ap.add_argument("--wob", default="5000lbf")
    ap.add_argument("--rounds", type=int, default=20)
    ap.add_argument("--dt", type=float, default=10.0,
                    help="[s] advance between bisections, also the labelling runs' piece")
    ap.add_argument("--tol", type=float, default=1e-5, help="bisection width (scaled)")
    ap.add_argument("--rtol", type=float, default=1e-10, help="every run's rtol (atol rtol/100)")
    ap.add_argument("--p-max", type=int, default=24)
    ap.add_argument("--seeds", type=int, default=6, help="closest returns shot per lag")
    args = ap.parse_args(argv)
    seed = np.array(SEED_500M)
    rows = []
    for l_dp in args.ldp:
        params, settings = resolve("length-sweep", None, l_dp=l_dp, F_b=parse_force(args.wob))
        settings = settings.replace(rtol=args.rtol, atol=args.rtol / 100.0)
        prob = Problem(params, settings)
        a_orbit = _shoot(prob, seed, 1)
        if not a_orbit.converged:
            print(f"{l_dp:g} m: the smooth orbit did not converge: {a_orbit.reason}")
            continue
        seed = a_orbit.section_point
        co = E.Coexistence(params, settings, orbit_points(prob, a_orbit), piece=args.dt)
        start = time.perf_counter()

        def progress(k, tr):
            print(f"  round {k}: t {tr.times[-1]:6.1f} s width {tr.widths[-1]:.2e} separation "
                  f"{tr.separations[-1]:.3e} labels {tr.labels}", file=sys.stderr, flush=True)

        on_a = E.state_from_section(a_orbit.section_point)
        tr = E.track(co.label, co.advance, co.distance, on_a, np.zeros(5), args.rounds, args.dt,
                     tol=args.tol, label_a=0, progress=progress)
        wall = time.perf_counter() - start
        rows.append(report(l_dp, prob, a_orbit, co, tr, wall, args))
    return 0


def report(l_dp, prob, a_orbit, co, tr, wall, args) -> dict:
    """Print the markdown summary of one length and return its numbers."""
    sec = tr.sections
    print(f"\n## {l_dp:g} m\n")
    print(f"smooth orbit A: p{a_orbit.crossings}, |mu|max {a_orbit.max_multiplier:.5f}, x "
          f"[{1e3 * a_orbit.x_min:.3f}, {1e3 * a_orbit.x_max:.3f}] mm\n")
    print(f"edge tracked for {tr.duration:g} s in {len(tr.widths)} rounds of up to {args.dt:g} s; "
          f"{tr.labels} labels, {co.runs} runs, {co.sim_time:.0f} s simulated, {wall:.0f} s wall; "
          f"separations at the rounds' ends {min(tr.separations):.2e} - "
          f"{max(tr.separations):.2e}" + (f"; stopped: {tr.stop_reason}" if tr.stop_reason else "")
          + "\n")
    if not sec.shape[0]:
        print("no lobe passages on the edge trajectory")
        return {}
    later = sec[sec[:, 0] >= min(50.0, 0.25 * tr.duration)]
    x = later[:, 1]
    print(f"edge trajectory (t >= {later[0, 0]:.0f} s, {later.shape[0]} passages): section x "
          f"[{1e3 * x.min():.3f}, {1e3 * x.max():.3f}] mm, phi_dot "
          f"[{later[:, 4].min():.4f}, {later[:, 4].max():.4f}] rad/s, distance to A "
          f"{min(co.distance_to_a(u) for u in later[:, 1:]):.3g} - "
          f"{max(co.distance_to_a(u) for u in later[:, 1:]):.3g}\n")
    ex = tr.exponents
    print(f"bracket separation rate (edge's unstable exponent): mean {ex.mean():+.3f} 1/s, "
          f"median {np.median(ex):+.3f}, range [{ex.min():+.3f}, {ex.max():+.3f}] over "
          f"{ex.size} rounds\n")
    pieces = [co.run(z, dt) for z, dt in zip(tr.starts, tr.steps, strict=True)]
    t0 = np.cumsum([0.0] + tr.steps[:-1])
    keep = [r for r, t in zip(pieces, t0, strict=True) if t >= 50.0] or pieces
    span = sum(r.t_reached for r in keep)
    lyap = sum(r.lyapunov * r.t_reached for r in keep) / span
    print(f"edge trajectory over its pieces from 50 s ({span:.0f} s): x "
          f"[{1e3 * min(r.x_min for r in keep):.3f}, {1e3 * max(r.x_max for r in keep):.3f}] mm, "
          f"phi_dot [{min(r.phidot_min for r in keep):.4f}, "
          f"{max(r.phidot_max for r in keep):.4f}] rad/s, sticks in "
          f"{sum(r.stick_slip for r in keep)} of {len(keep)} pieces, bounces in "
          f"{sum(r.bit_bounce for r in keep)}, contact lost "
          f"{100 * sum(r.contact_loss_fraction * r.t_reached for r in keep) / span:.1f} % of the "
          f"time; tangent exponent (time-weighted over the pieces) {lyap:+.3f} 1/s\n")
    rd = E.return_distances(later, prob.scales, args.p_max)
    print("| lag p | min return distance (scaled) |\n|---|---|")
    for p, d in enumerate(rd, 1):
        print(f"| {p} | {d:.3g} |")
    order = np.argsort(rd)[:3] + 1
    print("\n| p | seed t [s] | single: converged, it, |mu|max, residual | multiple: converged, "
          "it, |mu|max, residual | orbit x [mm], sticks, bounces |\n|---|---|---|---|---|")
    u = later[:, 1:] / prob.scales[None, :]
    found = []
    for p in order:
        d = np.linalg.norm(u[p:] - u[:-p], axis=1)
        for i in np.argsort(d)[:args.seeds]:
            if i + p > later.shape[0]:
                continue
            s = _shoot(prob, later[i, 1:], int(p))
            m = _multishoot(prob, later[i:i + p, 1:])
            o = m if m.converged else s
            what = (f"[{1e3 * o.x_min:.3f}, {1e3 * o.x_max:.3f}], {o.stick_slip}, {o.bit_bounce}"
                    if o.converged else "")
            if o.converged and co.distance_to_a(o.section_point) < 1e-3:
                what += " (A itself)"
            print(f"| {p} | {later[i, 0]:.1f} | {_cell(s)} | {_cell(m)} | {what} |", flush=True)
            if o.converged and co.distance_to_a(o.section_point) >= 1e-3 and not any(
                    prob.scaled_norm(o.section_point - f.section_point) < 1e-4 for f in found):
                found.append(o)
    for o in found:
        on_boundary(prob, co, o)
    if rd[order[0] - 1] < 1e-4 and not found:
        near_orbit(prob, later, int(order[0]))
    return {"l_dp": l_dp}


def near_orbit(prob, later, p: int) -> None:
    """Where the edge trajectory repeats after p passages to better than 1e-4 but shooting does
    not converge by its rules: the estimate at its last closest return, with its residual, the
    Newton correction there and the multipliers of DP^p (periodic QR of its p factors)."""
    from drillsweep.floquet import product_eigenvalues, segment_factors
    from drillsweep.periodic import _newton_step
    u = later[:, 1:] / prob.scales[None, :]
    d = np.linalg.norm(u[p:] - u[:-p], axis=1)
    i = int(np.flatnonzero(d <= 2.0 * d.min())[-1])
    x = later[i, 1:]
    rm = prob.evaluate(x, p)
    step = _newton_step(prob, rm, x)
    mu = product_eigenvalues(segment_factors(prob, x, p))
    print(f"\nnear-periodic edge state, p{p}, at t = {later[i, 0]:.1f} s: return distance "
          f"{d[i]:.2g}, |P^p(u) - u| {prob.scaled_norm(rm.point - x):.2g}, Newton correction "
          f"{prob.scaled_norm(step) if step is not None else float('nan'):.2g} (scaled), period "
          f"{rm.time:.7g} s, multipliers {np.array2string(mu, precision=5)}, section point "
          f"{np.array2string(x, precision=8)}", flush=True)


def on_boundary(prob, co, orbit, delta: float = 1e-3) -> None:
    """Print a saddle orbit found on the edge trajectory, and whether it lies on the boundary of
    the basins: the starts delta (scaled) either side of it along the eigenvector of its
    largest multiplier (of DP^p, the explicit product of its p one-passage factors) are
    labelled; different labels put it on the boundary between A and B."""
    from drillsweep.floquet import segment_factors
    u = orbit.section_point
    f = segment_factors(prob, u, orbit.crossings)
    m = np.eye(4)
    for fk in f:
        m = fk @ m
    mu, vec = np.linalg.eig(m)
    k = int(np.argmax(np.abs(mu)))
    v = np.real(vec[:, k]) * prob.scales
    v *= delta / prob.scaled_norm(v)
    labels = [co.label(E.state_from_section(u + sgn * v)) for sgn in (1.0, -1.0)]
    print(f"\nsaddle orbit: p{orbit.crossings}, period {orbit.period:.6g} s, section point "
          f"{np.array2string(u, precision=10)}, multipliers "
          f"{np.array2string(orbit.multipliers, precision=6)}; x [{1e3 * orbit.x_min:.3f}, "
          f"{1e3 * orbit.x_max:.3f}] mm, sticks {orbit.stick_slip}, bounces {orbit.bit_bounce}; "
          f"starts {delta:g} either side along the unstable eigenvector reach "
          f"{'A' if labels[0] == 0 else 'B'} and {'A' if labels[1] == 0 else 'B'}"
          f"{' (on the basin boundary)' if labels[0] != labels[1] else ''}", flush=True)


def _cell(o) -> str:
    if not o.converged:
        return f"no ({o.reason[:60]})"
    mu = o.multipliers[np.argmax(np.abs(o.multipliers))]
    return (f"yes, {o.iterations}, {abs(mu):.4f} ({mu.real:+.4f}{mu.imag:+.4f}i), "
            f"{o.residual:.2g}" if math.isfinite(o.residual) else "yes")


if __name__ == "__main__":
    sys.exit(main())
