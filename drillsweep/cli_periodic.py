"""Periodic orbits on the command line: ``simulate --shoot`` and the ``continue`` command.

    python -m drillsweep simulate ... --shoot [--json]
    python -m drillsweep continue --scenario frequency-sweep --wob 15000 --param omega_mr \\
        --from 20 --to 8 [--ds 0.02] [--max-points N] --out BRANCH.h5

``--shoot`` implies ``--classify`` (the seed is the window's last lobe passage). ``continue``
shoots the orbit at ``--from`` from a classified simulation there, then follows it by
pseudo-arclength continuation (:func:`drillsweep.periodic.continue_orbit`). It exits 0 when the
branch reached ``--to``, 3 when it stopped early (the branch so far is saved, and the reason
printed), 2 on bad input. Heavy imports happen inside the commands.
"""

from __future__ import annotations

import argparse
import math
import sys

from .errors import InputError

from .options import (
    EXIT_FAILED_POINTS,
    EXIT_OK,
    add_integration_options,
    add_phi_mr0,
    add_model_options,
    integration_changes,
    model_changes,
    positive_float,
    state_tuple,
)

#: ``--param`` names: the Params field they follow, and how --from/--to are read.
PARAMS = {"l_dp": ("l_dp", "m"), "omega_mr": ("omega_mr", "rad/s"), "rpm": ("omega_mr", "RPM"),
          "F_b": ("F_b", "N"), "wob": ("F_b", "lbf")}


# --- continue --------------------------------------------------------------------------------------

def _parameter_value(name: str, text: str, what: str) -> float:
    """A --from/--to value in SI for --param name (rpm and wob are converted)."""
    from .units import parse_force, rpm_to_rad_s

    field, unit = PARAMS[name]
    if unit == "lbf":
        value = parse_force(text)
    else:
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"{what}: malformed number {text!r}") from None
        if unit == "RPM":
            value = rpm_to_rad_s(value)
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{what} must be a positive finite {field} value, got {text!r}")
    return value


def cmd_continue(args: argparse.Namespace) -> int:
    from .periodic import continue_orbit, shoot_from_result
    from .simulate import resolve, simulate
    from .store import check_writable, refuse_existing, write_branch

    if args.param not in PARAMS:
        raise InputError(f"--param {args.param!r}: one of {', '.join(PARAMS)}")
    field, _ = PARAMS[args.param]
    start = _parameter_value(args.param, args.start, "--from")
    stop = _parameter_value(args.param, args.to, "--to")
    if start == stop:
        raise InputError("--from and --to are equal")
    refuse_existing(args.out, args.overwrite)
    check_writable(args.out)
    params, settings = resolve(args.scenario, **model_changes(args))
    params = params.replace(**{field: start})
    settings = settings.replace(**{**integration_changes(args), "classify": True})
    run = simulate(params, settings=settings, initial_state=args.ic or (0.0, 0.0, 0.0, 0.0),
                   phi_mr0=args.phi_mr0)
    if not run.ok:
        raise InputError(f"the seed simulation at {args.param} = {args.start} failed: "
                         f"{run.status.message}")
    orbit = shoot_from_result(run)
    if not orbit.converged:
        raise InputError(f"no periodic orbit to continue at {args.param} = {args.start}: "
                         f"{orbit.reason}")
    progress = None if args.quiet else _progress(field)
    branch = continue_orbit(orbit, params, settings, field, stop, ds=args.ds,
                            max_points=args.max_points, progress=progress)
    spec = {"kind": "branch", "scenario": args.scenario, "param": field, "from": start, "to": stop,
            "ds": args.ds, "max_points": args.max_points, "params": params.to_dict(),
            "settings": run.settings.to_dict(), "initial_state": list(run.initial_state),
            "phi_mr0": run.phi_mr0}
    write_branch(args.out, branch.arrays(), field, {"l_dp": "m", "omega_mr": "rad/s",
                                                     "F_b": "N"}[field], spec,
                 _branch_attrs(branch, orbit, run, args), overwrite=args.overwrite)
    n_special = sum(1 for s in branch.special if s)
    print(f"drillsweep continue: {len(branch.values)} points in {field} from {start:g} to "
          f"{branch.values[-1]:g}, {n_special} special points; {branch.stop_reason}; "
          f"wrote {args.out}")
    if not (branch.reached or branch.closed):
        print(f"error: the branch stopped early: {branch.stop_reason}", file=sys.stderr)
        return EXIT_FAILED_POINTS
    return EXIT_OK


