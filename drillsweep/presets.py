"""The paper's Tables 1-8 as named scenarios, in SI.

Values are the SI rows of the tables as printed (kN, rad/s, mm, kg/m³, Pa·s). The tables converted
lbf with 4.4763 N/lbf (:data:`drillsweep.units.N_PER_LBF_PAPER_TABLES`), so a preset's WOB differs
by 0.6 % from the same lbf typed by a user, which uses the exact factor (MODEL-NOTES §3).
"""

from __future__ import annotations

from dataclasses import dataclass

from .errors import InputError
from .params import MATERIALS, Params

MM = 1.0e-3
KN = 1.0e3

#: Table 1: rate-of-penetration constants, transition band and friction smoothing.
TABLE_1 = {"e_1": 1.35e-8, "e_2": -1.9e-4, "eta": 1.0e-6, "tau": 10.9, "eps": 1.0e4}

#: Table 3: fluid, formation and bit-rock constants (n_b = 1 as printed).
TABLE_3 = {
    "rho_f": 1497.83, "mu_f": 0.2, "C_A": 1.7, "c_a": 4000.0, "k_c": 25.0e6,
    "s_0": 1.0 * MM, "n_b": 1.0, "mu_e": 0.35, "mu_d": 0.3, "zeta": 0.1,
}


def _operating(F_b_kN, omega_mr, l_dp, d_i, d_e, d_ci, d_ce, d_p, l_BHA=200.0):
    """One row of Tables 2, 4-8: kN, rad/s, m and mm as printed."""
    return {
        "F_b": F_b_kN * KN, "omega_mr": omega_mr, "l_BHA": l_BHA, "l_dp": l_dp,
        "d_i": d_i * MM, "d_e": d_e * MM, "d_ci": d_ci * MM, "d_ce": d_ce * MM, "d_p": d_p * MM,
    }


TABLE_2 = _operating(44.763, 5.23599, 700.0, 101.6, 127.0, 76.2, 228.6, 444.5)
TABLE_4 = _operating(67.1445, 3.14159, 4000.0, 70.2056, 88.9, 71.4375, 165.1, 660.4)
TABLE_5 = _operating(22.3815, 7.33038, 5000.0, 70.2056, 88.9, 71.4375, 165.1, 444.5)
TABLE_6 = _operating(22.3815, 7.33038, 5000.0, 70.2056, 88.9, 71.4375, 165.1, 444.5)
#: Table 7 leaves l_dp to the sweep; 780 m (the torsional resonance of §4.1) is the default.
TABLE_7 = _operating(22.3815, 3.14159, 780.0, 135.763, 168.275, 76.2, 228.6, 311.15)
#: Table 8 leaves WOB and omega_mr to the sweep; 5000 lb (22.3815 kN) and 30 RPM are the defaults.
TABLE_8 = _operating(22.3815, 3.14159, 4000.0, 135.763, 168.275, 76.2, 228.6, 311.15)


@dataclass(frozen=True)
class Scenario:
    """A named parameter set with its default simulation window (MODEL-NOTES §4)."""

    name: str
    tables: str
    description: str
    params: Params
    t_end: float        # [s]
    transient: float    # [s] discarded before the analysis window [transient, t_end)


def _params(*parts: dict, **changes) -> Params:
    values: dict = {}
    for part in (TABLE_1, TABLE_3, *parts):
        values.update(part)
    values.update(changes)
    return Params(**values, **MATERIALS["paper"], materials="paper")


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("normal", "Tables 1, 2, 3", "normal operation (Section 3.1, Figs 2-3)",
                 _params(TABLE_2), 300.0, 250.0),
        Scenario("stick-slip", "Tables 1, 3, 4", "stick-slip (Section 3.2, Figs 4-5)",
                 _params(TABLE_4), 300.0, 250.0),
        Scenario("bit-bounce", "Tables 1, 3, 5", "bit-bounce (Section 3.3, Figs 6-7)",
                 _params(TABLE_5), 300.0, 250.0),
        Scenario("stick-slip-bit-bounce", "Tables 1, 3, 6 with mu_e=0.6, mu_d=0.5",
                 "simultaneous stick-slip and bit-bounce (Section 3.4, Fig 8)",
                 _params(TABLE_6, mu_e=0.6, mu_d=0.5), 100.0, 50.0),
        Scenario("length-sweep", "Tables 1, 3, 7 with n_b=3",
                 "drill-pipe length sweeps (Section 4.1, Figs 9-14); l_dp=780 m by default",
                 _params(TABLE_7, n_b=3.0), 1500.0, 1400.0),
        Scenario("frequency-sweep", "Tables 1, 3, 8 with n_b=3",
                 "rotary-speed sweeps (Section 4.2, Fig 15); WOB 22.3815 kN and 3.14159 rad/s by default",
                 _params(TABLE_8, n_b=3.0), 1500.0, 1400.0),
    )
}


def scenario(name: str) -> Scenario:
    """The named scenario; an unknown name is an :class:`InputError` listing the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise InputError(f"unknown scenario {name!r} (known: {', '.join(SCENARIOS)})") from None
