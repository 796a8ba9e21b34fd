"""The grid commands: ``map`` (two parameters), ``basins`` (two initial-state components) and
``fractions`` (random starts along one parameter); drillsweep.grid builds their specs.

They run, resume, shard, merge and go to dask exactly like the sweeps (one results file, one
group of points). Every point is classified (the attractor class is part of what they report).
Basins and fractions files also hold a ``catalogue`` group, filled once every point is done
(drillsweep.catalogue); ``merge`` fills it for merged shards.
"""

from __future__ import annotations

import argparse
import sys
from functools import partial
from pathlib import Path

from .jobs import Job, execute_sweep, file_attributes, resolve_out, run_job, settings_for
from .options import (
    EXIT_OK, add_model_options, add_point_options, int_at_least, model_changes,
    refuse_given_twice, state_tuple,
)



samples_count = int_at_least("--samples", 1)
seed_value = int_at_least("--seed", 0)


def add_commands(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "map", help="operating map over two parameters (e.g. WOB x rotary speed)",
        description="Simulate every point of a grid over two parameters (NAME=START:STOP:STEP "
                    "with NAME wob [lbf, or a unit suffix], rpm, omega [rad/s], l_dp [m] or any "
                    "parameter field in SI) from the frequency-sweep preset, and store each "
                    "point's flags, metrics, attractor class, stick-slip severity "
                    "(phidot_max - phidot_min) / (2 omega_mr) and regime in one 2-D group.")
    add_model_options(p, "frequency-sweep", wob=False, speed=False)
    p.add_argument("--axis", dest="axes", action="append", default=None, metavar="NAME=RANGE",
                   required=True, help="a grid axis, given twice (e.g. wob=5000:30000:2500)")
    p.add_argument("--ldp", type=float, default=None, metavar="L",
                   help="drill-pipe length [m] when not an axis (preset: 4000)")
    p.add_argument("--ic-state", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                   help="initial state of every point, or of each followed chain (default zeros)")
    p.add_argument("--follow", default=None, metavar="AXIS",
                   help="carry the final state along this axis (one followed chain per value of "
                        "the other axis), instead of restarting every point")
    add_point_options(p)
    p.set_defaults(func=run_job, job=partial(grid_job, kind="map"))

    p = sub.add_parser(
        "basins", help="basins of attraction over two initial-state components",
        description="Simulate one parameter point from every start of a grid over two of the "
                    "initial-state components (x [m], x_dot [m/s], phi [rad], phi_dot [rad/s]; the "
                    "others from --ic-state), identify the attractor each reaches, number them "
                    "in a catalogue and give their basin fractions.")
    add_model_options(p, "length-sweep")
    p.add_argument("--axis", dest="axes", action="append", default=None, metavar="NAME=RANGE",
                   required=True, help="an initial-state axis, given twice (e.g. x=-0.01:0.01:0.001)")
    p.add_argument("--ldp", type=float, default=None, metavar="L", help="drill-pipe length [m]")
    p.add_argument("--ic-state", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                   help="the components that are not axes (default zeros)")
    add_point_options(p)
    add_mapper_options(p)
    p.set_defaults(func=run_job, job=partial(grid_job, kind="basins"))

    p = sub.add_parser(
        "fractions", help="attractor fractions of random starts along one parameter",
        description="At every value of one parameter, simulate SAMPLES seeded random initial "
                    "states (the box is in docs/MODEL.md), identify their attractors, match them "
                    "across neighbouring values and give each attractor's basin fraction.")
    add_model_options(p, "length-sweep", speed=False)
    along = p.add_mutually_exclusive_group(required=True)
    along.add_argument("--ldp", dest="ldp_range", default=None, metavar="START:STOP:STEP",
                       help="drill-pipe length range [m]")
    along.add_argument("--rpm", dest="rpm_range", default=None, metavar="START:STOP:STEP",
                       help="rotary speed range [RPM]")
    along.add_argument("--axis", dest="axis", default=None, metavar="NAME=RANGE",
                       help="any parameter axis, as map takes it")
    p.add_argument("--samples", type=samples_count, default=64, metavar="N",
                   help="random initial states per parameter value (64)")
    p.add_argument("--seed", type=seed_value, default=1, metavar="S",
                   help="seed of the random initial states (1)")
    add_point_options(p)
    add_mapper_options(p)
    p.set_defaults(func=run_job, job=partial(grid_job, kind="fractions"))


