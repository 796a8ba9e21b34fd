"""simulate --shoot and the continue command (subprocesses), and the continuation itself."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from drillsweep import periodic as PO
from drillsweep.simulate import Settings, simulate
from drillsweep.store import read_branch

ORBIT_KEYS = {"converged", "crossings", "period", "section_point", "multipliers_abs", "stable",
              "residual"}


def drillsweep(*args, cwd):
    return subprocess.run([sys.executable, "-m", "drillsweep", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300, check=False)


def assert_one_line_error(stderr, *fragments):
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert "Traceback" not in stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def test_simulate_shoot_json_carries_the_periodic_orbit(tmp_path):
    proc = drillsweep("simulate", "--scenario", "length-sweep", "--set", "l_dp=300", "--shoot",
                      "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    orbit = out["periodic_orbit"]
    assert ORBIT_KEYS <= set(orbit)
    assert orbit["converged"] is True and orbit["stable"] is True and orbit["crossings"] == 1
    assert len(orbit["section_point"]) == 4 and len(orbit["multipliers_abs"]) == 4
    assert orbit["period"] == pytest.approx(2 * np.pi / 3 / 3.14159, rel=1e-3)
    assert out["attractor"]["class"] == "periodic"          # --shoot implied --classify


def test_simulate_shoot_prints_one_line(tmp_path):
    proc = drillsweep("simulate", "--scenario", "length-sweep", "--set", "l_dp=300", "--shoot",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = [ln for ln in proc.stdout.splitlines() if "periodic orbit" in ln]
    assert len(lines) == 1
    assert lines[0].strip().startswith("periodic orbit: exact, 1 crossings, period 0.6666")
    assert lines[0].strip().endswith(", stable")


def test_simulate_shoot_on_a_chaotic_point_says_why(tmp_path):
    proc = drillsweep("simulate", "--scenario", "length-sweep", "--shoot", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "no periodic orbit: chaotic seed" in proc.stdout


def test_continue_reaches_the_end_and_writes_the_branch(tmp_path):
    out = tmp_path / "b.h5"
    proc = drillsweep("continue", "--scenario", "frequency-sweep", "--wob", "15000", "--param",
                      "omega_mr", "--from", "20", "--to", "17", "--quiet", "--out", str(out),
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    b = read_branch(out)
    lam = b["parameter"]
    assert lam[0] == pytest.approx(20.0, rel=1e-9) and lam[-1] == 17.0
    assert np.all(np.diff(lam) < 0)
    assert b["attrs"]["reached"] == 1 and b["attrs"]["stop_reason"] == "reached omega_mr = 17"
    assert np.all(b["stable"] == 1) and np.all(b["residual"] < 1e-8)
    import xarray as xr

    with xr.open_dataset(out, group="branch", engine="h5netcdf") as ds:
        assert ds["section_point"].dims == ("point", "component")
        assert ds["parameter"].attrs["units"] == "rad/s"
    assert not (tmp_path / "b.h5.tmp").exists()


def test_continue_follows_the_orbit_through_grazing_and_locates_it(tmp_path):
    """Down in speed at 15000 lbf the in-contact orbit grazes the contact band near 5.28 rad/s
    (Fig 15's down sweep leaves it between 5.341 and 5.236 rad/s); the branch goes on, bouncing,
    and the grazing point is a point of it: min g + eta over the period zero to tolerance."""
    out = tmp_path / "b.h5"
    proc = drillsweep("continue", "--scenario", "frequency-sweep", "--wob", "15000", "--param",
                      "rpm", "--from", "60", "--to", "45", "--quiet", "--out", str(out),
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    b = read_branch(out)
    special = [s.decode() for s in b["special"]]
    assert special.count("G") == 1
    g = special.index("G")
    assert b["located"][g] == 1 and 5.236 < b["parameter"][g] < 5.341
    eta = _frequency_sweep(15000)[0].eta
    bracket = abs(b["gap_min"][g - 1] + eta) + abs(b["gap_min"][g + 1] + eta)
    assert abs(b["gap_min"][g] + eta) < 1e-3 * bracket
    assert np.all(b["bit_bounce"][:g] == 0) and np.all(b["bit_bounce"][g + 1:] == 1)


def test_continue_stopped_by_max_points_exits_3_and_saves(tmp_path):
    out = tmp_path / "b.h5"
    proc = drillsweep("continue", "--scenario", "frequency-sweep", "--wob", "15000", "--param",
                      "rpm", "--from", "60", "--to", "40", "--max-points", "3", "--quiet",
                      "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 3, proc.stderr
    assert_one_line_error(proc.stderr, "stopped early", "--max-points")
    assert read_branch(out)["parameter"].size == 3


def test_a_locked_stick_slip_orbit_is_an_isola_between_two_folds(tmp_path):
    """The stick-slip preset's 12-passage orbit at 50 RPM (5 stick-slip cycles) is locked in a
    window of speed: its branch, stable and unstable, closes on itself, and the window's ends are
    folds located to tolerance (the parameter's tangent component zero there)."""
    out = tmp_path / "b.h5"
    proc = drillsweep("continue", "--scenario", "stick-slip", "--param", "rpm", "--from", "50",
                      "--to", "60", "--quiet", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    b = read_branch(out)
    assert b["attrs"]["closed"] == 1 and b["attrs"]["reached"] == 0
    assert np.all(b["stick_slip"] == 1)
    special = np.array([s.decode() for s in b["special"]])
    folds = np.flatnonzero((special == "F") & (b["located"] == 1))
    ends = b["parameter"][folds]
    assert ends.min() == pytest.approx(5.23018, abs=2e-5)
    assert ends.max() == pytest.approx(5.24857, abs=2e-5)
    assert np.all(np.abs(b["tangent_dlambda"][folds]) < 1e-3 * np.abs(b["tangent_dlambda"]).max())
    lam = b["parameter"]
    assert ends.min() - 1e-9 <= lam.min() and lam.max() <= ends.max() + 1e-9
    assert np.any(b["stable"] == 1) and np.any(b["stable"] == 0)


def _frequency_sweep(wob_lbf):
    from drillsweep.simulate import resolve
    from drillsweep.units import parse_force

    return resolve("frequency-sweep", F_b=parse_force(str(wob_lbf)))


@pytest.mark.parametrize("args, fragments", [
    (["--param", "mu_e", "--from", "1", "--to", "2"], ["--param"]),
    (["--param", "l_dp", "--from", "300", "--to", "300"], ["equal"]),
    (["--param", "l_dp", "--from", "abc", "--to", "300"], ["--from", "abc"]),
    (["--param", "l_dp", "--from", "780", "--to", "800"], ["chaotic seed"]),
])
def test_continue_bad_input_is_one_line_and_exit_2(tmp_path, args, fragments):
    out = tmp_path / "b.h5"
    proc = drillsweep("continue", "--scenario", "length-sweep", *args, "--out", str(out),
                      cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert_one_line_error(proc.stderr, *fragments)
    assert not out.exists()


@pytest.mark.parametrize("prev, cur, expected", [
    ([0.9, 0.99, 0.5, 0.2], [0.9, 1.01, 0.5, 0.2], "F"),
    ([-0.9, -0.99, 0.5, 0.2], [-0.9, -1.01, 0.5, 0.2], "PD"),
    ([0.99 * np.exp(1j), 0.99 * np.exp(-1j), 0.5, 0.2],
     [1.01 * np.exp(1j), 1.01 * np.exp(-1j), 0.5, 0.2], "NS"),
    ([0.99 * np.exp(1j), 0.99 * np.exp(-1j), 0.5, 0.2],
     [0.98 * np.exp(1j), 0.98 * np.exp(-1j), 0.5, 0.2], ""),
])
def test_special_points_are_named(prev, cur, expected):
    assert PO._special(np.array(prev, dtype=complex), np.array(cur, dtype=complex),
                       -1.0, -1.0) == expected


def test_a_turning_parameter_is_a_fold():
    m = np.array([0.5, 0.4, 0.3, 0.2], dtype=complex)
    assert PO._special(m, m, -1.0, 1.0) == "F"


def test_branch_points_are_the_orbits_shot_directly():
    """Each continued point is a fixed point of P at its own parameter: shooting there anew from
    a perturbed start lands on it."""
    settings = Settings(t_end=1500.0, transient=1400.0, classify=True, rtol=1e-10, atol=1e-12)
    r = simulate("frequency-sweep", settings=settings, F_b=67144.5, omega_mr=20.0)
    orbit = PO.shoot_from_result(r)
    branch = PO.continue_orbit(orbit, r.params, r.settings, "omega_mr", 18.0, max_points=50)
    assert branch.reached and len(branch.values) >= 3
    k = len(branch.values) // 2
    lam, u = branch.values[k], branch.orbits[k].section_point
    direct = PO.shoot(r.params.replace(omega_mr=lam), r.settings, u * (1 + 1e-4), 1)
    assert direct.converged
    prob = PO.Problem(r.params, r.settings)
    assert prob.scaled_norm(direct.section_point - u) / prob.scaled_norm(u) < 1e-7


def _synthetic_branch(path, stable, special):
    from drillsweep.store import BRANCH_VARIABLES, write_branch

    n = len(stable)
    arrays = {name: np.zeros((n, 4)) if name in ("section_point", "multipliers_real",
                                                   "multipliers_imag", "multipliers_abs")
              else np.zeros(n) for name in BRANCH_VARIABLES}
    arrays["parameter"] = np.linspace(10.0, 5.0, n)
    arrays["x_max"] = np.linspace(2e-3, 4e-3, n)
    arrays["stable"] = np.array(stable, dtype=np.int8)
    arrays["special"] = np.array(special, dtype="S2")
    write_branch(path, arrays, "omega_mr", "rad/s", {"kind": "branch"},
                 {"param": "omega_mr", "crossings": 1, "stop_reason": "test", "scenario": "x"})


def test_branch_figure_draws_stable_solid_unstable_dashed_and_the_special_points(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from drillsweep.plot import make_figure

    path = tmp_path / "b.h5"
    _synthetic_branch(path, [1, 1, 1, 0, 0, 1], ["", "", "", "NS", "", "F"])
    fig = make_figure([path])
    ax = fig.axes[0]
    solid = [ln for ln in ax.lines if ln.get_gid() == "branch_stable"]
    dashed = [ln for ln in ax.lines if ln.get_gid() == "branch_unstable"]
    assert len(solid) == 2 and len(dashed) == 1
    assert all(ln.get_linestyle() == "-" for ln in solid) and dashed[0].get_linestyle() == "--"
    assert dashed[0].get_xdata().size == 3            # points 3, 4 and the join to point 5
    specials = sorted(ln.get_gid() for ln in ax.lines if ln.get_gid().startswith("special_"))
    assert specials == ["special_F", "special_NS"]


def test_branch_figure_refuses_a_sweep_of_the_other_coordinate(tmp_path):
    from drillsweep.errors import InputError
    from drillsweep.plot import make_figure

    path = tmp_path / "b.h5"
    _synthetic_branch(path, [1, 1], ["", ""])
    with pytest.raises(InputError, match="trajectory"):
        traj = tmp_path / "t.h5"
        subprocess.run([sys.executable, "-m", "drillsweep", "simulate", "--scenario", "normal",
                        "--t-end", "1", "--transient", "0", "--save", str(traj)], check=True,
                       capture_output=True)
        make_figure([path, traj], "branch")


# --- --shoot on the sweep and grid commands ------------------------------------------------------

SHOOT_SWEEP = ["length", "--wob", "5000", "--ldp", "300:400:100", "--ic", "restarted",
               "--t-end", "600", "--transient", "500", "--shoot", "--jobs", "1", "--quiet"]


def test_sweep_points_carry_the_orbit_shot_from_the_same_run(tmp_path):
    """--shoot on a sweep: each point's exact orbit is the one simulate(shoot=True) finds for the
    same parameters (bitwise), beside the window's values; --shoot implies --classify; a point
    that sticks says so (orbit_sticks) and keeps NaN."""
    import h5py

    from drillsweep.simulate import resolve
    from drillsweep.units import parse_force

    proc = drillsweep(*SHOOT_SWEEP, "--out", "s.h5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "s.h5", "r") as f:
        assert f.attrs["shoot"] == 1 and f.attrs["classify"] == 1
        g = f["wob5000lbf_restarted"]
        meanings = g["periodic"].attrs["flag_meanings"].split()
        rec = {name: g[name][()] for name in g if name.startswith(("orbit_", "periodic"))}
        x_max = g["x_max"][()]
    settings = Settings(t_end=600.0, transient=500.0, classify=True, shoot=True)
    for k, l_dp in enumerate((300.0, 400.0)):
        params, _ = resolve("length-sweep", l_dp=l_dp, F_b=parse_force("5000"))
        orbit = simulate(params, settings=settings).periodic_orbit
        assert meanings[rec["periodic"][k] + 1] == orbit.outcome
        if orbit.converged:
            assert rec["orbit_section_point"][k].tobytes() == orbit.section_point.tobytes()
            assert rec["orbit_period"][k] == orbit.period
            assert np.array_equal(rec["orbit_multipliers_abs"][k], orbit.multipliers_abs)
            assert rec["orbit_stable"][k] == int(orbit.stable)
            assert abs(rec["orbit_x_max"][k] - x_max[k]) < 1e-3 * x_max[k]
        else:
            assert np.isnan(rec["orbit_period"][k]) and rec["orbit_stable"][k] == -1
    assert meanings[rec["periodic"][0] + 1] == "exact"            # 300 m: the smooth orbit
    assert meanings[rec["periodic"][1] + 1] == "orbit_sticks"     # 400 m: the stick-slip one


def test_a_map_with_shoot_counts_its_exact_orbits(tmp_path):
    proc = drillsweep("map", "--axis", "wob=10000:20000:10000", "--axis", "rpm=150:180:30",
                      "--t-end", "300", "--transient", "250", "--shoot", "--jobs", "1",
                      "--quiet", "--out", "m.h5", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    info = drillsweep("info", "m.h5", "--json", cwd=tmp_path)
    group = json.loads(info.stdout)["groups"][0]
    assert group["exact_orbits"] >= 1 and group["done"] == 4


def test_switch_starts_the_period_doubled_branch_at_a_pd_point(tmp_path):
    """At 5000 lbf the bouncing period-1 orbit doubles its period near 8.229 rad/s going down;
    the switched branch has 2 crossings, starts at the PD point, and its points are fixed
    points of P^2 that P^1 does not fix (a new orbit, not the old one traversed twice)."""
    out = tmp_path / "b.h5"
    proc = drillsweep("continue", "--scenario", "frequency-sweep", "--wob", "5000", "--param",
                      "rpm", "--from", "200", "--to", "70", "--quiet", "--out", str(out),
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    b = read_branch(out)
    k = [s.decode() for s in b["special"]].index("PD")
    doubled = tmp_path / "b2.h5"
    proc = drillsweep("switch", "--branch", str(out), "--to", "7.8", "--quiet", "--out",
                      str(doubled), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    d = read_branch(doubled)
    assert d["attrs"]["crossings"] == 2 and d["attrs"]["point"] == k
    assert d["parameter"][0] == pytest.approx(b["parameter"][k], rel=1e-4)
    from drillsweep.simulate import resolve
    from drillsweep.units import parse_force

    params, settings = resolve("frequency-sweep", F_b=parse_force("5000"))
    j = len(d["parameter"]) // 2
    prob = PO.Problem(params.replace(omega_mr=float(d["parameter"][j])), settings)
    u = d["section_point"][j]
    twice, once = prob.evaluate(u, 2, False), prob.evaluate(u, 1, False)
    # the return map's noise on bouncing orbits (the printed torque jump) is 10-200 rtol
    assert prob.scaled_norm(twice.point - u) < 10 * prob.tolerance
    assert prob.scaled_norm(once.point - u) > 1e3 * prob.tolerance
    proc = drillsweep("switch", "--branch", str(doubled), "--to", "7", "--out",
                      str(tmp_path / "x.h5"), cwd=tmp_path)
    assert proc.returncode == 2 and "no located PD point" in proc.stderr
