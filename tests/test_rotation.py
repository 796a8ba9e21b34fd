"""The rotation number of the stick-slip cycle: hand-built trajectories with known advances, the
stick-slip preset (30 RPM on a torus, 50 RPM locked 12/5), and ``simulate --shoot``'s report."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from drillsweep import rotation as R
from drillsweep.cli import main
from drillsweep.simulate import simulate

GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
CYCLE = 3.0          # [s] hand-built cycle: stuck for STUCK s, then one slip pulse
STUCK = 1.0
THRESHOLD = 1e-3     # [rad/s]


def stick_slip(advances, n_b=1, dt=0.01):
    """(t, phi, phi_dot, omega_mr) of a bit that sticks for STUCK s and then turns by
    advances[k] lobes (2 pi advances[k] / n_b rad) in a pulse phi_dot = A sin^2(pi tau / slip),
    each cycle CYCLE s long, sampled every dt s."""
    advances = np.asarray(advances, dtype=float)
    slip = CYCLE - STUCK
    t = np.arange(0.0, CYCLE * advances.size, dt)
    k = np.minimum((t // CYCLE).astype(int), advances.size - 1)
    tau = np.clip(t - k * CYCLE - STUCK, 0.0, slip)
    turn = 2 * np.pi * advances / n_b
    start = np.concatenate([[0.0], np.cumsum(turn)])[k]
    phi = start + turn[k] * (tau / slip - np.sin(2 * np.pi * tau / slip) / (2 * np.pi))
    phi_dot = 2 * turn[k] / slip * np.sin(np.pi * tau / slip) ** 2
    omega_mr = turn.mean() / CYCLE
    return t, phi, phi_dot, omega_mr


def cycle_of(advances, n_b=1):
    t, phi, phi_dot, omega_mr = stick_slip(advances, n_b)
    return R.rotation_number(t, phi, phi_dot, n_b, omega_mr, THRESHOLD)


def conjugated(rho, n, eps=0.05):
    """Advances of a rotation by rho seen through the conjugacy y -> y + eps sin(2 pi y): the
    lifted orbit x_k = k rho + eps sin(2 pi k rho), so its discrepancy stays below 2 eps."""
    x = np.arange(n + 1) * rho + eps * np.sin(2 * np.pi * np.arange(n + 1) * rho)
    return np.diff(x)


def test_a_locked_cycle_is_locked_at_its_p_over_q():
    c = cycle_of(conjugated(2.4, 200))            # period 5 in the phases, 12 passages
    assert c.verdict == "locked" and (c.p, c.q) == (12, 5)
    assert c.n_cycles == 199 and c.period == pytest.approx(CYCLE, rel=1e-9)
    assert abs(c.rho - 2.4) <= c.uncertainty < 2 * 0.05 * 2 / 199
    assert c.describe().startswith("stick-slip cycle locked: 12 lobe passages per 5 cycles")


def test_a_golden_torus_is_quasi_periodic_and_rho_within_its_uncertainty():
    rho = 1.0 + GOLDEN
    c = cycle_of(conjugated(rho, 400), n_b=3)
    assert c.verdict == "quasi-periodic" and (c.p, c.q) == (0, 0)
    assert abs(c.rho - rho) <= c.uncertainty < 1e-3
    assert c.largest_gap < R.FILL_GAP
    assert "quasi-periodic" in c.describe() and "not locked at q ≤ 16" in c.describe()


def test_a_torus_close_to_a_lock_is_not_called_locked():
    """rho = 12/5 + 1e-4: the phases repeat after 5 cycles within PHASE_TOL, but rho lies many
    uncertainties from 12/5, and 300 cycles leave the five clusters far from filling the circle."""
    c = cycle_of(np.full(300, 2.4 + 1e-4))
    assert c.verdict == "unresolved"
    assert c.rho == pytest.approx(2.4 + 1e-4, abs=1e-9)


def test_too_few_cycles_and_no_stick_slip():
    assert cycle_of(np.full(R.MIN_EXITS - 1, 1.5)).verdict == "too few cycles"
    assert cycle_of(np.full(R.MIN_EXITS, 1.5)).verdict != "too few cycles"
    t = np.arange(0.0, 300.0, 0.01)
    c = R.rotation_number(t, 3.0 * t - np.cos(2.0 * t), 3.0 + 2.0 * np.sin(2.0 * t), 1, 3.0,
                          THRESHOLD)
    assert c.verdict == "no stick-slip" and math.isnan(c.rho)
    assert c.describe().startswith("stick-slip cycle: none")


def test_exits_need_a_stick_between_them():
    """A slip pulse with a dip that does not stick is one cycle, not two."""
    t, phi, phi_dot, omega_mr = stick_slip(np.full(50, 1.5))
    dip = (t % CYCLE > 2.0) & (t % CYCLE < 2.2)
    phi_dot = np.where(dip, 0.1 * omega_mr, phi_dot)
    t_exit, _ = R.stick_exits(t, phi, phi_dot, R.EXIT_LEVEL * omega_mr, THRESHOLD)
    assert t_exit.size == 50


def test_stick_slip_preset_at_30_rpm_is_quasi_periodic():
    r = simulate("stick-slip", omega_mr=30 * 2 * np.pi / 60)
    c = R.stick_slip_cycle(r)
    assert c.verdict == "quasi-periodic", c.describe()
    assert c.rho == pytest.approx(1.4789, abs=3e-4) and c.uncertainty < 3e-4
    assert c.span == (300.0, 1300.0) and c.n_cycles > 300


def test_stick_slip_preset_at_50_rpm_is_locked_12_over_5():
    r = simulate("stick-slip", omega_mr=50 * 2 * np.pi / 60)
    c = R.stick_slip_cycle(r, span=500.0)
    assert c.verdict == "locked" and (c.p, c.q) == (12, 5), c.describe()
    assert abs(c.rho - 2.4) <= c.uncertainty < 5e-4


def drillsweep(*args, cwd):
    return subprocess.run([sys.executable, "-m", "drillsweep", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300, check=False)


def test_simulate_shoot_reports_the_cycle_under_no_periodic_orbit(tmp_path):
    proc = drillsweep("simulate", "--scenario", "stick-slip", "--rpm", "30", "--shoot",
                      cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    lines = [ln.strip() for ln in proc.stdout.splitlines()]
    at = next(i for i, ln in enumerate(lines) if ln.startswith("no periodic orbit: orbit sticks"))
    assert lines[at + 1].startswith("stick-slip cycle quasi-periodic: 1.478")


def test_simulate_shoot_json_carries_the_cycle(capsys):
    assert main(["simulate", "--scenario", "stick-slip", "--rpm", "30", "--shoot", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["periodic_orbit"]["converged"] is False
    cycle = out["stick_slip_cycle"]
    assert cycle["verdict"] == "quasi-periodic" and cycle["rho"] == pytest.approx(1.4789, abs=3e-4)
    assert cycle["span"] == [300.0, 1300.0] and cycle["level"] == pytest.approx(np.pi / 2)


def test_a_converged_shot_has_no_cycle(capsys):
    assert main(["simulate", "--scenario", "stick-slip", "--rpm", "50", "--shoot", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["periodic_orbit"]["converged"] is True and "stick_slip_cycle" not in out


def test_bad_input_with_shoot_is_one_line_and_exit_2(tmp_path):
    proc = drillsweep("simulate", "--scenario", "stick-slip", "--rpm", "30", "--shoot",
                      "--rtol", "0", cwd=tmp_path)
    assert proc.returncode == 2 and proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "rtol" in lines[0], proc.stderr
