"""Resolved units of work: a command line (or a TOML spec) becomes a :class:`Job` that is
validated before anything runs; sweeps of every kind then run through :func:`execute_sweep`."""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .errors import InputError
from .options import (
    EXIT_FAILED_POINTS,
    EXIT_INTERRUPTED,
    EXIT_OK,
    decided_span,
    integration_changes,
)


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


def run_job(args: argparse.Namespace) -> int:
    """The ``func`` of every command that resolves into a Job (its parser's ``job`` builder,
    which ``run`` calls too): resolve, validate, then execute."""
    return args.job(args).execute(args)


def settings_for(args: argparse.Namespace, base_settings):
    changes = integration_changes(args)
    decided_span(changes, args.t_end_default, args.transient_default)
    if "t_end" in changes and "transient" not in changes and \
            changes["t_end"] <= args.transient_default:
        raise InputError(f"--t-end {changes['t_end']:g} s is not beyond the default transient "
                         f"{args.transient_default:g} s; give --transient too")
    changes.setdefault("t_end", args.t_end_default)
    changes.setdefault("transient", args.transient_default)
    if getattr(args, "max_peaks", None) is not None:
        changes["max_peaks"] = args.max_peaks
    return base_settings.replace(**changes)


def check_out(out: str, args: argparse.Namespace, resumable: bool = True) -> None:
    """Refuse an output that exists (unless resuming or overwriting) or cannot be written."""
    from .store import check_writable

    if getattr(args, "dry_run", False):
        return                      # run --dry-run writes nothing; --out-dir may not exist yet
    check_writable(out)
    exists = Path(out).exists()
    resume = getattr(args, "resume", False) or getattr(args, "run_resume", False)
    if resume and not exists:   # the same for every command: start fresh, and say so
        print(f"--resume: {out} does not exist yet; starting it fresh", file=sys.stderr)
        args.resume = args.skip = False
        return
    if getattr(args, "run_resume", False):    # run --resume: continue what exists
        args.resume = resumable
        args.skip = not resumable             # a trajectory file is complete once it exists
        return
    if exists and not (getattr(args, "resume", False) or getattr(args, "overwrite", False)):
        hint = "--resume to continue it or --overwrite" if resumable else "--overwrite"
        raise InputError(f"{out} already exists; pass {hint} to replace it")


def resolve_out(args: argparse.Namespace, default: str) -> str:
    """The output file of a sweep or grid command: ``--out`` (else ``default``), the shard's
    file under ``--shard I/N`` (``args.shard_share`` set for the file's attributes), checked
    writable and not clobbered; ``--backend dask`` must be installed."""
    from .cluster import shard_from_text, shard_path

    args.shard_share = shard_from_text(args.shard)
    if args.backend == "dask":
        from .cluster import _need_dask

        _need_dask()
    out = args.out or default
    if args.shard_share is not None:
        out = shard_path(out, args.shard_share)
    check_out(out, args)
    return out


def make_backend(args: argparse.Namespace):
    """The backend ``--backend`` and ``--jobs`` name (sweep.ThreadBackend, sweep.LocalBackend or
    cluster.DaskBackend)."""
    from .sweep import LocalBackend, ThreadBackend, default_jobs

    n_jobs = args.jobs or default_jobs()
    if args.backend == "dask":
        from .cluster import DaskBackend

        return DaskBackend(args.scheduler, n_jobs)
    if args.backend == "threads":
        return ThreadBackend(n_jobs)
    return LocalBackend(n_jobs)


def execute_sweep(spec, out: str, args: argparse.Namespace, create: Callable[[], object],
                  finish: Callable[[object], None] | None = None) -> int:
    """Run the points of ``spec`` not yet done in ``out`` on the backend ``args`` names.

    ``create()`` makes the empty file (a :class:`store.SweepFile`) unless resuming; ``finish``
    runs once every point is done (analyses that need all points: basins, fractions)."""
    from .provenance import canonical_json, command_line, now_utc, spec_hash
    from .store import SweepFile
    from .sweep import run_sweep

    spec_dict = spec.to_dict()
    if args.resume:
        writer = SweepFile.open_resume(out, spec_hash(spec_dict), canonical_json(spec_dict))
    else:
        if args.overwrite:
            Path(out).unlink(missing_ok=True)
        writer = create()
    backend = make_backend(args)
    with writer:
        writer.append_history(f"{now_utc()} {command_line()}")
        try:
            if getattr(spec, "mapper", None) is not None:
                spec = _mapped(spec, writer, backend, args)
            outcome = run_sweep(spec, writer, backend=backend, quiet=args.quiet,
                                shard=args.shard_share, label=Path(out).name)
        except KeyboardInterrupt:
            writer.append_history(f"{now_utc()} interrupted")
            print(f"error: interrupted; finished points are in {out}; continue with --resume",
                  file=sys.stderr)
            return EXIT_INTERRUPTED
        if finish is not None and outcome.complete:
            finish(writer)
    print(f"{outcome.summary}; {outcome.n_computed} computed now; wrote {out}", file=sys.stderr)
    if outcome.failed:
        for group, where, reason in outcome.failed:
            print(f"error: {group} at {where}: {reason}", file=sys.stderr)
        print(f"error: {len(outcome.failed)} point(s) failed (recorded with their status)",
              file=sys.stderr)
        return EXIT_FAILED_POINTS
    return EXIT_OK




def _mapped(spec, writer, backend, args: argparse.Namespace):
    """A mapped grid's stages before its points (drillsweep.mapper): the atlas, learnt or read
    back, then the escape of its chaotic attractors (drillsweep.transients; shard 0 only under
    --shard: a merge takes shard 0's file first)."""
    from . import transients
    from .mapper import with_atlas

    spec = with_atlas(spec, writer, backend, args.quiet)
    if spec.escape is not None and (args.shard_share is None or args.shard_share[0] == 0):
        transients.run(spec, writer, backend, args.quiet)
    return spec


def file_attributes(spec, sweep: str, title: str, shard: tuple[int, int] | None = None
                    ) -> dict[str, object]:
    """The root attributes of a results file of points (a sweep, map or grid): provenance, the
    spec, how every point was computed, and which share it holds under ``--shard``."""
    import json

    from .classify import attributes as classify_attributes
    from .provenance import canonical_json, root_attributes

    s = spec.settings
    root = root_attributes(spec.to_dict(), title)
    root.update({
        "kind": "sweep", "sweep": sweep, "scenario": spec.scenario,
        "materials": spec.base.materials, "t_end": s.t_end, "transient": s.transient,
        "rtol": s.rtol, "atol": s.atol, "max_step": s.max_step,
        "stick_threshold": s.stick_threshold, "transition": s.transition,
        "method": s.method, "max_peaks": s.max_peaks, "classify": int(s.classify),
        "shoot": int(s.shoot),
        **classify_attributes(s),
        "initial_state": list(spec.initial_state),
        "params_json": canonical_json(spec.base.to_dict()),
        "groups_json": json.dumps(spec.group_names()),
        "history": "",
    })
    if shard is not None:
        from .sweep import SHARD_SPLIT

        root["shard_index"], root["shard_count"] = shard
        root["shard_split"] = SHARD_SPLIT
    return root