def add_mapper_options(p: argparse.ArgumentParser) -> None:
    """--mapper and its settings (drillsweep.mapper; defaults there)."""
    from . import mapper as M
    from . import transients as T

    g = p.add_argument_group("attractor mapper (docs/MODEL.md, 'Mapping attractors')")
    g.add_argument("--mapper", action="store_true",
                   help="map each start onto the attractor it settles on (recurrences on the lobe "
                        "section, early stop on a known attractor) instead of a fixed span")
    g.add_argument("--cell", type=float, default=None, metavar="C",
                   help=f"cell size in units of the section scales ({M.CELL:g})")
    g.add_argument("--learn", type=int, default=None, metavar="N",
                   help=f"starts that learn the atlas (per parameter value; {M.LEARN})")
    g.add_argument("--hits", type=int, default=None, metavar="N",
                   help=f"consecutive passages in an attractor's cells that label a start ({M.HITS})")
    g.add_argument("--recurrences", type=int, default=None, metavar="N",
                   help=f"consecutive recurrences that declare a new attractor ({M.RECURRENCES})")
    g.add_argument("--locate", type=int, default=None, metavar="N",
                   help=f"passages whose cells are a new attractor's ({M.LOCATE})")
    g.add_argument("--piece", type=float, default=None, metavar="S",
                   help=f"pieces a start is run in [s] ({M.PIECE:g})")
    g.add_argument("--t-max", dest="t_max", type=float, default=None, metavar="S",
                   help=f"maximum span of a start [s] ({M.T_MAX:g})")
    g.add_argument("--escape-members", type=int, default=None, metavar="N",
                   help=f"escape members per chaotic attractor of the atlas ({T.MEMBERS}; "
                        f"fractions: {T.FRACTION_MEMBERS} at each value)")
    g.add_argument("--escape-t-max", type=float, default=None, metavar="S",
                   help=f"maximum span of an escape member [s] ({T.T_MAX:g}; fractions: "
                        f"{T.FRACTION_T_MAX:g})")
    g.add_argument("--no-escape", action="store_true",
                   help="do not measure whether the chaotic attractors are transients")


_MAPPER_FIELDS = ("cell", "learn", "hits", "recurrences", "locate", "piece", "t_max")
_ESCAPE_FIELDS = {"escape_members": "members", "escape_t_max": "t_max"}


def mapper_settings(args: argparse.Namespace):
    """The MapperSettings of --mapper (None without); a mapper setting without --mapper is an
    error."""
    from .errors import InputError
    from .mapper import MapperSettings

    given = {k: getattr(args, k) for k in (*_MAPPER_FIELDS, *_ESCAPE_FIELDS)
             if getattr(args, k, None) is not None}
    if getattr(args, "no_escape", False):
        given["no_escape"] = True
    if not getattr(args, "mapper", False):
        if given:
            name = next(iter(given)).replace("_", "-")
            raise InputError(f"--{name} is a mapper setting: give --mapper too")
        return None
    if args.no_escape and any(k in given for k in _ESCAPE_FIELDS):
        raise InputError("--no-escape and an --escape-* setting contradict each other")
    return MapperSettings(**{k: given[k] for k in _MAPPER_FIELDS if k in given})


def escape_settings(args: argparse.Namespace, kind: str):
    """The EscapeSettings of a mapped grid (None with --no-escape or without --mapper)."""
    from . import transients as T

    if not getattr(args, "mapper", False) or args.no_escape:
        return None
    defaults = ({"members": T.FRACTION_MEMBERS, "t_max": T.FRACTION_T_MAX}
                if kind == "fractions" else {})
    given = {v: getattr(args, k) for k, v in _ESCAPE_FIELDS.items() if getattr(args, k) is not None}
    return T.EscapeSettings(**{**defaults, **given})


