"""Model parameters in SI and the coefficients derived from them.

:class:`Params` holds what a user chooses (the paper's Tables 1-8 plus the material constants the
paper omits); :class:`Coefficients` holds what the equations of motion use, computed once by
:func:`derive` with the paper's equation numbers. Both are frozen: a sweep builds a new
``Params`` per point with :meth:`Params.replace`, never mutates a shared one.

Nomenclature (symbols spelled in ASCII so equations can be checked by eye):

==========  ===========  ===========================================  ==========  ===============
field       symbol       meaning                                      unit        source
==========  ===========  ===========================================  ==========  ===============
F_b         F̲_b          nominal weight on bit (WOB)                  N           Tables 2-8
omega_mr    ω_mr         rotary-table speed                           rad/s       Tables 2-8
l_BHA       l_BHA        bottom-hole-assembly (drill-collar) length   m           Tables 2-8
l_dp        l_dp         drill-pipe length                            m           Tables 2-8
d_i, d_e    d_i, d_e     drill-pipe inner / outer diameter            m           Tables 2-8
d_ci, d_ce  d_ci, d_ce   drill-collar inner / outer diameter          m           Tables 2-8
d_p         d_p          bit diameter (r_h = d_p / 2)                 m           Tables 2-8
rho_f       ρ_f          drilling-fluid density                       kg/m³       Table 3
mu_f        μ_f          drilling-fluid viscosity                     Pa·s        Table 3
C_A         C_A          added-mass coefficient                       1           Table 3
c_a         c_a          axial damping                                N·s/m       Table 3
k_c         k_c          formation stiffness                          N/m         Table 3
s_0         s_0          formation surface elevation amplitude        m           Table 3
n_b         n_b          lobes of the surface pattern (integer)       1           Table 3, §4
mu_e, mu_d  μ_e, μ_d     static / dynamic friction coefficients       1           Table 3
zeta        ζ            cutting-torque coefficient                   1           Table 3
e_1, e_2    e_1, e_2     rate-of-penetration constants (c_1, c_2)     m/(N·s^½),  Table 1, Eq 11
                                                                      m/s
eta         η            half-width of the contact transition band    m           Table 1
tau         τ            friction-smoothing decay constant            s/rad       Table 1, Eq 12
eps         ε            friction-smoothing sharpness                 s/rad       Table 1, Eq 12
rho         ρ            steel density                                kg/m³       MODEL-NOTES §1
E           E            Young's modulus                              Pa          MODEL-NOTES §1
G           G            shear modulus                                Pa          MODEL-NOTES §1
materials   —            name of the material set rho, E, G came from  —           MODEL-NOTES §1
==========  ===========  ===========================================  ==========  ===============
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields

from .errors import InputError

#: Material sets (MODEL-NOTES §1). ``paper`` reproduces the paper's numbers (G/ρ pinned by its
#: sqrt(k_t/I_t) = 9.4471 rad/s at l_dp = 780 m); ``steel`` is physical steel.
MATERIALS: dict[str, dict[str, float]] = {
    "paper": {"rho": 7850.0, "E": 2.03e11, "G": 7.8e11},
    "steel": {"rho": 7850.0, "E": 2.03e11, "G": 7.8e10},
}


@dataclass(frozen=True)
class Params:
    """Inputs of the model, all SI (see the module docstring for the nomenclature)."""

    F_b: float
    omega_mr: float
    l_BHA: float
    l_dp: float
    d_i: float
    d_e: float
    d_ci: float
    d_ce: float
    d_p: float
    rho_f: float
    mu_f: float
    C_A: float
    c_a: float
    k_c: float
    s_0: float
    n_b: float
    mu_e: float
    mu_d: float
    zeta: float
    e_1: float
    e_2: float
    eta: float
    tau: float
    eps: float
    rho: float
    E: float
    G: float
    materials: str = field(default="paper")

    def __post_init__(self) -> None:
        validate(self)

    def replace(self, **changes: object) -> Params:
        """A new validated ``Params`` with ``changes``; unknown field names are refused.

        ``materials=NAME`` applies that material set's rho, E, G (before other changes); changing
        rho, E or G away from the named set's values relabels the result ``custom``.
        """
        names = field_names()
        for key in changes:
            if key not in names:
                raise InputError(f"unknown parameter field {key!r} (known: {', '.join(sorted(names))})")
        base = self
        if "materials" in changes:
            name = changes.pop("materials")
            base = base.with_materials(name) if name != CUSTOM else dataclasses.replace(
                base, materials=CUSTOM)
        label = base.materials
        if label in MATERIALS and any(k in changes and changes[k] != MATERIALS[label][k]
                                      for k in ("rho", "E", "G")):
            label = CUSTOM
        return dataclasses.replace(base, **changes, materials=label)

    def with_materials(self, name: str) -> Params:
        """The same parameters with the named material set's ρ, E, G."""
        if not isinstance(name, str) or name not in MATERIALS:
            raise InputError(f"unknown material set {name!r} (known: {', '.join(MATERIALS)})")
        return dataclasses.replace(self, materials=name, **MATERIALS[name])

    def to_dict(self) -> dict[str, object]:
        return dataclasses.asdict(self)


