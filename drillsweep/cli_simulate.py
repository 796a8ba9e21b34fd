"""The single-run commands: ``params`` (derived coefficients) and ``simulate`` (one run)."""

from __future__ import annotations

import argparse
import sys

from .errors import InputError
from .options import (
    EXIT_FAILED_POINTS, EXIT_OK, add_integration_options, add_model_options, add_phi_mr0,
    decided_span,
    emit_json, integration_changes, model_changes, non_negative_float, positive_float, state_tuple,
)


def add_commands(sub: argparse._SubParsersAction) -> None:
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
    add_phi_mr0(p)
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument("--save", default=None, metavar="FILE.h5",
                   help="write the sampled trajectory to HDF5")
    p.add_argument("--sample-dt", type=positive_float, default=1e-3, metavar="S",
                   help="sampling interval of --save [s] (1e-3)")
    p.add_argument("--sample-from", type=non_negative_float, default=0.0, metavar="S",
                   help="first sample time of --save [s] (0)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --save file")
    p.set_defaults(func=cmd_simulate, job=simulate_job)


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
    from .decide import run
    from .simulate import resolve
    from .store import check_writable, refuse_existing

    params, settings = resolve(args.scenario, **model_changes(args))
    changes = integration_changes(args)
    decided_span(changes, settings.t_end, settings.transient)
    if "t_end" in changes and "transient" not in changes and changes["t_end"] <= settings.transient:
        raise InputError(f"--t-end {changes['t_end']:g} s is not beyond the scenario's transient "
                         f"{settings.transient:g} s; give --transient too")
    settings = settings.replace(**changes)
    if args.save:
        if settings.horizon == "decide":
            raise InputError("--save samples one fixed span; give --horizon fixed with --save")
        refuse_existing(args.save, args.overwrite)
        check_writable(args.save)
    sampling = dict(sample_dt=args.sample_dt, sample_from=args.sample_from) if args.save else {}
    result = run(params, settings=settings, initial_state=args.ic or (0.0, 0.0, 0.0, 0.0),
                 phi_mr0=args.phi_mr0, **sampling)
    if args.save:
        _save_trajectory(args, result)
    orbit = result.periodic_orbit
    cycle = _stick_slip_cycle(result)
    if args.json:
        emit_json({"scenario": args.scenario, "materials": params.materials, **result.metrics(),
                   **({"periodic_orbit": orbit.to_dict()} if orbit is not None else {}),
                   **({"stick_slip_cycle": cycle.to_dict()} if cycle is not None else {}),
                   **({"decision": result.decision.to_dict()} if result.decision else {})})
    else:
        _print_summary(args.scenario, result)
        if orbit is not None:
            print(f"  {orbit.describe()}")
        if cycle is not None:
            print(f"  {cycle.describe()}")
    if not result.ok:
        print(f"error: integration failed at t = {result.t_reached:.6g} s: {result.status.message}",
              file=sys.stderr)
        return EXIT_FAILED_POINTS
    return EXIT_OK


def _stick_slip_cycle(result):
    """Why shooting found no orbit in stick-slip: the rotation number of the stick-slip cycle
    against the lobe passages (:func:`drillsweep.rotation.stick_slip_cycle`), or None when
    shooting converged, was not asked for, or the window has no stick-slip."""
    orbit = result.periodic_orbit
    if orbit is None or orbit.converged or not (result.ok and result.stick_slip):
        return None
    from .rotation import stick_slip_cycle

    return stick_slip_cycle(result)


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
    if r.decision is not None:
        print(f"  decided      {r.decision.describe()}")
    print(f"  steps        {r.steps} accepted, {r.rejected_steps} rejected, {r.wall_time:.3g} s wall")


def simulate_job(args: argparse.Namespace):
    """A ``simulate`` spec of ``run``: one run saved to its trajectory file."""
    from .jobs import Job, check_out
    from .simulate import resolve

    if not args.save:
        raise InputError("a 'simulate' spec needs 'save' (the trajectory file)")
    _, settings = resolve(args.scenario, **model_changes(args))
    settings = settings.replace(**integration_changes(args))
    check_out(args.save, args, resumable=False)
    return Job("simulate", args.save, f"simulate {args.scenario}", 1, settings.t_end, cmd_simulate)