# --- resolving ------------------------------------------------------------------------------------

def _base(args: argparse.Namespace, ldp: float | None = None):
    from .simulate import resolve

    changes = model_changes(args)
    if ldp is not None:
        changes["l_dp"] = ldp
    base, settings = resolve(args.scenario, **changes)
    return base, settings_for(args, settings).replace(classify=True)


def resolve_grid(args: argparse.Namespace, kind: str):
    """The GridSpec of a map, basins or fractions command line."""
    from .grid import build_basins, build_fractions, build_map, parse_axis

    if kind == "map":
        axes = [parse_axis(a, "param") for a in args.axes]
        refuse_given_twice(args, {ax.target: f"--axis {text}" for ax, text in zip(axes, args.axes)})
        base, settings = _base(args, args.ldp)
        return build_map(base, settings, axes, args.ic_state or (0.0,) * 4, args.follow,
                         args.scenario)
    if kind == "basins":
        axes = [parse_axis(a, "state") for a in args.axes]
        base, settings = _base(args, args.ldp)
        return build_basins(base, settings, axes, args.ic_state or (0.0,) * 4, args.scenario,
                            mapper_settings(args), escape_settings(args, kind))
    text = (f"l_dp={args.ldp_range}" if args.ldp_range else
            f"rpm={args.rpm_range}" if args.rpm_range else args.axis)
    axis = parse_axis(text, "param")
    swept = ("--ldp " + args.ldp_range if args.ldp_range else
             "--rpm " + args.rpm_range if args.rpm_range else "--axis " + args.axis)
    refuse_given_twice(args, {axis.target: swept})
    base, settings = _base(args)
    return build_fractions(base, settings, axis, args.samples, args.seed, args.scenario,
                           mapper_settings(args), escape_settings(args, kind))


def default_out(spec) -> str:
    def rng(ax):
        v = ax.shown if ax.shown_name else ax.values
        return f"{ax.name}{v[0]:g}-{v[-1]:g}"

    if spec.kind == "fractions":
        return f"fractions_{rng(spec.axes[0])}_n{spec.shape[1]}_seed{spec.seed}.h5"
    return f"{spec.kind}_{rng(spec.axes[0])}_{rng(spec.axes[1])}.h5"


def grid_job(args: argparse.Namespace, kind: str) -> Job:
    spec = resolve_grid(args, kind)
    out = resolve_out(args, default_out(spec))
    finish = None if kind == "map" else _finish
    describe = f"{kind}: {spec.shape[0]} x {spec.shape[1]} points ({spec.axes[0].name} x " \
               f"{spec.axes[1].name})"
    span = spec.settings.t_end
    if spec.mapper is not None:      # an upper bound: mapped starts stop when labelled
        describe += f", mapped (each at most {spec.mapper.t_max:g} s; most stop far sooner)"
        span = spec.mapper.t_max
    return Job(kind, out, describe, spec.n_points, span,
               lambda a: _execute(spec, out, a, finish), spec)


# --- files ----------------------------------------------------------------------------------------

def _execute(spec, out: str, args: argparse.Namespace, finish) -> int:
    code = execute_sweep(spec, out, args, lambda: create_grid_file(spec, out, args), finish)
    if code == EXIT_OK and finish is not None and args.shard_share is None:
        _report(out)
    return code


