"""Two-parameter continuation of a special point (drillsweep.boundary) and the boundary command.

The point: the frequency-sweep preset (4000 m) at 15000 lbf, whose in-contact orbit grazes the
contact band near 5.28 rad/s on its way down in speed (tests/test_periodic_cli.py).
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from drillsweep import boundary as B
from drillsweep import periodic as PO
from drillsweep.errors import InputError
from drillsweep.simulate import simulate
from drillsweep.store import read_boundary
from drillsweep.units import N_PER_LBF, RAD_S_PER_RPM


def drillsweep(*args, cwd):
    return subprocess.run([sys.executable, "-m", "drillsweep", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300, check=False)


def _grazing_branch(wob_lbf):
    r = simulate("frequency-sweep", F_b=wob_lbf * N_PER_LBF, omega_mr=60 * RAD_S_PER_RPM,
                 classify=True, shoot=True)
    branch = PO.continue_orbit(r.periodic_orbit, r.params, r.settings, "omega_mr",
                               45 * RAD_S_PER_RPM)
    k = next(k for k, s in enumerate(branch.special) if s == "G" and branch.located[k])
    return r, branch, k


@pytest.fixture(scope="module")
def grazing():
    return _grazing_branch(15000)


def test_the_grazing_curve_holds_the_grazing_point_a_branch_locates_at_fixed_wob(grazing):
    """Each point of the curve is a periodic orbit that just touches the band edge; and the curve
    is not an artefact of its own equations: a branch continued at one of its WOB values, in
    speed alone, locates its grazing point at the curve's speed."""
    r, branch, k = grazing
    params = r.params.replace(omega_mr=branch.values[k])
    curve = B.follow("G", params, r.settings, branch.orbits[k].section_point, 1, "omega_mr",
                     "F_b", 17000 * N_PER_LBF, ds=0.02)
    assert curve.reached and len(curve.values) >= 3
    arrays = curve.arrays()
    assert np.all(np.abs(arrays["tau"]) < 1e-3 * r.params.eta)
    w = arrays["parameter_2"][-1] / N_PER_LBF                     # 17000 lbf
    _, other, j = _grazing_branch(w)
    assert other.values[j] == pytest.approx(arrays["parameter_1"][-1], rel=1e-5)
    assert abs(other.values[j] - branch.values[k]) > 100 * 1e-5 * branch.values[k]  # it moved


def test_a_start_that_is_not_the_special_point_is_refused(grazing):
    r, branch, k = grazing
    params = r.params.replace(omega_mr=branch.values[k - 1])     # a point before the grazing
    with pytest.raises(InputError, match="not a grazing"):
        B.follow("G", params, r.settings, branch.orbits[k - 1].section_point, 1, "omega_mr",
                 "F_b", 16000 * N_PER_LBF)


@pytest.fixture(scope="module")
def branch_file(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("boundary")
    out = tmp / "b.h5"
    proc = drillsweep("continue", "--scenario", "frequency-sweep", "--wob", "15000", "--param",
                      "rpm", "--from", "60", "--to", "45", "--quiet", "--out", str(out), cwd=tmp)
    assert proc.returncode == 0, proc.stderr
    return out


def test_boundary_command_writes_the_curve_and_draws_it_over_a_map(branch_file, tmp_path):
    out = tmp_path / "g.h5"
    proc = drillsweep("boundary", "--branch", str(branch_file), "--kind", "G", "--param", "wob",
                      "--to", "16000", "--quiet", "--out", str(out), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    c = read_boundary(out)
    assert c["attrs"]["special"] == "G" and c["attrs"]["param_2"] == "F_b"
    assert c["parameter_2"][-1] == pytest.approx(16000 * N_PER_LBF)
    grid = tmp_path / "m.h5"
    proc = drillsweep("map", "--ldp", "4000", "--axis", "wob=14000:16000:2000", "--axis",
                      "rpm=40:60:20", "--t-end", "20", "--transient", "10", "--jobs", "1",
                      "--quiet", "--out", str(grid), cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    import matplotlib

    matplotlib.use("Agg")
    from drillsweep.plot import make_figure

    fig = make_figure([grid, out])
    lines = [ln for ln in fig.axes[0].lines if ln.get_gid() == "boundary_G"]
    assert len(lines) == 1
    x, y = lines[0].get_data()
    assert np.allclose(x, c["parameter_1"] / RAD_S_PER_RPM)      # the map's RPM axis
    assert np.allclose(y, c["parameter_2"] / N_PER_LBF)          # and its lbf axis


@pytest.mark.parametrize("args, fragments", [
    (["--kind", "SO", "--param", "wob", "--to", "16000"], ["no located SO point", "G"]),
    (["--point", "1", "--param", "wob", "--to", "16000"], ["--point 1", "not a located"]),
    (["--kind", "G", "--param", "rpm", "--to", "50"], ["own parameter"]),
    (["--point", "999", "--param", "wob", "--to", "16000"], ["--point 999", "outside"]),
])
def test_boundary_bad_input_is_one_line_and_exit_2(branch_file, tmp_path, args, fragments):
    out = tmp_path / "g.h5"
    proc = drillsweep("boundary", "--branch", str(branch_file), *args, "--out", str(out),
                      cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    assert not out.exists()