def _branch_attrs(branch, orbit, run, args) -> dict[str, object]:
    from .periodic import TOL_FACTOR
    from .provenance import canonical_json

    return {"param": branch.param, "crossings": branch.crossings, "stop_reason": branch.stop_reason,
            "reached": int(branch.reached), "closed": int(branch.closed), "scenario": args.scenario,
            "params_json": canonical_json(run.params.to_dict()),
            "settings_json": canonical_json(run.settings.to_dict()),
            "seed_json": canonical_json({"initial_state": list(run.initial_state),
                                         "phi_mr0": run.phi_mr0,
                                         "t_end": run.settings.t_end,
                                         "transient": run.settings.transient,
                                         "section_point": list(orbit.seed),
                                         "shot_point": list(orbit.section_point)}),
            "rtol": run.settings.rtol, "atol": run.settings.atol, "tol_factor": TOL_FACTOR,
            "ds": args.ds, "method": run.settings.method}


def _progress(field: str):
    from .settings import SPECIAL_KINDS

    shown = [0]

    def show(branch) -> None:
        for k in range(shown[0], len(branch.values)):
            o = branch.orbits[k]
            mark = branch.special[k]
            mark = (f" {mark} ({SPECIAL_KINDS.get(mark, mark)}"
                    f"{', located' if branch.located[k] else ''}"
                    f"{', a discontinuous bifurcation' if branch.jumps[k] else ''})"
                    if mark else "")
            print(f"  {field} = {branch.values[k]:.8g}: |mu|max {o.max_multiplier:.6f}, "
                  f"x [{1e3 * o.x_min:.4g}, {1e3 * o.x_max:.4g}] mm, "
                  f"{'stable' if o.stable else 'unstable'}"
                  f"{', sticks' if o.stick_slip else ''}{', bounces' if o.bit_bounce else ''}"
                  f"{mark}", file=sys.stderr)
        shown[0] = len(branch.values)
    return show


# --- boundary --------------------------------------------------------------------------------------

UNITS = {"l_dp": "m", "omega_mr": "rad/s", "F_b": "N"}


def _read_source(path: str):
    """A ``--branch`` file (:func:`drillsweep.store.read_branch`), unreadable as an InputError."""
    from .store import read_branch

    try:
        return read_branch(path)
    except OSError as exc:
        raise InputError(f"--branch {path}: cannot read it ({exc})") from None


def _at_point(source: dict, row: int, out: str, overwrite: bool):
    """(params, settings) of a branch file's point ``row``: the branch's own, with its parameter
    at the point's value; the --out file checked first (refused if it holds results)."""
    import json

    from .params import Params
    from .settings import Settings
    from .store import check_writable, refuse_existing

    refuse_existing(out, overwrite)
    check_writable(out)
    attrs = source["attrs"]
    params = Params(**json.loads(attrs["params_json"]))
    params = params.replace(**{str(attrs["param"]): float(source["parameter"][row])})
    return params, Settings(**json.loads(attrs["settings_json"]))


