"""Fig 15's hysteresis from computed branches (docs/REPRODUCTION.md, "Fig 15's hysteresis from
computed branches"): each jump of a followed rotary-speed sweep is seeded from the sweep's own
state at the last speed before it, the orbit there shot and continued in the sweep's direction.

    python benchmarks/fig15_branches.py seed SWEEP.h5 GROUP INDEX [--to OMEGA] [--out B.h5] [--ds DS]
        reproduce sweep point INDEX of GROUP from its stored initial state and rotary-table angle,
        shoot its orbit and (with --to) continue it to OMEGA, writing a branch file.
    python benchmarks/fig15_branches.py hop SWEEP.h5 GROUP INDEX OMEGA... [--t-end S]
        run at each OMEGA from the final state of sweep point INDEX (the sweep's own hand-over).
    python benchmarks/fig15_branches.py follow SWEEP.h5 GROUP INDEX START STOP STEP [--shoot]
        a finer followed sweep START..STOP [rad/s] from the final state of sweep point INDEX.
    python benchmarks/fig15_branches.py figure B.h5... F.h5 FINE_UP.h5 FINE_DOWN.h5 --group G --out P.png
        the branch figure with the up and down sweeps (coarse first, then finer) told apart.
    python benchmarks/fig15_branches.py jumps SWEEP.h5
        the six largest jumps of the highest x peak per line with the class either side.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from drillsweep.periodic import continue_orbit, shoot_from_result
from drillsweep.simulate import handover, resolve, simulate
from drillsweep.store import read_sweep, write_branch


def line_params(line, omega: float, t_end: float = 1500.0, transient: float = 1400.0):
    params, settings = resolve("frequency-sweep")
    params = params.replace(F_b=line.wob_N, omega_mr=float(omega), l_dp=float(line.attrs["l_dp"]))
    settings = settings.replace(t_end=t_end, transient=transient, classify=True)
    return params, settings


def describe(run) -> str:
    a = run.attractor
    return (f"x_peak_max {1e3 * run.x_peak_max:.3f} mm, gap_min {1e3 * run.gap_min:+.3f} mm, "
            f"class {a.kind} (period {a.period}), lyapunov {a.lyapunov:+.3f}, "
            f"bit_bounce {int(run.bit_bounce)}, stick_slip {int(run.stick_slip)}")


def cmd_seed(args) -> int:
    line = read_sweep(args.sweep).lines[args.group]
    i = args.index
    omega = float(line.coord[i])
    params, settings = line_params(line, omega)
    y0 = np.asarray(line.var("initial_state")[i], dtype=float)
    phi0 = float(line.var("phi_mr0")[i])
    run = simulate(params, settings=settings, initial_state=y0, phi_mr0=phi0)
    print(f"point {i}: omega {omega:.6f} rad/s; sweep x_peak_max "
          f"{1e3 * line.var('x_peak_max')[i]:.3f} mm, class {line.classes()[i]}; "
          f"reproduced: {describe(run)}")
    print(f"  final state sweep {np.asarray(line.var('final_state')[i])} reproduced "
          f"{np.asarray(run.final_state)}")
    orbit = shoot_from_result(run)
    print(f"  shot: {orbit.describe()}")
    if not orbit.converged or args.to is None:
        return 0 if orbit.converged else 3

    def show(branch, shown=[0]):
        for k in range(shown[0], len(branch.values)):
            o = branch.orbits[k]
            mark = branch.special[k]
            print(f"  omega {branch.values[k]:.6f}: |mu|max {o.max_multiplier:.5f} "
                  f"x [{1e3 * o.x_min:.3f}, {1e3 * o.x_max:.3f}] mm "
                  f"{'stable' if o.stable else 'unstable'}{' sticks' if o.stick_slip else ''}"
                  f"{' bounces' if o.bit_bounce else ''} {mark}{' (located)' if branch.located[k] else ''}",
                  file=sys.stderr, flush=True)
        shown[0] = len(branch.values)

    branch = continue_orbit(orbit, params, settings, "omega_mr", args.to, ds=args.ds,
                            max_points=args.max_points, progress=show)
    print(f"  branch: {len(branch.values)} points to {branch.values[-1]:.6f}; {branch.stop_reason}")
    for k, s in enumerate(branch.special):
        if s:
            print(f"  special {s} at omega {branch.values[k]:.6f} rad/s "
                  f"({'located' if branch.located[k] else 'bracketed'})")
    if args.out:
        spec = {"kind": "branch", "scenario": "frequency-sweep", "param": "omega_mr",
                "from": omega, "to": args.to, "ds": args.ds, "max_points": args.max_points,
                "params": params.to_dict(), "settings": run.settings.to_dict(),
                "initial_state": list(run.initial_state), "phi_mr0": phi0,
                "seed": f"{args.sweep}:{args.group}[{i}]"}
        attrs = {"param": "omega_mr", "crossings": branch.crossings,
                 "stop_reason": branch.stop_reason, "reached": int(branch.reached),
                 "closed": int(branch.closed), "scenario": "frequency-sweep",
                 "seed": f"{args.group}[{i}] omega {omega:.6f}"}
        write_branch(args.out, branch.arrays(), "omega_mr", "rad/s", spec, attrs, overwrite=True)
        print(f"  wrote {args.out}")
    return 0


def handed_on(args):
    """(line, index, state, table angle): sweep point INDEX of the group and the state it hands
    on to the next speed."""
    line = read_sweep(args.sweep).lines[args.group]
    i = args.index
    y, phi0 = handover(np.asarray(line.var("final_state")[i], dtype=float),
                       float(line.var("phi_mr_end")[i]))
    return line, i, y, phi0


def cmd_hop(args) -> int:
    """One step of the sweep from point INDEX's final state to each OMEGA (each from that state)."""
    line, i, y, phi0 = handed_on(args)
    for omega in args.omega:
        params, settings = line_params(line, omega, t_end=args.t_end,
                                       transient=args.t_end - 100.0)
        run = simulate(params, settings=settings, initial_state=y, phi_mr0=phi0)
        print(f"from point {i} (omega {line.coord[i]:.6f}) to omega {omega:.6f}, "
              f"window [{args.t_end - 100:g}, {args.t_end:g}] s: {describe(run)}", flush=True)
    return 0


