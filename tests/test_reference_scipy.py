"""Short horizons of the full model: drillsweep.simulate against SciPy's DOP853 on tests/naive.py.

Two independent integrators (an 8th-order Dormand-Prince from SciPy, the kernel's RKF45) on two
independent right-hand sides (tests/naive.py, the jitted rhs) must land on the same final state.

Horizons are per scenario, because the bouncing transients amplify any difference between two
solutions by roughly an e-fold per second (the contact switch is only C0, and Eq. 15 as printed
even makes the torque jump at g = -eta): at rtol = 1e-11 both integrators agree to ~1e-9 after
a few seconds of bouncing but only to ~1e-5 after 10 s of the bit-bounce case. The stick-slip
case starts stuck, and sticking is stiff (an eigenvalue near -2e5 /s), which costs an explicit
SciPy integrator ~3e5 right-hand-side calls per stuck second; its horizon covers the first
stick, the first slip and the second stick.
"""

from __future__ import annotations

import functools

import naive
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from drillsweep import derive, scenario, simulate

RTOL = 1e-11
ATOL_DRILLSWEEP = 1e-13
ATOL_SCIPY = 1e-14
MAX_STEP = 1e-3
AGREEMENT = 1e-6

#: (scenario, transition, horizon [s])
CASES = [
    ("normal", "printed", 20.0),
    ("stick-slip", "printed", 0.45),            # stuck until 0.29 s, slips, sticks again at 0.37 s
    ("bit-bounce", "printed", 3.0),
    ("bit-bounce", "continuous", 3.0),
    ("stick-slip-bit-bounce", "printed", 8.0),
    ("stick-slip-bit-bounce", "continuous", 8.0),
    ("length-sweep", "printed", 8.0),           # Table 7 at l_dp = 780 m, the torsional resonance
    ("length-sweep", "continuous", 8.0),
]


@functools.cache
def reference(name, transition, t_end):
    """SciPy DOP853 on the naive right-hand side from a zero start (cached: tests/test_rosenbrock.py
    checks the other steppers against the same solutions)."""
    c = derive(scenario(name).params)
    continuous = transition == "continuous"
    sol = solve_ivp(lambda t, y: naive.rhs(t, y, c, 0.0, continuous), (0.0, t_end), np.zeros(4),
                    method="DOP853", rtol=RTOL, atol=ATOL_SCIPY)
    assert sol.status == 0, sol.message
    return sol


@pytest.mark.parametrize(("name", "transition", "t_end"), CASES,
                         ids=[f"{n}-{tr}-{t:g}s" for n, tr, t in CASES])
def test_final_state_agrees_with_scipy_dop853(name, transition, t_end):
    sol = reference(name, transition, t_end)
    result = simulate(name, t_end=t_end, transient=0.0, rtol=RTOL, atol=ATOL_DRILLSWEEP,
                      max_step=MAX_STEP, transition=transition)
    assert result.ok, result.status.message
    assert result.t_reached == t_end
    # the scale of each component: its largest magnitude along the reference trajectory
    scale = np.max(np.abs(sol.y), axis=1)
    deviation = np.abs(result.final_state - sol.y[:, -1]) / scale
    assert np.all(deviation < AGREEMENT), dict(zip(("x", "x_dot", "phi", "phi_dot"), deviation))


def test_reference_horizons_see_the_regimes():
    """The short horizons are not trivial: the bouncing cases lose contact, and the stick-slip
    case sticks and slips, within them."""
    for name, transition, t_end in CASES:
        r = simulate(name, t_end=t_end, transient=0.0, rtol=1e-9, atol=1e-12, max_step=MAX_STEP,
                     transition=transition)
        if name in ("bit-bounce", "stick-slip-bit-bounce"):
            assert r.bit_bounce and r.contact_loss_fraction > 0.1, name
        if name == "stick-slip":
            assert r.stick_slip and 0.2 < r.stick_fraction < 0.9
            assert r.phidot_max > 0.1    # it did slip