def cmd_boundary(args: argparse.Namespace) -> int:
    from .boundary import describe, follow, start_from_branch
    from .settings import SPECIAL_KINDS
    from .store import write_boundary

    if args.param not in PARAMS:
        raise InputError(f"--param {args.param!r}: one of {', '.join(PARAMS)}")
    field, _ = PARAMS[args.param]
    stop = _parameter_value(args.param, args.to, "--to")
    branch = _read_source(args.branch)
    attrs = branch["attrs"]
    first = str(attrs["param"])
    if field == first:
        raise InputError(f"--param {args.param} is the branch's own parameter; the curve needs "
                         f"a second one")
    row, kind = start_from_branch(branch, args.point, args.kind)
    params, settings = _at_point(branch, row, args.out, args.overwrite)
    progress = None if args.quiet else _curve_progress(first, field)
    curve = follow(kind, params, settings, branch["section_point"][row], int(attrs["crossings"]),
                   first, field, stop, ds=args.ds, max_points=args.max_points, progress=progress)
    spec = {"kind": "boundary", "branch": str(args.branch), "point": row, "special": kind,
            "params": list(curve.params), "to": stop, "ds": args.ds,
            "max_points": args.max_points, "start": params.to_dict(),
            "settings": settings.to_dict()}
    write_boundary(args.out, curve.arrays(), curve.params,
                   (UNITS[curve.params[0]], UNITS[curve.params[1]]), spec,
                   {"special": kind, "special_name": SPECIAL_KINDS[kind], "param_1": first,
                    "param_2": field,
                    "crossings": curve.crossings, "stop_reason": curve.stop_reason,
                    "reached": int(curve.reached), "branch": str(args.branch), "point": row,
                    "params_json": attrs["params_json"], "settings_json": attrs["settings_json"],
                    "rtol": settings.rtol, "atol": settings.atol, "method": settings.method},
                   overwrite=args.overwrite)
    print(f"drillsweep boundary: {describe(curve)}; wrote {args.out}")
    if not curve.reached:
        print(f"error: the curve stopped early: {curve.stop_reason}", file=sys.stderr)
        return EXIT_FAILED_POINTS
    return EXIT_OK


def cmd_switch(args: argparse.Namespace) -> int:
    from .boundary import start_from_branch
    from .periodic import switch_branch
    from .store import write_branch

    source = _read_source(args.branch)
    attrs = source["attrs"]
    field = str(attrs["param"])
    name = next(n for n, (f, _) in PARAMS.items() if f == field)
    stop = _parameter_value(name, args.to, "--to")
    row, _ = start_from_branch(source, args.point, "PD")
    params, settings = _at_point(source, row, args.out, args.overwrite)
    progress = None if args.quiet else _progress(field)
    branch = switch_branch(params, settings, field, source["section_point"][row],
                           int(attrs["crossings"]), stop, ds=args.ds,
                           max_points=args.max_points, progress=progress)
    spec = {"kind": "branch", "switched_from": str(args.branch), "point": row, "param": field,
            "to": stop, "ds": args.ds, "max_points": args.max_points, "params": params.to_dict(),
            "settings": settings.to_dict()}
    battrs = {"param": field, "crossings": branch.crossings, "stop_reason": branch.stop_reason,
              "reached": int(branch.reached), "closed": int(branch.closed),
              "switched_from": str(args.branch), "point": row,
              "params_json": attrs["params_json"], "settings_json": attrs["settings_json"],
              "rtol": settings.rtol, "atol": settings.atol, "ds": args.ds,
              "method": settings.method}
    write_branch(args.out, branch.arrays(), field, UNITS[field], spec, battrs,
                 overwrite=args.overwrite)
    print(f"drillsweep switch: period-{branch.crossings} branch, {len(branch.values)} points in "
          f"{field} from {branch.values[0]:g} to {branch.values[-1]:g}; {branch.stop_reason}; "
          f"wrote {args.out}")
    if not (branch.reached or branch.closed):
        print(f"error: the branch stopped early: {branch.stop_reason}", file=sys.stderr)
        return EXIT_FAILED_POINTS
    return EXIT_OK


def _curve_progress(first: str, second: str):
    def show(curve) -> None:
        a, b = curve.values[-1]
        print(f"  {second} = {b:.8g}: {first} = {a:.8g}, tau {curve.tau[-1]:.2g}", file=sys.stderr)
    return show