def cmd_follow(args) -> int:
    """A finer followed sweep from sweep point INDEX's final state (as the sweep hands it on)."""
    line, i, y, phi0 = handed_on(args)
    n = int(round((args.stop - args.start) / args.step)) + 1
    print(f"followed from point {i} (omega {line.coord[i]:.6f}) over {n} speeds "
          f"{args.start:g}..{args.stop:g} rad/s")
    for omega in np.linspace(args.start, args.stop, n):
        params, settings = line_params(line, omega)
        run = simulate(params, settings=settings, initial_state=y, phi_mr0=phi0)
        line_out = f"  omega {omega:.4f}: {describe(run)}"
        if args.shoot:
            orbit = shoot_from_result(run)
            if orbit.converged:
                mu = orbit.multipliers[np.argmax(np.abs(orbit.multipliers))]
                line_out += (f"; orbit p{orbit.crossings} |mu|max {abs(mu):.5f} "
                             f"(mu {mu.real:+.4f}{mu.imag:+.4f}i)")
            else:
                line_out += "; no orbit"
        print(line_out, flush=True)
        y, phi0 = run.handover()
    return 0


def cmd_figure(args) -> int:
    """drillsweep.plot's branch figure (as `drillsweep plot B.h5... F.h5 --figure branch`), with the
    sweeps told apart: coarse (1 RPM) up / down as open circles, finer ones as small dots."""
    import matplotlib
    matplotlib.use("Agg")
    from drillsweep.plot.motion import figure_branch

    xlim = tuple(float(v) for v in args.xlim.split(":")) if args.xlim else None
    fig = figure_branch(args.files, [args.group], xlim=xlim)
    ax = fig.axes[0]
    n_sweep = {}
    for line in ax.get_lines():
        if line.get_gid() != "sweep_points":
            continue
        direction = "up" if line.get_label().endswith("_up") else "down"
        k = n_sweep.setdefault(direction, 0)
        n_sweep[direction] = k + 1
        color = "tab:orange" if direction == "up" else "tab:cyan"
        if k == 0:          # the first sweep file of each direction: the 1 RPM sweep
            line.set_marker("o"); line.set_markersize(5); line.set_markerfacecolor("none")
            line.set_markeredgecolor(color); line.set_label(f"sweep {direction}, 1 RPM steps")
        else:
            line.set_marker("."); line.set_markersize(3); line.set_color(color)
            line.set_label(f"sweep {direction}, finer steps")
    handles, labels = ax.get_legend_handles_labels()
    seen, keep = set(), []
    for h, lab in zip(handles, labels):
        if lab not in seen:
            seen.add(lab); keep.append(h)
    from matplotlib.lines import Line2D
    from drillsweep.plot.motion import SPECIAL_MARKERS
    keep += [Line2D([], [], color="black", linestyle="-", label="stable"),
             Line2D([], [], color="black", linestyle="--", label="unstable")]
    keep += [Line2D([], [], linestyle="none", marker=m, markerfacecolor="white",
                    markeredgecolor="black", label=n) for n, m in SPECIAL_MARKERS.items()]
    ax.legend(handles=keep, fontsize=7, loc="upper left", ncol=3)
    ax.set_title(args.title or ax.get_title(), fontsize=9)
    if args.ylim:
        ax.set_ylim(*(float(v) for v in args.ylim.split(":")))
    fig.savefig(args.out, dpi=130, bbox_inches="tight")
    print(f"wrote {args.out}")
    return 0


