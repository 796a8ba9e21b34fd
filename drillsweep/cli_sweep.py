"""The sweep commands: ``length``, ``frequency`` (Figs 9-15), ``attractors`` (Fig 11), and the
file commands ``merge`` (shards) and ``info``."""

from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path

from .errors import InputError
from .jobs import Job, check_out, execute_sweep, resolve_out, run_job, settings_for
from .options import (
    EXIT_FAILED_POINTS, EXIT_OK, add_integration_options, add_model_options, add_point_options,
    emit_json, model_changes, refuse_given_twice, state_tuple,
)


def _add_sweep_common(p: argparse.ArgumentParser, scenario: str, speed: bool) -> None:
    add_model_options(p, scenario, wob=False, speed=speed)
    p.add_argument("--wob", dest="wobs", action="append", default=None, metavar="FORCE",
                   help="weight on bit, repeatable: bare number in lbf, or suffix lbf, kN, N "
                        "(default: the preset's)")
    p.add_argument("--ic-state", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                   help="initial state of restarted points and of each line's first point "
                        "(default zeros)")
    add_point_options(p)


def add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "length", help="drill-pipe length sweep (Section 4.1, Figs 9-14)",
        description="Sweep the drill-pipe length l_dp at fixed WOB and rotary speed, from the "
                    "length-sweep preset (Tables 3 and 7, n_b = 3), restarted and/or followed.")
    _add_sweep_common(p, "length-sweep", speed=True)
    p.add_argument("--ldp", default="100:10000:20", metavar="START:STOP:STEP",
                   help="l_dp range [m], STOP included when on the grid (100:10000:20)")
    p.add_argument("--ic", choices=("restarted", "followed", "both"), default="both",
                   help="initial conditions: restarted (same start at every point), followed "
                        "(previous point's final state) or both (default)")
    p.set_defaults(func=run_job, job=partial(sweep_job, sweep="length"))

    p = sub.add_parser(
        "frequency", help="rotary-speed sweep up and down (Section 4.2, Fig 15)",
        description="Sweep the rotary speed quasi-statically up and/or down at fixed WOB and l_dp, "
                    "from the frequency-sweep preset (Tables 3 and 8, n_b = 3, l_dp = 4000 m). "
                    "With --direction both, the down sweep starts from the up sweep's last point.")
    _add_sweep_common(p, "frequency-sweep", speed=False)
    speed = p.add_mutually_exclusive_group()
    speed.add_argument("--rpm", dest="rpm_range", default=None, metavar="START:STOP:STEP",
                       help="speed range [RPM] (10:200:1)")
    speed.add_argument("--omega", dest="omega_range", default=None, metavar="START:STOP:STEP",
                       help="speed range [rad/s]")
    p.add_argument("--direction", choices=("up", "down", "both"), default="both",
                   help="increasing, decreasing or both (default)")
    p.add_argument("--ldp", type=float, default=None, metavar="L",
                   help="drill-pipe length [m] (preset: 4000)")
    p.add_argument("--ic", choices=("followed",), default="followed", help=argparse.SUPPRESS)
    p.set_defaults(func=run_job, job=partial(sweep_job, sweep="frequency"))

    p = sub.add_parser(
        "attractors", help="one point from several initial states (Fig 11)",
        description="Simulate one parameter set from several initial states and save the "
                    "trajectories in one file (one group per initial state), to show coexisting "
                    "attractors.")
    add_model_options(p, "length-sweep")
    add_integration_options(p)
    p.add_argument("--ic", dest="ics", action="append", type=state_tuple, default=None,
                   metavar="X,XDOT,PHI,PHIDOT", help="an initial state, repeatable (two or more)")
    p.add_argument("--sample-dt", type=float, default=1e-3, metavar="S",
                   help="sampling interval [s] (1e-3)")
    p.add_argument("--sample-from", type=float, default=None, metavar="S",
                   help="first sample time [s] (default: the transient)")
    p.add_argument("--out", required=True, metavar="FILE.h5", help="results file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--quiet", action="store_true", help=argparse.SUPPRESS)
    p.set_defaults(func=run_job, job=attractors_job)

    p = sub.add_parser("merge", help="combine the shard files of one sweep",
                       description="Merge SHARD.h5 files written with --shard I/N into one file "
                                   "whose data equal an unsharded run's. Refuses shards of "
                                   "different specs and missing, overlapping or unfinished shards.")
    p.add_argument("shards", nargs="+", metavar="SHARD.h5")
    p.add_argument("--out", required=True, metavar="ALL.h5", help="merged results file")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.set_defaults(func=cmd_merge)

    p = sub.add_parser("info", help="summarise a results file",
                       description="Summarise a drillsweep results file: sweeps, sizes, flags, "
                                   "done and failed points.")
    p.add_argument("file", metavar="FILE.h5")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=cmd_info)


# --- resolving a command into a job -------------------------------------------------------------

def _wobs(args: argparse.Namespace, default_N: float) -> list[float]:
    from .units import parse_force

    if not args.wobs:
        return [default_N]
    wobs = [parse_force(w) for w in args.wobs]
    for text, w in zip(args.wobs, wobs):
        if w <= 0:
            raise InputError(f"--wob must be positive, got {text!r}")
    return wobs


