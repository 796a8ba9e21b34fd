"""Sweep subcommands of the CLI (length, frequency, run, info)."""

from __future__ import annotations

import argparse


def add_commands(sub: argparse._SubParsersAction) -> None:
    """Register the sweep subcommands."""
