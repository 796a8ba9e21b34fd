"""The escape ensemble (drillsweep.escape, ``python -m drillsweep escape``): the statistics on
hand-made records, the exit rule, and a tiny ensemble on the small chaotic state at l_dp = 2690 m
(members leave it within a few hundred seconds with x_max > 12 mm): stored escape times equal
direct runs of the same members, and resume, --jobs, threads and shards + merge all give the same
file bit for bit."""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
import pytest
from sweep_helpers import (
    assert_one_line_error, assert_same_results, cli, cli_inproc, interrupted_after,
    sharded_and_merged, with_flags,
)

from drillsweep.errors import InputError
from drillsweep.escape import parse_leave, piece_ends, statistics, survival

#: chi2.ppf(0.025, 4) and chi2.ppf(0.975, 6) (tables; scipy gives them to these digits).
CHI2_025_4, CHI2_975_6 = 0.4844185570, 14.4493753


def test_the_rate_and_its_interval_on_hand_made_records():
    ends = piece_ends(100.0, 1000.0)
    s = statistics([1, 1, 0, 0], [100.0, 300.0, 1000.0, 1000.0], 1000.0, ends)
    T = 100.0 + 300.0 + 1000.0 + 1000.0
    assert (s.d, s.T_total, s.escaped, s.at_risk) == (2, T, 2, 4)
    assert s.kappa == pytest.approx(2 / T, rel=1e-15)
    assert s.kappa_lo == pytest.approx(CHI2_025_4 / (2 * T), rel=1e-8)
    assert s.kappa_hi == pytest.approx(CHI2_975_6 / (2 * T), rel=1e-8)
    assert (s.lifetime, s.lifetime_lo, s.lifetime_hi) == pytest.approx(
        (T / 2, 1 / s.kappa_hi, 1 / s.kappa_lo))
    assert s.verdict == "chaotic transient" and s.first_escape == 100.0
    assert "chaotic transient" in s.text() and "lifetime 1.2e+03 s" in s.text()


def test_no_escape_gives_the_one_sided_bound_and_the_attractor_verdict():
    ends = piece_ends(100.0, 500.0)
    s = statistics(np.zeros(8), np.full(8, 500.0), 500.0, ends)
    assert s.d == 0 and s.kappa == 0.0 and s.lifetime == math.inf
    assert s.kappa_hi == pytest.approx(-math.log(0.05) / 4000.0, rel=1e-15)
    assert s.kappa_hi == pytest.approx(3.0 / (8 * 500.0), rel=2e-3)
    assert s.verdict == "chaotic attractor" and "kappa < bound" in s.text()


def test_counting_from_t_start_leaves_out_the_early_escapes():
    ends = piece_ends(100.0, 1000.0)
    s = statistics([1, 1, 1, 0], [100.0, 600.0, 900.0, 1000.0], 1000.0, ends, t_start=500.0)
    assert (s.d, s.at_risk, s.escaped) == (2, 3, 3)
    assert s.T_total == pytest.approx(100.0 + 400.0 + 500.0)


def test_survival_is_kaplan_meier_with_an_early_censoring():
    ends = piece_ends(100.0, 400.0)
    S, risk, events = survival([1, 0, 1, 0], [100.0, 150.0, 300.0, 400.0], ends)
    # piece 1: 4 at risk, 1 escape; the failed member leaves the risk set after 150 s
    assert list(risk) == [4, 3, 2, 1] and list(events) == [1, 0, 1, 0]
    assert S == pytest.approx([0.75, 0.75, 0.375, 0.375])


