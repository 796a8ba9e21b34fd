"""Where does stick-slip end on the stick-slip preset's up sweep near 78.25-78.5 RPM?

Reads a followed up sweep (``frequency --scenario stick-slip --rpm 72:82:0.25 --direction up
--classify``), restarts points exactly where the sweep was (the stored initial_state / phi_mr0
of a point, or the handover of its final_state / phi_mr_end) and reports the motion: class,
Lyapunov exponent, stick-slip / bit-bounce flags, shooting, and the rotation number of the
stick-slip cycle. See /work/notes/ssend.md for the findings.

    PYTHONPATH=. python benchmarks/ssend_78rpm.py points SWEEP.h5 78 78.25 78.5 78.75
    PYTHONPATH=. python benchmarks/ssend_78rpm.py long SWEEP.h5 78.25 --t-end 5000 --transient 3000 --rtol 1e-9
    PYTHONPATH=. python benchmarks/ssend_78rpm.py episodes SWEEP.h5 78.5 --span 5000
"""

from __future__ import annotations

import argparse
import json
import math
import sys

import numpy as np

from drillsweep.periodic import shoot_from_result
from drillsweep.rotation import stick_slip_cycle
from drillsweep.simulate import handover, simulate
from drillsweep.store import read_sweep

RPM = 60.0 / (2.0 * math.pi)


def sweep_point(path: str, rpm: float):
    """(line, index, settings-dict) of the sweep point nearest ``rpm``."""
    d = read_sweep(path)
    line = list(d.lines.values())[0]
    k = int(np.argmin(np.abs(line.coord * RPM - rpm)))
    if abs(line.coord[k] * RPM - rpm) > 1e-6:
        raise SystemExit(f"no point at {rpm} RPM in {path}")
    return d, line, k


def base_settings(d):
    from drillsweep.settings import Settings
    a = d.attrs
    return Settings(t_end=float(a["t_end"]), transient=float(a["transient"]), rtol=float(a["rtol"]),
                    atol=float(a["atol"]), max_step=float(a["max_step"]),
                    stick_threshold=float(a["stick_threshold"]), transition=str(a["transition"]),
                    method=str(a["method"]), classify=True)


def start(line, k: int, where: str):
    """The state a run starts from: 'initial' (as the sweep point started) or 'final' (where the
    sweep point ended: its handover to the next point)."""
    if where == "initial":
        return np.array(line.var("initial_state")[k], float), float(line.var("phi_mr0")[k])
    return handover(np.array(line.var("final_state")[k], float), float(line.var("phi_mr_end")[k]))


def describe(r, label: str, rotation_span: float = 1000.0) -> dict:
    att = r.attractor
    out = {"label": label, "rpm": r.params.omega_mr * RPM, "t_end": r.settings.t_end,
           "transient": r.settings.transient, "rtol": r.settings.rtol,
           "class": att.kind, "period": att.period, "lyapunov": att.lyapunov,
           "lyapunov_stderr": att.lyapunov_stderr, "settled": att.settled, "halves": att.halves,
           "stick_slip": r.stick_slip, "bit_bounce": r.bit_bounce,
           "stick_fraction": r.stick_fraction, "n_stick_episodes": r.n_stick_episodes,
           "n_contact_losses": r.n_contact_losses, "phidot_min": r.phidot_min,
           "phidot_max": r.phidot_max, "gap_min": r.gap_min}
    orbit = shoot_from_result(r)
    out["shoot"] = {"converged": orbit.converged, "crossings": orbit.crossings,
                    "reason": orbit.reason, "stable": orbit.stable,
                    "max_multiplier": orbit.max_multiplier, "period": orbit.period,
                    "stick_slip": orbit.stick_slip, "bit_bounce": orbit.bit_bounce,
                    "phidot_min": orbit.phidot_min, "residual": orbit.residual}
    if rotation_span > 0 and r.stick_slip:
        cyc = stick_slip_cycle(r, span=rotation_span)
        out["rotation"] = cyc.to_dict()
        out["rotation_line"] = cyc.describe()
    return out, orbit