def resolve_sweep(args: argparse.Namespace, sweep: str):
    """The SweepSpec of a ``length`` or ``frequency`` command line."""
    import numpy as np

    from .simulate import resolve
    from .sweep import build_spec, omega_values, parse_range
    swept = {"l_dp": f"--ldp {args.ldp}"} if sweep == "length" else {
        "omega_mr": f"--omega {args.omega_range}" if args.omega_range else
        f"--rpm {args.rpm_range or '10:200:1'}"}
    if args.wobs:
        swept["F_b"] = f"--wob {args.wobs[0]}"
    refuse_given_twice(args, swept)
    changes = model_changes(args)
    if sweep == "length":
        values = parse_range(args.ldp, "--ldp")
    else:
        values = omega_values(args.rpm_range, args.omega_range)
        if args.ldp is not None:
            changes["l_dp"] = args.ldp
    if np.any(values <= 0):
        raise InputError(f"the {'--ldp' if sweep == 'length' else '--rpm/--omega'} range must be "
                         f"positive, got values from {values.min():g}")
    if args.wobs:                # validate the base parameters at the user's WOB, not the preset's
        changes["F_b"] = _wobs(args, 0.0)[0]
    base, settings = resolve(args.scenario, **changes)
    settings = settings_for(args, settings)
    return build_spec(sweep, base, settings, _wobs(args, base.F_b), values, ic=args.ic,
                      direction=getattr(args, "direction", "both"),
                      initial_state=args.ic_state or (0.0, 0.0, 0.0, 0.0), scenario=args.scenario)


def default_out(args: argparse.Namespace, spec) -> str:
    from .sweep import _wob_label

    wobs = "-".join(_wob_label(w)[3:] for w in sorted({ln.wob_N for ln in spec.lines}))
    if spec.sweep == "length":
        rng = args.ldp.replace(":", "-")
        return f"length_wob{wobs}_ldp{rng}_{args.ic}.h5"
    rng = (args.rpm_range or (f"omega{args.omega_range}" if args.omega_range else "10:200:1"))
    rng = rng.replace(":", "-")
    return f"frequency_wob{wobs}_rpm{rng}_{args.direction}.h5"


def sweep_job(args: argparse.Namespace, sweep: str) -> Job:
    spec = resolve_sweep(args, sweep)
    out = resolve_out(args, default_out(args, spec))
    lines = ", ".join(f"{ln.name} ({len(ln.values)})" for ln in spec.lines)
    return Job(sweep, out, f"{sweep} sweep: {lines}", spec.n_points, spec.settings.t_end,
               lambda a: execute_sweep(spec, out, a, lambda: create_sweep_file(spec, out, a)), spec)


def sweep_attributes(spec, shard: tuple[int, int] | None = None
                     ) -> tuple[dict[str, object], dict[str, dict]]:
    from .jobs import file_attributes
    from .units import lbf

    root = file_attributes(spec, spec.sweep, f"drillsweep {spec.sweep} sweep", shard)
    groups: dict[str, dict] = {}
    for ln in spec.lines:
        a: dict[str, object] = {
            "sweep": spec.sweep, "wob_N": ln.wob_N, "wob_lbf": lbf(ln.wob_N), "ic": ln.ic,
            "direction": ln.direction, "coordinate": spec.coordinate,
        }
        if spec.sweep == "length":
            a["omega_mr"] = spec.base.omega_mr
        else:
            a["l_dp"] = spec.base.l_dp
        if ln.ic == "followed":
            a["initial_conditions"] = (
                "point k starts from the final state of point k-1; the first point starts from "
                + (f"the final state of the last point of {ln.start_after}" if ln.start_after
                   else "the initial_state attribute of the file"))
        else:
            a["initial_conditions"] = "every point starts from the initial_state attribute"
        groups[ln.name] = a
    return root, groups


def create_sweep_file(spec, out: str, args: argparse.Namespace):
    """The empty results file of a length or frequency sweep."""
    import numpy as np

    from .store import Coord, GroupLayout, SweepFile
    from .units import RAD_S_PER_RPM

    root, groups = sweep_attributes(spec, args.shard_share)
    layouts = []
    for ln in spec.lines:
        values = np.asarray(ln.values)
        if spec.coordinate == "l_dp":
            dims, aux = (Coord("l_dp", values, "m", "drill-pipe length"),), ()
        else:
            dims = (Coord("omega_mr", values, "rad/s", "rotary-table speed"),)
            aux = (Coord("rpm", values / RAD_S_PER_RPM, "rpm",
                         "rotary-table speed in revolutions per minute"),)
        layouts.append(GroupLayout(ln.name, dims, groups[ln.name], aux))
    return SweepFile.create(out, layouts, root, spec.settings)


# --- attractors (Fig 11) ------------------------------------------------------------------------

