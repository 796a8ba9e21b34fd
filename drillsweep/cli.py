"""Command line: ``python -m drillsweep SUBCOMMAND ...``.

Bad input prints one line ``error: ...`` on stderr and exits 2, before any work or file is made.
A run whose integration failed exits 3. Heavy imports (numba, h5py) happen inside the commands,
so ``--help`` is instant.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Callable, Sequence

from .errors import InputError

EXIT_OK = 0
EXIT_INPUT = 2
EXIT_FAILED_POINTS = 3
EXIT_INTERRUPTED = 130


class _Parser(argparse.ArgumentParser):
    """argparse that reports a usage mistake as an InputError (one line, exit 2)."""

    def error(self, message: str):  # type: ignore[override]
        raise InputError(f"{self.prog}: {message}")


# --- value parsers (argparse ``type=``); a bad value is reported as "argument --x: message" --------

def _argtype(fn: Callable[[str], object]) -> Callable[[str], object]:
    """Let argparse show our message (it would replace a ValueError by 'invalid ... value')."""
    def wrapped(text: str) -> object:
        try:
            return fn(text)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    wrapped.__name__ = fn.__name__
    return wrapped


def _float(text: str, what: str = "number") -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"malformed {what} {text!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{what} must be finite, got {text!r}")
    return value


@_argtype
def positive_float(text: str) -> float:
    value = _float(text)
    if value <= 0:
        raise InputError(f"expected a positive number, got {text!r}")
    return value


@_argtype
def non_negative_float(text: str) -> float:
    value = _float(text)
    if value < 0:
        raise InputError(f"expected a non-negative number, got {text!r}")
    return value


@_argtype
def state_tuple(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    if len(parts) != 4:
        raise InputError(f"--ic takes four comma-separated numbers X,XDOT,PHI,PHIDOT, got {text!r}")
    return tuple(_float(p, "initial-state value") for p in parts)  # type: ignore[return-value]


@_argtype
def assignment(text: str) -> tuple[str, float]:
    if "=" not in text:
        raise InputError(f"--set takes FIELD=VALUE in SI, got {text!r}")
    name, _, value = text.partition("=")
    return name.strip(), _float(value.strip(), f"value for {name.strip()}")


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
    p.add_argument("--method", choices=tuple(_methods()), default=None,
                   help="stepper (default rkf45, the paper's; see the README for which to choose)")


def _methods() -> tuple[str, ...]:
    """The stepper names, without importing numba (``--help`` stays instant)."""
    return ("rkf45", "rodas", "auto")


def integration_changes(args: argparse.Namespace) -> dict[str, object]:
    changes: dict[str, object] = {}
    for name in ("t_end", "transient", "rtol", "atol", "max_step", "stick_threshold", "transition",
                 "method", "classify", "settle"):
        value = getattr(args, name, None)
        if value is not None:
            changes[name] = value
    return changes


def emit_json(obj: object) -> None:
    from .provenance import _jsonable

    print(json.dumps(_jsonable(obj), indent=2, allow_nan=False))


# --- commands ------------------------------------------------------------------------------------

def cmd_params(args: argparse.Namespace) -> int:
    from .params import derive
    from .simulate import resolve

    params, _ = resolve(args.scenario, **model_changes(args))
    coeffs = derive(params)
    out = {"scenario": args.scenario, "materials": params.materials, **coeffs.to_dict(),
           "params": params.to_dict()}
    if args.json:
        emit_json(out)
    else:
        print(f"scenario {args.scenario} (materials {params.materials}), SI units")
        for key, value in coeffs.to_dict().items():
            print(f"  {key:<10} {value:.6g}")
    return EXIT_OK


def cmd_simulate(args: argparse.Namespace) -> int:
    from . import cli_periodic
    from .simulate import resolve, simulate
    from .store import check_writable, refuse_existing

    params, settings = resolve(args.scenario, **model_changes(args))
    changes = {**integration_changes(args), **cli_periodic.shoot_changes(args)}
    if "t_end" in changes and "transient" not in changes and changes["t_end"] <= settings.transient:
        raise InputError(f"--t-end {changes['t_end']:g} s is not beyond the scenario's transient "
                         f"{settings.transient:g} s; give --transient too")
    settings = settings.replace(**changes)
    if args.save:
        refuse_existing(args.save, args.overwrite)
        check_writable(args.save)
    result = simulate(params, settings=settings, initial_state=args.ic or (0.0, 0.0, 0.0, 0.0),
                      sample_dt=args.sample_dt if args.save else None,
                      sample_from=args.sample_from)
    if args.save:
        _save_trajectory(args, result)
    orbit_json, orbit_line = cli_periodic.shoot_summary(result) if args.shoot else (None, None)
    if args.json:
        emit_json({"scenario": args.scenario, "materials": params.materials, **result.metrics(),
                   **({"periodic_orbit": orbit_json} if args.shoot else {})})
    else:
        _print_summary(args.scenario, result)
        if args.shoot:
            print(orbit_line)
    if not result.ok:
        print(f"error: integration failed at t = {result.t_reached:.6g} s: {result.status.message}",
              file=sys.stderr)
        return EXIT_FAILED_POINTS
    return EXIT_OK


def _save_trajectory(args: argparse.Namespace, result) -> None:
    from .store import write_trajectory

    spec = {"kind": "trajectory", "scenario": args.scenario, "params": result.params.to_dict(),
            "settings": result.settings.to_dict(), "initial_state": list(result.initial_state),
            "phi_mr0": result.phi_mr0, "sample_dt": args.sample_dt, "sample_from": args.sample_from}
    write_trajectory(args.save, result, args.scenario, spec, overwrite=args.overwrite)


def _print_summary(name: str, r) -> None:
    c = r.coefficients
    settled = (f" (settled on a repeat of {r.settle_period} lobe passages)" if r.settled_early
               else "")
    print(f"drillsweep simulate: {name}, materials {r.params.materials}, "
          f"window [{r.window_start:g}, {r.t_reached:g}] s{settled}, "
          f"status {r.status.name.lower()}")
    print(f"  WOB {c.F_b / 1e3:.4g} kN, omega_mr {c.omega_mr:.5g} rad/s, "
          f"omega_t {c.omega_t:.5g} rad/s, l_dp {r.params.l_dp:g} m")
    print(f"  stick-slip   {'yes' if r.stick_slip else 'no':<4} (stuck {100 * r.stick_fraction:.3g} % "
          "of the window)")
    print(f"  bit-bounce   {'yes' if r.bit_bounce else 'no':<4} (no contact "
          f"{100 * r.contact_loss_fraction:.3g} % of the window)")
    print(f"  x            [{1e3 * r.x_min:.4g}, {1e3 * r.x_max:.4g}] mm")
    print(f"  phi_dot      [{r.phidot_min:.4g}, {r.phidot_max:.4g}] rad/s")
    print(f"  twist        mean {r.twist_mean:.4g} rad, amplitude {r.twist_amplitude:.4g} rad")
    if r.settings.classify:
        print(f"  motion       {r.attractor.describe()}")
    print(f"  steps        {r.steps} accepted, {r.rejected_steps} rejected, {r.wall_time:.3g} s wall")


COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {}


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="drillsweep", description=(
        "Drill-string stick-slip and bit-bounce: simulate the two-DOF axial-torsional model and "
        "sweep drill-pipe length or rotary speed. All values SI unless a flag says otherwise."))
    parser.add_argument("--version", action="version", version=f"drillsweep {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("params", help="print the derived coefficients of a scenario (SI)",
                       description="Print the coefficients of Eqs. 1-22 for a scenario.")
    add_model_options(p, None)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(func=cmd_params)

    p = sub.add_parser("simulate", help="simulate one scenario and report its metrics",
                       description="Simulate one parameter set from a zero (or --ic) start and "
                                   "report metrics over the analysis window.")
    add_model_options(p, None)
    add_integration_options(p)
    p.add_argument("--ic", type=state_tuple, default=None, metavar="X,XDOT,PHI,PHIDOT",
                   help="initial state in SI (m, m/s, rad, rad/s); default zeros")
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--save", default=None, metavar="FILE.h5",
                   help="write the sampled trajectory to HDF5")
    p.add_argument("--sample-dt", type=positive_float, default=1e-3, metavar="S",
                   help="sampling interval of --save [s] (1e-3)")
    p.add_argument("--sample-from", type=non_negative_float, default=0.0, metavar="S",
                   help="first sample time of --save [s] (0)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --save file")
    p.set_defaults(func=cmd_simulate)

    from . import cli_periodic, cli_plot, cli_sweep

    cli_periodic.add_shoot_option(p)
    cli_sweep.add_commands(sub)
    cli_plot.add_commands(sub)
    cli_periodic.add_commands(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        return args.func(args)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:          # output piped into head & co.: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