def cmd_points(a):
    for rpm in a.rpm:
        d, line, k = sweep_point(a.sweep, rpm)
        s = base_settings(d)
        y0, pm0 = start(line, k, "initial")
        r = simulate(d.attrs["scenario"], settings=s, initial_state=y0, phi_mr0=pm0,
                     omega_mr=float(line.coord[k]))
        same = np.allclose(r.final_state, line.var("final_state")[k], rtol=0, atol=0)
        out, _ = describe(r, "sweep point rerun", a.rotation_span)
        out["reproduces_sweep_final_state_bitwise"] = bool(same)
        out["sweep_class"] = line.classes()[k]
        print(json.dumps(out, default=float))
        sys.stdout.flush()


def cmd_long(a):
    """From the sweep point's final state (where the sweep was when it moved on), a longer run."""
    for rpm in a.rpm:
        d, line, k = sweep_point(a.sweep, rpm)
        s = base_settings(d).replace(t_end=a.t_end, transient=a.transient, rtol=a.rtol,
                                     atol=a.atol or base_settings(d).atol)
        y0, pm0 = start(line, k, a.start)
        r = simulate(d.attrs["scenario"], settings=s, initial_state=y0, phi_mr0=pm0,
                     omega_mr=float(line.coord[k]))
        out, _ = describe(r, f"from the sweep's {a.start} state", a.rotation_span)
        print(json.dumps(out, default=float))
        sys.stdout.flush()


def _min_after(tr, t_st) -> float | None:
    after = tr.phi_dot[tr.t > (t_st[-1] + 5.0)] if t_st.size else tr.phi_dot
    return float(np.min(after)) if after.size else None


def cmd_episodes(a):
    """When does the bit stick? Stick episodes of a run from the sweep's final state."""
    for rpm in a.rpm:
        d, line, k = sweep_point(a.sweep, rpm)
        s = base_settings(d).replace(t_end=a.span, transient=0.0, classify=False,
                                     rtol=a.rtol)
        y0, pm0 = start(line, k, a.start)
        r = simulate(d.attrs["scenario"], settings=s, initial_state=y0, phi_mr0=pm0,
                     omega_mr=float(line.coord[k]), sample_dt=0.01)
        tr = r.trajectory
        stuck = np.abs(tr.phi_dot) < r.settings.resolved(r.params).stick_threshold
        edges = np.flatnonzero(np.diff(stuck.astype(int)) == 1)
        t_st = tr.t[edges + 1]
        hist, bins = np.histogram(t_st, bins=np.arange(0, a.span + 1, a.bin))
        print(json.dumps({"rpm": rpm, "start": a.start, "rtol": a.rtol,
                          "n_stick_episodes": int(edges.size),
                          "last_stick_episode_t": float(t_st[-1]) if t_st.size else None,
                          "episodes_per_bin": hist.tolist(), "bin": a.bin,
                          "min_phidot_after_last_episode": _min_after(tr, t_st)}))
        sys.stdout.flush()


def cmd_fine(a):
    """A followed up sweep on a finer grid, seeded exactly where the coarse sweep started its
    point at ``--seed-rpm`` (its stored initial_state / phi_mr0), same settings, each point from
    the previous one's handover (as drillsweep.sweep does)."""
    d, line, k = sweep_point(a.sweep, a.seed_rpm)
    s = base_settings(d)
    y0, pm0 = start(line, k, "initial")
    for rpm in np.arange(a.start_rpm, a.stop_rpm + 1e-9, a.step):
        r = simulate(d.attrs["scenario"], settings=s, initial_state=y0, phi_mr0=pm0,
                     omega_mr=float(rpm) / RPM)
        att = r.attractor
        print(json.dumps({"rpm": round(float(rpm), 6), "class": att.kind,
                          "lyapunov": att.lyapunov, "lyapunov_stderr": att.lyapunov_stderr,
                          "stick_slip": r.stick_slip, "bit_bounce": r.bit_bounce,
                          "n_stick_episodes": r.n_stick_episodes,
                          "stick_fraction": r.stick_fraction, "phidot_min": r.phidot_min}))
        sys.stdout.flush()
        y0, pm0 = r.handover()