def test_the_ln_s_fit_recovers_an_exponential_with_a_delay():
    ends = piece_ends(10.0, 3000.0)
    rng = np.random.default_rng(3)
    t = 500.0 + rng.exponential(1000.0, 4000)          # no escape before 500 s
    times = np.ceil(t / 10.0) * 10.0
    esc = times <= 3000.0
    s = statistics(esc, np.where(esc, times, 3000.0), 3000.0, ends)
    assert s.fit_kappa == pytest.approx(1e-3, rel=0.1)
    assert s.kappa < 0.85e-3                         # the MLE from t = 0 is biased by the delay
    late = statistics(esc, np.where(esc, times, 3000.0), 3000.0, ends, t_start=500.0)
    assert late.kappa == pytest.approx(1e-3, rel=0.1)


@pytest.mark.parametrize("text, rule", [
    ("x_max>12mm", ("x_max", ">", 0.012)), ("x_min < -0.003m", ("x_min", "<", -0.003)),
    ("phidot_min<0.1rad/s", ("phidot_min", "<", 0.1)), ("stick_fraction>0.2", ("stick_fraction", ">", 0.2)),
])
def test_exit_rules_are_parsed_into_si(text, rule):
    r = parse_leave(text)
    assert (r.observable, r.op) == rule[:2] and r.threshold == pytest.approx(rule[2])


@pytest.mark.parametrize("text", ["x_max>=12mm", "x_mean>1mm", "x_max>12kg", "x_max>",
                                  "stick_fraction>0.2mm", "x_max>nan", "x_max>1e999mm"])
def test_bad_exit_rules_are_one_line_errors(text):
    with pytest.raises(InputError):
        parse_leave(text)


# --- a tiny ensemble through the command line ------------------------------------------------------

ENSEMBLE = ["escape", "--wob", "5000", "--set", "l_dp=2690", "--from-time", "1000",
            "--leave", "x_max>12mm", "--members", "4", "--t-max", "600", "--quiet"]


def assert_same_escape(a, b) -> None:
    assert_same_results(a, b)
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb:
        for name in fa["survival"]:
            assert fa["survival"][name][()].tobytes() == fb["survival"][name][()].tobytes()
        sa = {k: repr(v) for k, v in fa["survival"].attrs.items() if k.startswith("escape_")}
        sb = {k: repr(v) for k, v in fb["survival"].attrs.items() if k.startswith("escape_")}
        assert sa == sb and sa


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("escape")
    mp = pytest.MonkeyPatch()
    try:
        assert cli_inproc([*ENSEMBLE, "--jobs", "1", "--out", "ref.h5"], d, mp) == 0
    finally:
        mp.undo()
    return d / "ref.h5"


def test_stored_escape_times_equal_direct_runs_of_the_members(reference):
    from drillsweep import Params, Settings, simulate

    with h5py.File(reference, "r") as f:
        spec = json.loads(f.attrs["spec_json"])
        g = f["escape"]
        escaped, times = g["escaped"][()], g["escape_time"][()]
        x_max = g["x_max"][()]
    params, settings = Params(**spec["params"]), Settings(**spec["settings"])
    for k in range(4):
        state = np.array(spec["initial_state"], dtype=float)
        state[0] += (k + 1) * 1e-6
        phi, t, left, last = spec["phi_mr0"], 0.0, 0, None
        while t < 600.0:
            last = simulate(params, settings=settings, initial_state=state, phi_mr0=phi,
                            tangent=False)
            t += 100.0
            if last.x_max > 0.012:
                left = 1
                break
            state, phi = last.handover()
        assert (escaped[k], times[k], x_max[k]) == (left, t, last.x_max)
    assert 0 < escaped.sum() < 4          # the tiny ensemble has both escapes and censorings


def test_the_state_is_the_zero_starts_at_the_from_time(reference):
    from drillsweep import Params, Settings, simulate

    with h5py.File(reference, "r") as f:
        spec = json.loads(f.attrs["spec_json"])
    s = Settings(**spec["settings"]).replace(t_end=1000.0, classify=False)
    run = simulate(Params(**spec["params"]), settings=s)
    state, phi = run.handover()
    assert spec["initial_state"] == list(state) and spec["phi_mr0"] == phi