def _add_run_options(p, max_points: int, out: str) -> None:
    """--ds, --max-points, --out, --overwrite, --quiet: what every continuation command takes."""
    p.add_argument("--ds", type=positive_float, default=0.02,
                   help="first arclength step in the scaled variables (0.02)")
    p.add_argument("--max-points", type=int, default=max_points, metavar="N",
                   help="at most N points")
    p.add_argument("--out", required=True, metavar="FILE.h5", help=out)
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")


def add_commands(sub) -> None:
    """Register ``continue``, ``boundary`` and ``switch``."""
    p = sub.add_parser("continue", help="follow a periodic orbit in one parameter (pseudo-"
                                        "arclength continuation, with stability)",
                       description="Shoot the periodic orbit of a simulation at --from, then follow "
                                   "it to --to, stable and unstable, through stick phases and "
                                   "contact loss, locating folds (F), period doublings (PD), "
                                   "Neimark-Sacker points (NS), grazing of the contact band (G) "
                                   "and stick onset (SO) as points of the branch. Exit 0 when it "
                                   "reached --to or closed on itself (an isola), 3 when it "
                                   "stopped early (saved).")
    add_model_options(p, None)
    add_integration_options(p)
    p.add_argument("--param", required=True, choices=tuple(PARAMS),
                   help="l_dp [m], omega_mr [rad/s], rpm [RPM], F_b [N] or wob [lbf or suffix]")
    p.add_argument("--from", dest="start", required=True, metavar="VALUE",
                   help="start value (in --param's unit); the seed simulation runs there")
    p.add_argument("--to", required=True, metavar="VALUE", help="end value")
    p.add_argument("--ic", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                   help="initial state of the seed simulation (SI; default zeros)")
    add_phi_mr0(p)
    _add_run_options(p, 200, "the branch file")
    p.set_defaults(func=cmd_continue)

    p = sub.add_parser("boundary", help="follow a special point of a branch in a second parameter "
                                        "(a stability boundary curve)",
                       description="Follow a located special point of a continue branch (F, PD, "
                                   "NS, G grazing, SO stick onset) in a second parameter: the "
                                   "curve in the plane of the branch's parameter and --param "
                                   "where it holds (two-parameter continuation of the extended "
                                   "system). Exit 0 when it reached --to, 3 when it stopped "
                                   "early (saved). Draw it over a map: plot MAP.h5 CURVE.h5.")
    p.add_argument("--branch", required=True, metavar="BRANCH.h5", help="a continue file")
    p.add_argument("--point", type=int, default=None, metavar="K",
                   help="the branch point to start from (a located special point)")
    p.add_argument("--kind", default=None, choices=("F", "PD", "NS", "G", "SO"),
                   help="start from the branch's first located point of this kind")
    p.add_argument("--param", required=True, choices=tuple(PARAMS),
                   help="the second parameter: l_dp [m], omega_mr [rad/s], rpm [RPM], F_b [N] or "
                        "wob [lbf or suffix]")
    p.add_argument("--to", required=True, metavar="VALUE", help="end value of --param")
    _add_run_options(p, 100, "the curve file")
    p.set_defaults(func=cmd_boundary)

    p = sub.add_parser("switch", help="the period-doubled branch born at a PD point of a branch "
                                      "(branch switching)",
                       description="Start the period-2p branch at a located period doubling (PD) "
                                   "of a continue branch and follow it towards --to (the side "
                                   "where it exists). Exit 0 when it reached --to or closed, 3 "
                                   "when it stopped early (saved).")
    p.add_argument("--branch", required=True, metavar="BRANCH.h5", help="a continue file")
    p.add_argument("--point", type=int, default=None, metavar="K",
                   help="the located PD point (default: the branch's first)")
    p.add_argument("--to", required=True, metavar="VALUE",
                   help="end value, in the branch parameter's SI unit")
    _add_run_options(p, 200, "the new branch file")
    p.set_defaults(func=cmd_switch)