def attractors_job(args: argparse.Namespace) -> Job:
    from .simulate import resolve

    if not args.ics or len(args.ics) < 2:
        raise InputError("attractors needs at least two --ic X,XDOT,PHI,PHIDOT")
    params, settings = resolve(args.scenario, **model_changes(args))
    args.t_end_default, args.transient_default = settings.t_end, settings.transient
    settings = settings_for(args, settings)
    if settings.horizon == "decide":
        raise InputError("attractors samples each run over one fixed span; give --horizon fixed")
    sample_from = settings.transient if args.sample_from is None else args.sample_from
    if not 0 <= sample_from < settings.t_end:
        raise InputError(f"--sample-from {sample_from:g} s must lie in [0, t_end)")
    if not args.sample_dt > 0:
        raise InputError(f"--sample-dt must be positive, got {args.sample_dt!r}")
    check_out(args.out, args, resumable=False)

    def execute(a: argparse.Namespace) -> int:
        from .simulate import simulate
        from .store import write_attractors

        results = [simulate(params, settings=settings, initial_state=ic, sample_dt=args.sample_dt,
                            sample_from=sample_from) for ic in args.ics]
        spec = {"kind": "attractors", "scenario": args.scenario, "params": params.to_dict(),
                "settings": settings.to_dict(), "initial_states": [list(ic) for ic in args.ics],
                "sample_dt": args.sample_dt, "sample_from": sample_from}
        write_attractors(args.out, results, args.scenario, spec, overwrite=True)
        for ic, r in zip(args.ics, results):
            motion = f"; {r.attractor.describe()}" if r.settings.classify else ""
            print(f"ic {ic}: stick-slip {r.stick_slip}, bit-bounce {r.bit_bounce}, "
                  f"x_max {1e3 * r.x_max:.4g} mm, phidot_max {r.phidot_max:.4g} rad/s{motion}",
                  file=sys.stderr)
        print(f"wrote {args.out}", file=sys.stderr)
        return EXIT_OK if all(r.ok for r in results) else EXIT_FAILED_POINTS

    return Job("attractors", args.out, f"attractors: {len(args.ics)} runs", len(args.ics),
               settings.t_end, execute)


def cmd_merge(args: argparse.Namespace) -> int:
    from .store import merge_shards

    summary = merge_shards(args.shards, args.out, overwrite=args.overwrite,
                           finish=_catalogue_if_grid)
    print(f"wrote {args.out}: {summary['points']} points from {summary['shards']} shards",
          file=sys.stderr)
    return EXIT_OK


def _catalogue_if_grid(f) -> None:
    """A merged basins or fractions file gets its catalogue (drillsweep.catalogue)."""
    if str(f.attrs.get("sweep", "")) in ("basins", "fractions"):
        from .catalogue import analyse

        analyse(f)
    elif str(f.attrs.get("sweep", "")) == "escape":       # its survival curve and escape rate
        from .escape import analyse as escape_analyse

        escape_analyse(f)


def cmd_info(args: argparse.Namespace) -> int:
    from .store import summarize
    from .store.summary import entropy_line

    if not Path(args.file).exists():
        raise InputError(f"{args.file} does not exist")
    s = summarize(args.file)
    if args.json:
        emit_json(s)
        return EXIT_OK
    print(f"{s['path']}: drillsweep {s['kind']}"
          + (f" ({s['sweep']})" if "sweep" in s else "")
          + (f", scenario {s['scenario']}" if "scenario" in s else ""))
    for key in ("materials", "t_end", "transient", "rtol", "atol", "created_utc",
                "drillsweep_version", "git_commit", "command_line"):
        if key in s:
            print(f"  {key}: {s[key]}")
    for g in s.get("groups", []):
        if "axes" in g:
            extent = " x ".join(f"{a['dimension']} {a['first']:g} .. {a['last']:g}"
                                for a in g["axes"])
            size = f"{' x '.join(str(n) for n in g['shape'])} points of {extent}"
        else:
            size = f"{g['points']} points of {g['coordinate']} {g['first']:g} .. {g['last']:g}"
        print(f"  {g['group']}: {size}, done {g['done']}, failed {g['failed']}, "
              f"stick-slip {g['stick_slip']}, bit-bounce {g['bit_bounce']}")
        if "classes" in g:
            print("    classes: " + ", ".join(f"{k} {v}" for k, v in g["classes"].items() if v))
        if "decisions" in g:
            med = g["decided_at_median"]
            print(f"    decided (--horizon decide): {g['decided']} of {g['done']}"
                  + (f", median at {med:.4g} s" if med is not None else "") + "; "
                  + ", ".join(f"{k} {v}" for k, v in g["decisions"].items() if v))
        if "exact_orbits" in g:
            print(f"    exact periodic orbits (--shoot): {g['exact_orbits']} of {g['done']}")
    if "attractors" in s:
        print(f"  attractors: {s['attractors']} (points reaching each: "
              + ", ".join(str(n) for n in s["points_per_attractor"]) + ")")
        print(f"  {entropy_line(s)}")
        for line in s.get("transients", []):
            print(f"  {line}")
    if "escape" in s:
        from .escape import escape_line

        print(f"  {escape_line(s['escape'])}")
    for line in s.get("edge", []):
        print(f"  {line}")
    if "samples" in s:
        print(f"  samples: {s['samples']}")
    return EXIT_OK
