"""What kind of motion the paper's sweeps show (docs/REPRODUCTION.md, "What kind of motion").

    python -m drillsweep run DIR/paper.toml --out-dir DIR/results   # the specs with classify = true
    python docs/motion_classes.py DIR/results > docs/motion_classes.txt

Reads the classified sweep files (fig09, fig12-fig15, fig10) and prints:

1. per WOB and line, the fraction of lengths in each class (drillsweep.classify.CLASSES), and how
   the classes split the bouncing and the stick-slipping points;
2. 1500 s against 3000 s: every 200 m from 2000 to 4000 m, each point of the restarted and the
   followed line is continued for another 1500 s from its final state (the state a 3000 s run
   has at 1500 s) and classified over [2900, 3000) s;
3. the coexistence window 2600-2900 m (fig10) and l_dp = 2690 m from the two starts of
   fig11_2690 (zero, and x_dot = 0.003 m/s) at 1500 and 3000 s;
4. Fig 15: classes of the up and down sweeps, the classes on either side of each line's largest
   jumps, and stick-slip / bit-bounce / class counts on the high-amplitude points of each line.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from drillsweep import scenario, simulate
from drillsweep.classify import CLASSES
from drillsweep.simulate import handover
from drillsweep.store import load_sweep, stretches

LENGTH_FILES = ("fig09.h5", "fig12.h5", "fig13.h5", "fig14.h5")
SHORT = {"periodic": "P", "quasi-periodic": "Q", "chaotic": "C", "regular": "R",
         "unclassified": "U"}


def _classes(ds) -> np.ndarray:
    code = ds.attractor_class.values
    return np.array([CLASSES[int(c)] if c >= 0 else "-" for c in code])


def _counts(cl) -> str:
    return ", ".join(f"{k} {int(np.sum(cl == k))}" for k in CLASSES if np.any(cl == k))


def fractions(res: Path) -> None:
    print("\n## 1. Class fractions of the length sweeps (1500 s, window [1400, 1500) s)\n")
    print("| WOB | line | n | " + " | ".join(CLASSES) + " | settled | chaotic among bouncing "
          "| chaotic among stick-slip | bouncing among chaotic |")
    print("|---|---|---:|" + "---:|" * (len(CLASSES) + 4))
    for f in LENGTH_FILES:
        for name, ds in load_sweep(res / f).items():
            ok = ds.ok.values
            cl = _classes(ds)[ok]
            n = int(ok.sum())
            bb = ds.bit_bounce.values[ok] == 1
            ss = ds.stick_slip.values[ok] == 1
            ch = cl == "chaotic"
            cells = [f"{np.mean(cl == k):.0%}" for k in CLASSES]
            cells.append(f"{np.mean(ds.settled.values[ok] == 1):.0%}")
            cells += [f"{np.mean(ch[bb]):.0%}" if bb.any() else "-",
                      f"{np.mean(ch[ss]):.0%}" if ss.any() else "-",
                      f"{np.mean(bb[ch]):.0%}" if ch.any() else "-"]
            print(f"| {ds.attrs['wob_lbf']:g} lbf | {ds.attrs['ic']} | {n} | " + " | ".join(cells)
                  + " |")
    print("\nExponent by class, all length sweeps together: median [10 %, 90 %] of the exponent "
          "and of its stderr [1/s], and the share of bouncing points\n")
    print("| class | n | exponent | stderr | exponent > 0.05 | bit-bounce |")
    print("|---|---:|---|---|---:|---:|")
    pool = [ds for f in LENGTH_FILES for ds in load_sweep(res / f).values()]
    cl = np.concatenate([_classes(ds)[ds.ok.values] for ds in pool])
    lam = np.concatenate([ds.lyapunov.values[ds.ok.values] for ds in pool])
    se = np.concatenate([ds.lyapunov_stderr.values[ds.ok.values] for ds in pool])
    bb = np.concatenate([ds.bit_bounce.values[ds.ok.values] == 1 for ds in pool])
    for k in CLASSES:
        m = cl == k
        if not m.any():
            continue
        q = np.nanpercentile(lam[m], [50, 10, 90])
        s = np.nanpercentile(se[m], [50, 10, 90])
        print(f"| {k} | {m.sum()} | {q[0]:+.3f} [{q[1]:+.3f}, {q[2]:+.3f}] | {s[0]:.3f} "
              f"[{s[1]:.3f}, {s[2]:.3f}] | {np.mean(lam[m] > 0.05):.0%} | {np.mean(bb[m]):.0%} |")


def _continue(base, ds, i, coord):
    y, phi_mr0 = handover(ds.final_state.values[i], float(ds.phi_mr_end.values[i]))
    params = base.replace(F_b=float(ds.attrs["wob_N"]), **{coord: float(ds[coord].values[i])})
    return simulate(params, t_end=1500.0, transient=1400.0, initial_state=y, phi_mr0=phi_mr0,
                    classify=True)


def deep(res: Path) -> None:
    print("\n## 2. 1500 s against 3000 s, l_dp = 2000-4000 m every 200 m\n")
    base = scenario("length-sweep").params
    # the sweep's own point, re-simulated from its initial state, is the file's (a check)
    ds0 = load_sweep(res / "fig09.h5")["wob5000lbf_restarted"]
    i0 = int(np.flatnonzero(ds0.l_dp.values == 2000.0)[0])
    r0 = simulate(base.replace(F_b=float(ds0.attrs["wob_N"]), l_dp=2000.0), t_end=1500.0,
                  transient=1400.0, classify=True)
    assert r0.x_max == float(ds0.x_max.values[i0]), "the sweep point is not reproduced"
    print("| WOB | line | class at 1500 s -> at 3000 s, per length (P periodic, Q quasi-periodic, "
          "C chaotic, R regular, U unclassified; b bit-bounce, s stick-slip) | same class | "
          "bounce at 1500 -> 3000 s |")
    print("|---|---|---|---:|---|")
    totals = {"n": 0, "same": 0, "bb_before": 0, "bb_after": 0, "ch_before": 0, "ch_after": 0}
    for f in LENGTH_FILES:
        for name, ds in load_sweep(res / f).items():
            cl = _classes(ds)
            cells, same, bb = [], 0, [0, 0]
            lengths = np.arange(2000.0, 4000.1, 200.0)
            for L in lengths:
                i = int(np.flatnonzero(ds.l_dp.values == L)[0])
                r = _continue(base, ds, i, "l_dp")
                a = r.attractor
                flags0 = ("b" if ds.bit_bounce.values[i] == 1 else "") + \
                         ("s" if ds.stick_slip.values[i] == 1 else "")
                flags1 = ("b" if r.bit_bounce else "") + ("s" if r.stick_slip else "")
                cells.append(f"{L:g}: {SHORT.get(cl[i], '-')}{flags0}→{SHORT[a.kind]}{flags1}")
                same += cl[i] == a.kind
                bb[0] += ds.bit_bounce.values[i] == 1
                bb[1] += r.bit_bounce
                totals["ch_before"] += cl[i] == "chaotic"
                totals["ch_after"] += a.kind == "chaotic"
            totals["n"] += len(lengths)
            totals["same"] += same
            totals["bb_before"] += bb[0]
            totals["bb_after"] += bb[1]
            print(f"| {ds.attrs['wob_lbf']:g} lbf | {ds.attrs['ic']} | {', '.join(cells)} | "
                  f"{same}/{len(lengths)} | {bb[0]} → {bb[1]} |")
    print(f"\nAll: {totals['n']} points; same class at 3000 s: {totals['same']}; bouncing "
          f"{totals['bb_before']} → {totals['bb_after']}; chaotic {totals['ch_before']} → "
          f"{totals['ch_after']}.")


def coexistence(res: Path) -> None:
    print("\n## 3. Coexistence window 2600-2900 m (fig10, 5 m steps)\n")
    for name, ds in load_sweep(res / "fig10.h5").items():
        cl = _classes(ds)
        ok = ds.ok.values
        amp = ds.amplitude.values * 1e3
        print(f"{ds.attrs['ic']}: " + "; ".join(
            f"{k} at {stretches(ds.l_dp.values, (cl == k) & ok, 'm')}" for k in CLASSES
            if np.any(cl == k)))
        big = amp > 12.0
        print(f"  large state (x peak > 12 mm): {stretches(ds.l_dp.values, big, 'm')}; classes "
              f"there: {_counts(cl[big])}; small state: {_counts(cl[~big & ok])}")
        lam = ds.lyapunov.values
        print(f"  exponent, large: median {np.nanmedian(lam[big]):+.3f} 1/s; small: "
              f"{np.nanmedian(lam[~big & ok]):+.3f} 1/s")
    print("\nl_dp = 2690 m, 5000 lbf, the two starts of fig11_2690:\n")
    print("| start | window | class | exponent [1/s] | x_max [mm] | phidot_max [rad/s] | flags |")
    print("|---|---|---|---:|---:|---:|---|")
    wob = float(next(iter(load_sweep(res / "fig10.h5").values())).attrs["wob_N"])   # 5000 lbf
    params = scenario("length-sweep").params.replace(l_dp=2690.0, F_b=wob)
    for ic in ((0.0, 0.0, 0.0, 0.0), (0.0, 0.003, 0.0, 0.0)):
        r = simulate(params, t_end=1500.0, transient=1400.0, initial_state=ic, classify=True)
        y, phi_mr0 = r.handover()
        r2 = simulate(params, t_end=1500.0, transient=1400.0, initial_state=y, phi_mr0=phi_mr0,
                      classify=True)
        for win, rr in (("[1400, 1500)", r), ("[2900, 3000)", r2)):
            a = rr.attractor
            flags = "+".join(k for k, on in (("SS", rr.stick_slip), ("BB", rr.bit_bounce)) if on)
            print(f"| x_dot0 = {ic[1]:g} | {win} | {a.kind} | {a.lyapunov:+.3f} ± "
                  f"{a.lyapunov_stderr:.3f} | {rr.x_max * 1e3:.1f} | {rr.phidot_max:.2f} | "
                  f"{flags or 'none'} |")


def fig15(res: Path) -> None:
    print("\n## 4. Fig 15: frequency sweeps up and down (l_dp = 4000 m)\n")
    lines = load_sweep(res / "fig15.h5")
    print("| WOB | dir | " + " | ".join(CLASSES) + " | high points (x peak > 10 mm): n, stick-slip, "
          "bounce, chaotic | largest jumps (omega_mr pair [rad/s]: class before → after, "
          "x peak [mm]) |")
    print("|---|---|" + "---:|" * len(CLASSES) + "---|---|")
    for name, ds in lines.items():
        ok = ds.ok.values
        cl = _classes(ds)
        amp = ds.amplitude.values * 1e3
        w = ds.omega_mr.values
        order = np.argsort(w) if ds.attrs["direction"] == "up" else np.argsort(-w)
        jumps = np.abs(np.diff(amp[order]))
        top = np.argsort(-np.nan_to_num(jumps))[:3]
        jtxt = "; ".join(f"{w[order[j]]:.2f}→{w[order[j + 1]]:.2f}: {SHORT.get(cl[order[j]], '-')}"
                         f"→{SHORT.get(cl[order[j + 1]], '-')}, {amp[order[j]]:.1f}→"
                         f"{amp[order[j + 1]]:.1f}" for j in sorted(top))
        high = (amp > 10.0) & ok
        htxt = (f"{high.sum()}, {np.sum(ds.stick_slip.values[high] == 1)}, "
                f"{np.sum(ds.bit_bounce.values[high] == 1)}, {np.sum(cl[high] == 'chaotic')}")
        print(f"| {ds.attrs['wob_lbf']:g} lbf | {ds.attrs['direction']} | "
              + " | ".join(str(int(np.sum(cl[ok] == k))) for k in CLASSES) + f" | {htxt} | {jtxt} |")


def main() -> None:
    res = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("results")
    parts = sys.argv[2:] or ["fractions", "deep", "coexistence", "fig15"]
    for part in parts:
        {"fractions": fractions, "deep": deep, "coexistence": coexistence, "fig15": fig15}[part](res)
        sys.stdout.flush()


if __name__ == "__main__":
    main()
