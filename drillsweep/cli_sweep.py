"""Sweep subcommands: ``length``, ``frequency``, ``attractors``, ``run`` (TOML specs), ``info``.

A TOML spec is translated into the same arguments the command line takes and parsed by the same
parser, so a spec and a command line mean exactly the same thing. All specs of a ``run`` are
resolved and validated before the first point is computed.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .cli import (
    EXIT_FAILED_POINTS, EXIT_INTERRUPTED, EXIT_OK, _argtype, add_integration_options,
    add_model_options, emit_json, integration_changes, model_changes, state_tuple,
)
from .errors import InputError


@_argtype
def jobs_count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise InputError(f"--jobs takes a positive integer, got {text!r}") from None
    if n < 1:
        raise InputError(f"--jobs must be at least 1, got {n}")
    return n


def _add_run_options(p: argparse.ArgumentParser) -> None:
    """Options that change how a sweep runs, not what it computes (not part of the spec hash)."""
    p.add_argument("--jobs", type=jobs_count, default=None, metavar="N",
                   help="points computed at once: threads or worker processes (default: all cores)")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--resume", action="store_true",
                      help="continue an interrupted run of the same spec in --out")
    mode.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--quiet", action="store_true", help="no progress bar; one summary line")
    p.add_argument("--backend", choices=("threads", "local", "dask"), default="local",
                   help="where points run: threads of this process (threads), worker processes "
                        "on this machine through joblib's loky (local, the default) or a "
                        "dask.distributed cluster (dask; needs pip install 'drillsweep[dask]')")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="dask scheduler address (default $DRILLSWEEP_SCHEDULER; without either, "
                        "a LocalCluster of --jobs workers)")
    p.add_argument("--shard", default=None, metavar="I/N",
                   help="compute only share I of N into FILE.shard-I-of-N.h5 (followed lines "
                        "whole, restarted points spread evenly); default from "
                        "SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT when set")


def _add_sweep_common(p: argparse.ArgumentParser, scenario: str, speed: bool) -> None:
    add_model_options(p, scenario, wob=False, speed=speed)
    p.add_argument("--wob", dest="wobs", action="append", default=None, metavar="FORCE",
                   help="weight on bit, repeatable: bare number in lbf, or suffix lbf, kN, N "
                        "(default: the preset's)")
    p.add_argument("--ic-state", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                   help="initial state of restarted points and of each line's first point "
                        "(default zeros)")
    add_integration_options(p)
    p.add_argument("--max-peaks", type=int, default=None, metavar="N",
                   help="peaks of x and phi_dot stored per point (64)")
    p.add_argument("--out", default=None, metavar="FILE.h5",
                   help="results file (default: a name derived from the command)")
    _add_run_options(p)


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
    p.set_defaults(func=cmd_length, t_end_default=1500.0, transient_default=1400.0)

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
    p.set_defaults(func=cmd_frequency, t_end_default=1500.0, transient_default=1400.0)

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
    p.set_defaults(func=cmd_attractors)

    p = sub.add_parser(
        "run", help="run sweeps described in a TOML file (sweeps/*.toml)",
        description="Run the sweeps of a TOML spec (any flag of length, frequency, simulate or "
                    "attractors as a key; 'include' lists other specs). Every spec is validated "
                    "before anything runs.")
    p.add_argument("spec", metavar="SPEC.toml")
    p.add_argument("--dry-run", action="store_true",
                   help="print the points and an estimate of the work; run nothing")
    p.add_argument("--out-dir", default="results", metavar="DIR",
                   help="where relative 'out' paths of the specs go (results)")
    _add_run_options(p)
    p.set_defaults(func=cmd_run)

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

@dataclass
class Job:
    """A resolved, validated unit of work of one command; ``execute`` runs it."""

    kind: str                    # length | frequency | simulate | attractors
    out: str
    describe: str
    n_points: int
    t_end: float
    execute: Callable[[argparse.Namespace], int]
    spec: object = None


def _settings_for(args: argparse.Namespace, base_settings):
    changes = integration_changes(args)
    if "t_end" in changes and "transient" not in changes and \
            changes["t_end"] <= args.transient_default:
        raise InputError(f"--t-end {changes['t_end']:g} s is not beyond the default transient "
                         f"{args.transient_default:g} s; give --transient too")
    changes.setdefault("t_end", args.t_end_default)
    changes.setdefault("transient", args.transient_default)
    if getattr(args, "max_peaks", None) is not None:
        changes["max_peaks"] = args.max_peaks
    return base_settings.replace(**changes)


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
    settings = _settings_for(args, settings)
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
    from .cluster import shard_from_text, shard_path

    spec = resolve_sweep(args, sweep)
    args.shard_share = shard_from_text(args.shard)
    if args.backend == "dask":
        from .cluster import _need_dask

        _need_dask()
    out = args.out or default_out(args, spec)
    if args.shard_share is not None:
        out = shard_path(out, args.shard_share)
    _check_out(out, args)
    lines = ", ".join(f"{ln.name} ({len(ln.values)})" for ln in spec.lines)
    return Job(sweep, out, f"{sweep} sweep: {lines}", spec.n_points, spec.settings.t_end,
               lambda a: execute_sweep(spec, out, a), spec)


def _check_out(out: str, args: argparse.Namespace, resumable: bool = True) -> None:
    """Refuse an output that exists (unless resuming or overwriting) or cannot be written."""
    from .store import check_writable

    if getattr(args, "dry_run", False):
        return                      # run --dry-run writes nothing; --out-dir may not exist yet
    check_writable(out)
    exists = Path(out).exists()
    if getattr(args, "run_resume", False):    # run --resume: continue what exists, start the rest
        args.resume = exists and resumable
        args.skip = exists and not resumable  # a trajectory file is complete once it exists
        return
    if exists and not (getattr(args, "resume", False) or getattr(args, "overwrite", False)):
        hint = "--resume to continue it or --overwrite" if resumable else "--overwrite"
        raise InputError(f"{out} already exists; pass {hint} to replace it")
    if getattr(args, "resume", False) and not exists:
        raise InputError(f"--resume: {out} does not exist")


def classify_attributes(settings) -> dict[str, object]:
    """How a classified result was classified (the thresholds of drillsweep.classify)."""
    if not settings.classify:
        return {}
    from .classify import THRESHOLDS
    from .provenance import canonical_json

    return {"classify_thresholds_json": canonical_json(THRESHOLDS.to_dict()),
            "max_sections": settings.max_sections}


def sweep_attributes(spec) -> tuple[dict[str, object], dict[str, dict]]:
    from .provenance import canonical_json, root_attributes
    from .units import lbf

    s = spec.settings
    root = root_attributes(spec.to_dict(), f"drillsweep {spec.sweep} sweep")
    root.update({
        "kind": "sweep", "sweep": spec.sweep, "scenario": spec.scenario,
        "materials": spec.base.materials, "t_end": s.t_end, "transient": s.transient,
        "rtol": s.rtol, "atol": s.atol, "max_step": s.max_step,
        "stick_threshold": s.stick_threshold, "transition": s.transition,
        "method": s.method, "max_peaks": s.max_peaks, "classify": int(s.classify),
        **classify_attributes(s),
        "initial_state": list(spec.initial_state),
        "params_json": canonical_json(spec.base.to_dict()),
        "groups_json": json.dumps([ln.name for ln in spec.lines]),
        "history": "",
    })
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


def execute_sweep(spec, out: str, args: argparse.Namespace) -> int:
    from .provenance import canonical_json, command_line, now_utc, spec_hash
    from .store import SweepFile
    from .sweep import LocalBackend, ThreadBackend, default_jobs, run_sweep

    spec_dict = spec.to_dict()
    if args.resume:
        writer = SweepFile.open_resume(out, spec_hash(spec_dict), canonical_json(spec_dict))
    else:
        if args.overwrite:
            Path(out).unlink(missing_ok=True)
        root, groups = sweep_attributes(spec)
        if args.shard_share is not None:
            root["shard_index"], root["shard_count"] = args.shard_share
        writer = SweepFile.create(out, spec, root, groups, spec.settings.max_peaks)
    n_jobs = args.jobs or default_jobs()
    if args.backend == "dask":
        from .cluster import DaskBackend

        backend = DaskBackend(args.scheduler, n_jobs)
    elif args.backend == "threads":
        backend = ThreadBackend(n_jobs)
    else:
        backend = LocalBackend(n_jobs)
    with writer:
        writer.append_history(f"{now_utc()} {command_line()}")
        try:
            outcome = run_sweep(spec, writer, backend=backend, quiet=args.quiet,
                                shard=args.shard_share, label=Path(out).name)
        except KeyboardInterrupt:
            writer.append_history(f"{now_utc()} interrupted")
            print(f"error: interrupted; finished points are in {out}; continue with --resume",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
    print(f"{outcome.summary}; {outcome.n_computed} computed now; wrote {out}", file=sys.stderr)
    if outcome.failed:
        for line, value, reason in outcome.failed:
            print(f"error: {line} at {spec.coordinate}={value:g}: {reason}", file=sys.stderr)
        print(f"error: {len(outcome.failed)} point(s) failed (recorded with their status)",
              file=sys.stderr)
        return EXIT_FAILED_POINTS
    return EXIT_OK


def cmd_length(args: argparse.Namespace) -> int:
    return sweep_job(args, "length").execute(args)


def cmd_frequency(args: argparse.Namespace) -> int:
    return sweep_job(args, "frequency").execute(args)


# --- attractors (Fig 11) ------------------------------------------------------------------------

def attractors_job(args: argparse.Namespace) -> Job:
    from .simulate import resolve

    if not args.ics or len(args.ics) < 2:
        raise InputError("attractors needs at least two --ic X,XDOT,PHI,PHIDOT")
    params, settings = resolve(args.scenario, **model_changes(args))
    args.t_end_default, args.transient_default = settings.t_end, settings.transient
    settings = _settings_for(args, settings)
    sample_from = settings.transient if args.sample_from is None else args.sample_from
    if not 0 <= sample_from < settings.t_end:
        raise InputError(f"--sample-from {sample_from:g} s must lie in [0, t_end)")
    if not args.sample_dt > 0:
        raise InputError(f"--sample-dt must be positive, got {args.sample_dt!r}")
    _check_out(args.out, args, resumable=False)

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


def cmd_attractors(args: argparse.Namespace) -> int:
    return attractors_job(args).execute(args)


# --- TOML specs -----------------------------------------------------------------------------------

#: The commands a spec may name with ``sweep = ...``, and the keys each takes (beyond the common).
_SPEC_KINDS = ("length", "frequency", "simulate", "attractors")
_RUN_KEYS = {"jobs", "resume", "overwrite", "quiet", "backend", "scheduler", "shard"}


def _known_keys(kind: str) -> set[str]:
    """The TOML keys a spec of this kind takes: its command's long options, as key names."""
    from .cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return {opt[2:].replace("-", "_") for action in sub.choices[kind]._actions
            for opt in action.option_strings if opt.startswith("--") and opt != "--help"}


