"""drillsweep.edge: bisection and edge tracking on a flow whose edge is known.

x' = x - x^3, y' = -y has attractors (±1, 0) and between their basins the line x = 0, on which
the saddle (0, 0) attracts: the edge state, with unstable exponent +1 and stable exponent -1.
The flow is solved exactly, so the only error is the bisection's. And the model's labels at
480 m (length-sweep, 5000 lbf): the smooth orbit and the zero start reach different attractors.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from drillsweep import edge as E
from drillsweep.errors import InputError

#: The smooth orbit at 500 m (`simulate --scenario length-sweep --wob 5000 --set l_dp=500 --shoot`).
SEED_500M = (0.0008876129798780993, 0.012946809666441527, 0.010462981482384524, 3.0899944503171777)


def _advance(z, dt):
    x0, y0 = float(z[0]), float(z[1])
    e = math.exp(dt)
    x = x0 * e / math.sqrt(1.0 - x0 * x0 + x0 * x0 * e * e)
    return np.array([x, y0 / e]), np.empty((0, 5))


def _label(z):
    return int(_advance(z, 30.0)[0][0] > 0.0)


def _distance(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))


def test_bisection_brackets_the_basin_boundary():
    br = E.bisect(_label, _distance, [-0.5, 1.0], [0.7, 1.0], tol=1e-9)
    assert br.width < 1e-9 and br.label_a == 0 and br.label_b == 1
    assert abs(br.a[0]) < 1e-9 and abs(br.b[0]) < 1e-9 and br.a[0] <= 0.0 < br.b[0]
    with pytest.raises(InputError):
        E.bisect(_label, _distance, [0.1, 1.0], [0.7, 1.0])


def test_tracking_follows_the_edge_to_the_edge_state():
    tr = E.track(_label, _advance, _distance, [-0.5, 1.0], [0.7, 2.0], rounds=10, dt=2.0,
                 tol=1e-8)
    assert tr.stop_reason == "" and len(tr.starts) == 10 and tr.duration == pytest.approx(20.0)
    # along the edge x = 0 the stable direction decays like exp(-t) onto the saddle (0, 0) ...
    assert np.linalg.norm(tr.starts[-1]) < 5e-8 + 2.0 * math.exp(-18.0)
    # ... and the bracket opens at the saddle's unstable exponent, +1
    assert np.allclose(tr.exponents[3:], 1.0, atol=1e-3)


def test_tracking_stops_when_the_label_is_not_kept_along_trajectories():
    def flaky(z):          # says 0 for every advanced state: not a property of the trajectory
        return 0 if abs(z[1] - 1.0) > 1e-12 and abs(z[1] - 2.0) > 1e-12 else _label(z)

    tr = E.track(flaky, _advance, _distance, [-0.5, 1.0], [0.7, 1.0], rounds=3, dt=1.0)
    assert tr.stop_reason.startswith("round 0") and len(tr.starts) == 0


def test_return_distances_find_the_period():
    t = np.arange(30.0)
    u = np.stack([np.cos(2 * math.pi * t / 3), np.sin(2 * math.pi * t / 3), 0 * t, 0 * t], axis=1)
    d = E.return_distances(np.column_stack([t, u]), np.ones(4), 6)
    assert d[2] < 1e-12 and d[5] < 1e-12 and np.all(d[[0, 1, 3, 4]] > 1.0)


def test_the_model_labels_the_restarted_fig9_attractors_apart():
    """At 480 m (5000 lbf) the smooth orbit is A and the zero start reaches the stick-slip B."""
    from drillsweep.periodic import Problem, _shoot, orbit_points
    from drillsweep.simulate import resolve
    from drillsweep.units import parse_force

    params, settings = resolve("length-sweep", None, l_dp=480.0, F_b=parse_force("5000lbf"))
    prob = Problem(params, settings)
    orbit = _shoot(prob, np.array(SEED_500M), 1)
    assert orbit.converged and orbit.stable and not orbit.stick_slip
    co = E.Coexistence(params, settings, orbit_points(prob, orbit))
    assert co.label(E.state_from_section(orbit.section_point)) == 0
    assert co.label(np.zeros(5)) == 1
    # the advance is the label's first piece: the same run, so the same state
    z1, _ = co.advance(np.zeros(5), co.piece)
    assert np.array_equal(z1, E._state(co.run(np.zeros(5), co.piece)))
