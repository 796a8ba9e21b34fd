"""Command line: ``python -m drillsweep SUBCOMMAND ...``.

Bad input prints one line ``error: ...`` on stderr and exits 2, before any work or file is made.
A run whose integration failed exits 3. Heavy imports (numba, h5py) happen inside the commands,
so ``--help`` is instant.

The commands come in families, one module each, all built on :mod:`drillsweep.options`:
``cli_simulate`` (params, simulate), ``cli_sweep`` (length, frequency, attractors, merge, info),
``cli_map`` (map, basins, fractions), ``cli_escape`` (escape), ``cli_edge`` (edge), ``cli_periodic`` (continue, boundary; simulate's --shoot),
``cli_run`` (run: TOML specs of any of them) and ``cli_plot`` (plot). This module only assembles them.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from .errors import InputError
from .options import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, Parser


class _Version(argparse.Action):
    """``--version``: the installed version, looked up only when asked (importlib.metadata
    costs more than the rest of ``--help``)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show the version and exit"):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from ._version import __version__

        print(f"drillsweep {__version__}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    from . import cli_edge, cli_escape, cli_map, cli_periodic, cli_plot, cli_run, cli_simulate, cli_sweep

    parser = Parser(prog="drillsweep", description=(
        "Drill-string stick-slip and bit-bounce: simulate the two-DOF axial-torsional model and "
        "sweep drill-pipe length or rotary speed. All values SI unless a flag says otherwise."))
    parser.add_argument("--version", action=_Version)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    sub.required = True
    cli_simulate.add_commands(sub)
    cli_sweep.add_commands(sub)
    cli_map.add_commands(sub)
    cli_escape.add_commands(sub)
    cli_edge.add_commands(sub)
    cli_periodic.add_commands(sub)
    cli_run.add_commands(sub, build_parser)
    cli_plot.add_commands(sub)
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
