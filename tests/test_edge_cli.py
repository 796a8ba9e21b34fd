"""The ``edge`` command (drillsweep.edge.EdgeRun, EdgeSpec; drillsweep.cli_edge): one edge track
per drill-pipe length between the smooth orbit A and the sticking attractor B of the restarted
Fig 9 sweep (length-sweep preset, 5000 lbf, 480 and 520 m), a round each: what the file holds
is what the tracking did (the stored round reproduces its piece, the bracket straddles the edge,
the pair separates), and resume, --jobs, threads, dask and shards + merge all give the same
file bit for bit; bad input is one line and exit 2 with no file."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from sweep_helpers import (
    assert_one_line_error, assert_same_results, cli, cli_inproc, interrupted_after,
    sharded_and_merged, with_flags,
)

#: The smooth orbit at 500 m (`simulate --scenario length-sweep --wob 5000 --set l_dp=500 --shoot`).
SEED = "0.0008876129798780993,0.012946809666441527,0.010462981482384524,3.0899944503171777"
EDGE = ["edge", "--wob", "5000", "--ldp", "480:520:40", "--orbit", SEED, "--rounds", "1",
        "--quiet"]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("edge")
    mp = pytest.MonkeyPatch()
    try:
        assert cli_inproc([*EDGE, "--jobs", "1", "--out", "ref.h5"], d, mp) == 0
    finally:
        mp.undo()
    return d / "ref.h5"


def _model(path):
    from drillsweep import Params, Settings

    with h5py.File(path, "r") as f:
        spec = json.loads(f.attrs["spec_json"])
        data = {k: f["edge"][k][()] for k in f["edge"] if isinstance(f["edge"][k], h5py.Dataset)}
    return spec, Params(**spec["params"]), Settings(**spec["settings"]), data


def test_the_stored_round_is_what_the_tracking_did(reference):
    """A side of the bracket is labelled A, its piece (round_start advanced by round_step) gives
    the stored passages, the bracket is narrower than --width and the pair then separates: the
    edge's unstable direction."""
    from drillsweep import edge as E
    from drillsweep.periodic import Problem, orbit_points, shoot

    spec, params, settings, d = _model(reference)
    assert list(d["edge_stop"]) == [0, 0] and list(d["rounds_run"]) == [1, 1]
    for k, l_dp in enumerate(d["l_dp"]):
        p = params.replace(l_dp=float(l_dp))
        a = shoot(p, settings, np.array(spec["seed"]), 1)
        assert np.array_equal(a.section_point, d["a_point"][k])
        co = E.Coexistence(p, settings, orbit_points(Problem(p, settings), a), piece=10.0)
        start = d["round_start"][k, 0]
        assert co.label(start) == 0
        _, sections = co.advance(start, float(d["round_step"][k, 0]))
        stored = d["edge_sections"][k]
        stored = stored[np.isfinite(stored[:, 0])]
        assert np.array_equal(sections, stored)
        assert d["width"][k, 0] < 1e-5 < d["separation"][k, 0]
        assert d["separation_rate"][k] > 0
        assert d["distance_to_a_min"][k] > 1e-3      # the edge trajectory is not on A


def test_info_and_the_figure(reference, tmp_path, capsys):
    from drillsweep.cli import main

    assert main(["info", str(reference)]) == 0
    out = capsys.readouterr().out
    assert "edge at l_dp = 480 m: 1 rounds, 10 s tracked; separation rate +" in out
    assert "edge at l_dp = 520 m: " in out
    assert main(["plot", str(reference), "--out", str(tmp_path / "e.png")]) == 0
    assert (tmp_path / "e.png").stat().st_size > 10_000


@pytest.mark.parametrize("run", [["--jobs", "2"], ["--jobs", "2", "--backend", "threads"]])
def test_jobs_and_threads_give_the_same_file(run, reference, tmp_path, monkeypatch):
    assert cli_inproc([*EDGE, *run, "--out", "b.h5"], tmp_path, monkeypatch) == 0
    assert_same_results(reference, tmp_path / "b.h5")


def test_shards_merged_equal_the_whole(reference, tmp_path, monkeypatch):
    assert_same_results(reference, sharded_and_merged(EDGE, tmp_path, monkeypatch))


def test_resume_after_a_partial_run_equals_an_uninterrupted_one(reference, tmp_path,
                                                                 monkeypatch):
    with h5py.File(interrupted_after(EDGE, 1, tmp_path, monkeypatch), "r") as f:
        assert f["edge"]["done"][()].sum() == 1
    assert cli_inproc([*EDGE, "--jobs", "1", "--out", "r.h5", "--resume"], tmp_path,
                      monkeypatch) == 0
    assert_same_results(reference, tmp_path / "r.h5")


BAD = [
    (["--rounds", "0"], "--rounds"), (["--dt", "0"], "--dt"), (["--width", "-1"], "--width"),
    (["--orbit", "0.001,0.01,0.01"], "--orbit"), (["--orbit", "0.001,0.01,0.01,-3"], "--orbit"),
    (["--orbit", "0.02,0.5,1.5,9"], "no stable period-1 orbit A"),
    (["--t-label", "100"], "--t-label"), (["--b-when", "speed>3"], "unknown observable"),
    (["--ldp", "480:400:40"], "l_dp"), (["--t-end", "100"], "--t-end"),
    (["--horizon", "decide"], "--horizon fixed"), (["--period", "0"], "--period"),
]


