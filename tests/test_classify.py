"""Period detection on section points; the two-trajectory estimator's input checks (its values
are checked against the kernel's tangent in test_motion.py)."""

from __future__ import annotations

import numpy as np
import pytest

from drillsweep.classify import find_period
from drillsweep.lyapunov import two_trajectory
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


def test_two_trajectory_refuses_a_window_too_short():
    with pytest.raises(InputError, match="intervals"):
        two_trajectory("normal", t_end=2.0, transient=0.0, dt=0.5)
