"""drillsweep.multishoot: multiple shooting on the lobe-passage section.

A stable orbit (the smooth in-contact orbit of the length-sweep preset at 500 m, 5000 lbf, p = 1)
is found again with nodes at each of three passages. The saddle period-4 orbit of Fig 15's down
sweep at 15000 lbf, omega_mr = 5.204 rad/s (docs/REPRODUCTION.md, |mu| = 2.2642), taken two and
three times round (|mu| 5.13 and 11.6), is found by multiple shooting from seeds 3 % (scaled) off
it, where single shooting on P^8 lands on the stable period-4 orbit beside it and on P^12 stalls
(the seeds: the saddle's first point plus 0.03 x a standard normal draw x the scales,
numpy default_rng(0); benchmarks/RESULTS.md, "Multiple shooting and the edge state").
"""

from __future__ import annotations

import numpy as np
import pytest

from drillsweep import multishoot as MS
from drillsweep import periodic as PO
from drillsweep.errors import InputError
from drillsweep.simulate import resolve
from drillsweep.units import parse_force

#: The smooth orbit at 500 m (`simulate --scenario length-sweep --wob 5000 --set l_dp=500 --shoot`).
SEED_500M = (0.0008876129798780993, 0.012946809666441527, 0.010462981482384524, 3.0899944503171777)
#: The saddle p4 orbit at 15000 lbf, 5.204 rad/s, as single shooting found it from a followed run.
SADDLE_P4 = (0.0010642858228678653, -0.0397047798603864, 0.2665141947916674, 4.951799818703369)
#: Seeds 3 % off it: single shooting on P^8 reaches the stable p4 orbit, on P^12 stalls.
SEED_P8 = (0.0011183348689638491, -0.039208990407111795, 0.2772356071114361, 4.837550130580082)
SEED_P12 = (0.0010793663083641114, -0.03933166155837117, 0.26158535701290864, 4.850215810393089)


@pytest.fixture(scope="module")
def smooth():
    params, settings = resolve("length-sweep", None, l_dp=500.0, F_b=parse_force("5000lbf"))
    prob = PO.Problem(params, settings)
    return prob, PO._shoot(prob, np.array(SEED_500M) * 1.01, 1)


def test_a_stable_orbit_is_reproduced_with_a_node_at_each_passage(smooth):
    prob, single = smooth
    assert single.converged and single.stable
    seed = MS.nodes_from_point(prob, np.array(SEED_500M) * 1.01, 3)
    multi = MS._multishoot(prob, seed)
    assert multi.converged and multi.crossings == 3
    assert prob.scaled_norm(multi.section_point - single.section_point) < 2 * prob.tolerance
    # three passages of a period-1 orbit: the multipliers are the single ones cubed
    want = np.sort(single.multipliers_abs ** 3)
    assert np.allclose(np.sort(multi.multipliers_abs), want, rtol=1e-5)
    assert multi.x_max == pytest.approx(single.x_max, rel=1e-6)
    assert multi.period == pytest.approx(3 * single.period, rel=1e-9)


@pytest.fixture(scope="module")
def saddle():
    params, settings = resolve("frequency-sweep", None, F_b=parse_force("15000lbf"),
                               omega_mr=5.204)
    prob = PO.Problem(params, settings)
    orbit = PO._shoot(prob, np.array(SADDLE_P4), 4)
    assert orbit.converged and orbit.max_multiplier == pytest.approx(2.2642, abs=1e-3)
    return prob, PO.orbit_points(prob, orbit), orbit


def _distance(prob, u, points) -> float:
    return min(prob.scaled_norm(u - x) for x in points)


@pytest.mark.parametrize("laps, seed", [(2, SEED_P8), (3, SEED_P12)])
def test_a_saddle_missed_by_single_shooting_is_found_by_multiple_shooting(saddle, laps, seed):
    prob, points, orbit = saddle
    p = 4 * laps
    single = PO._shoot(prob, np.array(seed), p)
    assert not single.converged or _distance(prob, single.section_point, points) > 1.0
    multi = MS._multishoot(prob, MS.nodes_from_point(prob, np.array(seed), p))
    assert multi.converged and _distance(prob, multi.section_point, points) < prob.tolerance
    # the periodic QR of the p factors gives the saddle's multipliers to the power laps
    assert multi.max_multiplier == pytest.approx(orbit.max_multiplier ** laps, rel=1e-5)
    assert not multi.stable


def test_one_node_is_single_shooting(smooth):
    prob, single = smooth
    multi = MS._multishoot(prob, np.array(SEED_500M)[None, :] * 1.01)
    assert multi.converged and multi.iterations == single.iterations
    assert prob.scaled_norm(multi.section_point - single.section_point) < 1e-3 * prob.tolerance


def test_the_newton_matrix_is_block_cyclic():
    f = np.arange(2 * 16, dtype=float).reshape(2, 4, 4)
    a = MS.newton_matrix(f, np.ones(4))
    assert np.array_equal(a[:4, :4], f[0]) and np.array_equal(a[4:, 4:], f[1])
    assert np.array_equal(a[:4, 4:], -np.eye(4)) and np.array_equal(a[4:, :4], -np.eye(4))
    one = MS.newton_matrix(f[:1], np.array([1.0, 2.0, 4.0, 8.0]))
    assert np.allclose(one, (f[0] - np.eye(4)) * np.array([1, 2, 4, 8])[None, :]
                       / np.array([1, 2, 4, 8])[:, None])


def test_bad_nodes_are_an_input_error():
    with pytest.raises(InputError):
        MS.check_nodes(np.zeros((2, 3)))
    with pytest.raises(InputError):
        MS.check_nodes([[0.0, 0.0, 0.0, -1.0]])
    with pytest.raises(InputError):
        MS.check_nodes([[0.0, np.nan, 0.0, 1.0]])
