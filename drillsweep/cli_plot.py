"""The ``plot`` subcommand: draw the paper's figures from drillsweep HDF5 files.

    python -m drillsweep plot FILE.h5 [FILE.h5 ...] [--figure KIND] [--group G ...]
                              [--xlim A:B] [--all-peaks] [--overlay] [--rpm-axis]
                              [--quantity regime|severity|attractor_class]
                              --out FIG.png|.pdf|.svg [--dpi N] [--overwrite]

Without ``--figure`` the file's ``kind`` decides: trajectory -> scenario (Figs 2-8), length sweep
-> length (Figs 9, 12-14), frequency sweep -> frequency (Fig 15), attractors file or two
trajectory files -> attractors (Fig 11). ``enlargement`` (Fig 10) needs ``--xlim``. ``orbit``
draws the section points of a sweep made with ``--classify`` (an orbit diagram), coloured by
attractor class. The grid files of ``map``, ``basins`` and ``fractions`` are drawn as the figure
of the same name: the regime map (``--quantity severity`` or ``attractor_class`` colours it by
those instead), the basins of attraction, the stacked attractor fractions.
``branch`` draws a branch file of ``continue`` (stable solid, unstable dashed, F / PD / NS marked),
over the highest x peaks of a sweep file given beside it.
matplotlib is imported only when the command runs.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from .errors import InputError

#: Output formats the figure can be written in (by extension).
FORMATS = ("png", "pdf", "svg")
FIGURES = ("scenario", "length", "enlargement", "frequency", "attractors",
           "orbit", "map", "basins", "fractions", "branch", "escape", "edge")  # = plot.FIGURES
MAP_QUANTITIES = ("regime", "severity", "attractor_class")  # = plot.MAP_QUANTITIES


def parse_range(text: str) -> tuple[float, float]:
    """``"A:B"`` -> (A, B) with A < B, both finite; else an InputError."""
    a, sep, b = str(text).partition(":")
    if not sep:
        raise InputError(f"expected A:B (two numbers separated by ':'), got {text!r}")
    try:
        lo, hi = float(a), float(b)
    except ValueError:
        raise InputError(f"expected A:B (two numbers separated by ':'), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"the bounds must be finite, got {text!r}")
    if not lo < hi:
        raise InputError(f"expected A < B, got {text!r}")
    return lo, hi


def _range_arg(text: str) -> tuple[float, float]:
    try:
        return parse_range(text)
    except InputError as exc:  # argparse shows an ArgumentTypeError's own message
        raise argparse.ArgumentTypeError(str(exc)) from None


def _dpi_arg(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"malformed number {text!r}") from None
    if not (math.isfinite(value) and 10 <= value <= 2400):
        raise argparse.ArgumentTypeError(f"--dpi must be between 10 and 2400, got {text!r}")
    return value


def check_output(out: str, overwrite: bool) -> str:
    """The format of ``out`` (from its extension), after checking it may be written."""
    ext = Path(out).suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise InputError(f"--out {out}: unsupported extension {Path(out).suffix or '(none)'!r}; "
                         f"use {', '.join('.' + f for f in FORMATS)}")
    if Path(out).exists() and not overwrite:
        raise InputError(f"{out} already exists; pass --overwrite to replace it")
    parent = Path(out).resolve().parent
    if not parent.is_dir():
        raise InputError(f"cannot write {out}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise InputError(f"cannot write {out}: directory {parent} is not writable")
    return ext


def cmd_plot(args: argparse.Namespace) -> int:
    fmt = check_output(args.out, args.overwrite)
    for path in args.files:
        if not Path(path).exists():
            raise InputError(f"cannot read {path}: no such file")
    import matplotlib

    matplotlib.use("Agg")
    from .plot import make_figure

    fig = make_figure(args.files, args.figure, groups=args.group, xlim=args.xlim,
                      all_peaks=args.all_peaks, overlay=args.overlay, rpm_axis=args.rpm_axis,
                      quantity=args.quantity)
    tmp = Path(f"{args.out}.tmp")
    try:
        fig.savefig(tmp, format=fmt, dpi=args.dpi)
        os.replace(tmp, args.out)
    finally:
        tmp.unlink(missing_ok=True)
    print(f"drillsweep plot: wrote {args.out}")
    return 0


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the ``plot`` subcommand on the CLI's subparsers."""
    p = sub.add_parser(
        "plot", help="draw the paper's figures (Figs 2-15) from drillsweep files",
        description="Draw a figure from a trajectory, sweep or attractors file. Without "
                    "--figure the file's kind decides: trajectory -> scenario (Figs 2-8), "
                    "length sweep -> length (Figs 9, 12-14), frequency sweep -> frequency "
                    "(Fig 15), attractors file or several trajectory files -> attractors "
                    "(Fig 11); enlargement (Fig 10) needs --xlim; orbit (an orbit diagram "
                    "of the section points, coloured by attractor class) needs a sweep made "
                    "with --classify. Grid files are drawn as the figure of their command: "
                    "map (regime map in the WOB-RPM plane with severity contours), basins "
                    "(basins of attraction), fractions (stacked attractor fractions); an escape "
                    "file as escape (its survival curve and escape-rate fit); an edge file as edge (bracket "
                    "widths, the edge trajectory's passages, returns per lag, its exponent).")
    p.add_argument("files", nargs="+", metavar="FILE.h5", help="drillsweep HDF5 file(s)")
    p.add_argument("--figure", choices=FIGURES, default=None,
                   help="figure kind (default: the natural one for the file)")
    p.add_argument("--group", action="extend", nargs="+", default=None, metavar="G",
                   help="sweep lines or runs to draw: group names, or a WOB prefix such as "
                        "wob10000lbf (default: the first WOB of a length sweep, every line of a "
                        "frequency sweep, every run of an attractors file)")
    p.add_argument("--xlim", type=_range_arg, default=None, metavar="A:B",
                   help="horizontal range: l_dp [m] or omega_mr [rad/s] for sweeps, time [s] for "
                        "the scenario time histories; required by --figure enlargement")
    p.add_argument("--all-peaks", action="store_true",
                   help="sweeps: every stored peak per point as dots, not only the highest")
    p.add_argument("--overlay", action="store_true",
                   help="attractors: overlay the runs in one row instead of one row per run")
    p.add_argument("--rpm-axis", action="store_true",
                   help="frequency, orbit of a frequency sweep: add a secondary RPM axis on "
                        "top")
    p.add_argument("--quantity", choices=MAP_QUANTITIES, default=None,
                   help="map: colour the cells by regime (default), severity or attractor_class")
    p.add_argument("--out", required=True, metavar="FIG.png|.pdf|.svg",
                   help="output image; the format follows the extension")
    p.add_argument("--dpi", type=_dpi_arg, default=150.0, help="resolution of .png output (150)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=cmd_plot)
