"""The ``edge`` command: the edge state between two coexisting attractors, along a parameter.

At every value of one parameter axis (``--ldp START:STOP:STEP`` or ``--axis NAME=RANGE``),
attractor A is the stable periodic orbit shot from ``--orbit`` (checked at every value before
anything runs) and B is the attractor that the start ``--ic`` (default zeros) reaches, recognised
by its pieces sticking (or ``--b-when RULE``). The edge between their basins is tracked
(drillsweep.edge: bisection on the segment from A to the start, repeated every ``--dt`` seconds
along the bracketing pair), and the edge trajectory is read: its exponent, its motion, its return
distances and a periodic edge state shot from its closest returns. The file is a 1-D grid over
the axis (group ``edge``): it runs, resumes, shards, merges and goes to dask like the grids, each
value a pure function of the spec.
"""

from __future__ import annotations

import argparse
import sys

from .jobs import Job, execute_sweep, file_attributes, resolve_out, run_job
from .options import (
    EXIT_OK, add_model_options, add_point_options, int_at_least, integration_changes,
    model_changes, positive_float, refuse_given_twice, refuse_options, state_tuple,
)

rounds_count = int_at_least("--rounds", 1)
#: [s] simulated per round of tracking, for estimates: its labels run many pieces (measured at
#: 400-580 m, 5000 lbf, rtol 1e-8, dt 10 s: 3400-4300 s per round; sweeps/edge_ldp.toml).
SIM_PER_ROUND = 4500.0
period_count = int_at_least("--period", 1)
pieces_count = int_at_least("--b-pieces", 1)


def add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "edge", help="edge state between two coexisting attractors, along a parameter",
        description="At every value of one parameter, track the edge between the basins of A "
                    "(the stable periodic orbit shot from --orbit) and B (the attractor the "
                    "start --ic reaches, whose pieces stick, or satisfy --b-when) by bisection "
                    "and edge tracking, and read the edge trajectory: the rate at which the "
                    "bracketing pair separates, its motion, its return distances per lag and a "
                    "periodic edge state (a saddle) shot from its closest returns "
                    "(docs/MODEL.md, 'The edge between two attractors').")
    add_model_options(p, "length-sweep", speed=True)
    along = p.add_mutually_exclusive_group(required=True)
    along.add_argument("--ldp", dest="ldp_range", default=None, metavar="START:STOP:STEP",
                       help="drill-pipe lengths [m] (or one length)")
    along.add_argument("--axis", dest="axis", default=None, metavar="NAME=RANGE",
                       help="any parameter axis, as map takes it (e.g. rpm=48:52:1)")
    p.add_argument("--orbit", type=state_tuple, required=True, metavar="X,XDOT,THETA,PHIDOT",
                   help="a section point on or near A (SI), e.g. simulate --shoot's")
    p.add_argument("--period", type=period_count, default=1, metavar="P",
                   help="A's period in lobe passages (1)")
    p.add_argument("--ic", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                   help="the start on B's side (default zeros)")
    p.add_argument("--rounds", type=rounds_count, default=40, metavar="N",
                   help="rounds of bisection and advance (40)")
    p.add_argument("--dt", type=positive_float, default=10.0, metavar="S",
                   help="[s] advance per round, also the labelling pieces (10)")
    p.add_argument("--width", type=positive_float, default=1e-5, metavar="D",
                   help="bisection width, scaled (1e-5; well above the label noise)")
    p.add_argument("--d-a", type=positive_float, default=1e-3, metavar="D",
                   help="a start is on A once a passage is this close to A's points (1e-3)")
    p.add_argument("--t-b", type=float, default=200.0, metavar="S",
                   help="[s] pieces count for B from here on (200)")
    p.add_argument("--b-pieces", type=pieces_count, default=3, metavar="N",
                   help="consecutive pieces like B that label a start B (3)")
    p.add_argument("--b-when", default=None, metavar="RULE",
                   help="what makes a piece look like B, as escape's --leave (e.g. "
                        "x_max>12mm); default: the piece sticks")
    p.add_argument("--t-label", type=positive_float, default=2000.0, metavar="S",
                   help="[s] longest labelling run (2000)")
    add_point_options(p)
    p.set_defaults(func=run_job, job=edge_job)


#: Integration options that do not apply: the rounds replace the span.
_REFUSED = {"t_end": "--t-end (the runs are pieces of --dt)",
            "transient": "--transient (every piece is observed whole)",
            "settle": "--settle (a piece must run its whole length)",
            "shoot": "--shoot (A is shot from --orbit, the saddle from the edge trajectory)"}


