"""The scenario presets reproduce the paper's numbers and MODEL-NOTES §1, §3 and §4.

* Tables 2-7 as SI presets: the WOBs are the tables' kN values, the materials are ``paper``.
* Section 4.1: the torsional natural frequency sqrt(k_t/I_t) of Table 7 is 9.4471 rad/s at
  l_dp = 780 m and 16.78 rad/s at 280 m with ``paper`` materials, sqrt(10) less with ``steel``.
* Section 3.2: mean twist ~7 rad (stick-slip) and ~0.11 rad (normal); MODEL-NOTES §1: 6.4 and
  0.125 rad with ``paper`` materials, ten times that with ``steel``.
* MODEL-NOTES §4: the verdicts of the four scenarios over their own analysis windows.
"""

from __future__ import annotations

import math

import pytest

import drillsweep
from drillsweep import derive, scenario, simulate
from drillsweep.units import N_PER_LBF_PAPER_TABLES

#: MODEL-NOTES §4: (stick_slip, bit_bounce) over each scenario's own window.
VERDICTS = {
    "normal": (False, False),
    "stick-slip": (True, False),
    "bit-bounce": (False, True),
    "stick-slip-bit-bounce": (True, True),
}


@pytest.fixture(scope="module")
def default_runs():
    """One run of each scenario over its own window (each well under a second)."""
    return {name: simulate(name) for name in VERDICTS}


# --- presets -------------------------------------------------------------------------------------

@pytest.mark.parametrize(("name", "kN", "lb"), [
    ("normal", 44.763, 10_000),
    ("stick-slip", 67.1445, 15_000),
    ("bit-bounce", 22.3815, 5_000),
    ("stick-slip-bit-bounce", 22.3815, 5_000),
    ("length-sweep", 22.3815, 5_000),
    ("frequency-sweep", 22.3815, 5_000),
])
def test_preset_wob_is_the_tables_kN_value(name, kN, lb):
    F_b = scenario(name).params.F_b
    assert F_b == pytest.approx(kN * 1e3, rel=1e-12)
    # the tables converted lbf with 4.4763 N/lbf, not the exact 4.4482 (MODEL-NOTES §3)
    assert F_b == pytest.approx(lb * N_PER_LBF_PAPER_TABLES, rel=1e-12)


@pytest.mark.parametrize(("name", "omega_mr", "l_dp", "d_e", "d_p", "n_b", "mu_e", "mu_d"), [
    ("normal", 5.23599, 700.0, 0.127, 0.4445, 1, 0.35, 0.3),            # Tables 2, 3
    ("stick-slip", 3.14159, 4000.0, 0.0889, 0.6604, 1, 0.35, 0.3),      # Tables 3, 4
    ("bit-bounce", 7.33038, 5000.0, 0.0889, 0.4445, 1, 0.35, 0.3),      # Tables 3, 5
    ("stick-slip-bit-bounce", 7.33038, 5000.0, 0.0889, 0.4445, 1, 0.6, 0.5),  # Table 6, §3.4
    ("length-sweep", 3.14159, 780.0, 0.168275, 0.31115, 3, 0.35, 0.3),  # Table 7, §4.1
    ("frequency-sweep", 3.14159, 4000.0, 0.168275, 0.31115, 3, 0.35, 0.3),  # Table 8, §4.2
])
def test_preset_tables(name, omega_mr, l_dp, d_e, d_p, n_b, mu_e, mu_d):
    p = scenario(name).params
    assert (p.omega_mr, p.l_dp, p.n_b, p.mu_e, p.mu_d) == (omega_mr, l_dp, n_b, mu_e, mu_d)
    assert p.d_e == pytest.approx(d_e, rel=1e-12)
    assert p.d_p == pytest.approx(d_p, rel=1e-12)
    assert p.l_BHA == 200.0
    # Table 1 and Table 3
    assert (p.e_1, p.e_2, p.eta, p.tau, p.eps) == (1.35e-8, -1.9e-4, 1e-6, 10.9, 1e4)
    assert (p.rho_f, p.mu_f, p.C_A, p.c_a, p.k_c, p.s_0, p.zeta) == (
        1497.83, 0.2, 1.7, 4000.0, 25e6, 1e-3, 0.1)


@pytest.mark.parametrize("name", list(drillsweep.SCENARIOS))
def test_presets_use_paper_materials(name):
    p = scenario(name).params
    assert p.materials == "paper"
    assert (p.rho, p.E, p.G) == (7850.0, 2.03e11, 7.8e11)


@pytest.mark.parametrize(("name", "t_end", "transient"), [
    ("normal", 300.0, 250.0), ("stick-slip", 300.0, 250.0), ("bit-bounce", 300.0, 250.0),
    ("stick-slip-bit-bounce", 100.0, 50.0),
])
def test_scenario_windows(name, t_end, transient, default_runs):
    sc = scenario(name)
    assert (sc.t_end, sc.transient) == (t_end, transient)
    r = default_runs[name]
    assert (r.settings.t_end, r.settings.transient) == (t_end, transient)
    assert r.ok and r.t_reached == t_end


