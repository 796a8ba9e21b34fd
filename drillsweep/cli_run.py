"""The ``run`` command: sweeps, maps and single runs described in TOML files (sweeps/*.toml).

A TOML spec is translated into the same arguments the command line takes and parsed by the same
parser, so a spec and a command line mean exactly the same thing. All specs of a ``run`` are
resolved and validated before the first point is computed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Callable

from .errors import InputError
from .jobs import Job
from .options import EXIT_INTERRUPTED, EXIT_OK, add_run_options

#: build_parser of drillsweep.cli, handed over by add_commands (the full parser a spec is read by).
_PARSER_FACTORY: list[Callable[[], argparse.ArgumentParser]] = []


def add_commands(sub: argparse._SubParsersAction,
                 parser_factory: Callable[[], argparse.ArgumentParser]) -> None:
    _PARSER_FACTORY[:] = [parser_factory]
    p = sub.add_parser(
        "run", help="run sweeps described in a TOML file (sweeps/*.toml)",
        description="Run the sweeps of a TOML spec (any flag of length, frequency, simulate, "
                    "attractors, map, basins, fractions, escape or edge as a key; 'include' lists other specs). Every spec is validated "
                    "before anything runs.")
    p.add_argument("spec", metavar="SPEC.toml")
    p.add_argument("--dry-run", action="store_true",
                   help="print the points and an estimate of the work; run nothing")
    p.add_argument("--out-dir", default="results", metavar="DIR",
                   help="where relative 'out' paths of the specs go (results)")
    add_run_options(p)
    p.set_defaults(func=cmd_run)


#: The commands a spec may name with ``sweep = ...`` (each sets a ``job`` builder on its parser).
SPEC_KINDS = ("length", "frequency", "simulate", "attractors", "map", "basins", "fractions",
              "escape", "edge")
_RUN_KEYS = {"jobs", "resume", "overwrite", "quiet", "backend", "scheduler", "shard"}


def _spec_actions(kind: str) -> dict[str, argparse.Action]:
    """The TOML keys a spec of this kind takes (its command's long options as key names), each
    with its argparse action."""
    sub = next(a for a in _PARSER_FACTORY[0]()._actions
               if isinstance(a, argparse._SubParsersAction))
    return {opt[2:].replace("-", "_"): action for action in sub.choices[kind]._actions
            for opt in action.option_strings if opt.startswith("--") and opt != "--help"}


def _spec_to_argv(spec: dict, source: str) -> list[str]:
    """TOML keys become the command's flags: ``t_end = 1500`` -> ``--t-end 1500``; a list for a
    repeatable flag (``wob``, ``axis``, attractors' ``ic``) repeats it; a list of numbers for a
    state is written X,XDOT,PHI,PHIDOT."""
    kind = spec.get("sweep")
    if kind not in SPEC_KINDS:
        raise InputError(f"{source}: 'sweep' must be one of {', '.join(SPEC_KINDS)}, got {kind!r}")
    argv = [kind]
    actions = _spec_actions(kind)
    known = set(actions) - _RUN_KEYS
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
        elif isinstance(value, list) and isinstance(actions[key], argparse._AppendAction):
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
    from .cluster import shard_from_text

    specs = load_specs(args.spec, args.out_dir)
    parser = _PARSER_FACTORY[0]()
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
        if "jobs" in _spec_actions(argv[0]):           # the sweep kinds: run options pass on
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
    """The command's resolved Job (each command family sets ``job`` on its parsers)."""
    if getattr(args, "job", None) is None:
        raise InputError(f"unsupported command {args.command!r} in a spec")
    return args.job(args)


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