def resolve_edge(args: argparse.Namespace):
    """The EdgeSpec of an ``edge`` command line (A shot at every value before anything runs)."""
    from .edge import build_edge
    from .escape import parse_leave
    from .grid import parse_axis
    from .simulate import resolve

    refuse_options(args, "edge", _REFUSED, "pieces of --dt")
    text = f"l_dp={args.ldp_range}" if args.ldp_range else args.axis
    axis = parse_axis(text, "param")
    refuse_given_twice(args, {axis.target: "--ldp " + args.ldp_range if args.ldp_range
                              else "--axis " + args.axis})
    b_when = parse_leave(args.b_when) if args.b_when is not None else None
    base, settings = resolve(args.scenario, **model_changes(args))
    changes = integration_changes(args)
    changes.pop("classify", None)
    settings = settings.replace(**changes)
    return build_edge(base, settings, axis, seed=args.orbit, period=args.period,
                      initial_state=args.ic or (0.0,) * 4, rounds=args.rounds, dt=args.dt,
                      width=args.width, d_a=args.d_a, t_b=args.t_b, b_pieces=args.b_pieces,
                      t_label=args.t_label, b_when=b_when, scenario=args.scenario)


def default_out(spec) -> str:
    from .units import lbf

    ax = spec.axis
    v = ax.shown if ax.shown_name else ax.values
    return (f"edge_{ax.name}{v[0]:g}-{v[-1]:g}_wob{lbf(spec.base.F_b):.0f}lbf_"
            f"r{spec.run.rounds}.h5")


def edge_job(args: argparse.Namespace) -> Job:
    spec = resolve_edge(args)
    out = resolve_out(args, default_out(spec))
    describe = (f"edge: {spec.n_points} value(s) of {spec.axis.name}, {spec.run.rounds} rounds "
                f"of {spec.run.dt:g} s, bisection to {spec.run.width:g}")
    span = spec.run.rounds * SIM_PER_ROUND           # for run --dry-run's estimate
    return Job("edge", out, describe, spec.n_points, span,
               lambda a: _execute(spec, out, a), spec)


def _execute(spec, out: str, args: argparse.Namespace) -> int:
    code = execute_sweep(spec, out, args, lambda: create_edge_file(spec, out, args))
    if code == EXIT_OK and args.shard_share is None:
        _report(out)
    return code


def layout(spec):
    """The GroupLayout of an edge file: the axis as its one dimension, the edge variables with
    their own extra dimensions (rounds, passages, lags)."""
    import json

    import numpy as np

    from .edge import LAGS
    from .store import Coord, GroupLayout
    from .store.variables import EDGE_VARIABLES, edge_dims

    ax = spec.axis
    dims = (Coord(ax.target, np.asarray(ax.values), ax.unit, ax.long_name),)
    aux = ((Coord(ax.shown_name, ax.shown, ax.shown_unit, f"{ax.long_name} in {ax.shown_unit}"),)
           if ax.shown_name else ())
    attrs = {"grid": "edge",
             "axes_json": json.dumps([{"name": ax.name, "dimension": ax.target,
                                       "unit": ax.unit}]),
             "initial_conditions": "A: the orbit shot from the orbit_seed attribute; B's side: "
                                   "the initial_state attribute, table at 0",
             "rounds": spec.run.rounds, "dt": spec.run.dt, "width": spec.run.width}
    return GroupLayout(spec.group, dims, attrs, aux, EDGE_VARIABLES,
                       edge_dims(spec.run.rounds, spec.run.sections, LAGS))


def create_edge_file(spec, out: str, args: argparse.Namespace):
    from .store import SweepFile

    root = file_attributes(spec, "edge", "drillsweep edge", args.shard_share)
    run = spec.run
    root.update({"t_end": run.dt, "rounds": run.rounds, "dt": run.dt, "width": run.width,
                 "orbit_seed": list(run.seed), "orbit_period": run.period, "d_a": run.d_a,
                 "t_b": run.t_b, "b_pieces": run.b_pieces, "t_label": run.t_label,
                 "b_when": run.b_when.describe() if run.b_when is not None else "the piece sticks"})
    return SweepFile.create(out, [layout(spec)], root, spec.settings)


def _report(path: str) -> None:
    """The per-value lines, as ``info`` prints them."""
    from .store.edge import edge_lines, read_edge

    for line in edge_lines(read_edge(path)):
        print(line, file=sys.stderr)