def test_unknown_scenario():
    with pytest.raises(drillsweep.InputError, match="unknown scenario 'nope'.*stick-slip"):
        scenario("nope")


# --- Table 7: the torsional natural frequency (Section 4.1) --------------------------------------

def table7(l_dp, materials="paper"):
    return derive(scenario("length-sweep").params.replace(l_dp=l_dp).with_materials(materials))


def test_table7_torsional_frequency_at_780m():
    c = table7(780.0)
    assert math.sqrt(c.k_t / c.I_t) == c.omega_t
    assert round(c.omega_t, 4) == 9.4471
    # three times the table speed (to 0.3 %): the n_b = 3 resonance of Fig. 9
    assert c.omega_t == pytest.approx(3 * c.omega_mr, rel=3e-3)


def test_table7_torsional_frequency_at_280m():
    assert round(table7(280.0).omega_t, 2) == 16.78


@pytest.mark.parametrize("l_dp", [280.0, 780.0, 2750.0, 6000.0])
def test_steel_lowers_torsional_frequency_by_sqrt10(l_dp):
    """G/rho is ten times smaller for steel (MODEL-NOTES §1); I_t does not involve G."""
    paper, steel = table7(l_dp, "paper"), table7(l_dp, "steel")
    assert paper.omega_t / steel.omega_t == pytest.approx(math.sqrt(10.0), rel=1e-12)
    assert steel.I_t == paper.I_t and steel.k_a == paper.k_a and steel.m_a == paper.m_a


# --- mean twist (Section 3.2, MODEL-NOTES §1) ----------------------------------------------------

@pytest.mark.parametrize(("name", "ours", "paper"), [("stick-slip", 6.4, 7.0),
                                                      ("normal", 0.125, 0.11)])
def test_mean_twist(name, ours, paper, default_runs):
    twist = default_runs[name].twist_mean
    assert twist == pytest.approx(ours, rel=0.01)
    assert twist == pytest.approx(paper, rel=0.15)


@pytest.mark.parametrize(("name", "ours"), [("stick-slip", 6.4), ("normal", 0.125)])
def test_mean_twist_with_steel_is_ten_times_larger(name, ours):
    """The mean twist is ~ torque / k_t, and k_t ~ G: real steel misses the paper by 10x."""
    r = simulate(name, materials="steel")
    assert r.params.materials == "steel"
    assert r.twist_mean == pytest.approx(10 * ours, rel=0.05)


# --- the four verdicts (MODEL-NOTES §4) ----------------------------------------------------------

@pytest.mark.parametrize("name", list(VERDICTS))
def test_verdict_over_the_scenarios_own_window(name, default_runs):
    r = default_runs[name]
    assert (r.stick_slip, r.bit_bounce) == VERDICTS[name]


@pytest.mark.parametrize("name", list(VERDICTS))
def test_flags_match_the_time_fractions(name, default_runs):
    """A flag is raised exactly when its indicator is ever on; the fractions are consistent."""
    r = default_runs[name]
    assert 0.0 <= r.stick_fraction <= 1.0 and 0.0 <= r.contact_loss_fraction <= 1.0
    if not r.stick_slip:
        assert r.stick_fraction == 0.0
        assert r.phidot_min > r.settings.stick_threshold
    if not r.bit_bounce:
        assert r.contact_loss_fraction == 0.0
    if r.stick_slip:
        assert r.phidot_min < r.settings.stick_threshold


@pytest.mark.parametrize("fraction_of_omega", [None, 0.02])
@pytest.mark.parametrize("name", list(VERDICTS))
def test_verdict_does_not_depend_on_the_stick_threshold(name, fraction_of_omega):
    """The same verdicts for stick thresholds from 1e-3 rad/s to 2 % of omega_mr.

    MODEL-NOTES §4 says up to 5 %, but in the bit-bounce window the bit slows to
    |phi_dot| = 0.206 rad/s = 2.8 % of omega_mr (default settings), so 5 % would flag it stuck.
    """
    omega = scenario(name).params.omega_mr
    threshold = 1e-3 if fraction_of_omega is None else fraction_of_omega * omega
    r = simulate(name, stick_threshold=threshold)
    assert r.settings.stick_threshold == threshold
    assert (r.stick_slip, r.bit_bounce) == VERDICTS[name]


def test_normal_bounces_during_its_start_up():
    """MODEL-NOTES §4: the normal case bounces during its first ~200 s (hence its window)."""
    assert simulate("normal", t_end=200.0, transient=100.0).bit_bounce


def test_bit_bounce_is_a_long_transient():
    """MODEL-NOTES §4: the bit-bounce case stops bouncing after roughly 400-900 s."""
    r = simulate("bit-bounce", t_end=1600.0, transient=1500.0)
    assert r.ok
    assert not r.bit_bounce and r.contact_loss_fraction == 0.0