#: The label of parameters whose rho, E, G were set by hand rather than from a named set.
CUSTOM = "custom"


def field_names() -> frozenset[str]:
    return frozenset(f.name for f in fields(Params))


def numeric_field_names() -> tuple[str, ...]:
    return tuple(f.name for f in fields(Params) if f.name != "materials")


_POSITIVE = (
    "F_b", "omega_mr", "l_BHA", "l_dp", "d_i", "d_e", "d_ci", "d_ce", "d_p",
    "k_c", "n_b", "eta", "eps", "rho", "E", "G",
)
_NON_NEGATIVE = ("rho_f", "mu_f", "C_A", "c_a", "s_0", "mu_e", "mu_d", "zeta", "tau")


def validate(p: Params) -> None:
    """Refuse parameters the model cannot use, with a message naming the field and value."""
    for name in numeric_field_names():
        value = getattr(p, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"parameter {name} must be a number, got {value!r}")
        if not math.isfinite(value):
            raise InputError(f"parameter {name} must be finite, got {value!r}")
    for name in _POSITIVE:
        if getattr(p, name) <= 0.0:
            raise InputError(f"parameter {name} must be positive, got {getattr(p, name)!r}")
    for name in _NON_NEGATIVE:
        if getattr(p, name) < 0.0:
            raise InputError(f"parameter {name} must be non-negative, got {getattr(p, name)!r}")
    if p.materials != CUSTOM:
        if not isinstance(p.materials, str) or p.materials not in MATERIALS:
            raise InputError(f"unknown material set {p.materials!r} "
                             f"(known: {', '.join(MATERIALS)}, or {CUSTOM!r} for your own rho, E, G)")
        for key, value in MATERIALS[p.materials].items():
            if getattr(p, key) != value:
                raise InputError(f"parameter {key}={getattr(p, key)!r} is not the {p.materials!r} "
                                 f"set's {value!r}; label it materials={CUSTOM!r}")
    if p.n_b != round(p.n_b):
        raise InputError(f"parameter n_b must be an integer number of lobes, got {p.n_b!r}")
    if not p.d_i < p.d_e:
        raise InputError(f"drill-pipe inner diameter d_i={p.d_i!r} m must be below d_e={p.d_e!r} m")
    if not p.d_ci < p.d_ce:
        raise InputError(f"drill-collar inner diameter d_ci={p.d_ci!r} m must be below d_ce={p.d_ce!r} m")
    if not p.d_p > p.d_ce:
        raise InputError(
            f"bit diameter d_p=2 r_h={p.d_p!r} m must exceed the collar diameter d_ce={p.d_ce!r} m (Eq. 22)"
        )
    rop = rate_of_penetration(p.F_b, p.omega_mr, p.e_1, p.e_2)
    if not rop > 0.0:
        raise InputError(
            f"rate of penetration P = e_1 F_b sqrt(omega_mr) + e_2 = {rop:.3g} m/s is not positive "
            f"for F_b={p.F_b:g} N and omega_mr={p.omega_mr:g} rad/s (Eq. 11); raise the WOB or the speed"
        )


