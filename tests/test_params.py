"""Parameters: the derived coefficients of Eqs. 1-22, and validation of what a user may pass.

Every refusal is a drillsweep.InputError whose message names the offending field and its value.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math

import naive
import pytest

from drillsweep import MATERIALS, InputError, Settings, derive, scenario, simulate
from drillsweep.params import rate_of_penetration
from drillsweep.units import N_PER_LBF

SCENARIOS = ["normal", "stick-slip", "bit-bounce", "stick-slip-bit-bounce", "length-sweep",
             "frequency-sweep"]
NOT_POSITIVE = [-1.0, 0.0]
NOT_FINITE = [math.nan, math.inf, -math.inf]


def base():
    return scenario("normal").params


@contextlib.contextmanager
def raises_naming(field, value, match=None):
    """pytest.raises(InputError) whose message names ``field`` and shows ``repr(value)``."""
    with pytest.raises(InputError, match=match) as info:
        yield info
    message = str(info.value)
    assert field in message, message
    assert repr(value) in message, message


# --- derived coefficients ------------------------------------------------------------------------

@pytest.mark.parametrize("name", SCENARIOS)
def test_derive_matches_the_equations(name):
    p = scenario(name).params
    got = derive(p).to_dict()
    want = naive.derive(p)
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-13), key


@pytest.mark.parametrize("name", SCENARIOS)
def test_coefficients_carry_the_model_constants(name):
    p = scenario(name).params
    c = derive(p)
    for key in ("c_a", "k_c", "F_b", "omega_mr", "s_0", "n_b", "mu_e", "mu_d", "zeta", "tau",
                "eps", "eta"):
        assert getattr(c, key) == getattr(p, key), key
    assert c.F_0 == pytest.approx(c.F_b + c.k_a * c.x_static, rel=1e-14)      # Eqs. 1, 4-5
    assert c.k_c * c.x_static == pytest.approx(c.F_b, rel=1e-15)             # Eq. 1


def test_normal_scenario_magnitudes():
    """Hand-checked magnitudes of Table 2 (paper materials)."""
    c = derive(base())
    assert c.m_BHA == pytest.approx(57_300, rel=1e-3)
    assert c.m_a == pytest.approx(87_800, rel=2e-3)
    assert c.k_a == pytest.approx(1.3228e6, rel=1e-3)
    assert c.c_t == pytest.approx(3.4766, rel=1e-3)
    assert c.delta_c == pytest.approx(1.4313e-3, rel=1e-4)


def test_rate_of_penetration_eq11():
    assert rate_of_penetration(22_381.5, 3.14159, 1.35e-8, -1.9e-4) == pytest.approx(
        1.35e-8 * 22_381.5 * math.sqrt(3.14159) - 1.9e-4, rel=1e-15)


@pytest.mark.parametrize("name", ["paper", "steel"])
def test_material_sets(name):
    p = base().with_materials(name)
    assert p.materials == name
    assert (p.rho, p.E, p.G) == (MATERIALS[name]["rho"], MATERIALS[name]["E"],
                                 MATERIALS[name]["G"])
    assert MATERIALS["paper"]["G"] == 10 * MATERIALS["steel"]["G"]


def test_replace_builds_a_new_object():
    p = base()
    q = p.replace(l_dp=780.0)
    assert q.l_dp == 780.0 and p.l_dp == 700.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.l_dp = 1.0  # type: ignore[misc]


# --- validation of Params ------------------------------------------------------------------------

LENGTHS_AND_DIAMETERS = ["l_BHA", "l_dp", "d_i", "d_e", "d_ci", "d_ce", "d_p"]
OPERATING = ["F_b", "omega_mr"]


@pytest.mark.parametrize("value", NOT_POSITIVE)
@pytest.mark.parametrize("field", LENGTHS_AND_DIAMETERS + OPERATING)
def test_non_positive_is_refused(field, value):
    with raises_naming(field, value, match="must be positive"):
        base().replace(**{field: value})


@pytest.mark.parametrize("value", NOT_FINITE, ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize("field", LENGTHS_AND_DIAMETERS + OPERATING + ["k_c", "c_a", "mu_e"])
def test_non_finite_is_refused(field, value):
    with raises_naming(field, value, match="must be finite"):
        base().replace(**{field: value})


@pytest.mark.parametrize("value", ["5", None, True, [1.0]])
def test_non_number_is_refused(value):
    with pytest.raises(InputError, match="F_b must be a number"):
        base().replace(F_b=value)


@pytest.mark.parametrize("field", ["rho_f", "mu_f", "C_A", "c_a", "s_0", "mu_e", "mu_d", "zeta",
                                   "tau"])
def test_negative_is_refused_where_zero_is_allowed(field):
    base().replace(**{field: 0.0})
    with raises_naming(field, -0.5, match="non-negative"):
        base().replace(**{field: -0.5})


@pytest.mark.parametrize("d_i", [0.127, 0.2])
def test_pipe_inner_diameter_must_be_below_outer(d_i):
    with raises_naming("d_i", d_i, match="d_e"):
        base().replace(d_i=d_i)


@pytest.mark.parametrize("d_ci", [0.2286, 0.3])
def test_collar_inner_diameter_must_be_below_outer(d_ci):
    with raises_naming("d_ci", d_ci, match="d_ce"):
        base().replace(d_ci=d_ci)


@pytest.mark.parametrize("d_p", [0.2286, 0.2])
def test_bit_must_be_wider_than_the_collars_eq22(d_p):
    """Eq. 22 divides by 2 r_h - d_ce = d_p - d_ce."""
    with raises_naming("d_p", d_p, match=r"Eq\. 22"):
        base().replace(d_p=d_p)


@pytest.mark.parametrize("n_b", [2.5, 1.0001])
def test_n_b_must_be_an_integer(n_b):
    with raises_naming("n_b", n_b, match="integer"):
        base().replace(n_b=n_b)
    assert base().replace(n_b=3.0).n_b == 3.0
    assert base().replace(n_b=3).n_b == 3


@pytest.mark.parametrize(("F_b", "omega_mr"), [
    (5000 * N_PER_LBF, 0.39),       # 5000 lbf: P < 0 below about 0.40 rad/s (MODEL-NOTES §3)
    (10 * N_PER_LBF, 5.23599),      # 10 lbf at 50 RPM
    (1.9e-4 / 1.35e-8, 1.0),        # exactly P = 0
])
def test_negative_rate_of_penetration_is_refused(F_b, omega_mr):
    with pytest.raises(InputError) as info:
        base().replace(F_b=F_b, omega_mr=omega_mr)
    message = str(info.value)
    assert "rate of penetration" in message
    assert f"F_b={F_b:g}" in message and f"omega_mr={omega_mr:g}" in message


def test_rate_of_penetration_threshold_at_5000_lbf():
    p = base().replace(F_b=5000 * N_PER_LBF, omega_mr=0.41)
    assert derive(p).P > 0 and derive(p).delta_c > 0


@pytest.mark.parametrize("field", ["foo", "L_dp", "omega"])
def test_replace_refuses_unknown_fields(field):
    with pytest.raises(InputError, match=f"unknown parameter field '{field}'"):
        base().replace(**{field: 1.0})


def test_unknown_material_set():
    with pytest.raises(InputError, match="unknown material set 'titanium'"):
        base().with_materials("titanium")


def test_replace_materials_applies_the_set():
    p = base().replace(materials="steel")
    assert (p.materials, p.rho, p.E, p.G) == ("steel", *MATERIALS["steel"].values())
    assert p.replace(materials="paper").G == MATERIALS["paper"]["G"]


def test_hand_set_moduli_are_labelled_custom():
    assert base().replace(G=1.0e11).materials == "custom"
    assert base().replace(materials="steel", G=5.0e11).materials == "custom"
    assert base().replace(G=MATERIALS["paper"]["G"]).materials == "paper"


def test_unknown_materials_label_is_refused_by_params():
    with pytest.raises(InputError, match="bogus"):
        base().replace(materials="bogus")
    with pytest.raises(InputError, match="custom"):
        dataclasses.replace(base(), G=1.0e11)       # labelled 'paper' with a foreign G


# --- validation of Settings and simulate() -------------------------------------------------------

@pytest.mark.parametrize(("t_end", "transient"), [(300.0, 300.0), (100.0, 250.0), (10.0, -1.0)])
def test_transient_must_lie_in_the_span(t_end, transient):
    with raises_naming("transient", transient, match="t_end"):
        Settings(t_end=t_end, transient=transient)


@pytest.mark.parametrize("value", [0.0, -1e-8, math.nan, math.inf])
@pytest.mark.parametrize("field", ["rtol", "atol", "t_end", "max_step", "stick_threshold"])
def test_settings_refuse_non_positive(field, value):
    with raises_naming(field, value, match="positive"):
        Settings(**{field: value, **({"transient": 0.0} if field == "t_end" else {})})


def test_settings_refuse_rtol_below_double_precision():
    with raises_naming("rtol", 1e-14):
        Settings(rtol=1e-14)
    Settings(rtol=1e-13)


@pytest.mark.parametrize(("field", "value"), [("max_steps", 0), ("max_steps", 10.5),
                                              ("max_peaks", 0), ("max_steps", True)])
def test_settings_refuse_bad_counts(field, value):
    with pytest.raises(InputError, match=field):
        Settings(**{field: value})


@pytest.mark.parametrize(("field", "value"), [("transition", "smooth"), ("method", "euler")])
def test_settings_refuse_unknown_choices(field, value):
    with pytest.raises(InputError, match=f"{value!r}"):
        Settings(**{field: value})


def test_settings_replace_refuses_unknown_fields():
    with pytest.raises(InputError, match="unknown setting 'tol'"):
        Settings().replace(tol=1e-6)


@pytest.mark.parametrize("state", [(0.0, 0.0, 0.0), (0.0, 0.0, math.nan, 0.0), "abcd", 3.0])
def test_simulate_refuses_bad_initial_states(state):
    with pytest.raises(InputError, match="initial state"):
        simulate("normal", t_end=1.0, transient=0.0, initial_state=state)


def test_simulate_refuses_unknown_changes_and_scenarios():
    with pytest.raises(InputError, match="'nope'"):
        simulate("nope")
    with pytest.raises(InputError, match="'rtl'"):
        simulate("normal", rtl=1e-6)
    with pytest.raises(InputError, match="phi_mr0"):
        simulate("normal", t_end=1.0, transient=0.0, phi_mr0=math.inf)
    with pytest.raises(InputError, match="l_dp"):
        simulate("normal", t_end=1.0, transient=0.0, l_dp=-3.0)
