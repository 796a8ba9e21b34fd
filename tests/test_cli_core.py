"""The params and simulate subcommands, through a real subprocess and through main([...]).

Contract (drillsweep/cli.py): bad input prints exactly one line ``error: ...`` on stderr, no
traceback, and exits 2 before any work or file is made; --help exits 0.
"""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys

import h5py
import naive
import numpy as np
import pytest

from drillsweep import derive, scenario, simulate
from drillsweep.cli import main

N_PER_LBF = 4.4482216152605   # exact international pound-force, written out independently

COEFFICIENT_KEYS = ["m_a", "c_a", "k_a", "k_c", "I_t", "c_t", "k_t", "F_b", "F_0", "r_h",
                    "delta_c", "omega_mr", "omega_t"]
METRIC_KEYS = ["x_max", "x_min", "phidot_max", "phidot_min", "twist_mean", "twist_amplitude",
               "stick_fraction", "contact_loss_fraction", "stick_slip", "bit_bounce", "steps",
               "rejected_steps", "final_state", "t_end", "transient", "status"]
TRAJECTORY_UNITS = {"t": "s", "x": "m", "x_dot": "m/s", "phi": "rad", "phi_dot": "rad/s",
                    "twist": "rad", "gap": "m"}
SHORT = ["--t-end", "5", "--transient", "1"]


def drillsweep(*args, cwd):
    """Run ``python -m drillsweep ARGS`` in ``cwd``."""
    return subprocess.run([sys.executable, "-m", "drillsweep", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300, check=False)


def ok_json(*args, cwd):
    proc = drillsweep(*args, "--json", cwd=cwd)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def assert_one_line_error(stderr, *fragments):
    lines = stderr.splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), stderr
    assert "Traceback" not in stderr
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])


