"""--classify and --settle through the command line: files, JSON, resume, shards, specs."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest
from sweep_helpers import assert_input_error, cli

import drillsweep
from drillsweep.classify import CLASSES

SHORT = ["--t-end", "60", "--transient", "40"]


@pytest.fixture(scope="module")
def classified(tmp_path_factory):
    d = tmp_path_factory.mktemp("classified")
    proc = cli(["length", "--wob", "5000", "--ldp", "280:760:240", *SHORT, "--classify",
                "--out", "l.h5", "--quiet"], d)
    assert proc.returncode == 0, proc.stderr
    return d


def test_classified_sweep_points_equal_single_classified_runs(classified):
    with h5py.File(classified / "l.h5", "r") as f:
        g = f["wob5000lbf_restarted"]
        assert g["attractor_class"].attrs["flag_meanings"] == "not_computed " + " ".join(CLASSES)
        assert g["section_points"].shape == (3, 32, 5)
        for k, l_dp in enumerate(g["l_dp"][()]):
            r = drillsweep.simulate("length-sweep", l_dp=float(l_dp), F_b=g.attrs["wob_N"],
                                    t_end=60.0, transient=40.0, classify=True)
            att = r.attractor
            assert CLASSES[g["attractor_class"][k]] == att.kind
            assert g["lyapunov"][k] == att.lyapunov
            assert g["period"][k] == (att.period or 0)
            assert g["n_sections"][k] == att.n_sections
            n = min(32, att.n_sections)
            np.testing.assert_array_equal(g["section_points"][k, :n], att.section_points[-n:])
            assert np.isnan(g["section_points"][k, n:]).all()
            assert g["x_max"][k] == r.x_max
        thresholds = json.loads(f.attrs["classify_thresholds_json"])
        assert thresholds["p_max"] == 16


def test_info_counts_classes(classified):
    proc = cli(["info", "l.h5", "--json"], classified)
    assert proc.returncode == 0, proc.stderr
    groups = json.loads(proc.stdout)["groups"]
    assert sum(groups[0]["classes"].values()) == 3


def test_resume_with_other_classify_is_refused(classified):
    proc = cli(["length", "--wob", "5000", "--ldp", "280:760:240", *SHORT, "--out", "l.h5",
                "--resume"], classified)
    line = assert_input_error(proc)
    assert "classify" in line


def test_unclassified_sweep_files_have_no_class_variables(tmp_path):
    proc = cli(["length", "--wob", "5000", "--ldp", "280:300:20", *SHORT, "--out", "p.h5",
                "--quiet"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "p.h5", "r") as f:
        assert "attractor_class" not in f["wob5000lbf_restarted"]
        assert "classify_thresholds_json" not in f.attrs


def test_shards_of_a_classified_sweep_merge_to_the_whole(classified, tmp_path):
    for i in (0, 1):
        proc = cli(["length", "--wob", "5000", "--ldp", "280:760:240", *SHORT, "--classify",
                    "--ic", "restarted", "--out", "s.h5", "--shard", f"{i}/2", "--quiet"],
                   tmp_path)
        assert proc.returncode == 0, proc.stderr
    proc = cli(["merge", "s.shard-0-of-2.h5", "s.shard-1-of-2.h5", "--out", "s.h5"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "s.h5", "r") as a, h5py.File(classified / "l.h5", "r") as b:
        for var in ("attractor_class", "lyapunov", "section_points", "period", "settled"):
            np.testing.assert_array_equal(a["wob5000lbf_restarted"][var][()],
                                          b["wob5000lbf_restarted"][var][()])


def test_simulate_json_attractor_and_settle(tmp_path):
    proc = cli(["simulate", "--scenario", "length-sweep", "--set", "l_dp=300", "--t-end", "1500",
                "--transient", "1400", "--classify", "--settle", "--json"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    att = out["attractor"]
    assert set(att) >= {"class", "period", "lyapunov", "settled", "section_points"}
    assert att["class"] == "periodic"
    assert out["settled_early"] is True and out["window_start"] < 1400.0
    text = cli(["simulate", "--scenario", "length-sweep", "--set", "l_dp=300", "--t-end", "1500",
                "--transient", "1400", "--classify"], tmp_path).stdout
    assert "motion       periodic, period 1 lobe passages" in text


def test_classify_as_a_spec_key(tmp_path):
    (tmp_path / "c.toml").write_text(
        'sweep = "length"\nwob = 5000\nldp = "280:300:20"\nt_end = 60\ntransient = 40\n'
        'classify = true\nic = "restarted"\nout = "c.h5"\n')
    proc = cli(["run", "c.toml", "--quiet", "--out-dir", "res"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "res" / "c.h5", "r") as f:
        assert "attractor_class" in f["wob5000lbf_restarted"]


def test_method_is_recorded_and_resume_with_another_method_is_refused(tmp_path):
    args = ["length", "--wob", "5000", "--ldp", "280:300:20", *SHORT, "--ic", "restarted",
            "--out", "m.h5", "--quiet"]
    proc = cli([*args, "--method", "auto"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "m.h5", "r") as f:
        assert f.attrs["method"] == "auto"
        assert json.loads(f.attrs["spec_json"])["settings"]["method"] == "auto"
    line = assert_input_error(cli([*args, "--resume"], tmp_path))
    assert "method" in line
    proc = cli(["simulate", "--scenario", "normal", "--t-end", "2", "--transient", "1",
                "--method", "rodas", "--save", "t.h5", "--sample-dt", "0.01"], tmp_path)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(tmp_path / "t.h5", "r") as f:
        assert f.attrs["method"] == "rodas"
