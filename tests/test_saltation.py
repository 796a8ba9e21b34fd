"""The saltation matrix at the printed torque jump (drillsweep.kernel.tangent): the return map's
Jacobian against central finite differences of the return map, on a bouncing in-contact orbit
at 4000 m (5000 lbf, 150 RPM) whose gap crosses g = -eta every lobe passage. With the paper's
eta = 1 um the torque jump k_c (2/3 r_h) eta f is too small to matter (below 1e-5 of the scaled
Jacobian); with eta = 0.1 mm the Jacobian without the saltation term is off by 1.3e-3 (measured
before it was added), with it by about 1e-5."""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillsweep import periodic as PO
from drillsweep.simulate import resolve, simulate

LBF = 4.4482216152605
RPM = 2.0 * math.pi / 60.0


def central_differences(prob, u, h: float, columns=range(4)) -> np.ndarray:
    """Columns of dP/du by central differences of the one-passage return map, u_j +- h scale_j."""
    F = np.empty((4, 4))
    for j in columns:
        d = h * prob.scales[j]
        up, dn = u.copy(), u.copy()
        up[j] += d
        dn[j] -= d
        F[:, j] = (prob.evaluate(up, 1, False).point - prob.evaluate(dn, 1, False).point) / (2 * d)
    return F


def jacobian_error(eta: float, transition: str = "printed") -> tuple[float, int]:
    """|DP - FD| / |FD| (scaled) at the last lobe passage of a 600 s run, and the crossings of
    g = -eta in the return (counted on the jump of DP's phi_dot row: see below)."""
    p, s = resolve("frequency-sweep", None, F_b=5000.0 * LBF, omega_mr=150.0 * RPM, l_dp=4000.0,
                   eta=eta, transition=transition)
    s = s.replace(t_end=600.0, transient=500.0, classify=True, rtol=1e-10, atol=1e-12)
    run = simulate(p, settings=s, tangent=False)
    u = np.asarray(run.sections[-1, 1:], dtype=float)
    # the return map at a tighter tolerance: its differences' noise (rtol / step) is then 1e-7
    prob = PO.Problem(p, s.replace(rtol=1e-11, atol=1e-13))
    J = prob.evaluate(u, 1, True).jacobian
    F = central_differences(prob, u, 1e-4)
    sc = prob.scales
    Js, Fs = J * sc[None, :] / sc[:, None], F * sc[None, :] / sc[:, None]
    return float(np.linalg.norm(Js - Fs) / np.linalg.norm(Fs)), int(run.n_contact_losses)


def test_the_return_maps_jacobian_takes_the_torque_jump():
    err, losses = jacobian_error(1e-4)
    assert losses > 0                    # the window crosses the band edge
    assert err < 1e-4, err


@pytest.mark.parametrize("eta, transition", [(1e-6, "printed"), (1e-4, "continuous")])
def test_without_a_jump_worth_the_name_the_jacobian_agrees_too(eta, transition):
    err, _ = jacobian_error(eta, transition)
    assert err < 1e-4, err


def test_the_tangent_exponent_agrees_with_two_trajectories_on_a_bouncing_point():
    """The bit-bounce preset (printed transition, chaotic, the gap crossing g = -eta about once a
    second): the tangent exponent with the saltation against the two-trajectory one, which needs
    no Jacobian, within three combined standard errors (measured: 0.42 +- 0.11 and 0.38 +- 0.09
    1/s). A consistency check: at the paper's eta the saltation term is too small to move the
    exponent (test above)."""
    from drillsweep.lyapunov import two_trajectory

    kw = dict(t_end=300.0, transient=200.0, rtol=1e-10, atol=1e-12)
    r = simulate("bit-bounce", classify=True, **kw)
    two = two_trajectory("bit-bounce", **kw)
    assert r.bit_bounce and r.n_contact_losses > 50
    assert r.attractor.kind == "chaotic" and two.value > 0.1
    assert abs(r.lyapunov - two.value) < 3.0 * math.hypot(r.attractor.lyapunov_stderr, two.stderr)


def test_at_the_default_tolerance_the_bouncing_jacobian_is_the_tight_finite_difference():
    """The return map steps onto the torque jump (returnmap.step_to_band) instead of over it, so
    its Jacobian at the default rtol 1e-8 is the derivative of the map: the multipliers of the
    period-1 bouncing orbit at 4000 m, 5000 lbf, 120 RPM equal those of central differences at
    rtol 1e-10 to 1e-4 (measured 3e-5; stepping over the jump they were 1.2e-3 off,
    benchmarks/RESULTS.md "Floquet multipliers")."""
    p, s = resolve("frequency-sweep", None, F_b=5000.0 * LBF, omega_mr=120.0 * RPM, l_dp=4000.0)
    s = s.replace(t_end=1500.0, transient=1400.0, classify=True)
    run = simulate(p, settings=s, tangent=False)
    prob = PO.Problem(p, s)
    orbit = PO._shoot(prob, np.asarray(run.sections[-1, 1:], dtype=float), 1)
    assert orbit.converged and orbit.bit_bounce
    mu = np.sort_complex(np.linalg.eigvals(prob.evaluate(orbit.section_point, 1).jacobian))
    tight = PO.Problem(p, s.replace(rtol=1e-10, atol=1e-12))
    mu_fd = np.sort_complex(np.linalg.eigvals(central_differences(tight, orbit.section_point,
                                                                  1e-3)))
    assert np.max(np.abs(mu - mu_fd)) < 1e-4


def test_the_return_map_is_smooth_across_the_torque_jump_at_the_default_tolerance():
    """Deep in bit-bounce (15000 lbf, 2.9584 rad/s, the bit 10 mm off the formation) the return
    map stepped over the torque jump: at rtol 1e-8 its x column was 0.39 off its own central
    differences (so Newton and continuation stalled there at a residual of 1e-5). Stepping onto
    the jump (returnmap.step_to_band), P is smooth to the integration's accuracy and DP is its
    derivative: measured 2.4e-4 (scaled)."""
    p, s = resolve("frequency-sweep", None, F_b=15000.0 * LBF, omega_mr=2.958399674485056,
                   l_dp=4000.0)
    prob = PO.Problem(p, s)
    u = np.array([-0.0044025900773344865, -0.06843331457968986, 0.280277663925897,
                  2.492883759824863])        # a point of the bouncing branch there
    rm = prob.evaluate(u, 1, True)
    assert rm.ok and bool(rm.obs[PO.K.O_BOUNCE_FLAG])
    fd = central_differences(prob, u, 1e-6, columns=[0])[:, 0]
    err = np.linalg.norm((rm.jacobian[:, 0] - fd) * prob.scales[0] / prob.scales)
    assert err < 1e-2