def sha256(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


# --- params ------------------------------------------------------------------------------------

def test_params_json_length_sweep(tmp_path):
    out = ok_json("params", "--scenario", "length-sweep", cwd=tmp_path)
    assert set(COEFFICIENT_KEYS) <= set(out)
    assert out["scenario"] == "length-sweep" and out["materials"] == "paper"
    p = scenario("length-sweep").params
    want = naive.derive(p)
    for key in COEFFICIENT_KEYS:
        assert out[key] == pytest.approx(want[key], rel=1e-13), key
    # Table 7 at l_dp = 780 m (Section 4.1) in SI
    assert out["F_b"] == 22381.5
    assert out["omega_mr"] == 3.14159
    assert out["r_h"] == pytest.approx(0.31115 / 2, rel=1e-15)
    assert out["k_c"] == 25e6
    assert round(out["omega_t"], 4) == 9.4471
    assert out["F_0"] == pytest.approx(out["F_b"] * (1 + out["k_a"] / out["k_c"]), rel=1e-14)
    assert out["delta_c"] == pytest.approx(
        2 * math.pi * (1.35e-8 * 22381.5 * math.sqrt(3.14159) - 1.9e-4) / 3.14159, rel=1e-13)
    assert out["params"]["l_dp"] == 780.0 and out["params"]["n_b"] == 3.0


@pytest.mark.parametrize(("flags", "field", "expected"), [
    (["--wob", "5000"], "F_b", 5000 * N_PER_LBF),
    (["--wob", "5000lbf"], "F_b", 5000 * N_PER_LBF),
    (["--wob", "22.24kN"], "F_b", 22240.0),
    (["--wob", "22240N"], "F_b", 22240.0),
    (["--rpm", "30"], "omega_mr", math.pi),
    (["--omega", "3.0"], "omega_mr", 3.0),
    (["--set", "l_dp=780"], "l_dp", 780.0),
], ids=["wob-bare", "wob-lbf", "wob-kN", "wob-N", "rpm", "omega", "set-l_dp"])
def test_params_options_take_effect(tmp_path, flags, field, expected):
    out = ok_json("params", "--scenario", "normal", *flags, cwd=tmp_path)
    value = out[field] if field in out else out["params"][field]
    assert value == pytest.approx(expected, rel=1e-15)
    # and the coefficients follow the changed parameter
    assert out["k_t"] == pytest.approx(naive.derive(_params(out))["k_t"], rel=1e-14)


def _params(out):
    return scenario("normal").params.replace(
        **{k: v for k, v in out["params"].items() if k != "materials"})


def test_params_materials_steel(tmp_path):
    paper = ok_json("params", "--scenario", "length-sweep", cwd=tmp_path)
    steel = ok_json("params", "--scenario", "length-sweep", "--materials", "steel", cwd=tmp_path)
    assert steel["materials"] == "steel" and steel["params"]["G"] == 7.8e10
    assert paper["omega_t"] / steel["omega_t"] == pytest.approx(math.sqrt(10), rel=1e-12)


def test_params_text_output(tmp_path):
    proc = drillsweep("params", "--scenario", "stick-slip", cwd=tmp_path)
    assert proc.returncode == 0 and proc.stderr == ""
    assert "stick-slip" in proc.stdout and "omega_t" in proc.stdout


# --- simulate ----------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["normal", "stick-slip", "bit-bounce", "stick-slip-bit-bounce"])
def test_simulate_json(tmp_path, name):
    out = ok_json("simulate", "--scenario", name, *SHORT, cwd=tmp_path)
    assert set(METRIC_KEYS) <= set(out)
    assert out["status"] == "ok" and out["scenario"] == name
    assert (out["t_end"], out["transient"]) == (5.0, 1.0)
    assert isinstance(out["stick_slip"], bool) and isinstance(out["bit_bounce"], bool)
    assert isinstance(out["steps"], int) and isinstance(out["rejected_steps"], int)
    assert out["steps"] > 0 and out["rejected_steps"] >= 0
    assert len(out["final_state"]) == 4
    assert all(isinstance(v, float) for v in out["final_state"])
    assert out["x_min"] <= out["x_max"] and out["phidot_min"] <= out["phidot_max"]
    # the same run in-process gives the same numbers: the CLI passes its options through
    r = simulate(name, t_end=5.0, transient=1.0)
    assert out["final_state"] == [float(v) for v in r.final_state]
    assert (out["stick_slip"], out["bit_bounce"], out["steps"]) == (r.stick_slip, r.bit_bounce,
                                                                     r.steps)


def test_simulate_options_take_effect(tmp_path):
    out = ok_json("simulate", "--scenario", "normal", *SHORT, "--materials", "steel",
                  "--wob", "12000", "--rpm", "60", "--ic", "0.001,0,0,0.5", "--rtol", "1e-9",
                  cwd=tmp_path)
    assert out["materials"] == "steel"
    assert out["initial_state"] == [0.001, 0.0, 0.0, 0.5]
    r = simulate("normal", t_end=5.0, transient=1.0, materials="steel", F_b=12000 * N_PER_LBF,
                 omega_mr=2 * math.pi, initial_state=(0.001, 0.0, 0.0, 0.5), rtol=1e-9)
    assert out["final_state"] == pytest.approx(list(r.final_state), rel=1e-12, abs=1e-15)


def test_simulate_save_hdf5(tmp_path):
    path = tmp_path / "run.h5"
    out = ok_json("simulate", "--scenario", "stick-slip", "--t-end", "2", "--transient", "1",
                  "--save", str(path), cwd=tmp_path)
    assert path.is_file() and not (tmp_path / "run.h5.tmp").exists()
    with h5py.File(path, "r") as f:
        for name, unit in TRAJECTORY_UNITS.items():
            assert name in f, name
            assert f[name].attrs["units"] == unit, name
        t = f["t"][:]
        assert len(t) == 2001 and t[0] == 0.0 and t[-1] == pytest.approx(2.0, rel=1e-15)
        # the last sample is the final state; the derived columns follow the state columns
        assert f["x"][-1] == pytest.approx(out["final_state"][0], rel=1e-12)
        assert f["phi_dot"][-1] == pytest.approx(out["final_state"][3], rel=1e-12)
        c = derive(scenario("stick-slip").params)
        assert f["twist"][:] == pytest.approx(c.omega_mr * t - f["phi"][:], rel=1e-12, abs=1e-12)
        assert f["gap"][:] == pytest.approx(f["x"][:] - c.s_0 * np.sin(c.n_b * f["phi"][:]),
                                            rel=1e-12, abs=1e-15)


def test_simulate_save_refuses_to_overwrite(tmp_path):
    path = tmp_path / "run.h5"
    args = ["simulate", "--scenario", "normal", "--t-end", "2", "--transient", "1"]
    assert drillsweep(*args, "--save", "run.h5", cwd=tmp_path).returncode == 0
    before = sha256(path)
    proc = drillsweep(*args, "--save", "run.h5", cwd=tmp_path)
    assert proc.returncode == 2
    assert_one_line_error(proc.stderr, "run.h5", "--overwrite")
    assert sha256(path) == before
    proc = drillsweep("simulate", "--scenario", "normal", "--t-end", "3", "--transient", "1",
                      "--save", "run.h5", "--overwrite", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with h5py.File(path, "r") as f:
        assert len(f["t"]) == 3001


def test_simulate_save_into_missing_directory(tmp_path):
    proc = drillsweep("simulate", "--scenario", "normal", *SHORT, "--save", "nowhere/run.h5",
                      cwd=tmp_path)
    assert proc.returncode == 2
    assert_one_line_error(proc.stderr, "nowhere")
    assert list(tmp_path.iterdir()) == []


# --- bad input ---------------------------------------------------------------------------------

BAD_INPUT = [
    (["params", "--scenario", "nope"], ["nope"]),
    (["simulate", "--scenario", "nope", *SHORT], ["nope"]),
    (["params", "--scenario", "normal", "--set", "foo=1"], ["foo"]),
    (["params", "--scenario", "normal", "--set", "l_dp=abc"], ["abc"]),
    (["params", "--scenario", "normal", "--set", "l_dp=-5"], ["l_dp", "-5"]),
    (["simulate", "--scenario", "normal", "--t-end", "5", "--transient", "5"], ["transient"]),
    (["simulate", "--scenario", "normal", "--t-end", "5", "--transient", "9"], ["transient"]),
    (["simulate", "--scenario", "normal", *SHORT, "--ic", "1,2"], ["--ic"]),
    (["params", "--scenario", "normal", "--wob", "10"], ["F_b", "omega_mr"]),
    (["simulate", "--scenario", "normal", *SHORT, "--wob", "10"], ["F_b", "omega_mr"]),
]


@pytest.mark.parametrize(("argv", "fragments"), BAD_INPUT,
                         ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_bad_input_subprocess(tmp_path, argv, fragments):
    proc = drillsweep(*argv, cwd=tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert_one_line_error(proc.stderr, *fragments)
    assert proc.stdout == ""
    assert list(tmp_path.iterdir()) == []


MORE_BAD_INPUT = [
    ["params", "--scenario", "normal", "--set", "l_dp"],
    ["params", "--scenario", "normal", "--set", "materials=1"],
    ["params", "--scenario", "normal", "--wob", "5000stone"],
    ["params", "--scenario", "normal", "--wob", "lots"],
    ["params", "--scenario", "normal", "--rpm", "-30"],
    ["params", "--scenario", "normal", "--rpm", "30", "--omega", "3"],
    ["params", "--scenario", "normal", "--materials", "wood"],
    ["params", "--scenario", "normal", "--set", "d_p=0.1"],
    ["params", "--scenario", "normal", "--set", "n_b=2.5"],
    ["params", "--scenario", "normal", "--set", "l_dp=nan"],
    ["params"],
    [],
    ["simulate", "--scenario", "normal", "--t-end", "abc"],
    ["simulate", "--scenario", "normal", "--t-end", "100"],   # not beyond the 250 s transient
    ["simulate", "--scenario", "normal", *SHORT, "--rtol", "0"],
    ["simulate", "--scenario", "normal", *SHORT, "--ic", "1,2,x,4"],
    ["simulate", "--scenario", "normal", *SHORT, "--transition", "smooth"],
]


@pytest.mark.parametrize("argv", MORE_BAD_INPUT,
                         ids=[" ".join(a) or "(none)" for a in MORE_BAD_INPUT])
def test_bad_input_in_process(argv, capsys):
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert_one_line_error(captured.err)
    assert captured.out == ""


# --- help and in-process runs ------------------------------------------------------------------

@pytest.mark.parametrize("argv", [["--help"], ["params", "--help"], ["simulate", "--help"]],
                         ids=["top", "params", "simulate"])
def test_help(tmp_path, argv):
    proc = drillsweep(*argv, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("usage:") and proc.stderr == ""


def test_help_in_process(capsys):
    with pytest.raises(SystemExit) as info:
        main(["simulate", "--help"])
    assert info.value.code == 0
    assert "--t-end" in capsys.readouterr().out


def test_main_params_in_process(capsys):
    assert main(["params", "--scenario", "normal", "--json", "--set", "l_dp=1000"]) == 0
    out = json.loads(capsys.readouterr().out)
    want = naive.derive(scenario("normal").params.replace(l_dp=1000.0))
    assert out["k_t"] == pytest.approx(want["k_t"], rel=1e-14)
    assert out["m_a"] == pytest.approx(want["m_a"], rel=1e-14)


def test_main_simulate_in_process(capsys):
    assert main(["simulate", "--scenario", "stick-slip", "--t-end", "3", "--transient", "1",
                 "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    r = simulate("stick-slip", t_end=3.0, transient=1.0)
    assert out["final_state"] == [float(v) for v in r.final_state]
    assert out["stick_slip"] is r.stick_slip


def test_simulate_phi_mr0_restarts_a_state_with_its_table_angle(tmp_path):
    """--ic with --phi-mr0 is the Python API's (initial_state, phi_mr0): a stored state (a run's
    final state and table angle) restarts where it was, and without the angle it does not."""
    first = simulate("stick-slip", t_end=20.0, transient=10.0)
    state = ",".join(repr(float(v)) for v in first.final_state)
    args = ["simulate", "--scenario", "stick-slip", "--t-end", "10", "--transient", "0",
            "--ic", state]
    cli = ok_json(*args, "--phi-mr0", repr(first.phi_mr_end), cwd=tmp_path)
    api = simulate("stick-slip", t_end=10.0, transient=0.0, initial_state=first.final_state,
                   phi_mr0=first.phi_mr_end)
    assert cli["phi_mr0"] == first.phi_mr_end
    assert cli["x_max"] == api.x_max and cli["phidot_max"] == api.phidot_max
    without = ok_json(*args, cwd=tmp_path)
    assert without["x_max"] != api.x_max
