"""Period detection on section points, and the two-trajectory Lyapunov estimate where the answer
is known: with the contact held closed (F_b / k_c = 40 mm >> s_0 = 1 mm) and friction and cutting
off (mu_e = mu_d = zeta = 0), the model is a damped linear torsional oscillator driving a damped
linear axial one, whose largest exponent is max(-c_a / 2 m_a, -c_t / 2 I_t) (both underdamped)."""

from __future__ import annotations

import numpy as np
import pytest

import drillsweep
from drillsweep import derive
from drillsweep.classify import find_period, lyapunov_two_trajectory
from drillsweep.errors import InputError


def cycle(p, n, noise, seed=0):
    rng = np.random.default_rng(seed)
    base = rng.normal(size=(p, 4))
    return np.array([base[i % p] for i in range(n)]) + noise * rng.normal(size=(n, 4))


@pytest.mark.parametrize("p", [1, 2, 3, 7])
def test_find_period_smallest_repeat(p):
    pts = cycle(p, 40, 1e-9)
    assert find_period(pts, 1e-6) == p
    assert find_period(pts, 1e-12) is None            # the noise exceeds the tolerance
    if p > 1:
        assert find_period(pts, 1e-6, p_max=p - 1) is None


def test_find_period_needs_repeats_and_checks_every_point():
    pts = cycle(5, 12, 0.0)
    assert find_period(pts, 1e-9) is None               # 12 < 3 * 5 points
    assert find_period(pts, 1e-9, min_repeats=1) == 5
    pts = cycle(2, 30, 0.0)
    pts[17, 2] += 1e-3                                  # one point off the cycle
    assert find_period(pts, 1e-6) is None
    # per-component tolerances: a big spread in phi_dot tolerated only when its tol allows
    pts = cycle(1, 20, 0.0)
    pts[:, 3] += np.linspace(0.0, 1e-4, 20)
    assert find_period(pts, [1e-9, 1e-9, 1e-9, 1e-3]) == 1
    assert find_period(pts, 1e-9) is None


def test_find_period_refuses_bad_input():
    with pytest.raises(InputError, match="shape"):
        find_period(np.zeros((5, 3)), 1e-6)
    with pytest.raises(InputError, match="tolerance"):
        find_period(np.zeros((5, 4)), 0.0)


def linear_case():
    return drillsweep.scenario("length-sweep").params.replace(
        F_b=1e6, mu_e=0.0, mu_d=0.0, zeta=0.0, l_dp=300.0)


def test_two_trajectory_exponent_of_the_linear_case_converges_to_the_damping():
    params = linear_case()
    c = derive(params)
    assert c.x_static > 20 * c.s_0                     # the contact stays closed
    expected = max(-c.c_a / (2 * c.m_a), -c.c_t / (2 * c.I_t))
    errors = []
    for t_end in (200.0, 600.0):
        est = lyapunov_two_trajectory(params, t_end=t_end, transient=50.0, rtol=1e-10,
                                      atol=1e-12, d0=1e-6)
        errors.append(abs(est.value - expected))
        r = drillsweep.simulate(params, t_end=t_end, transient=50.0)
        assert not r.bit_bounce and not r.stick_slip
    assert errors[1] < errors[0]                        # converges as the window grows
    assert errors[1] < 0.1 * abs(expected)


def test_two_trajectory_refuses_a_window_too_short():
    with pytest.raises(InputError, match="intervals"):
        lyapunov_two_trajectory("normal", t_end=2.0, transient=0.0, dt=0.5)
