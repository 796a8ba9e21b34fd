"""Shared by the benchmark scripts: the machine line and section-wise updates of RESULTS.md."""

from __future__ import annotations

import os
import platform
import re
import subprocess
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"
ROOT = RESULTS.parent.parent


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            return next(line.split(":", 1)[1].strip() for line in fh
                        if line.startswith("model name"))
    except (OSError, StopIteration):
        return "unknown CPU"


def machine() -> str:
    """CPU model, cores and the versions that shape the numbers."""
    import numba

    from drillsweep import __version__
    return (f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numba {numba.__version__}, drillsweep {__version__}, {time.strftime('%Y-%m-%d')}")


def git(*args: str) -> str:
    """A git command's output in the repository ('' without git)."""
    try:
        return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                              check=False).stdout.strip()
    except OSError:
        return ""


def machine_info(watched: str = "drillsweep") -> dict:
    """The machine, versions, commit (dirty when ``watched`` has uncommitted changes), time and
    load average, as a dict for a benchmark's report."""
    import numba
    import numpy as np
    import scipy

    return {"cpu": cpu_model(), "cores": os.cpu_count(), "python": platform.python_version(),
            "numba": numba.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "commit": git("rev-parse", "--short", "HEAD"),
            "dirty": bool(git("status", "--porcelain", "--", watched)),
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "load": os.getloadavg()[0]}


def add_write_flags(parser, what: str, default: bool | None = None) -> None:
    """``--write`` / ``--no-write`` (dest ``write``): whether to write ``what`` into RESULTS.md;
    ``default`` None lets the script decide (usually: yes for a full run, no for --quick)."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--write", dest="write", action="store_true", default=default,
                       help=f"write {what} (default for a full run)")
    group.add_argument("--no-write", dest="write", action="store_false")


def write_section(title: str, text: str) -> None:
    """Replace (or append) the ``## title`` section of RESULTS.md, keeping the others."""
    old = RESULTS.read_text() if RESULTS.exists() else "# Benchmark results\n"
    pattern = re.compile(rf"^## {re.escape(title)}\n.*?(?=^## |\Z)", re.S | re.M)
    section = f"## {title}\n\n{text.strip()}\n\n"
    new = pattern.sub(lambda _: section, old) if pattern.search(old) else old.rstrip() + "\n\n" + section
    RESULTS.write_text(new)
