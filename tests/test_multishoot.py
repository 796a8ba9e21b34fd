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


# --- nodes between the lobe passages: at the contact band -----------------------------------------

def test_maps_between_phase_sections_compose_to_the_lobe_passage(smooth):
    """P from the section to the phase o, then from o back to the section, is P (to the
    integration's accuracy), and the Jacobians chain: DP = D2 D1."""
    prob, orbit = smooth
    u = orbit.section_point
    lobe = 2.0 * np.pi / prob.coefficients.n_b
    full = prob.evaluate(u, 1)
    for o in (0.3 * lobe, 0.7 * lobe):
        a = prob.evaluate(u, 1, phase_out=o)
        b = prob.evaluate(a.point, 1, phase_in=o)
        assert abs(a.time + b.time - full.time) < 1e-9
        assert prob.scaled_norm(b.point - full.point) < 1e-7
        assert np.abs(b.jacobian @ a.jacobian - full.jacobian).max() < 1e-5


def test_a_layout_counts_its_lobe_passages():
    lobe = 2.0 * np.pi / 3.0
    assert MS.NodeLayout.passages(4).lobe_passages(lobe) == 4
    # 0 -> 0.5 -> 1.5 -> (next lobe) 0 -> 1.0 of the lobe after next (2 passages of 1.0) -> 0:
    # 0.5 + 1.0 + (lobe - 1.5) + (lobe + 1.0) + (lobe - 1.0) = 3 lobes
    assert MS.NodeLayout((0.0, 0.5, 1.5, 0.0, 1.0), (1, 1, 1, 2, 1)).lobe_passages(lobe) == 3


#: The period-3 edge state at 400 m (5000 lbf, length-sweep), a passage of the edge trajectory
#: near it (tests/test_edge_cli.py, EDGE_400M).
EDGE_400M = (0.0024449299433526085, 0.0033225728731295485, -0.03240669033574051,
             2.8761686149278907)


def test_nodes_at_the_contact_band_converge_where_nodes_at_the_passages_stall():
    """The 400 m edge state crosses the contact band ten times a revolution (five contact
    losses, one per lobe passage and two more). At rtol 1e-10 multiple
    shooting with a node at each passage stalls (residual ~1e-8, the map's roughness across the
    band); with nodes at the band's crossings as well (13 nodes) it converges to the tolerance:
    the saddle, |mu|max 1.2652."""
    params, settings = resolve("length-sweep", None, l_dp=400.0, F_b=parse_force("5000lbf"))
    prob = PO.Problem(params, settings.replace(rtol=1e-10, atol=1e-12))
    nodes, layout = MS.band_nodes(prob, np.array(EDGE_400M), 3)
    assert layout.size == 13 and layout.lobe_passages(2.0 * np.pi / 3.0) == 3
    assert list(layout.phases).count(0.0) == 3 and set(layout.crossings) == {1}
    banded = MS._multishoot(prob, nodes, 20, layout)
    assert banded.converged and banded.crossings == 3 and banded.residual < 1e-10
    assert abs(banded.max_multiplier - 1.2652) < 1e-3 and not banded.stable
    passages = MS._multishoot(prob, MS.nodes_from_point(prob, np.array(EDGE_400M), 3), 20)
    assert not passages.converged and passages.residual > 1e-9
