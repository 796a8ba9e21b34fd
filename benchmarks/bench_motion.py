"""What classifying the motion costs, and what --settle saves.

    python benchmarks/bench_motion.py [--rounds N] [--baseline REV] [--paper DIR] [--write | --no-write]

A script, not a test. It prints a report and writes the ``## Motion costs`` section of
benchmarks/RESULTS.md (other sections are kept).

(a) ``simulate(preset, classify=True)`` against the same call without it on the six presets over
    1500 s with [1400, 1500) s analysed; best of ``--rounds`` (5) interleaved rounds. *kernel*: the
    kernel call alone (``Result.wall_time``); *call*: the whole ``simulate`` call, including the
    classification in Python (``Result.attractor``, read once). Target: at most 30 % extra.
(b) What runs that do not ask pay: ns per accepted step of the current kernel, called without
    section, tangent or settle (as ``simulate`` calls it by default), against the kernel of
    ``--baseline`` (87263fd: before the section and tangent were added), loaded beside it with
    ``bench_kernel.load_baseline`` and timed in the same interleaved rounds on the same inputs;
    results compared bit for bit (the observers the two share). Target: at most 3 %.
(c) ``--paper DIR``: the paper's specs (sweeps/paper.toml) run into DIR/full and DIR/settle, the
    latter with ``settle = true`` added to every spec (``--classify``: ``classify = true`` added
    to both), each timed as a whole command (``python -m drillsweep run ... --jobs 2``, niced),
    unless DIR/times.json already holds the times of such runs
    (``{"classify": bool, "full": {"wall": s, "load": [start, end]}, "settle": {...}}``, with
    the results in DIR/full/results and DIR/settle/results). On the points that settled early
    (``settled_early``), the largest relative change of x_max, x_min, phidot_max, phidot_min and
    twist_mean against the full span, and on all sweep points how many stick-slip / bit-bounce
    flags (and classes, periods) changed. The relative change is |settle - full| /
    max(|full|, floor) with floors 1 mm for x, omega_mr for phi_dot and 1 rad for the twist
    (x_min near 0 would otherwise give a meaningless ratio).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_kernel as bk  # noqa: E402
from results_md import RESULTS, machine, write_section  # noqa: E402

from drillsweep import _kernel as K  # noqa: E402
from drillsweep import simulate  # noqa: E402
from drillsweep.presets import SCENARIOS  # noqa: E402
from drillsweep.simulate import warm_up  # noqa: E402

SECTION = "Motion costs"
T_END, TRANSIENT = 1500.0, 1400.0
OBSERVABLES = ("x_max", "x_min", "phidot_max", "phidot_min", "twist_mean")


def bench_classify(rounds: int) -> list[dict]:
    rows = []
    for name in SCENARIOS:
        best = {}
        for _ in range(rounds):
            for key, classify in (("plain", False), ("classify", True)):
                start = time.perf_counter()
                r = simulate(name, t_end=T_END, transient=TRANSIENT, classify=classify)
                kind = r.attractor.kind if classify else ""
                call = time.perf_counter() - start
                b = best.setdefault(key, {"kernel": math.inf, "call": math.inf})
                b["kernel"] = min(b["kernel"], r.wall_time)
                b["call"] = min(b["call"], call)
                b["steps"], b["kind"] = r.steps, kind
        rows.append({"name": name, **best})
    return rows


def bench_baseline(rounds: int, rev: str) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        base, _ = bk.load_baseline(rev, Path(tmp))
        bk.run_kernel(base, *bk.setup("normal", 0.01, 0.0))
        for name in SCENARIOS:
            p, st = bk.setup(name, T_END, TRANSIENT)
            best = {}
            for _ in range(rounds):
                for key, mod in (("current", K), ("baseline", base)):
                    r = bk.run_kernel(mod, p, st)
                    if key not in best or r["wall"] < best[key]["wall"]:
                        best[key] = r
            c, b = best["current"], best["baseline"]
            same = (c["accepted"] == b["accepted"] and c["rejected"] == b["rejected"]
                    and np.array_equal(c["y_final"], b["y_final"]) and bk.same_obs(b["obs"], c["obs"]))
            rows.append({"name": name, "current": c, "baseline": b, "same": same})
    return rows


# --- (c) the paper's specs with and without settle --------------------------------------------------

def run_paper(out: Path, jobs: int, classify: bool) -> dict:
    """Run sweeps/paper.toml into out/full and out/settle (settle = true added to every spec; with
    ``classify``, classify = true added to both); the wall time of each whole command."""
    times = {"classify": classify}
    for mode in ("full", "settle"):
        d = out / mode
        d.mkdir(parents=True, exist_ok=True)
        for spec in (ROOT / "sweeps").glob("*.toml"):
            text = spec.read_text()
            if spec.name != "paper.toml":
                text += ("\nsettle = true\n" if mode == "settle" else "\n")
                text += "classify = true\n" if classify else ""
            (d / spec.name).write_text(text)
        cmd = ["nice", "-n", "5", sys.executable, "-m", "drillsweep", "run", str(d / "paper.toml"),
               "--out-dir", str(d / "results"), "--jobs", str(jobs), "--quiet", "--overwrite"]
        load0 = os.getloadavg()[0]
        start = time.perf_counter()
        subprocess.run(cmd, check=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
        times[mode] = {"wall": time.perf_counter() - start, "load": [load0, os.getloadavg()[0]]}
    (out / "times.json").write_text(json.dumps(times, indent=1))
    return times


def compare_settle(full_dir: Path, settle_dir: Path) -> dict:
    from drillsweep.errors import InputError
    from drillsweep.store import load_sweep

    floors = {"x": 1e-3, "phidot": None, "twist": 1.0}
    per_file, worst = {}, (0.0, "", "")
    n_points = n_settled = 0
    flag_changes = {"stick_slip": 0, "bit_bounce": 0, "attractor_class": 0, "period": 0}
    saved = []
    for f in sorted(full_dir.glob("*.h5")):
        g = settle_dir / f.name
        try:
            full, fast = load_sweep(f), load_sweep(g)
        except InputError:                      # simulate / attractors files are not sweeps
            continue
        for line, a in full.items():
            b = fast[line]
            ok = (a.ok & b.ok).values
            settled = (b.settled_early.values == 1) & ok
            n_points += int(ok.sum())
            n_settled += int(settled.sum())
            saved.append(float((b.t_reached.values[settled] - b.window_start.values[settled]).sum())
                         if settled.any() else 0.0)
            for flag in flag_changes:
                if flag in a and flag in b:
                    flag_changes[flag] += int((a[flag].values[ok] != b[flag].values[ok]).sum())
            if not settled.any():
                continue
            omega = a.omega_mr.values[settled] if "omega_mr" in a else None
            for v in OBSERVABLES:
                va, vb = a[v].values[settled], b[v].values[settled]
                kind = v.split("_")[0]
                floor = floors.get(kind)
                if kind == "phidot":
                    floor = omega if omega is not None else float(a.attrs.get("omega_mr", 1.0))
                rel = np.abs(vb - va) / np.maximum(np.abs(va), floor)
                i = int(np.nanargmax(rel))
                if rel[i] > worst[0]:
                    coord = {k: float(a[k].values[settled][i]) for k in ("l_dp", "omega_mr")
                             if k in a.coords and a[k].ndim == 1}
                    worst = (float(rel[i]), f"{f.name} {line} {v}", json.dumps(coord))
            per_file.setdefault(f.name, [0, 0])
            per_file[f.name][0] += int(ok.sum())
            per_file[f.name][1] += int(settled.sum())
    return {"points": n_points, "settled": n_settled, "worst": worst,
            "flag_changes": flag_changes, "per_file": per_file}


def _rev() -> str:
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                          text=True).stdout.strip()


def render(args, rows_a, rows_b, settle, load0) -> str:
    out = [f"Measured {time.strftime('%Y-%m-%d %H:%M')} with `python benchmarks/bench_motion.py"
           f"{' --paper DIR' if settle else ''}` at commit {_rev()}.",
           "", f"Machine: {machine()}. Load average {load0:.1f} at start, "
           f"{os.getloadavg()[0]:.1f} at end (a shared machine: differences below 10 % are noise).",
           "", f"### (a) classify=True against without, 1500 s, [1400, 1500) s analysed, "
           f"best of {args.rounds} interleaved", "",
           "| preset | class | steps | kernel plain [s] | kernel classify [s] | extra | "
           "call plain [s] | call classify [s] | extra |",
           "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
    tk = [0.0, 0.0]
    tc = [0.0, 0.0]
    for r in rows_a:
        p, c = r["plain"], r["classify"]
        tk[0] += p["kernel"]
        tk[1] += c["kernel"]
        tc[0] += p["call"]
        tc[1] += c["call"]
        out.append(f"| {r['name']} | {c['kind']} | {p['steps']:,} | {p['kernel']:.3f} | "
                   f"{c['kernel']:.3f} | {c['kernel'] / p['kernel'] - 1:+.0%} | {p['call']:.3f} | "
                   f"{c['call']:.3f} | {c['call'] / p['call'] - 1:+.0%} |")
    out.append(f"| **all six** | | | {tk[0]:.3f} | {tk[1]:.3f} | **{tk[1] / tk[0] - 1:+.0%}** | "
               f"{tc[0]:.3f} | {tc[1]:.3f} | **{tc[1] / tc[0] - 1:+.0%}** |")
    out += ["", "Target: at most +30 %. The steps are the same with and without (classify changes "
            "no other result)."]
    if rows_b:
        out += ["", f"### (b) what runs that do not ask pay: the kernel against {args.baseline}, "
                f"best of {args.rounds} interleaved", "",
                "| preset | accepted | ns/step now | ns/step at " + args.baseline + " | change | "
                "identical |", "|---|---:|---:|---:|---:|---|"]
        for r in rows_b:
            c, b = r["current"], r["baseline"]
            ns_c, ns_b = 1e9 * c["wall"] / c["accepted"], 1e9 * b["wall"] / b["accepted"]
            out.append(f"| {r['name']} | {c['accepted']:,} | {ns_c:.0f} | {ns_b:.0f} | "
                       f"{ns_c / ns_b - 1:+.1%} | {'yes' if r['same'] else '**no**'} |")
        wc = sum(r["current"]["wall"] for r in rows_b)
        wb = sum(r["baseline"]["wall"] for r in rows_b)
        acc = sum(r["current"]["accepted"] for r in rows_b)
        out.append(f"| **all six** | {acc:,} | {1e9 * wc / acc:.0f} | {1e9 * wb / acc:.0f} | "
                   f"**{wc / wb - 1:+.1%}** | |")
        out += ["", "Target: at most +3 %. identical: steps, final state and the observers both "
                "kernels have, bit for bit."]
    if settle:
        t, cmp_ = settle["times"], settle["compare"]
        w = cmp_["worst"]
        with_c = " (both with classify = true)" if t.get("classify") else ""
        out += ["", f"### (c) --settle on the paper's specs (sweeps/paper.toml, 6390 points){with_c}", "",
                "| run | wall | load average (start, end) |", "|---|---:|---|",
                *(f"| {m} | {t[m]['wall'] / 60:.1f} min | {t[m]['load'][0]:.1f}, "
                  f"{t[m]['load'][1]:.1f} |" for m in ("full", "settle")),
                "", f"Time saved: {1 - t['settle']['wall'] / t['full']['wall']:.0%} of the full "
                f"run. Sweep points: {cmp_['points']}, of which {cmp_['settled']} settled early "
                f"({', '.join(f'{k}: {v[1]} of {v[0]}' for k, v in cmp_['per_file'].items())}).",
                f"Largest relative change of {', '.join(OBSERVABLES)} on a settled point: "
                f"**{w[0]:.1e}** ({w[1]}, at {w[2]}). Flags changed on all sweep points: "
                f"stick-slip {cmp_['flag_changes']['stick_slip']}, bit-bounce "
                f"{cmp_['flag_changes']['bit_bounce']}; classes changed "
                f"{cmp_['flag_changes']['attractor_class']}, periods "
                f"{cmp_['flag_changes']['period']}."]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--baseline", default="87263fd", help="kernel revision for (b) ('' to skip)")
    ap.add_argument("--paper", metavar="DIR", help="(c): run into DIR/full and DIR/settle (or reuse "
                    "them when DIR/times.json exists) and compare")
    ap.add_argument("--classify", action="store_true", help="(c) with classify = true on both")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--skip-a", action="store_true", help="skip (a) and (b)")
    group = ap.add_mutually_exclusive_group()
    group.add_argument("--write", dest="write", action="store_true", default=True)
    group.add_argument("--no-write", dest="write", action="store_false")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    warm_up()
    rows_a = rows_b = []
    if not args.skip_a:
        print("(a) classify ...", flush=True)
        rows_a = bench_classify(args.rounds)
        if args.baseline:
            print(f"(b) kernel against {args.baseline} ...", flush=True)
            rows_b = bench_baseline(args.rounds, args.baseline)
    settle = None
    if args.paper:
        out = Path(args.paper)
        tf = out / "times.json"
        times = (json.loads(tf.read_text()) if tf.exists()
                 else run_paper(out, args.jobs, args.classify))
        settle = {"times": times,
                  "compare": compare_settle(out / "full" / "results", out / "settle" / "results")}
    text = render(args, rows_a, rows_b, settle, load0)
    print("\n" + text)
    if args.write:
        if args.skip_a and RESULTS.exists():       # keep (a) and (b) of an earlier run
            old = RESULTS.read_text()
            start = old.find(f"## {SECTION}\n")
            if start >= 0:
                body = old[start:].split("\n## ", 1)[0].split("\n", 1)[1]
                text = body.split("### (c)")[0].rstrip() + "\n\n### (c)" + text.split("### (c)", 1)[1]
        write_section(SECTION, text)
        print(f"\nwrote the '## {SECTION}' section of {RESULTS.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