def _spec_to_argv(spec: dict, source: str) -> list[str]:
    """TOML keys become the command's flags: ``t_end = 1500`` -> ``--t-end 1500``."""
    kind = spec.get("sweep")
    if kind not in _SPEC_KINDS:
        raise InputError(f"{source}: 'sweep' must be one of {', '.join(_SPEC_KINDS)}, got {kind!r}")
    argv = [kind]
    known = _known_keys(kind) - _RUN_KEYS
    for key, value in spec.items():
        if key in ("sweep", "name", "description"):
            continue
        if key in _RUN_KEYS:
            raise InputError(f"{source}: {key!r} is a run option; give it to 'run', not the spec")
        if key not in known:
            raise InputError(f"{source}: unknown key {key!r} for a {kind} spec "
                             f"(known: {', '.join(sorted(known))})")
        flag = "--" + key.replace("_", "-")
        if key == "set":
            if not isinstance(value, dict):
                raise InputError(f"{source}: 'set' must be a table of FIELD = VALUE")
            for field_name, v in value.items():
                argv += ["--set", f"{field_name}={v}"]
        elif isinstance(value, bool):
            if value:
                argv.append(flag)
        elif isinstance(value, list) and (key == "wob" or (key == "ic" and value
                                                            and isinstance(value[0], list))):
            for v in value:
                argv += [flag, _state_text(v) if isinstance(v, list) else str(v)]
        elif isinstance(value, list):
            argv += [flag, _state_text(value)]
        else:
            argv += [flag, str(value)]
    return argv