def layout(spec):
    """The GroupLayout of a grid: its two axes as dimensions (with wob_lbf / rpm beside F_b /
    omega_mr), the map variables, and the attractor label of basins and fractions."""
    import numpy as np

    from .store import MAP_VARIABLES, Coord, GroupLayout
    from .store.variables import MAPPER_VARIABLES

    dims = tuple(Coord(ax.target, np.asarray(ax.values), ax.unit, ax.long_name)
                 for ax in spec.axes)
    aux = tuple(Coord(ax.shown_name, ax.shown, ax.shown_unit, f"{ax.long_name} in {ax.shown_unit}",
                      dim=d) for d, ax in enumerate(spec.axes) if ax.shown_name)
    variables = MAP_VARIABLES
    if getattr(spec, "mapper", None) is not None:
        variables += MAPPER_VARIABLES
    if spec.kind != "map":
        variables += (("attractor", "i2", None, -1, "1", "number of the attractor reached "
                       "(catalogue; -1 failed or not analysed, -2 not catalogued)"),)
    attrs = {"grid": spec.kind, "axes_json": _axes_json(spec),
             "follow": "" if spec.follow is None else spec.axes[spec.follow].name,
             "initial_conditions": _initial_conditions(spec)}
    return GroupLayout(spec.group, dims, attrs, aux, variables)


def _axes_json(spec) -> str:
    import json

    return json.dumps([{"name": ax.name, "dimension": ax.target, "unit": ax.unit}
                       for ax in spec.axes])


def _initial_conditions(spec) -> str:
    if spec.kind == "fractions":
        return ("point (i, j) starts from random draw j mapped to the box of docs/MODEL.md "
                "(phi_dot in units of the point's omega_mr); the same draws at every value")
    if spec.kind == "basins":
        return "each point starts from its axes' values, the other components from initial_state"
    if spec.follow is not None:
        return (f"each point starts from the final state of the previous point along "
                f"{spec.axes[spec.follow].name}; the first from the initial_state attribute")
    return "every point starts from the initial_state attribute"


def create_grid_file(spec, out: str, args: argparse.Namespace):
    from . import catalogue
    from .store import Coord, SweepFile, create_catalogue

    root = file_attributes(spec, spec.kind, f"drillsweep {spec.kind}", args.shard_share)
    if spec.kind != "map":
        root["analysed"] = 0
    if spec.seed is not None:
        root["seed"] = spec.seed
    along = None
    if spec.kind == "fractions":
        ax = spec.axes[0]
        along = Coord(ax.target, ax.values, ax.unit, ax.long_name)

    def with_catalogue(f):
        create_catalogue(f, catalogue.MAX_ATTRACTORS, catalogue.ENTRY_SECTIONS, along)
    extra = with_catalogue if spec.kind != "map" else None
    return SweepFile.create(out, [layout(spec)], root, spec.settings, extra)


def _finish(writer) -> None:
    from .catalogue import analyse

    analyse(writer.f)


def _report(path: str) -> None:
    """One line per attractor found: number, class, flags, basin share; and a basins file's
    basin entropy (as ``info`` prints it)."""
    import h5py
    import numpy as np

    from .classify import CLASSES
    from .store.summary import entropy_line, summarize

    with h5py.File(path, "r") as f:
        basins = str(f.attrs.get("sweep", "")) == "basins"
        g = f["catalogue"]
        n = int(g.attrs["n_attractors"])
        frac = g["fraction"][()]
        share = frac if frac.ndim == 1 else np.nanmax(frac, axis=0)
        for e in range(min(n, g["attractor"].shape[0])):
            kind = CLASSES[int(g["attractor_class"][e])] if g["attractor_class"][e] >= 0 else "?"
            flags = [name for name in ("stick_slip", "bit_bounce") if g[name][e] == 1]
            what = "basin fraction" if frac.ndim == 1 else "largest fraction"
            print(f"attractor {e}: {kind}, {' + '.join(flags) or 'no stick-slip or bit-bounce'}, "
                  f"x [{1e3 * g['x_min'][e]:.4g}, {1e3 * g['x_max'][e]:.4g}] mm, "
                  f"{what} {share[e]:.3f}", file=sys.stderr)
    print(f"{n} attractor(s) in {Path(path).name}", file=sys.stderr)
    s = summarize(path)
    if basins:
        print(entropy_line(s), file=sys.stderr)
    for line in s.get("transients", []):
        print(line, file=sys.stderr)
