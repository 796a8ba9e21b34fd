"""The decided horizon (drillsweep.decide): a point runs until its class is decided.

The checks are against the dynamics, not against stored numbers: a point decided on an orbit
keeps converging onto that orbit at its leading multiplier's rate when run on; the decision
holds at a tighter tolerance; a fixed horizon is the plain simulate, bit for bit.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace

import h5py

import numpy as np
import pytest

from drillsweep import decide
from drillsweep.classify import section_scales
from drillsweep.errors import InputError
from drillsweep.periodic import Problem
from drillsweep.settings import Settings
from drillsweep.simulate import resolve, simulate

LBF = 4.4482216152605
RPM = 2.0 * math.pi / 60.0
#: 4000 m, 15000 lbf, 120 RPM: an in-contact orbit whose slowest decay time is ~300 s, so the
#: paper's fixed 1500 s window reads it ``regular``.
POINT = dict(l_dp=4000.0, F_b=15000.0 * LBF, omega_mr=120.0 * RPM)
DECIDE = dict(t_end=3000.0, transient=2900.0, classify=True, horizon="decide")


@pytest.fixture(scope="module")
def decided():
    return decide.run("frequency-sweep", shoot=True, **POINT, **DECIDE)


def test_settings_refuse_a_bad_horizon():
    with pytest.raises(InputError, match="unknown horizon 'long'"):
        Settings(horizon="long")
    with pytest.raises(InputError, match="needs classify"):
        Settings(horizon="decide")
    with pytest.raises(InputError, match="settle"):
        Settings(horizon="decide", classify=True, settle=True)


def test_fixed_horizon_is_the_plain_simulate():
    kw = dict(t_end=120.0, transient=100.0, classify=True, **POINT)
    a = decide.run("frequency-sweep", **kw)
    b = simulate("frequency-sweep", **kw)
    assert a.decision is None
    np.testing.assert_array_equal(a.final_state, b.final_state)
    np.testing.assert_array_equal(a.sections, b.sections)
    assert a.lyapunov == b.lyapunov and a.steps == b.steps


def test_a_converging_point_is_decided_periodic_on_a_stable_orbit(decided):
    d = decided.decision
    assert (d.kind, d.reason) == ("periodic", "orbit")
    assert decided.attractor.kind == "periodic" and decided.attractor.settled
    assert d.decided_at < 3000.0 and d.t_simulated < 3000.0     # stopped before the maximum
    assert d.orbit_distance <= decide.DISTANCE_NEAR
    orbit = decided.periodic_orbit
    assert orbit is not None and orbit.converged and orbit.stable
    assert d.period == orbit.crossings
    # the exponent of a decided orbit is its leading Floquet exponent
    assert decided.lyapunov == pytest.approx(math.log(orbit.max_multiplier) / orbit.period)
    # the observed window is whole periods of the orbit: its passages lie on the orbit
    c = decided.coefficients
    scales = section_scales(c.s_0, c.n_b, c.omega_mr)
    prob = Problem(decided.params, decided.settings)
    on = decide.distances(np.asarray(decided.sections)[:, 1:],
                          decide.orbit_points(prob, orbit), scales)
    assert on.max() < 1e-4


def test_the_distance_falls_at_the_leading_multipliers_rate(decided):
    """Run on from the start past the decision: the distance to the orbit at t + dt is the
    decided distance times exp(-sigma dt), within a factor of 3 (the next multipliers add)."""
    d, orbit = decided.decision, decided.periodic_orbit
    sigma = -math.log(orbit.max_multiplier) / orbit.period
    dt = 600.0
    on = simulate("frequency-sweep", t_end=d.decided_at + dt, transient=d.decided_at + dt - 100.0,
                  classify=True, **POINT)
    c = on.coefficients
    prob = Problem(on.params, on.settings)
    dist = decide.distances(np.asarray(on.sections)[-1:, 1:], decide.orbit_points(prob, orbit),
                            section_scales(c.s_0, c.n_b, c.omega_mr))[0]
    predicted = d.orbit_distance * math.exp(-sigma * (dt - 0.0))
    assert predicted / 3.0 < dist < predicted * 3.0
    assert d.orbit_eta == pytest.approx(math.log(d.orbit_distance / decide.DISTANCE_TARGET) / sigma)


def test_the_decision_holds_at_a_tighter_tolerance(decided):
    tight = decide.run("frequency-sweep", rtol=1e-10, atol=1e-12, **POINT, **DECIDE)
    assert (tight.decision.kind, tight.decision.period) == (decided.decision.kind,
                                                            decided.decision.period)
    assert tight.x_max == pytest.approx(decided.x_max, rel=1e-5)
    assert tight.stick_slip == decided.stick_slip and tight.bit_bounce == decided.bit_bounce


def test_a_short_maximum_span_leaves_the_point_undecided():
    r = decide.run("frequency-sweep", **POINT, **dict(DECIDE, t_end=600.0, transient=500.0))
    # the last 100 s window classifies it (here its transient reads chaotic: an escape
    # measurement, not the horizon, tells a chaotic transient from an attractor)
    assert not r.decision.early and r.decision.kind == r.attractor.kind
    assert r.decision.reason in ("chaotic", "quasi-periodic", "max-span")
    assert r.decision.t_simulated == pytest.approx(600.0)
    assert math.isfinite(r.lyapunov)          # the final window carries the tangent
    # ... and is FINAL_WINDOW long (a maximum span below it is refused)
    assert r.window_start == pytest.approx(600.0 - decide.FINAL_WINDOW)
    chaotic = dict(POINT, F_b=5000.0 * LBF, omega_mr=60.0 * RPM)    # chaotic to 3000 s
    longer = decide.run("frequency-sweep", **chaotic, **dict(DECIDE, t_end=900.0, transient=800.0))
    assert not longer.decision.early
    assert longer.window_start == pytest.approx(900.0 - decide.FINAL_WINDOW)
    assert longer.decision.pieces == 1 + math.ceil((900.0 - decide.FINAL_WINDOW) / 100.0)


def test_judge_stuck_and_steady():
    params, settings = resolve("frequency-sweep", **POINT, t_end=20.0, transient=0.0,
                               classify=True)
    piece = simulate(params, settings=settings)
    prob = Problem(params, settings)
    stuck = replace(piece, n_sections=0, sections=np.empty((0, 5)), stick_fraction=1.0)
    assert decide.judge(prob, stuck).reason == "stuck"
    loose = replace(stuck, stick_fraction=0.5)
    assert decide.judge(prob, loose) is None
    steady = replace(piece, x_min=piece.x_max, phidot_min=piece.phidot_max)
    assert decide.judge(prob, steady).reason == "steady"


def test_a_decided_map_stores_how_each_point_was_decided(tmp_path):
    from sweep_helpers import cli

    args = ["map", "--axis", "wob=15000:30000:15000", "--axis", "rpm=120:120:1", "--ldp", "4000",
            "--t-end", "1500", "--transient", "1400", "--horizon", "decide", "--out", "m.h5",
            "--quiet"]
    proc = cli(args, tmp_path)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "m.h5", "r") as f:
        g = f["map"]
        assert g["decision"].attrs["flag_meanings"].split()[1:] == [
            r.replace("-", "_") for r in decide.REASONS]
        reasons = [decide.REASONS[c] for c in g["decision"][()].ravel()]
        decided_at = g["decided_at"][()].ravel()
        for k, (wob, reason) in enumerate(zip((15000.0, 30000.0), reasons)):
            direct = decide.run("frequency-sweep", l_dp=4000.0, F_b=wob * LBF, omega_mr=120 * RPM,
                                **dict(DECIDE, t_end=1500.0, transient=1400.0))
            assert reason == direct.decision.reason
            assert decided_at[k] == direct.decision.decided_at
            assert g["x_max"][()].ravel()[k] == direct.x_max
    info = cli(["info", "m.h5", "--json"], tmp_path)
    summary = json.loads(info.stdout)["groups"][0]
    assert summary["decided"] == sum(r in decide.EARLY + ("chaotic", "quasi-periodic")
                                     for r in reasons)
    assert sum(summary["decisions"].values()) == 2
    from drillsweep.plot.style import grid_footer
    from drillsweep.store import read_grid

    footer = " ".join(grid_footer(read_grid(tmp_path / "m.h5")))
    assert "horizon decide: pieces of 100 s up to 1500 s" in footer
    assert f"{summary['decided']} of 2 decided" in footer and "analysis window" not in footer
    resumed = cli(args[:-1] + ["--resume"], tmp_path)   # nothing left to do
    assert resumed.returncode == 0, resumed.stderr


def test_without_t_end_the_decided_horizon_runs_to_its_default_span(tmp_path):
    from sweep_helpers import cli

    from drillsweep.settings import DECIDE_SPAN

    proc = cli(["simulate", "--scenario", "frequency-sweep", "--wob", "15000", "--rpm", "120",
                "--horizon", "decide", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    # the maximum span is DECIDE_SPAN and the pieces keep the preset's 100 s window
    assert out["t_end"] == DECIDE_SPAN
    assert out["t_end"] - out["transient"] == 100.0
    assert out["decision"]["decided"] and out["decision"]["t_simulated"] < DECIDE_SPAN
    bad = cli(["simulate", "--scenario", "normal", "--horizon", "decide", "--save", "t.h5"],
              tmp_path)
    assert bad.returncode == 2 and bad.stderr.count("\n") == 1 and "--horizon fixed" in bad.stderr


def test_decision_counts_count_only_decided_points_in_the_mask():
    from drillsweep.store.summary import decision_counts

    names = tuple(r.replace("-", "_") for r in decide.REASONS)
    codes = np.array([0, 6, 4, 0])                       # orbit, max-span, chaotic, orbit
    decided_at = np.array([700.0, np.nan, 3000.0, 900.0])
    mask = np.array([True, True, True, False])           # the last point failed
    d = decision_counts(codes, decided_at, names, mask)
    assert d["decided"] == 2 and d["decided_at_median"] == 1850.0
    assert d["decisions"]["orbit"] == 1 and d["decisions"]["max-span"] == 1
    assert d["decisions"]["chaotic"] == 1 and sum(d["decisions"].values()) == 3
    assert decision_counts(codes[1:2], decided_at[1:2], names, mask[:1])["decided_at_median"] is None


def test_a_maximum_span_below_the_final_window_is_refused(tmp_path):
    from sweep_helpers import cli

    proc = cli(["simulate", "--scenario", "normal", "--horizon", "decide", "--t-end", "300",
                "--transient", "200"], tmp_path)
    assert proc.returncode == 2
    err = proc.stderr.strip().splitlines()
    assert len(err) == 1 and "at least 500 s" in err[0] and "got 300 s" in err[0]
    with pytest.raises(InputError, match="at least 500 s"):
        Settings(horizon="decide", classify=True, t_end=499.0, transient=399.0)


def test_a_stick_slip_orbit_is_decided_at_its_return_maps_noise():
    """20278 lbf, 20 RPM at 4000 m: a stable stick-slip orbit of 2 passages (|mu| 0.71). Through
    its stick phases the return map wanders 1e-6-1e-5 (scaled) at rtol 1e-9, Newton stalls at
    50-260 rtol, and the point used to run to the maximum span as ``regular`` at 1e-9 while it was
    decided periodic at 1e-8. Decided on the orbit at both now, known to the map's noise."""
    point = dict(l_dp=4000.0, F_b=20277.77777779 * LBF, omega_mr=20.0 * RPM)
    d = {}
    for rtol in (1e-8, 1e-9):
        res = decide.run("frequency-sweep", rtol=rtol, atol=rtol / 100, **point, **DECIDE)
        d[rtol] = res.decision
        assert (res.decision.kind, res.decision.reason, res.decision.period) == (
            "periodic", "orbit", 2), rtol
        assert res.stick_slip
    assert d[1e-9].decided_at < 3000.0
    # the map's noise at the orbit is what let it converge: well above the shooting tolerance
    prob = Problem(*resolve("frequency-sweep", Settings(rtol=1e-9, atol=1e-11, classify=True),
                            **point))
    orbit, noise = decide._stable_orbit(prob, np.asarray(res.sections[-1][1:]), [2])
    assert orbit.converged and orbit.stable
    assert prob.tolerance < noise <= decide.ORBIT_NOISE
