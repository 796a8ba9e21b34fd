"""Shooting on the lobe-passage section: the return map's Jacobian, the shot orbits, the refusals.

Points (regular, in contact, from MODEL-NOTES §6 and issue 11): the length-sweep preset at
l_dp = 300 m (Table 7, 5000 lb, 30 RPM) and the frequency-sweep preset's high-speed in-contact
branch, 15000 lb (Table 8's 67.1445 kN) at omega_mr = 20 rad/s, l_dp = 4000 m.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from drillsweep import kernel as K
from drillsweep import periodic as PO
from drillsweep.errors import InputError
from drillsweep.simulate import Settings, simulate

POINTS = {
    "300m": ("length-sweep", {"l_dp": 300.0}),
    "20rad_s": ("frequency-sweep", {"F_b": 67144.5, "omega_mr": 20.0}),
}
TIGHT = {"rtol": 1e-10, "atol": 1e-12}


@pytest.fixture(scope="module", params=sorted(POINTS))
def window_run(request):
    """A 1500 s run with the last 100 s classified: the seed a user would shoot from."""
    name, changes = POINTS[request.param]
    return simulate(name, settings=Settings(t_end=1500.0, transient=1400.0, classify=True, **TIGHT),
                    **changes)


def _scaled(prob, a):
    """A 4x4 matrix in the scaled variables of the residual norm."""
    return a * prob.scales[None, :] / prob.scales[:, None]


def _fd_jacobian(prob, u, p, rel=1e-6):
    """Central differences of the return map, step rel x each variable's scale."""
    out = np.empty((4, 4))
    for j in range(4):
        du = np.zeros(4)
        du[j] = rel * prob.scales[j]
        plus = prob.evaluate(u + du, p, jacobian=False)
        minus = prob.evaluate(u - du, p, jacobian=False)
        assert plus.ok and minus.ok
        out[:, j] = (plus.point - minus.point) / (2.0 * du[j])
    return out


@pytest.mark.parametrize("p", [1, 2])
def test_monodromy_matches_finite_differences(window_run, p):
    prob = PO.Problem(window_run.params, window_run.settings)
    u = window_run.sections[-1, 1:]
    rm = prob.evaluate(u, p)
    assert rm.ok
    jac = _scaled(prob, rm.jacobian)
    fd = _scaled(prob, _fd_jacobian(prob, u, p))
    assert np.max(np.abs(jac - fd)) / np.max(np.abs(fd)) < 1e-4


def test_multipliers_of_two_returns_are_the_squares(window_run):
    """DP^2(u*) = DP(P(u*)) DP(u*) at a fixed point: the same spectrum as DP(u*) squared."""
    orbit = PO.shoot_from_result(window_run)
    assert orbit.converged and orbit.crossings == 1
    prob = PO.Problem(window_run.params, window_run.settings)
    twice = np.linalg.eigvals(prob.evaluate(orbit.section_point, 2).jacobian)
    assert np.allclose(np.sort_complex(twice), np.sort_complex(orbit.multipliers ** 2),
                       rtol=0, atol=1e-7)


def test_determinant_is_the_phase_volume_change(window_run):
    """Liouville for a section map at a fixed point: det DP = exp(integral of div f over the
    period), div f = d x_ddot/d x_dot + d phi_ddot/d phi_dot, taken here on a sampled simulate run
    of one period from the orbit's point (independent of the kernel's fundamental matrix)."""
    orbit = PO.shoot_from_result(window_run)
    x, x_dot, theta, phi_dot = orbit.section_point
    dt = 1e-4
    r = simulate(window_run.params, settings=window_run.settings.replace(
        t_end=orbit.period, transient=0.0, classify=False, max_step=1e-3),
        initial_state=(x, x_dot, 0.0, phi_dot), phi_mr0=theta, sample_dt=dt)
    p = PO.Problem(window_run.params, window_run.settings).p.copy()
    p[K.P_PHI_MR0] = theta
    tr = r.trajectory
    jac = np.empty((4, 4))
    div = np.empty(tr.t.size)
    for i in range(tr.t.size):
        K.jacobian_matrix(tr.t[i], np.array([tr.x[i], tr.x_dot[i], tr.phi[i], tr.phi_dot[i]]), p,
                          jac)
        div[i] = jac[1, 1] + jac[3, 3]
    tail = orbit.period - tr.t[-1]            # the samples stop short of T by less than dt
    integral = np.trapezoid(div, tr.t) + tail * div[-1]
    det = np.prod(orbit.multipliers).real
    assert det == pytest.approx(math.exp(integral), rel=1e-4)


def test_shot_orbit_is_the_limit_of_a_long_simulation(window_run):
    """The shot section point equals the last lobe passage of a 5000 s run to 1e-6 (scaled,
    relative), and so does its period."""
    orbit = PO.shoot_from_result(window_run)
    assert orbit.converged and orbit.stable
    long_run = simulate(window_run.params, settings=window_run.settings.replace(
        t_end=5000.0, transient=4990.0))
    sec = long_run.sections
    prob = PO.Problem(window_run.params, window_run.settings)
    # the long run's last passage lies on the orbit: one of its p points
    points = [orbit.section_point] + [prob.evaluate(orbit.section_point, k, False).point
                                      for k in range(1, orbit.crossings)]
    err = min(prob.scaled_norm(q - sec[-1, 1:]) for q in points)
    assert err / prob.scaled_norm(orbit.section_point) < 1e-6
    assert sec[-1, 0] - sec[-1 - orbit.crossings, 0] == pytest.approx(orbit.period, rel=1e-6)