def _state_text(v: list) -> str:
    return ",".join(str(x) for x in v)


def load_specs(path: str, out_dir: str, seen: tuple[str, ...] = ()) -> list[tuple[str, list[str]]]:
    """(source, argv) of every sweep a TOML file describes, following ``include`` lists."""
    import tomllib

    p = Path(path)
    if str(p.resolve()) in seen:
        raise InputError(f"{path}: include cycle")
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"spec file {path} not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"malformed TOML spec {path}: {exc}") from None
    out: list[tuple[str, list[str]]] = []
    includes = data.pop("include", [])
    if not isinstance(includes, list):
        raise InputError(f"{path}: 'include' must be a list of spec files")
    for inc in includes:
        out += load_specs(str(p.parent / inc), out_dir, seen + (str(p.resolve()),))
    for key in ("description", "name"):
        data.pop(key, None)
    if data:
        if "out" in data and not Path(str(data["out"])).is_absolute():
            data["out"] = str(Path(out_dir) / str(data["out"]))
        if "save" in data and not Path(str(data["save"])).is_absolute():
            data["save"] = str(Path(out_dir) / str(data["save"]))
        out.append((str(p), _spec_to_argv(data, str(p))))
    if not out:
        raise InputError(f"{path}: the spec describes no sweep")
    return out


