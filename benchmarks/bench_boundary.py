"""Computed stability boundaries against the brute-force WOB x RPM map at 4000 m.

    python benchmarks/bench_boundary.py [--map MAP.h5] [--write | --no-write]

Writes the ``## Stability boundaries`` section of benchmarks/RESULTS.md (other sections kept)
and docs/figures/map_boundaries_4000m.png. (1) The in-contact orbit of the frequency-sweep preset
(4000 m) continued down in speed from 200 RPM at 15000 and 30000 lbf (``continue_orbit``): its
located special points. (2) Their two-parameter curves in (WOB, speed) (``boundary.follow``): the
grazing point (G) from 15000 lbf up to 30000 lbf and down to 5000 lbf, the Neimark-Sacker point
(NS) from 30000 lbf down. (3) The maps (default the 19 x 20 maps of bench_decide.py,
benchmarks/_build/decide/fixed.h5 and decide.h5, made here when missing, the fixed window and
the decided horizon): the edges between normal cells and the others, and
the fraction of the curves' length inside the map that lies within one cell of such an edge
(distances in cells: WOB step and speed step). (4) Each map row's own continuation from 200 RPM
down: where the in-contact orbit stops being normal (its first located G, SO, NS, PD or F), and
the map cells above that speed that are not normal: there a stable in-contact orbit coexists
with the state the zero start reached.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results_md import add_write_flags, machine, write_section

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from drillsweep import boundary as B
from drillsweep import periodic as PO
from drillsweep.errors import InputError
from drillsweep.settings import SPECIAL_KINDS
from drillsweep.simulate import simulate
from drillsweep.store import read_grid
from drillsweep.units import N_PER_LBF, RAD_S_PER_RPM

MAPS = [ROOT / "benchmarks" / "_build" / "decide" / f"{name}.h5" for name in ("fixed", "decide")]
MAP_COMMAND = ["map", "--ldp", "4000", "--axis", "wob=5000:30000:1388.88888889", "--axis",
               "rpm=10:200:10", "--classify", "--jobs", "2", "--quiet"]
#: bench_decide.py's windows: the paper's fixed one, and a decided horizon of at most 3000 s.
HORIZONS = {"fixed": ["--t-end", "1500", "--transient", "1400", "--horizon", "fixed"],
            "decide": ["--t-end", "3000", "--transient", "2900", "--horizon", "decide"]}
FIGURE = ROOT / "docs" / "figures" / "map_boundaries_4000m.png"
TOP = 200 * RAD_S_PER_RPM
ENDS = ("G", "SO", "NS", "PD", "F")


def branch_down(wob_lbf: float):
    """The orbit at 200 RPM continued down to 10 RPM (stops at the first failure)."""
    r = simulate("frequency-sweep", F_b=wob_lbf * N_PER_LBF, omega_mr=TOP, classify=True,
                 shoot=True)
    return r, PO.continue_orbit(r.periodic_orbit, r.params, r.settings, "omega_mr",
                                10 * RAD_S_PER_RPM, max_points=150)


def first_end(branch) -> tuple[int, str] | None:
    """The first located point that ends normal drilling (or where the orbit turns unstable)."""
    for k in range(1, len(branch.values)):
        if branch.special[k] in ENDS and branch.located[k]:
            return k, branch.special[k]
        if not branch.orbits[k].stable:
            return k, "unstable"
    return None


def curve(r, branch, kind: str, to_lbf: float, max_points: int):
    k = next(k for k, s in enumerate(branch.special) if s == kind and branch.located[k])
    params = r.params.replace(omega_mr=branch.values[k])
    return B.follow(kind, params, r.settings, branch.orbits[k].section_point, branch.crossings,
                    "omega_mr", "F_b", to_lbf * N_PER_LBF, max_points=max_points)


def map_edges(normal: np.ndarray) -> np.ndarray:
    """Edges between normal and other cells as segments ((x0, y0), (x1, y1)) in cell units (x:
    speed index, y: WOB index; cell (i, j) spans [j - 0.5, j + 0.5] x [i - 0.5, i + 0.5])."""
    segs = []
    n, m = normal.shape
    for i in range(n):
        for j in range(m):
            if j + 1 < m and normal[i, j] != normal[i, j + 1]:
                segs.append(((j + 0.5, i - 0.5), (j + 0.5, i + 0.5)))
            if i + 1 < n and normal[i, j] != normal[i + 1, j]:
                segs.append(((j - 0.5, i + 0.5), (j + 0.5, i + 0.5)))
    return np.array(segs, dtype=float)


def distance_to_edges(p: np.ndarray, segs: np.ndarray) -> np.ndarray:
    """Distance of each point (k, 2) to the nearest segment."""
    a, b = segs[:, 0], segs[:, 1]
    ab = b - a
    t = np.clip(np.einsum("kij,ij->ki", p[:, None, :] - a[None], ab) / np.sum(ab * ab, 1), 0, 1)
    near = a[None] + t[..., None] * ab[None]
    return np.min(np.linalg.norm(p[:, None, :] - near, axis=2), axis=1)


def to_cells(grid, omega: np.ndarray, f_b: np.ndarray) -> np.ndarray:
    w, s = grid.axes[0].values, grid.axes[1].values
    return np.c_[(omega - s[0]) / (s[1] - s[0]), (f_b - w[0]) / (w[1] - w[0])]


def along(points: np.ndarray, n: int = 2000) -> np.ndarray:
    """Points evenly spaced in arclength along a polyline (cell units)."""
    d = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))]
    s = np.linspace(0.0, d[-1], n)
    return np.c_[np.interp(s, d, points[:, 0]), np.interp(s, d, points[:, 1])]


def curve_rows(grid, normal: np.ndarray, curves) -> tuple[list[str], float]:
    """Per curve: its extent and the fraction of its length inside the map within one cell of
    an edge between normal and other cells; and that fraction over all curves."""
    segs = map_edges(normal)
    rows = ["| curve | points | WOB range [lbf] | speed range [RPM] | inside the map | within one "
            "cell of a map edge | stop |", "|---|---|---|---|---|---|---|"]
    total_in, total_near = 0.0, 0.0
    n, m = normal.shape
    for c in curves:
        lam = np.array(c.values)
        cells = along(to_cells(grid, lam[:, 0], lam[:, 1]))
        inside = ((cells[:, 0] >= -0.5) & (cells[:, 0] <= m - 0.5) & (cells[:, 1] >= -0.5)
                  & (cells[:, 1] <= n - 0.5))
        step = np.linalg.norm(np.diff(cells, axis=0), axis=1)
        near = distance_to_edges(0.5 * (cells[1:] + cells[:-1]), segs) <= 1.0
        ins = inside[1:] & inside[:-1]
        length_in, length_near = float(step[ins].sum()), float(step[ins & near].sum())
        total_in += length_in
        total_near += length_near
        frac = f"{100 * length_near / length_in:.0f} %" if length_in else "-"
        rows.append(f"| {c.kind} | {len(c.values)} | {lam[:, 1].min() / N_PER_LBF:.0f}-"
                    f"{lam[:, 1].max() / N_PER_LBF:.0f} | {lam[:, 0].min() / RAD_S_PER_RPM:.1f}-"
                    f"{lam[:, 0].max() / RAD_S_PER_RPM:.1f} | {length_in:.1f} cells | {frac} | "
                    f"{c.stop_reason} |")
    return rows, total_near / total_in


def row_ends(grid) -> list[tuple[float, str | None, float]]:
    """Each map row's own continuation from 200 RPM down: (WOB [lbf], its end's kind or why
    there is none, the end's speed [RPM] or NaN)."""
    out = []
    for w in grid.axes[0].values / N_PER_LBF:
        try:
            _, b = branch_down(float(w))
        except InputError as exc:
            out.append((w, f"no orbit to continue: {exc}", float("nan")))
            continue
        first = b.orbits[0]
        if first.bit_bounce or first.stick_slip or not first.stable:
            state = "bounces" if first.bit_bounce else "sticks" if first.stick_slip else "unstable"
            out.append((w, f"none: the orbit at 200 RPM {state}", float("nan")))
            continue
        end = first_end(b)
        if end is None:
            out.append((w, f"no end found: {b.stop_reason}", float("nan")))
            continue
        out.append((w, end[1], b.values[end[0]] / RAD_S_PER_RPM))
    return out