def cmd_jumps(args) -> int:
    for name, line in read_sweep(args.sweep).lines.items():
        om, h, cl = line.coord, line.highest("x"), line.classes()
        dh = np.abs(np.diff(h))
        print(f"{name}:")
        for k in sorted(np.argsort(-np.nan_to_num(dh))[:6]):
            print(f"  {om[k]:.4f} -> {om[k + 1]:.4f} rad/s: {1e3 * h[k]:.2f} mm {cl[k]} -> "
                  f"{1e3 * h[k + 1]:.2f} mm {cl[k + 1]}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    s = sub.add_parser("seed")
    s.add_argument("sweep"); s.add_argument("group"); s.add_argument("index", type=int)
    s.add_argument("--to", type=float); s.add_argument("--out"); s.add_argument("--ds", type=float)
    s.add_argument("--max-points", type=int, default=200)
    h = sub.add_parser("hop")
    h.add_argument("sweep"); h.add_argument("group"); h.add_argument("index", type=int)
    h.add_argument("omega", type=float, nargs="+"); h.add_argument("--t-end", type=float, default=1500.0)
    f = sub.add_parser("follow")
    f.add_argument("sweep"); f.add_argument("group"); f.add_argument("index", type=int)
    f.add_argument("start", type=float); f.add_argument("stop", type=float)
    f.add_argument("step", type=float)
    f.add_argument("--shoot", action="store_true", help="also shoot the orbit at each speed")
    g = sub.add_parser("figure")
    g.add_argument("files", nargs="+"); g.add_argument("--group", required=True)
    g.add_argument("--xlim"); g.add_argument("--ylim"); g.add_argument("--title")
    g.add_argument("--out", required=True)
    j = sub.add_parser("jumps")
    j.add_argument("sweep")
    args = ap.parse_args(argv)
    return {"seed": cmd_seed, "hop": cmd_hop, "follow": cmd_follow,
            "figure": cmd_figure,
            "jumps": cmd_jumps}[args.cmd](args)


if __name__ == "__main__":
    sys.exit(main())