def cmd_run(args: argparse.Namespace) -> int:
    from .cli import build_parser
    from .cluster import shard_from_text

    specs = load_specs(args.spec, args.out_dir)
    parser = build_parser()
    out_dir = Path(args.out_dir)
    made_dir = not out_dir.exists() and not args.dry_run
    if made_dir:         # outputs are checked for writability while the jobs are resolved
        out_dir.mkdir(parents=True)
    try:
        jobs = _resolve_jobs(args, specs, parser)
    except InputError:
        if made_dir:
            out_dir.rmdir()   # a refused spec leaves nothing behind
        raise
    if args.dry_run:
        return _dry_run(jobs)
    worst = EXIT_OK
    share = shard_from_text(args.shard)
    for source, job, sub_args in jobs:
        if share is not None and share[0] != 0 and job.kind in ("simulate", "attractors"):
            continue                         # single runs belong to shard 0 of an array job
        if getattr(sub_args, "skip", False):
            print(f"run {source}: {job.out} is complete; skipped (--resume)", file=sys.stderr)
            continue
        print(f"run {source}: {job.describe} -> {job.out}", file=sys.stderr)
        code = job.execute(sub_args)
        if code == EXIT_INTERRUPTED:
            return code
        worst = max(worst, code)
    return worst


def _resolve_jobs(args: argparse.Namespace, specs: list[tuple[str, list[str]]], parser
                  ) -> list[tuple[str, Job, argparse.Namespace]]:
    """Every spec parsed and validated into a Job before anything runs."""
    jobs: list[tuple[str, Job, argparse.Namespace]] = []
    outs: set[str] = set()
    for source, argv in specs:
        run_flags = ["--overwrite"] if args.overwrite else []
        if argv[0] in ("length", "frequency"):
            run_flags += ["--quiet"] if args.quiet else []
            run_flags += ["--jobs", str(args.jobs)] if args.jobs else []
            run_flags += ["--backend", args.backend]
            run_flags += ["--scheduler", args.scheduler] if args.scheduler else []
            run_flags += ["--shard", args.shard] if args.shard else []
        try:
            sub_args = parser.parse_args(argv + run_flags)
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None
        sub_args.dry_run = args.dry_run
        sub_args.run_resume = args.resume
        try:
            job = _job_for(sub_args)
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None
        if job.out in outs:
            raise InputError(f"{source}: output {job.out} is written by another spec too")
        outs.add(job.out)
        jobs.append((source, job, sub_args))
    return jobs


def _job_for(args: argparse.Namespace) -> Job:
    if args.command in ("length", "frequency"):
        return sweep_job(args, args.command)
    if args.command == "attractors":
        return attractors_job(args)
    if args.command == "simulate":
        return simulate_job(args)
    raise InputError(f"unsupported command {args.command!r} in a spec")


def simulate_job(args: argparse.Namespace) -> Job:
    from .cli import cmd_simulate
    from .simulate import resolve

    if not args.save:
        raise InputError("a 'simulate' spec needs 'save' (the trajectory file)")
    _, settings = resolve(args.scenario, **model_changes(args))
    settings = settings.replace(**integration_changes(args))
    _check_out(args.save, args, resumable=False)
    return Job("simulate", args.save, f"simulate {args.scenario}", 1, settings.t_end, cmd_simulate)


def _dry_run(jobs: list[tuple[str, Job, argparse.Namespace]]) -> int:
    from .sweep import default_jobs, estimate_seconds

    total_points = 0
    total_seconds = 0.0
    for source, job, sub_args in jobs:
        n_jobs = getattr(sub_args, "jobs", None) or default_jobs()
        est = estimate_seconds(job, n_jobs)
        total_points += job.n_points
        total_seconds += est
        print(f"{source}: {job.describe}")
        print(f"    -> {job.out}: {job.n_points} points x {job.t_end:g} s simulated, "
              f"estimated {est:.0f} s wall on {n_jobs} worker(s)")
    print(f"total: {total_points} points, estimated {total_seconds / 60:.1f} min wall")
    return EXIT_OK


def cmd_merge(args: argparse.Namespace) -> int:
    from .store import merge_shards

    summary = merge_shards(args.shards, args.out, overwrite=args.overwrite)
    print(f"wrote {args.out}: {summary['points']} points from {summary['shards']} shards",
          file=sys.stderr)
    return EXIT_OK


def cmd_info(args: argparse.Namespace) -> int:
    from .store import summarize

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
        print(f"  {g['group']}: {g['points']} points of {g['coordinate']} "
              f"{g['first']:g} .. {g['last']:g}, done {g['done']}, failed {g['failed']}, "
              f"stick-slip {g['stick_slip']}, bit-bounce {g['bit_bounce']}")
        if "classes" in g:
            print("    classes: " + ", ".join(f"{k} {v}" for k, v in g["classes"].items() if v))
    if "samples" in s:
        print(f"  samples: {s['samples']}")
    return EXIT_OK
