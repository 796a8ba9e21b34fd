"""Maps, basins and fractions (drillsweep.grid, cli_map): axes, bad input, points equal to single
runs, the same file whatever runs the points (jobs, threads, dask, shards + merge), followed
maps, resume, and the catalogue of attractors (drillsweep.catalogue)."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from sweep_helpers import (
    assert_input_error, assert_same_results, cli, cli_inproc, expected_handover, read_group,
    same_attrs, stop_after,
)

from drillsweep import catalogue
from drillsweep.errors import InputError
from drillsweep.grid import parse_axis
from drillsweep.simulate import Settings, resolve, simulate
from drillsweep.units import RAD_S_PER_RPM, parse_force

SHORT = ["--t-end", "30", "--transient", "20", "--quiet"]
MAP = ["map", "--axis", "wob=5000:25000:10000", "--axis", "rpm=40:160:60", *SHORT]
BASINS = ["basins", "--set", "l_dp=2690", "--wob", "5000", "--axis", "x=-0.004:0.004:0.004",
          "--axis", "x_dot=0:0.003:0.003", *SHORT]
FRACTIONS = ["fractions", "--wob", "5000", "--ldp", "2600:2800:100", "--samples", "4",
             "--seed", "3", *SHORT]


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """The three small grids, each computed once with two loky workers."""
    d = tmp_path_factory.mktemp("grids")
    out = {}
    for name, args in (("map", MAP), ("basins", BASINS), ("fractions", FRACTIONS)):
        proc = cli([*args, "--jobs", "2", "--out", f"{name}.h5"], cwd=d)
        assert proc.returncode == 0, proc.stderr
        out[name] = d / f"{name}.h5"
    return out


# --- axes -----------------------------------------------------------------------------------------

def test_axis_values_are_the_floats_a_single_run_uses():
    wob = parse_axis("wob=5000:30000:2500", "param")
    assert wob.target == "F_b" and len(wob.values) == 11
    assert [v == parse_force(str(5000 + 2500 * k)) for k, v in enumerate(wob.values)] == [True] * 11
    rpm = parse_axis("rpm=10:200:10", "param")
    assert rpm.target == "omega_mr"
    assert all(v == (10 + 10 * k) * RAD_S_PER_RPM for k, v in enumerate(rpm.values))
    assert parse_axis("wob=20:130:10kN", "param").values[:2] == (20e3, 30e3)
    assert parse_axis("l_dp=100:200:50", "param").values == (100.0, 150.0, 200.0)
    assert parse_axis("x_dot=-0.01:0.01:0.01", "state").target == "x_dot"


@pytest.mark.parametrize("text, allowed, message", [
    ("foo=1:2:1", "param", "unknown axis 'foo'"),
    ("wob=1:2", "param", "malformed --axis wob range"),
    ("rpm=", "param", "--axis takes NAME=START:STOP:STEP"),
    ("rpm=50:10:10", "param", "reversed"),
    ("x=-1:1:0.5", "state", "out of bounds"),
    ("x=0:0.01:0.01", "param", "initial-state component"),
    ("wob=1:2:1", "state", "not an initial-state component"),
    ("l_dp=1:2:1m", "param", "without a unit"),
    # issue 15: the bad field is named (it used to read "unknown force unit 'c' in '1c'")
    ("wob=a:b:c", "param", r"^--axis wob=a:b:c: 'a' is not a number$"),
    ("wob=5000:x:10kN", "param", r"^--axis wob=5000:x:10kN: 'x' is not a number$"),
    ("wob=1:2:3kg", "param", r"^--axis wob=1:2:3kg: unknown force unit 'kg': use lbf, kN or N$"),
    ("x=0:y:0.001", "state", r"^--axis x=0:y:0.001: 'y' is not a number$"),
])
def test_bad_axes_are_refused(text, allowed, message):
    with pytest.raises(InputError, match=message):
        parse_axis(text, allowed)


@pytest.mark.parametrize("args, message", [
    (["map", "--axis", "depth=1:2:1", "--axis", "rpm=10:20:10"], "unknown axis 'depth'"),
    (["map", "--axis", "wob=5000:6000:1000", "--axis", "F_b=1e4:2e4:1e4"], "the same axis twice"),
    (["map", "--axis", "rpm=10:20:10", "--axis", "rpm=10:20:10"], "the same axis twice"),
    (["map", "--axis", "wob=5000:6000:1000", "--axis", "rpm=30:20:10"], "reversed"),
    (["map", "--axis", "wob=5000:6000:1000"], "exactly two --axis"),
    # issue 15: an axis's field given one value too is refused (--set used to be ignored)
    (["map", "--axis", "l_dp=100:200:50", "--axis", "rpm=40:80:20", "--set", "l_dp=300"],
     "l_dp is given twice, by --axis l_dp=100:200:50 and by --set l_dp=300; give it once"),
    (["map", "--axis", "l_dp=100:200:50", "--axis", "rpm=40:80:20", "--ldp", "300"],
     "l_dp is given twice, by --axis l_dp=100:200:50 and by --ldp 300"),
    (["map", "--axis", "wob=5000:6000:1000", "--axis", "rpm=40:80:20", "--set", "F_b=3e4"],
     "F_b is given twice, by --axis wob=5000:6000:1000"),
    (["fractions", "--axis", "wob=5000:6000:1000", "--wob", "5000"],
     "F_b is given twice, by --axis wob=5000:6000:1000 and by --wob 5000"),
    (["fractions", "--rpm", "40:60:10", "--set", "omega_mr=3"],
     "omega_mr is given twice, by --rpm 40:60:10"),
    (["map", "--axis", "wob=5000:6000:1000", "--axis", "rpm=10:20:10", "--follow", "x"],
     "--follow 'x' is not one of the axes"),
    (["basins", "--axis", "x=-0.01:0.01:0.01", "--axis", "x_dot=0:5:1"], "out of bounds"),
    (["basins", "--axis", "x=0:0.01:0.01", "--axis", "x_dot=0:0.01:0.01",
      "--ic-state", "0,0,0,500"], "out of bounds"),
    (["fractions", "--ldp", "2600:2700:100", "--samples", "0"], "--samples must be at least 1"),
    (["fractions", "--ldp", "2700:2600:100"], "reversed"),
])
def test_bad_input_exits_2_with_one_line_and_no_file(args, message, tmp_path):
    proc = cli([*args, *SHORT, "--out", "x.h5"], cwd=tmp_path)
    line = assert_input_error(proc)
    assert message in line, line
    assert not any(tmp_path.iterdir()), list(tmp_path.iterdir())


# --- points are single runs -----------------------------------------------------------------------

def _settings(t_end=30.0, transient=20.0) -> Settings:
    return Settings(t_end=t_end, transient=transient, classify=True)


def _same_point(g: dict, index: tuple, r) -> None:
    for name in ("x_max", "x_min", "phidot_max", "phidot_min", "stick_fraction", "lyapunov",
                 "twist_mean"):
        assert g[name][index].tobytes() == np.float64(getattr(r, name) if name != "lyapunov"
                                                      else r.attractor.lyapunov).tobytes(), name
    assert g["steps"][index] == r.steps
    assert g["final_state"][index].tobytes() == np.asarray(r.final_state).tobytes()
    assert g["severity"][index] == (r.phidot_max - r.phidot_min) / (2 * r.coefficients.omega_mr)
    assert g["regime"][index] == int(r.stick_slip) + 2 * int(r.bit_bounce)


def test_map_points_equal_single_runs(files):
    g = read_group(files["map"], "map")
    assert g["done"].shape == (3, 3) and g["done"].all()
    for i, j in ((0, 0), (1, 2), (2, 1)):
        wob_lbf, rpm = g["wob_lbf"][i], g["rpm"][j]
        params, _ = resolve("frequency-sweep", F_b=parse_force(f"{wob_lbf:g}"),
                            omega_mr=float(rpm) * RAD_S_PER_RPM)
        assert params.F_b == g["F_b"][i] and params.omega_mr == g["omega_mr"][j]
        _same_point(g, (i, j), simulate(params, settings=_settings()))


def test_basins_points_equal_single_runs_from_their_starts(files):
    g = read_group(files["basins"], "basins")
    params, _ = resolve("length-sweep", l_dp=2690.0, F_b=parse_force("5000"))
    for i, j in ((0, 0), (2, 1)):
        state = (g["x"][i], g["x_dot"][j], 0.0, 0.0)
        assert np.array_equal(g["initial_state"][i, j], state)
        _same_point(g, (i, j), simulate(params, settings=_settings(), initial_state=state))


def test_fractions_draw_the_same_starts_at_every_value_inside_the_box(files):
    g = read_group(files["fractions"], "fractions")
    spec = json.loads(h5py.File(files["fractions"], "r").attrs["spec_json"])
    draws = np.array(spec["draws"])
    assert np.array_equal(draws, np.random.default_rng(3).random((4, 4)))
    starts = g["initial_state"]                                  # (l_dp, sample, state)
    omega = resolve("length-sweep")[0].omega_mr
    for c, comp in enumerate(("x", "x_dot", "phi")):
        lo, hi = spec["fraction_box"][comp]
        assert np.all(starts[..., c] == lo + (hi - lo) * draws[None, :, c])
    assert np.all(starts[..., 3] == omega * (2.0 * draws[None, :, 3]))


def test_a_followed_map_hands_each_point_on_along_its_axis(tmp_path, monkeypatch):
    args = ["map", "--axis", "wob=5000:15000:10000", "--axis", "rpm=60:100:20",
            "--follow", "rpm", *SHORT, "--jobs", "1", "--out", "f.h5"]
    assert cli_inproc(args, tmp_path, monkeypatch) == 0
    g = read_group(tmp_path / "f.h5", "map")
    for i in range(2):
        assert np.array_equal(g["initial_state"][i, 0], np.zeros(4))
        for j in (1, 2):
            state, phi_mr0 = expected_handover(g["final_state"][i, j - 1], g["phi_mr_end"][i, j - 1])
            assert np.array_equal(g["initial_state"][i, j], state)
            assert g["phi_mr0"][i, j] == phi_mr0


# --- whatever runs the points ---------------------------------------------------------------------

@pytest.mark.parametrize("kind", ["map", "basins"])
def test_jobs_threads_and_shards_give_the_same_file(kind, files, tmp_path):
    args = {"map": MAP, "basins": BASINS}[kind]
    for label, extra in (("one", ["--jobs", "1"]), ("threads", ["--jobs", "2", "--backend", "threads"])):
        proc = cli([*args, *extra, "--out", f"{label}.h5"], cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
        assert_same_results(files[kind], tmp_path / f"{label}.h5")
    for i in range(2):
        proc = cli([*args, "--jobs", "1", "--shard", f"{i}/2", "--out", "s.h5"], cwd=tmp_path)
        assert proc.returncode == 0, proc.stderr
    proc = cli(["merge", "s.shard-0-of-2.h5", "s.shard-1-of-2.h5", "--out", "merged.h5"],
               cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert_same_results(files[kind], tmp_path / "merged.h5")
    if kind == "basins":
        _same_catalogue(files[kind], tmp_path / "merged.h5")


def _same_catalogue(a, b) -> None:
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        assert fa.attrs["analysed"] == fb.attrs["analysed"] == 1
        ca, cb = fa["catalogue"], fb["catalogue"]
        assert ca.attrs["n_attractors"] == cb.attrs["n_attractors"] >= 1
        assert same_attrs(ca.attrs, cb.attrs)           # the basin entropy too
        assert "basin_entropy_verdict" in cb.attrs
        for var in ca:
            assert np.array_equal(ca[var][()], cb[var][()],
                                  equal_nan=ca[var].dtype.kind == "f"), var


def test_dask_gives_the_same_map(files, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        proc = cli([*MAP, "--backend", "dask", "--scheduler", cluster.scheduler_address,
                    "--out", "dask.h5"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert_same_results(files["map"], tmp_path / "dask.h5")


def test_a_map_resumes_to_the_uninterrupted_file(files, tmp_path, monkeypatch):
    """Stopped after 4 points (as a kill leaves it: those written, the rest not done), --resume
    computes only the rest and gives the uninterrupted file."""
    from drillsweep import sweep

    real = stop_after(monkeypatch, sweep, "run_point", 4)
    assert cli_inproc([*MAP, "--jobs", "1", "--out", "r.h5"], tmp_path, monkeypatch) == 130
    assert read_group(tmp_path / "r.h5", "map")["done"].sum() == 4
    monkeypatch.setattr(sweep, "run_point", real)
    assert cli_inproc([*MAP, "--jobs", "1", "--resume", "--out", "r.h5"], tmp_path,
                      monkeypatch) == 0
    assert_same_results(files["map"], tmp_path / "r.h5")
    proc = cli([*MAP, "--out", "r.h5"], cwd=tmp_path)
    assert "already exists" in assert_input_error(proc)


def test_xarray_opens_a_map_as_a_2d_dataset(files):
    xr = pytest.importorskip("xarray")
    ds = xr.open_dataset(files["map"], group="map", engine="h5netcdf")
    assert ds.regime.dims == ("F_b", "omega_mr") and ds.sizes["F_b"] == 3
    assert ds.rpm.dims == ("omega_mr",) and ds.wob_lbf.dims == ("F_b",)
    assert float(ds.wob_lbf[0]) == 5000.0


# --- the catalogue --------------------------------------------------------------------------------

def _records(x_max, pd_max, kind=None, ok=None, stick=None, bounce=None, sections=None
             ) -> catalogue.Records:
    """Synthetic records; ``kind`` per point: 'p' periodic, 'r' regular, 'c' chaotic,
    'u' unclassified."""
    n = len(x_max)
    kind = np.array(list(kind or "r" * n))
    return catalogue.Records(
        ok=np.ones(n, bool) if ok is None else np.asarray(ok),
        stick_slip=np.zeros(n, np.int8) if stick is None else np.asarray(stick, np.int8),
        bit_bounce=np.zeros(n, np.int8) if bounce is None else np.asarray(bounce, np.int8),
        chaotic=kind == "c", unclassified=kind == "u", periodic=kind == "p",
        kind=np.select([kind == "p", kind == "c", kind == "u"], [0, 2, 4], 3),
        period=np.zeros(n, np.int16), x_max=np.asarray(x_max, float),
        x_min=-np.asarray(x_max, float), pd_max=np.asarray(pd_max, float), pd_min=np.zeros(n),
        sections=np.full((n, 8, 5), np.nan) if sections is None else sections)


def test_periodic_points_within_the_tolerance_share_an_attractor_others_do_not():
    # x ranges 2 mm and 4 mm: distance (2 * 1 mm) / (2 * 4 mm) = 0.25 > 0.1
    r = _records([1e-3, 1.02e-3, 2e-3, 0.99e-3, 2.01e-3], [5.0] * 5, kind="ppppp")
    cat = catalogue.catalogue(r)
    assert cat.labels.tolist() == [0, 0, 1, 0, 1]
    assert cat.representatives == [0, 2]
    _, frac = catalogue.basins(r)
    assert frac.tolist() == [0.6, 0.4]


def test_points_not_both_periodic_match_within_the_looser_tolerance():
    # x ranges 2 mm and 2.6 mm: distance (2 * 0.3 mm) / (2 * 2.6 mm) = 0.115, within 0.3 for
    # chaotic or converging points (chaotic ones whatever their stick-slip), not within 0.1 for
    # periodic ones
    x = [1e-3, 1.3e-3, 1e-3, 1.3e-3, 1e-3, 1.3e-3]
    assert catalogue.catalogue(_records(x, [5.0] * 6, kind="ccpprr", stick=[0, 1, 0, 0, 1, 1])
                               ).labels.tolist() == [0, 0, 1, 2, 3, 3]
    # an unclassified point joins a chaotic one, a chaotic one never a regular one
    assert catalogue.catalogue(_records(x[:4], [5.0] * 4, kind="cucr")).labels.tolist() == [0, 0, 0, 1]
    # 2 mm vs 6 mm: (2 * 2 mm) / (2 * 6 mm) = 0.33 > 0.3
    assert catalogue.catalogue(_records([1e-3, 3e-3], [5.0] * 2, kind="cc")
                               ).labels.tolist() == [0, 1]


def test_flags_and_failures_separate_points():
    r = _records([1e-3] * 4, [5.0] * 4, kind="pppp", stick=[0, 0, 1, 0], bounce=[0, 1, 0, 0],
                 ok=[True, True, True, False])
    assert catalogue.catalogue(r).labels.tolist() == [0, 1, 2, -1]
    assert catalogue.basins(r)[1].tolist() == [1 / 3] * 3
    r = _records([1e-3] * 2, [5.0] * 2, kind="cc", bounce=[0, 1])
    assert catalogue.catalogue(r).labels.tolist() == [0, 1]


def test_section_points_separate_orbits_with_the_same_extrema():
    sec = np.full((2, 8, 5), np.nan)
    sec[:, :, 0] = np.arange(8)
    sec[0, :, 1], sec[1, :, 1] = 0.5e-3, -0.5e-3         # same extrema, other lobe passages
    sec[:, :, 4] = 5.0
    r = _records([1e-3, 1e-3], [5.0, 5.0], kind="pp", sections=sec)
    assert catalogue.catalogue(r).labels.tolist() == [0, 1]
    sec[1, :, 1] = 0.5e-3
    assert catalogue.catalogue(_records([1e-3, 1e-3], [5.0, 5.0], kind="pp", sections=sec)
                               ).labels.tolist() == [0, 0]


def test_fractions_follow_attractors_along_the_parameter():
    # 3 values x 4 samples. A (x ~ 1 mm) drifts slowly; B (x ~ 3 mm) appears at the second
    # value; at the third, A has gone. The drift stays within the tolerance step to step.
    x = [1.00e-3, 1.00e-3, 1.00e-3, 1.00e-3,
         1.05e-3, 1.05e-3, 3e-3, 3e-3,
         3.05e-3, 3.05e-3, 3.05e-3, 3.05e-3]
    cat, frac = catalogue.continued(_records(x, [5.0] * 12, kind="p" * 12), (3, 4))
    assert cat.labels.reshape(3, 4).tolist() == [[0, 0, 0, 0], [0, 0, 1, 1], [1, 1, 1, 1]]
    assert frac.tolist() == [[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]]


def test_an_attractor_absent_for_a_value_keeps_its_number_when_it_returns():
    x = [1e-3, 1e-3, 3e-3, 3e-3, 1.02e-3, 1.02e-3]       # A, then B only, then A again
    cat, frac = catalogue.continued(_records(x, [5.0] * 6, kind="p" * 6), (3, 2))
    assert cat.labels.reshape(3, 2).tolist() == [[0, 0], [1, 1], [0, 0]]
    assert frac.tolist() == [[1.0, 0.0], [0.0, 1.0], [1.0, 0.0]]


def test_basins_and_fractions_files_hold_their_catalogue(files):
    for kind in ("basins", "fractions"):
        with h5py.File(files[kind], "r") as f:
            assert f.attrs["analysed"] == 1
            c = f["catalogue"]
            n = int(c.attrs["n_attractors"])
            labels = f[kind]["attractor"][()]
            assert n >= 1 and labels.min() >= 0 and labels.max() == n - 1
            assert c["points"][:n].sum() == labels.size
            frac = c["fraction"][()]
            assert np.allclose(frac.sum(axis=-1), 1.0)
            if kind == "fractions":
                assert frac.shape[0] == 3 and "l_dp" in c


def test_fractions_along_rpm_scale_the_speed_box_by_each_points_speed():
    from drillsweep.grid import build_fractions

    base, settings = resolve("frequency-sweep")
    spec = build_fractions(base, settings, parse_axis("rpm=40:80:20", "param"), 3, 7)
    for k in range(spec.n_points):
        i, j = spec.index(k)
        state, _ = spec.start_state(spec.group, k)
        omega = spec.point_params(spec.group, k).omega_mr
        assert omega == (40 + 20 * i) * RAD_S_PER_RPM
        assert state[3] == omega * (2.0 * spec.draws[j][3])
