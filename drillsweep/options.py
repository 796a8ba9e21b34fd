"""Options shared by every command family: value parsers, option builders, exit codes.

Each ``cli_*`` module owns one family of commands and builds its parsers from these pieces;
``cli.py`` only assembles the families into one parser. Nothing here imports numba or h5py, so
``--help`` stays instant.
"""

from __future__ import annotations

import argparse
import json
from typing import Callable

from .errors import InputError
from .units import parse_number

EXIT_OK = 0
EXIT_INPUT = 2
EXIT_FAILED_POINTS = 3
EXIT_INTERRUPTED = 130


class Parser(argparse.ArgumentParser):
    """argparse that reports a usage mistake as an InputError (one line, exit 2)."""

    def error(self, message: str):  # type: ignore[override]
        raise InputError(f"{self.prog}: {message}")


# --- value parsers (argparse ``type=``); a bad value is reported as "argument --x: message" --------

def argtype(fn: Callable[[str], object]) -> Callable[[str], object]:
    """Let argparse show our message (it would replace a ValueError by 'invalid ... value')."""
    def wrapped(text: str) -> object:
        try:
            return fn(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    wrapped.__name__ = fn.__name__
    return wrapped


@argtype
def positive_float(text: str) -> float:
    value = parse_number(text)
    if value <= 0:
        raise InputError(f"expected a positive number, got {text!r}")
    return value


@argtype
def non_negative_float(text: str) -> float:
    value = parse_number(text)
    if value < 0:
        raise InputError(f"expected a non-negative number, got {text!r}")
    return value


@argtype
def finite_float(text: str) -> float:
    return parse_number(text)


def add_phi_mr0(p) -> None:
    """``--phi-mr0``: the rotary-table angle at t = 0 beside ``--ic`` (a stored state restarts
    exactly only with its table angle, e.g. a sweep point's final state and phi_mr_end)."""
    p.add_argument("--phi-mr0", type=finite_float, default=0.0, metavar="RAD",
                   help="rotary-table angle phi_mr at t = 0 [rad] (default 0)")


@argtype
def state_tuple(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    if len(parts) != 4:
        raise InputError(f"--ic takes four comma-separated numbers X,XDOT,PHI,PHIDOT, got {text!r}")
    return tuple(parse_number(p, "initial-state value") for p in parts)  # type: ignore[return-value]


@argtype
def assignment(text: str) -> tuple[str, float]:
    if "=" not in text:
        raise InputError(f"--set takes FIELD=VALUE in SI, got {text!r}")
    name, _, value = text.partition("=")
    return name.strip(), parse_number(value.strip(), f"value for {name.strip()}")


# --- shared options ------------------------------------------------------------------------------

def add_model_options(p: argparse.ArgumentParser, default_scenario: str | None,
                      wob: bool = True, speed: bool = True) -> None:
    """--scenario, --materials, --set, and a single --wob and --rpm / --omega if asked for."""
    from .presets import SCENARIOS

    if default_scenario is None:
        p.add_argument("--scenario", required=True, metavar="NAME",
                       help=f"parameter preset: {', '.join(SCENARIOS)}")
    else:
        p.add_argument("--scenario", default=default_scenario, metavar="NAME",
                       help=f"parameter preset (default {default_scenario}): {', '.join(SCENARIOS)}")
    p.add_argument("--materials", choices=("paper", "steel"), default=None,
                   help="material set for rho, E, G (default: the preset's, 'paper'; MODEL-NOTES §1)")
    p.add_argument("--set", dest="sets", action="append", default=[], type=assignment,
                   metavar="FIELD=VALUE", help="override a parameter field in SI, e.g. --set l_dp=780")
    if wob:
        p.add_argument("--wob", default=None, metavar="FORCE",
                       help="weight on bit: bare number in lbf, or with suffix lbf, kN, N")
    if speed:
        group = p.add_mutually_exclusive_group()
        group.add_argument("--rpm", type=positive_float, default=None, help="rotary speed [RPM]")
        group.add_argument("--omega", type=positive_float, default=None,
                           help="rotary speed omega_mr [rad/s]")


def model_changes(args: argparse.Namespace) -> dict[str, object]:
    """Parameter changes from --set, --wob, --rpm/--omega and --materials, in SI."""
    from .params import field_names
    from .units import parse_force, rpm_to_rad_s

    given_fields(args)                  # a field given twice is refused, not overridden
    changes: dict[str, object] = {}
    known = field_names() - {"materials"}
    for name, value in args.sets:
        if name not in known:
            raise InputError(f"unknown parameter field {name!r} in --set "
                             f"(known: {', '.join(sorted(known))})")
        changes[name] = value
    if getattr(args, "wob", None) is not None:
        changes["F_b"] = parse_force(args.wob)
    if getattr(args, "rpm", None) is not None:
        changes["omega_mr"] = rpm_to_rad_s(args.rpm)
    if getattr(args, "omega", None) is not None:
        changes["omega_mr"] = args.omega
    if args.materials is not None:
        changes["materials"] = args.materials
    return changes


def given_fields(args: argparse.Namespace) -> dict[str, str]:
    """The parameter fields the command line gives one value of, each with the option that does
    (``--set``, a single ``--wob``, ``--rpm`` / ``--omega``, a single ``--ldp``)."""
    given: dict[str, str] = {}
    options = [(name, f"--set {name}={value:g}") for name, value in args.sets]
    if getattr(args, "wob", None) is not None:
        options.append(("F_b", f"--wob {args.wob}"))
    if getattr(args, "rpm", None) is not None:
        options.append(("omega_mr", f"--rpm {args.rpm:g}"))
    if getattr(args, "omega", None) is not None:
        options.append(("omega_mr", f"--omega {args.omega:g}"))
    if isinstance(getattr(args, "ldp", None), float):
        options.append(("l_dp", f"--ldp {args.ldp:g}"))
    for name, how in options:
        if name in given:
            raise InputError(f"{name} is given twice, by {given[name]} and by {how}; give it once")
        given[name] = how
    return given


def refuse_given_twice(args: argparse.Namespace, swept: dict[str, str]) -> None:
    """An InputError if a field the command sweeps (field -> the option that sweeps it, e.g.
    ``{"l_dp": "--axis l_dp=100:200:50"}``) is also given one value: one of the two would be
    silently ignored."""
    given = given_fields(args)
    for name, how in swept.items():
        if name in given:
            raise InputError(f"{name} is given twice, by {how} and by {given[name]}; give it once")


def add_integration_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--t-end", type=positive_float, default=None, metavar="S",
                   help="simulated span [s] (default: the scenario's)")
    p.add_argument("--transient", type=non_negative_float, default=None, metavar="S",
                   help="discarded start [s]; analysis window is [transient, t_end]")
    p.add_argument("--rtol", type=positive_float, default=None, help="relative tolerance (1e-8)")
    p.add_argument("--atol", type=positive_float, default=None, help="absolute tolerance (1e-10)")
    p.add_argument("--max-step", type=positive_float, default=None, metavar="S",
                   help="largest step [s] (0.01)")
    p.add_argument("--stick-threshold", type=positive_float, default=None, metavar="RAD_S",
                   help="|phi_dot| below this counts as stuck [rad/s] (1e-3 = 10/eps)")
    p.add_argument("--transition", choices=("printed", "continuous"), default=None,
                   help="transition-band torque: Eq. 15 as printed, or continuous (MODEL-NOTES §3)")
    p.add_argument("--classify", action="store_true", default=None,
                   help="also classify the motion: lobe-passage section, Lyapunov exponent, "
                        "periodic / quasi-periodic / chaotic / regular, settled or not")
    p.add_argument("--settle", action="store_true", default=None,
                   help="stop early once the lobe passages repeat (a periodic orbit); the "
                        "window becomes whole periods there (docs/MODEL.md)")
    p.add_argument("--shoot", action="store_true", default=None,
                   help="after the run, converge the periodic orbit from the window's lobe "
                        "passages (Newton on the section map; implies --classify) and report its "
                        "period, Floquet multipliers and stability beside the window's values")
    p.add_argument("--method", choices=tuple(_methods()), default=None,
                   help="stepper (default rkf45, the paper's; see the README for which to choose)")
    p.add_argument("--horizon", choices=("fixed", "decide"), default=None,
                   help="fixed: one run over [0, t_end], observed over [transient, t_end] (the "
                        "paper's windows); decide: run in pieces of t_end - transient s until "
                        "the class is decided (converged onto a stable orbit found by shooting, "
                        "stuck, steady), at most t_end (default then 3000 s); implies --classify "
                        "(docs/MODEL.md)")


def _methods() -> tuple[str, ...]:
    """The stepper names, without importing numba (``--help`` stays instant)."""
    return ("rkf45", "rodas", "auto")


def refuse_options(args: argparse.Namespace, command: str, refused: dict[str, str],
                   pieces: str) -> None:
    """One line for an integration option that a command running its own pieces does not take
    (``refused``: option dest -> how to name it), and for ``--horizon decide`` (``pieces`` says
    what it runs instead)."""
    for key, what in refused.items():
        if getattr(args, key, None):
            raise InputError(f"{command} does not take {what}")
    if getattr(args, "horizon", None) == "decide":
        raise InputError(f"{command} runs {pieces}; give --horizon fixed")


def integration_changes(args: argparse.Namespace) -> dict[str, object]:
    changes: dict[str, object] = {}
    for name in ("t_end", "transient", "rtol", "atol", "max_step", "stick_threshold", "transition",
                 "method", "classify", "settle", "shoot", "horizon"):
        value = getattr(args, name, None)
        if value is not None:
            changes[name] = value
    if changes.get("shoot") or changes.get("horizon") == "decide":
        changes["classify"] = True          # the lobe passages shooting / deciding start from
    return changes


def decided_span(changes: dict[str, object], t_end: float, transient: float) -> None:
    """With ``--horizon decide`` and no ``--t-end``: the maximum span is
    :data:`drillsweep.settings.DECIDE_SPAN` (or the default span, if longer) and the pieces
    keep the default window t_end - transient (``--transient`` still sets them)."""
    if changes.get("horizon") == "decide" and "t_end" not in changes:
        from .settings import DECIDE_SPAN

        changes["t_end"] = max(DECIDE_SPAN, t_end)
        changes.setdefault("transient", changes["t_end"] - (t_end - transient))


def emit_json(obj: object) -> None:
    from .provenance import _jsonable

    print(json.dumps(_jsonable(obj), indent=2, allow_nan=False))


def int_at_least(flag: str, minimum: int) -> Callable[[str], int]:
    """The ``type=`` of an integer option ``flag`` that must be at least ``minimum`` (0 or 1)."""
    kind = "a non-negative integer" if minimum == 0 else "a positive integer"
    bound = "must be non-negative" if minimum == 0 else f"must be at least {minimum}"

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise InputError(f"{flag} takes {kind}, got {text!r}") from None
        if n < minimum:
            raise InputError(f"{flag} {bound}, got {n}")
        return n

    parse.__name__ = flag.lstrip("-").replace("-", "_")
    return argtype(parse)


jobs_count = int_at_least("--jobs", 1)


def add_run_options(p: argparse.ArgumentParser) -> None:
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
                   help="compute only share I of N into FILE.shard-I-of-N.h5 (about 1/N of "
                        "the points: a followed line stays whole, restarted points fill the "
                        "shares up); default from "
                        "SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT when set")


#: Default span of every point of a sweep or grid [s]: the paper's sweeps' 1500 s, with the last
#: 100 s analysed (the scenarios' own spans are in drillsweep.presets).
POINT_T_END, POINT_TRANSIENT = 1500.0, 1400.0


def add_point_options(p: argparse.ArgumentParser) -> None:
    """What every command of many points takes beside its own options: integration, stored
    peaks, the results file and how the points run; the default span of its points."""
    add_integration_options(p)
    p.add_argument("--max-peaks", type=int, default=None, metavar="N",
                   help="peaks of x and phi_dot stored per point (64)")
    p.add_argument("--out", default=None, metavar="FILE.h5",
                   help="results file (default: a name derived from the command)")
    add_run_options(p)
    p.set_defaults(t_end_default=POINT_T_END, transient_default=POINT_TRANSIENT)