def cmd_occupancy(a):
    """Members (x shifted by k * spread) on a start state, run in pieces of ``piece`` s chained
    by handover; per piece whether the bit stuck (n_stick_episodes > 0, exact on the dense
    output). Prints per member the first non-sticking piece, the fraction of sticking pieces
    and whether sticking came back after a non-sticking stretch of >= 5 pieces."""
    for rpm in a.rpm:
        d, line, k = sweep_point(a.sweep, rpm)
        s = base_settings(d).replace(t_end=a.piece, transient=0.0, classify=False,
                                     rtol=a.rtol)
        y00, pm00 = (start(line, k, a.start) if a.state_rpm is None
                     else start(*sweep_point(a.sweep, a.state_rpm)[1:], a.start))
        rows = []
        for m in range(a.members):
            y0 = y00.copy(); y0[0] += m * a.spread; pm0 = pm00
            flags = []
            for _ in range(int(round(a.span / a.piece))):
                r = simulate(d.attrs["scenario"], settings=s, initial_state=y0, phi_mr0=pm0,
                             omega_mr=float(line.coord[k]), tangent=False)
                if not r.ok:
                    break
                flags.append(int(r.n_stick_episodes > 0))
                y0, pm0 = r.handover()
            f = np.array(flags)
            off = np.flatnonzero(f == 0)
            # longest non-sticking stretch, and whether sticking resumed after >= 5 pieces off
            runs, cur, back = [], 0, False
            for v in f:
                if v == 0:
                    cur += 1
                else:
                    if cur >= 5:
                        back = True
                    if cur:
                        runs.append(cur)
                    cur = 0
            rows.append({"member": m, "first_off_piece_end": float((off[0] + 1) * a.piece)
                         if off.size else None, "stick_pieces": float(f.mean()) if f.size else None,
                         "longest_off": float(max(runs + [cur]) * a.piece),
                         "stuck_again_after_5_off": back, "sticks_in_last_piece": bool(f[-1]),
                         "flags": "".join(map(str, f))})
        frac = np.mean([r["stick_pieces"] for r in rows])
        print(json.dumps({"rpm": rpm, "start": a.start, "state_rpm": a.state_rpm, "rtol": a.rtol,
                          "piece": a.piece, "span": a.span, "members": a.members,
                          "mean_stick_piece_fraction": frac,
                          "members_sticking_at_end": int(sum(r["sticks_in_last_piece"] for r in rows)),
                          "members_reentering": int(sum(r["stuck_again_after_5_off"] for r in rows)),
                          "rows": rows}))
        sys.stdout.flush()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    p = sub.add_parser("points"); p.add_argument("sweep"); p.add_argument("rpm", type=float, nargs="+")
    p.add_argument("--rotation-span", type=float, default=1000.0)
    p.set_defaults(f=cmd_points)
    p = sub.add_parser("long"); p.add_argument("sweep"); p.add_argument("rpm", type=float, nargs="+")
    p.add_argument("--t-end", type=float, default=5000.0)
    p.add_argument("--transient", type=float, default=3000.0)
    p.add_argument("--rtol", type=float, default=1e-9); p.add_argument("--atol", type=float, default=None)
    p.add_argument("--start", choices=("initial", "final"), default="final")
    p.add_argument("--rotation-span", type=float, default=2000.0)
    p.set_defaults(f=cmd_long)
    p = sub.add_parser("episodes"); p.add_argument("sweep"); p.add_argument("rpm", type=float, nargs="+")
    p.add_argument("--span", type=float, default=5000.0); p.add_argument("--bin", type=float, default=500.0)
    p.add_argument("--rtol", type=float, default=1e-8)
    p.add_argument("--start", choices=("initial", "final"), default="final")
    p.set_defaults(f=cmd_episodes)
    p = sub.add_parser("fine"); p.add_argument("sweep")
    p.add_argument("--seed-rpm", type=float, default=78.25)
    p.add_argument("--start-rpm", type=float, default=78.25)
    p.add_argument("--stop-rpm", type=float, default=78.55)
    p.add_argument("--step", type=float, default=0.01)
    p.set_defaults(f=cmd_fine)
    p = sub.add_parser("occupancy"); p.add_argument("sweep"); p.add_argument("rpm", type=float, nargs="+")
    p.add_argument("--members", type=int, default=8); p.add_argument("--spread", type=float, default=1e-6)
    p.add_argument("--piece", type=float, default=100.0); p.add_argument("--span", type=float, default=10000.0)
    p.add_argument("--rtol", type=float, default=1e-8)
    p.add_argument("--start", choices=("initial", "final"), default="initial")
    p.add_argument("--state-rpm", type=float, default=None,
                   help="take the start state from this sweep point instead of the run's own")
    p.set_defaults(f=cmd_occupancy)
    a = ap.parse_args(argv)
    a.f(a)


if __name__ == "__main__":
    main()
