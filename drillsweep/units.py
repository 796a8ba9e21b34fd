"""The one place that knows non-SI units.

Everything inside drillsweep is SI (kg, m, s, N, N·m, rad, rad/s). Non-SI values appear only at
the edges — the paper's tables, the command line and plot labels — and are converted here, once,
through the named constants below.
"""

from __future__ import annotations

import math
import re

from .errors import InputError

#: Exact international pound-force [N/lbf]. Used for every WOB a *user* types in lbf.
N_PER_LBF = 4.4482216152605
#: The factor the paper's Tables 2-8 used to print their kN rows [N/lbf] (44.763 kN for 10,000 lb).
#: Presets take the tables' kN values as printed, so this factor is only documentation.
N_PER_LBF_PAPER_TABLES = 4.4763
#: Inch [m].
M_PER_IN = 0.0254
#: Revolutions per minute to rad/s.
RAD_S_PER_RPM = 2.0 * math.pi / 60.0
#: Pound per US gallon [kg/m³].
KG_M3_PER_LB_GAL = 119.826427
#: Centipoise [Pa·s].
PA_S_PER_CP = 1.0e-3

_FORCE_SUFFIX = {"lbf": N_PER_LBF, "lb": N_PER_LBF, "kn": 1.0e3, "n": 1.0}
_FORCE_RE = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([A-Za-z]*)\s*$")


def parse_number(text: str, what: str = "number") -> float:
    """A finite number typed by a user (SI unless the caller converts it); an InputError naming
    ``what`` otherwise."""
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"malformed {what} {text!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{what} must be finite, got {text!r}")
    return value


def parse_force(text: str) -> float:
    """Parse a weight on bit typed by a user into newtons.

    A bare number is lbf (as in the paper's text); the suffixes ``lbf``, ``kN`` and ``N``
    (case-insensitive) are accepted: ``5000``, ``5000lbf``, ``22.24kN``, ``22240N``.
    """
    m = _FORCE_RE.match(str(text))
    if not m:
        raise InputError(f"malformed force {text!r}: expected a number with optional lbf, kN or N")
    value = float(m.group(1))
    suffix = m.group(2).lower() or "lbf"
    if suffix not in _FORCE_SUFFIX:
        raise InputError(f"unknown force unit {m.group(2)!r} in {text!r}: use lbf, kN or N")
    return value * _FORCE_SUFFIX[suffix]


def lbf(value_n: float) -> float:
    """Newtons to lbf (exact factor), for labels and file attributes.

    Rounded to 9 decimals, so that a WOB typed as 15000 lbf reads back as 15000.0, not
    15000.000000000002 (the newton value is what the model uses and is stored exactly).
    """
    return round(value_n / N_PER_LBF, 9)


def rpm_to_rad_s(rpm: float) -> float:
    return rpm * RAD_S_PER_RPM


def rad_s_to_rpm(omega: float) -> float:
    return omega / RAD_S_PER_RPM