def rate_of_penetration(F_b: float, omega_mr: float, e_1: float, e_2: float) -> float:
    """Average rate of penetration P [m/s] (Eq. 11)."""
    return e_1 * F_b * math.sqrt(omega_mr) + e_2


@dataclass(frozen=True)
class Coefficients:
    """Coefficients of the equations of motion (Eqs. 1-22), SI. Build with :func:`derive`."""

    m_BHA: float      # [kg]       Eq 17
    m_ad: float       # [kg]       Eq 18
    m_a: float        # [kg]       Eq 16
    c_a: float        # [N·s/m]    Table 3
    k_a: float        # [N/m]      Eq 19
    k_c: float        # [N/m]      Table 3
    F_b: float        # [N]        nominal WOB
    F_0: float        # [N]        Eqs 4-5: F_b (1 + k_a/k_c)
    x_static: float   # [m]        Eq 1: F_b / k_c
    I_t: float        # [kg·m²]    Eq 20
    c_t: float        # [N·m·s/rad] Eq 22
    k_t: float        # [N·m/rad]  Eq 21
    omega_mr: float   # [rad/s]
    omega_t: float    # [rad/s]    sqrt(k_t / I_t)
    omega_a: float    # [rad/s]    sqrt((k_a + k_c) / m_a), axial natural frequency in contact
    r_h: float        # [m]        d_p / 2
    P: float          # [m/s]      Eq 11
    delta_c: float    # [m]        Eq 10 with omega_d = omega_mr
    cut: float        # [m]        zeta sqrt(r_h delta_c), the cutting arm of Eq 9
    s_0: float        # [m]
    n_b: float        # [1]
    mu_e: float
    mu_d: float
    zeta: float
    tau: float        # [s/rad]
    eps: float        # [s/rad]
    eta: float        # [m]

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)


def derive(p: Params) -> Coefficients:
    """Compute the coefficients of Eqs. 1-22 from validated parameters."""
    pi = math.pi
    m_BHA = p.rho * pi * (p.d_ce**2 - p.d_ci**2) * p.l_BHA / 4.0                  # Eq 17
    m_ad = p.rho_f * pi * (p.d_ci**2 + p.C_A * p.d_ce**2) * p.l_BHA / 4.0          # Eq 18
    m_a = m_BHA + m_ad + p.rho * pi * (p.d_e**2 - p.d_i**2) * p.l_dp / 12.0       # Eq 16
    k_a = p.E * pi * (p.d_e**2 - p.d_i**2) / (4.0 * p.l_dp)                        # Eq 19
    I_t = (p.rho * pi * (p.d_ce**4 - p.d_ci**4) * p.l_BHA / 32.0
           + p.rho * pi * (p.d_e**4 - p.d_i**4) * p.l_dp / (3.0 * 32.0))          # Eq 20
    k_t = p.G * pi * (p.d_e**4 - p.d_i**4) / (32.0 * p.l_dp)                       # Eq 21
    r_h = p.d_p / 2.0
    c_t = pi * p.mu_f * p.l_BHA * p.d_ce**3 / (2.0 * (2.0 * r_h - p.d_ce))         # Eq 22
    P = rate_of_penetration(p.F_b, p.omega_mr, p.e_1, p.e_2)                        # Eq 11
    delta_c = 2.0 * pi * P / p.omega_mr                                             # Eq 10
    return Coefficients(
        m_BHA=m_BHA, m_ad=m_ad, m_a=m_a, c_a=p.c_a, k_a=k_a, k_c=p.k_c,
        F_b=p.F_b, F_0=p.F_b * (1.0 + k_a / p.k_c), x_static=p.F_b / p.k_c,         # Eqs 1, 4-5
        I_t=I_t, c_t=c_t, k_t=k_t, omega_mr=p.omega_mr, omega_t=math.sqrt(k_t / I_t),
        omega_a=math.sqrt((k_a + p.k_c) / m_a), r_h=r_h, P=P, delta_c=delta_c,
        cut=p.zeta * math.sqrt(r_h * delta_c), s_0=p.s_0, n_b=float(p.n_b),
        mu_e=p.mu_e, mu_d=p.mu_d, zeta=p.zeta, tau=p.tau, eps=p.eps, eta=p.eta,
    )
