"""The ``escape`` command: is a chaotic state an attractor or a chaotic transient?

N members placed on one state of one parameter set (``--state``, or ``--from-time T`` of a run
from the zero start or ``--ic``; member k has x shifted by k ``--spread``) run in pieces until a
piece satisfies ``--leave`` or the span reaches ``--t-max`` (drillsweep.escape). The file is a
1-D grid over the member index (group ``escape``) and runs, resumes, shards, merges and goes to
dask like the grids; once every member is done the survival curve, the escape rate with its 95 %
interval and the lifetime are stored (group ``survival``) and printed.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace

from .errors import InputError
from .jobs import Job, execute_sweep, file_attributes, resolve_out, run_job
from .options import (
    EXIT_OK, add_model_options, add_point_options, given_fields, int_at_least,
    integration_changes, model_changes, positive_float, refuse_options, state_tuple,
)

members_count = int_at_least("--members", 1)


def add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "escape", help="escape ensemble: attractor or chaotic transient, escape rate, lifetime",
        description="Place N members on one state (member k has x shifted by k * SPREAD), run "
                    "each in pieces until a piece satisfies the exit rule (--leave) or the span "
                    "reaches --t-max, and give the survival curve, the escape rate kappa with "
                    "its 95 %% interval (censored exponential), the mean lifetime 1/kappa and "
                    "the verdict: chaotic attractor or chaotic transient (docs/MODEL.md).")
    add_model_options(p, "length-sweep")
    p.add_argument("--ldp", type=positive_float, default=None, metavar="L",
                   help="drill-pipe length [m] (or --set l_dp=L)")
    start = p.add_mutually_exclusive_group(required=True)
    start.add_argument("--state", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                       help="the state the members are placed on (SI)")
    start.add_argument("--from-time", type=positive_float, default=None, metavar="T",
                       help="the state at time T [s] of a run from the zero start (or --ic), "
                            "with its rotary-table angle")
    p.add_argument("--ic", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                   help="with --from-time: the start of that run (default zeros)")
    p.add_argument("--phi-mr0", type=float, default=None, metavar="RAD",
                   help="with --state: the rotary-table angle there [rad] (default 0)")
    p.add_argument("--members", type=members_count, default=64, metavar="N",
                   help="ensemble members (64)")
    p.add_argument("--spread", type=float, default=1e-6, metavar="M",
                   help="member k starts with x shifted by k * M [m] (1e-6)")
    p.add_argument("--leave", required=True, metavar="RULE",
                   help="exit rule on a piece: OBSERVABLE>VALUE or OBSERVABLE<VALUE with a unit, "
                        "e.g. x_max>12mm (observables: x_max, x_min [m, mm], phidot_max, "
                        "phidot_min [rad/s], stick_fraction, contact_loss_fraction)")
    p.add_argument("--piece", type=float, default=100.0, metavar="S",
                   help="length of a piece [s]; the rule is tested on each (100)")
    p.add_argument("--t-max", type=float, default=8000.0, metavar="S",
                   help="maximum span of a member [s]; later members are censored (8000)")
    p.add_argument("--t-start-stats", type=float, default=0.0, metavar="S",
                   help="count escapes and observed time from here [s] (0: the start)")
    add_point_options(p)        # (its --t-end / --transient are refused: _REFUSED)
    p.set_defaults(func=run_job, job=escape_job)


#: Integration options that do not apply: the pieces replace the span and the window.
_REFUSED = {"t_end": "--t-end (the span is --t-max, in pieces of --piece)",
            "transient": "--transient (every piece is observed whole)",
            "settle": "--settle (a piece must run its whole length)",
            "shoot": "--shoot (no periodic orbit is sought)"}


def resolve_escape(args: argparse.Namespace):
    """The EscapeSpec of an ``escape`` command line, its state a placeholder when it comes from
    --from-time (every number is checked before anything is simulated)."""
    from .escape import build_escape, parse_leave
    from .simulate import resolve
    from .units import parse_number

    refuse_options(args, "escape", _REFUSED,
                   "every member in pieces of --piece up to --t-max")
    if args.ic is not None and args.from_time is None:
        raise InputError("--ic is the start of the --from-time run; with --state give the state")
    if args.phi_mr0 is not None and args.from_time is not None:
        raise InputError("--phi-mr0 goes with --state; --from-time takes the run's own angle")
    leave = parse_leave(args.leave)
    given_fields(args)          # l_dp by --ldp and by --set l_dp: refused, one line
    changes = model_changes(args)
    if args.ldp is not None:
        changes["l_dp"] = args.ldp
    base, settings = resolve(args.scenario, **changes)
    changes = integration_changes(args)
    changes.pop("classify", None)
    if args.max_peaks is not None:
        changes["max_peaks"] = args.max_peaks
    settings = settings.replace(**changes)
    phi = args.phi_mr0 if args.phi_mr0 is not None else 0.0
    parse_number(str(phi), "--phi-mr0")
    origin = ({"state": "given (--state)", "phi_mr0": phi} if args.state is not None else
              {"from_time": args.from_time, "ic": list(args.ic or (0.0,) * 4)})
    return build_escape(base, settings, state=args.state or args.ic or (0.0,) * 4, phi_mr0=phi,
                        members=args.members, spread=args.spread, leave=leave, piece=args.piece,
                        t_max=args.t_max, origin=origin, t_start_stats=args.t_start_stats,
                        scenario=args.scenario)


def default_out(spec) -> str:
    from .units import lbf

    return (f"escape_ldp{spec.base.l_dp:g}_wob{lbf(spec.base.F_b):.0f}lbf_n{spec.members}_"
            f"tmax{spec.run.t_max:g}.h5")


def escape_job(args: argparse.Namespace) -> Job:
    spec = resolve_escape(args)
    out = resolve_out(args, default_out(spec))
    if args.from_time is not None and not getattr(args, "dry_run", False):
        from .escape import state_at

        state, phi = state_at(spec.base, spec.settings, args.from_time, args.ic or (0.0,) * 4)
        spec = replace(spec, state=state, phi_mr0=phi)
    describe = (f"escape: {spec.members} members, pieces of {spec.run.piece:g} s up to "
                f"{spec.run.t_max:g} s, leaving when {spec.run.leave.describe()}")
    return Job("escape", out, describe, spec.members, spec.run.t_max,
               lambda a: _execute(spec, out, a), spec)


def _execute(spec, out: str, args: argparse.Namespace) -> int:
    from .escape import analyse

    code = execute_sweep(spec, out, args, lambda: create_escape_file(spec, out, args),
                         lambda writer: analyse(writer.f))
    if code == EXIT_OK and args.shard_share is None:
        _report(out)
    return code


def layout(spec):
    """The GroupLayout of an escape ensemble: the member index (1..N) as its one dimension,
    the per-member escape variables beside the point record of the last piece."""
    import json

    import numpy as np

    from .store import Coord, GroupLayout
    from .store.variables import ESCAPE_VARIABLES

    dims = (Coord("member", np.arange(1, spec.members + 1, dtype=np.int64), "1",
                  "ensemble member k (x shifted by k * spread)"),)
    attrs = {"grid": "escape",
             "axes_json": json.dumps([{"name": "member", "dimension": "member", "unit": "1"}]),
             "initial_conditions": "member k starts from the initial_state attribute with x "
                                   "shifted by k * spread, the table at phi_mr0",
             "leave": spec.run.leave.describe(), "piece": spec.run.piece,
             "t_max": spec.run.t_max}
    return GroupLayout(spec.group, dims, attrs, (), ESCAPE_VARIABLES)


def create_escape_file(spec, out: str, args: argparse.Namespace):
    from .escape import piece_ends
    from .store import SweepFile
    from .store.escape import create_survival

    root = file_attributes(spec, "escape", "drillsweep escape", args.shard_share)
    root.update({"analysed": 0, "t_end": spec.run.t_max, "piece": spec.run.piece,
                 "members": spec.members, "spread": spec.spread, "phi_mr0": spec.phi_mr0,
                 "leave": spec.run.leave.describe(), "t_start_stats": spec.t_start_stats})
    ends = piece_ends(spec.run.piece, spec.run.t_max)
    return SweepFile.create(out, [layout(spec)], root, spec.settings,
                            lambda f: create_survival(f, ends))


def _report(path: str) -> None:
    """The statistics line, as ``info`` prints it."""
    import h5py

    from .escape import escape_line
    from .store.escape import summary

    with h5py.File(path, "r") as f:
        print(escape_line(summary(f)), file=sys.stderr)
