"""drillsweep: drill-string stick-slip and bit-bounce, simulated and swept.

A two-degree-of-freedom axial-torsional model (after Christoforou & Yigit) with smoothed dry
friction and a smoothed contact switch, integrated by a numba-jitted adaptive Runge-Kutta-Fehlberg
4(5) stepper. Public names:

* :func:`simulate`, :class:`Result`, :class:`Settings`, :class:`Status` — one run;
* :class:`Params`, :func:`derive`, :class:`Coefficients`, :data:`MATERIALS` — the model in SI;
* :data:`SCENARIOS`, :func:`scenario` — the paper's Tables 1-8.
"""

from importlib.metadata import PackageNotFoundError, version

from .errors import InputError
from .params import MATERIALS, Coefficients, Params, derive
from .presets import SCENARIOS, Scenario, scenario
from .simulate import Result, Settings, Status, Trajectory, simulate

try:
    __version__ = version("drillsweep")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [
    "MATERIALS", "SCENARIOS", "Coefficients", "InputError", "Params", "Result", "Scenario",
    "Settings", "Status", "Trajectory", "__version__", "derive", "scenario", "simulate",
]