def ends_rows(grid, normal: np.ndarray, ends) -> tuple[list[str], int]:
    rows = ["| WOB [lbf] | in-contact orbit normal down to [RPM] (its end) | map cells not normal "
            "above it [RPM] |", "|---|---|---|"]
    rpm = grid.axes[1].values / RAD_S_PER_RPM
    coexist = 0
    for i, (w, kind, lo) in enumerate(ends):
        if not np.isfinite(lo):
            rows.append(f"| {w:.0f} | {kind} | (not counted) |")
            continue
        above = [f"{v:.0f}" for j, v in enumerate(rpm) if v > lo and not normal[i, j]]
        coexist += len(above)
        rows.append(f"| {w:.0f} | {lo:.2f} ({kind}) | {', '.join(above) or '-'} |")
    return rows, coexist


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", type=Path, nargs="+", default=MAPS,
                        help="map files (default: bench_decide.py's fixed and decided maps)")
    add_write_flags(parser, "the stability boundaries section", default=True)
    args = parser.parse_args(argv)
    for path in args.map:
        if not path.exists():
            horizon = "decide" if path.stem.startswith("decide") else "fixed"
            path.parent.mkdir(parents=True, exist_ok=True)
            subprocess.run([sys.executable, "-m", "drillsweep", *MAP_COMMAND, *HORIZONS[horizon],
                            "--out", str(path)], check=True, cwd=ROOT)
    t0 = time.process_time()
    r15, b15 = branch_down(15000)
    r30, b30 = branch_down(30000)
    t_branch = time.process_time() - t0
    t0 = time.process_time()
    curves = [curve(r15, b15, "G", 30000, 100), curve(r15, b15, "G", 5000, 300),
              curve(r30, b30, "NS", 5000, 100)]
    t_curve = time.process_time() - t0
    grids = [read_grid(p) for p in args.map]
    ends = row_ends(grids[0])
    parts = []
    for path, grid in zip(args.map, grids):
        normal = np.asarray(grid.var("regime")) == 0
        rows, frac = curve_rows(grid, normal, curves)
        erows, coexist = ends_rows(grid, normal, ends)
        parts.append(f"**Map `{path.name}`** (`{grid.attrs.get('command_line', '')}`): **{100 * frac:.0f} % "
                     "of the curves' length inside the map lies within one cell of an edge "
                     "between normal and other cells.**\n\n" + "\n".join(rows)
                     + f"\n\nEach map row's own continuation from 200 RPM down, and the cells "
                       f"above its end that are not normal on this map ({coexist}: there the zero "
                       "start reached another state while the in-contact orbit is stable):\n\n"
                     + "\n".join(erows))
    with tempfile.TemporaryDirectory() as tmp:
        files = []
        for k, c in enumerate(curves):
            files.append(Path(tmp) / f"c{k}.h5")
            _write(files[-1], c)
        from drillsweep.plot import make_figure

        fig = make_figure([args.map[-1], *files])
        fig.savefig(FIGURE, dpi=110)
    text = (f"`python benchmarks/bench_boundary.py` ({machine()}). Branches at 15000 and 30000 "
            f"lbf {t_branch:.1f} s CPU, the three curves {t_curve:.1f} s CPU.\n\n"
            + "\n\n".join(parts)
            + f"\n\n![map with boundaries](../docs/figures/{FIGURE.name}) (drawn over "
              f"`{args.map[-1].name}`)")
    print(text)
    if args.write:
        write_section("Stability boundaries", text)
    return 0


def _write(path: Path, c) -> None:
    from drillsweep.store import write_boundary

    write_boundary(path, c.arrays(), c.params, ("rad/s", "N"), {"kind": "boundary"},
                   {"special": c.kind, "special_name": SPECIAL_KINDS[c.kind],
                    "param_1": c.params[0], "param_2": c.params[1], "crossings": c.crossings,
                    "stop_reason": c.stop_reason, "params_json": json.dumps({})})


if __name__ == "__main__":
    raise SystemExit(main())