def test_shooting_converges_from_the_window_and_reports_one_period(window_run):
    orbit = PO.shoot_from_result(window_run)
    assert orbit.converged, orbit.reason
    assert orbit.residual < window_run.settings.rtol
    assert orbit.multipliers.shape == (4,)
    assert 0.9 < orbit.max_multiplier < 1.0
    # one period of the orbit: its extrema bracket the section point, in contact, no sticking
    x, _, theta, phi_dot = orbit.section_point
    assert orbit.x_min <= x <= orbit.x_max
    assert orbit.phidot_min <= phi_dot <= orbit.phidot_max
    assert orbit.twist_mean - orbit.twist_amplitude <= theta + 1e-12
    assert not orbit.stick_slip and not orbit.bit_bounce
    c = window_run.coefficients
    lobes = orbit.crossings * 2.0 * math.pi / c.n_b
    assert orbit.period == pytest.approx(lobes / c.omega_mr, rel=1e-2)


def test_a_multiple_of_the_period_is_reduced_to_the_least_one(window_run):
    prob = PO.Problem(window_run.params, window_run.settings)
    orbit4 = PO._shoot(prob, window_run.sections[-1, 1:], 4)
    assert orbit4.converged and orbit4.crossings == 4
    least = PO.minimal_period(prob, orbit4)
    assert least.crossings == 1
    assert np.allclose(least.multipliers_abs ** 4, np.sort(orbit4.multipliers_abs)[::-1][
        np.argsort(np.argsort(-least.multipliers_abs))], atol=1e-6)


def test_json_form_has_the_documented_keys(window_run):
    d = PO.shoot_from_result(window_run).to_dict()
    for key in ("converged", "crossings", "period", "section_point", "multipliers_abs", "stable",
                "residual"):
        assert key in d
    assert len(d["section_point"]) == 4 and len(d["multipliers_abs"]) == 4
    json.dumps(d, allow_nan=False)


def test_a_chaotic_window_is_refused():
    r = simulate("length-sweep", l_dp=780.0, classify=True)      # MODEL-NOTES §6: chaotic
    assert r.attractor.kind == "chaotic"
    orbit = PO.shoot_from_result(r)
    assert not orbit.converged and orbit.reason.startswith("chaotic seed")
    assert not orbit.stable
    assert PO.PeriodicOrbit.describe(orbit).startswith("no periodic orbit: chaotic seed")


def test_bad_input_is_an_input_error():
    r = simulate("normal", t_end=1.0, transient=0.0)
    with pytest.raises(InputError, match="classify"):
        PO.shoot_from_result(r)
    with pytest.raises(InputError, match="crossings"):
        PO.shoot(r.params, r.settings, (0.0, 0.0, 0.0, 5.0), 0)
    with pytest.raises(InputError, match="phi_dot"):
        PO.shoot(r.params, r.settings, (0.0, 0.0, 0.0, -1.0), 1)
    with pytest.raises(InputError, match="seed"):
        PO.shoot(r.params, r.settings, (0.0, math.nan, 0.0, 1.0), 1)


def test_a_return_that_never_comes_says_so(monkeypatch):
    """With t_max far below one lobe passage the kernel reports STATUS_NO_RETURN, and shoot
    turns it into its reason."""
    r = simulate("length-sweep", l_dp=300.0, classify=True)
    monkeypatch.setattr(PO, "RETURN_TIME_FACTOR", 1e-3)
    prob = PO.Problem(r.params, r.settings)
    assert prob.evaluate(r.sections[-1, 1:], 1).status == K.STATUS_NO_RETURN
    orbit = PO.shoot(r.params, r.settings, r.sections[-1, 1:], 1)
    assert not orbit.converged and orbit.reason.startswith("no return")


def test_a_stick_slip_orbit_converges_at_the_return_maps_noise_floor():
    """Through stick phases the return map's noise is above rtol (2-10 rtol at 50 RPM): at rtol
    1e-9 the damped Newton stalls there, within the tolerance, and that is the orbit; its largest
    multiplier is the finite-difference one (0.663525, benchmarks/RESULTS.md "Floquet")."""
    r = simulate("stick-slip", omega_mr=50 * 2 * math.pi / 60, classify=True, shoot=True,
                 rtol=1e-9)
    orbit = r.periodic_orbit
    assert orbit.converged and orbit.crossings == 12 and orbit.stick_slip
    assert orbit.max_multiplier == pytest.approx(0.663525, abs=1e-5)
    # the multipliers come from the periodic QR of the 12 one-passage factors: the stick phases'
    # contraction appears as it is, not as the explicit product's roundoff (about 1e-16)
    assert np.min(orbit.multipliers_abs) < 1e-30


@pytest.mark.parametrize("model, changes", [
    ("frequency-sweep", {"l_dp": 4000.0, "F_b": 20277.78 * 4.4482216152605,
                         "omega_mr": 20 * 2 * math.pi / 60}),           # sticks and bounces
    ("bit-bounce", {}),
])
def test_a_return_is_the_same_with_and_without_its_jacobian(model, changes):
    """The tangent rides along: the step control sees the state only, so P^p(u), its time and
    the observers are the same bit for bit with and without DP. Newton's halved trial steps are
    evaluated without DP on that ground (periodic._shoot)."""
    r = simulate(model, settings=Settings(t_end=200.0, transient=100.0, classify=True), **changes)
    prob = PO.Problem(r.params, r.settings)
    u = np.asarray(r.sections)[-1, 1:]
    for p in (1, 3):
        a, b = prob.evaluate(u, p), prob.evaluate(u, p, jacobian=False)
        assert a.ok and b.ok
        assert np.array_equal(a.point, b.point) and a.time == b.time
        assert np.array_equal(a.obs, b.obs)