def test_info_and_its_json_carry_the_statistics(reference, capsys):
    from drillsweep.cli import main

    assert main(["info", str(reference)]) == 0
    out = capsys.readouterr().out
    assert "escape: 4 members, " in out and "escaped by 600 s; kappa" in out
    assert main(["info", "--json", str(reference)]) == 0
    stats = json.loads(capsys.readouterr().out)["escape"]["stats"]
    assert stats["members"] == 4 and stats["kappa"] > 0 and stats["verdict"] == "chaotic transient"


def test_the_escape_figure(reference, tmp_path, capsys):
    from drillsweep.cli import main

    assert main(["plot", str(reference), "--out", str(tmp_path / "e.png")]) == 0
    assert (tmp_path / "e.png").stat().st_size > 10_000


@pytest.mark.parametrize("run", [["--jobs", "2"], ["--jobs", "2", "--backend", "threads"]])
def test_jobs_and_threads_give_the_same_file(run, reference, tmp_path, monkeypatch):
    assert cli_inproc([*ENSEMBLE, *run, "--out", "b.h5"], tmp_path, monkeypatch) == 0
    assert_same_escape(reference, tmp_path / "b.h5")


def test_shards_merged_equal_the_whole(reference, tmp_path, monkeypatch):
    assert_same_escape(reference, sharded_and_merged(ENSEMBLE, tmp_path, monkeypatch))


def test_resume_after_a_partial_run_equals_an_uninterrupted_one(reference, tmp_path,
                                                                 monkeypatch):
    with h5py.File(interrupted_after(ENSEMBLE, 2, tmp_path, monkeypatch), "r") as f:
        assert f["escape"]["done"][()].sum() == 2 and int(f.attrs["analysed"]) == 0
        assert "escape_kappa" not in f["survival"].attrs
    assert cli_inproc([*ENSEMBLE, "--jobs", "1", "--out", "r.h5", "--resume"], tmp_path,
                      monkeypatch) == 0
    assert_same_escape(reference, tmp_path / "r.h5")


BAD = [
    (["--members", "0"], "--members"), (["--members", "-3"], "--members"),
    (["--piece", "0"], "--piece"), (["--piece", "-5"], "--piece"),
    (["--t-max", "50"], "--t-max"), (["--leave", "x_max>=12mm"], "--leave"),
    (["--leave", "speed>3"], "unknown observable"), (["--spread", "0"], "--spread"),
    (["--t-end", "100"], "--t-end"), (["--horizon", "decide"], "--horizon fixed"),
    (["--t-start-stats", "700"], "--t-start-stats"),
]


@pytest.mark.parametrize("change, message", BAD)
def test_bad_input_is_one_line_and_exit_2(change, message, tmp_path, monkeypatch, capsys):
    argv = with_flags(ENSEMBLE, change)
    assert cli_inproc([*argv, "--out", "bad.h5"], tmp_path, monkeypatch) == 2
    assert_one_line_error(capsys, message, tmp_path)


@pytest.mark.parametrize("state", ["nan,0,0,0", "0,inf,0,0", "0,0,0"])
def test_a_bad_state_is_refused(state, tmp_path, monkeypatch, capsys):
    argv = [a for a in ENSEMBLE if a not in ("--from-time", "1000")]
    assert cli_inproc([*argv, "--state", state, "--out", "bad.h5"], tmp_path, monkeypatch) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


def test_an_existing_file_is_not_clobbered(reference, tmp_path, monkeypatch, capsys):
    out = tmp_path / "x.h5"
    out.write_bytes(b"keep")
    assert cli_inproc([*ENSEMBLE, "--out", "x.h5"], tmp_path, monkeypatch) == 2
    assert "already exists" in capsys.readouterr().err and out.read_bytes() == b"keep"


def test_dask_gives_the_same_file(reference, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        proc = cli([*ENSEMBLE, "--backend", "dask", "--scheduler", cluster.scheduler_address,
                    "--out", "dask.h5"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert_same_escape(reference, tmp_path / "dask.h5")