@pytest.mark.parametrize("change, message", BAD)
def test_bad_input_is_one_line_and_exit_2(change, message, tmp_path, monkeypatch, capsys):
    argv = with_flags(EDGE, change)
    assert cli_inproc([*argv, "--out", "bad.h5"], tmp_path, monkeypatch) == 2
    assert_one_line_error(capsys, message, tmp_path)


def test_a_state_axis_is_refused(tmp_path, monkeypatch, capsys):
    argv = [a for a in EDGE if a not in ("--ldp", "480:520:40")]
    assert cli_inproc([*argv, "--axis", "x=0:0.001:0.001", "--out", "bad.h5"], tmp_path,
                      monkeypatch) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_an_existing_file_is_not_clobbered(tmp_path, monkeypatch, capsys):
    out = tmp_path / "x.h5"
    out.write_bytes(b"keep")
    assert cli_inproc([*EDGE, "--out", "x.h5"], tmp_path, monkeypatch) == 2
    assert "already exists" in capsys.readouterr().err and out.read_bytes() == b"keep"


def test_dask_gives_the_same_file(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        proc = cli([*EDGE, "--backend", "dask", "--scheduler", cluster.scheduler_address,
                    "--out", "dask.h5"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert_same_results(reference, tmp_path / "dask.h5")


# --- reading the edge trajectory -----------------------------------------------------------------

def test_the_lags_shot_are_the_first_near_the_closest_return():
    from drillsweep.edge import shooting_lags

    d = np.array([2.0, 0.5, 3e-6, 1.0, 0.4, 2e-6, 0.9, 1.0, 2e-6, np.nan])
    assert shooting_lags(d) == [3, 6]          # not 6 and 9, the two smallest
    assert shooting_lags(np.full(4, np.nan)) == []


#: A passage of the edge trajectory at 400 m (5000 lbf) once it has reached the period-3 edge
#: state (`edge --ldp 400 --rounds 40`, t = 343 s): it returns within 3e-6 (scaled) at lag 3.
EDGE_400M = (0.0024449299433526085, 0.0033225728731295485, -0.03240669033574051,
             2.8761686149278907)


SKIP_T = 60.0          # passage times past edge.SKIP, so every passage counts


def read_passages(l_dp: float, start, n: int):
    """The record edge.EdgeRun reads (edge._read_sections) from n lobe passages of the chain
    P^k(start) at l_dp (5000 lbf), with A the smooth orbit shot from SEED; and the Problem."""
    from drillsweep import edge as E
    from drillsweep.periodic import Problem, orbit_points, shoot
    from drillsweep.simulate import resolve
    from drillsweep.units import parse_force

    params, settings = resolve("length-sweep", None, l_dp=l_dp, F_b=parse_force("5000lbf"))
    settings = settings.replace(classify=True, t_end=10.0, transient=0.0)
    prob = Problem(params, settings)
    a = shoot(params, settings, np.array([float(v) for v in SEED.split(",")]), 1)
    co = E.Coexistence(params, settings, orbit_points(prob, a), piece=10.0)
    run = E.EdgeRun(tuple(a.section_point), 1, 1, 10.0, 1e-5, 1e-3, 200.0, 3, 2000.0)
    pts = [np.asarray(start(a), dtype=np.float64)]
    for _ in range(n - 1):
        pts.append(prob.evaluate(pts[-1], 1, jacobian=False).point.copy())
    rec = E._empty_record(run)
    E._read_sections(rec, run, co, np.column_stack((SKIP_T + np.arange(float(n)), pts)),
                     params, settings)
    return rec, prob


def test_the_400m_edge_state_is_a_period_3_saddle_at_the_maps_noise():
    """From passages that return at lag 3, the reading shoots a period-3 orbit with one
    multiplier outside the unit circle (1.265: one unstable direction, an edge state). Newton
    cannot reach the shooting tolerance there (the orbit crosses the contact band; P^3 is
    smooth only to ~1e-5), so it is the orbit to the map's noise, which is stored. Its two sides
    along the unstable eigenvector reach A and B: it separates the basins."""
    rec, prob = read_passages(400.0, lambda a: EDGE_400M, 12)
    assert rec["return_distance"][2] < 1e-4 < rec["return_distance"][0]
    assert rec["return_lag"] == 3
    assert rec["saddle_found"] == 1 and rec["saddle_crossings"] == 3
    assert abs(rec["saddle_max_multiplier"] - 1.265) < 2e-3
    assert prob.tolerance < rec["saddle_noise"] < 1e-4
    assert rec["saddle_bit_bounce"] == 1 and rec["saddle_stick_slip"] == 0
    assert list(rec["saddle_sides"]) == [0, 1]      # its unstable manifold leads to A and to B


def test_an_orbit_shot_from_the_edge_is_a_saddle_never_a_stable_one():
    """Passages that return onto A itself (a short track that has not left it yet) shoot A:
    stable, so not an edge state, and no saddle is stored; nor is one shot from returns that
    are far apart."""
    from drillsweep import edge as E

    rec, _ = read_passages(480.0, lambda a: np.array(a.section_point) * (1.0 + 1e-4), 9)
    assert rec["return_lag"] == 1 and rec["return_distance"][0] < E.RETURN_GATE
    assert rec["saddle_found"] == 0 and np.isnan(rec["saddle_max_multiplier"])
