"""Two-parameter continuation of a special point: the boundary curves of a stability map.

A special point of a branch (:mod:`drillsweep.periodic`: F fold, PD period doubling, NS
Neimark-Sacker, G grazing of the contact band, SO stick onset) is a periodic orbit u of P^p at
parameter lambda_1 where one more scalar condition holds, the kind's test function tau = 0:

* G: min over the period of g + eta (the orbit just touches the edge of the contact band),
* SO: min over the period of phi_dot minus the stick threshold (it just reaches the stick band),
* NS: the product of |mu|^2 - 1 over the complex pairs of multipliers (a pair on the unit circle),
* PD: det(DP^p + I) (a multiplier at -1), F: det(DP^p - I) (a multiplier at +1).

With a second parameter lambda_2 free, the five equations P^p(u) - u = 0, tau(u, lambda_1,
lambda_2) = 0 in six unknowns z = (u / scales, lambda_1 / |lambda_1,0|, lambda_2 / |lambda_2,0|)
have a curve of solutions: the special point's locus in the (lambda_1, lambda_2) plane, e.g. where
the in-contact orbit starts to bounce, in (WOB, rotary speed). :func:`follow` traces it by
pseudo-arclength continuation as :func:`drillsweep.periodic.continue_orbit` traces a branch: the
tangent the null vector of the 5 x 6 Jacobian, a Newton corrector on the extended system with the
arclength condition, the step adapted to the corrector. The Jacobian's first four rows are DP - I
(the kernel's, with the saltation term) and central differences in the two parameters; tau's row
is central differences of the return map in all six unknowns (tau is a function of the whole
orbit: a minimum over the period, or the multipliers). These are the stability maps of the
drilling literature computed rather than sampled.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import kernel as K
from .errors import InputError
from .params import Params
from .periodic import (
    CORRECTOR_REACH,
    DLAMBDA_REL,
    DS_GROW,
    DS_MIN_FACTOR,
    DS_SHRINK,
    MIN_TURN_COS,
    Problem,
    ReturnMap,
    _pairs,
    arclength_newton,
    null_tangent,
)
from .settings import SPECIAL_KINDS, Settings

#: The kinds a boundary can follow (every kind a branch locates).
KINDS = tuple(SPECIAL_KINDS)
#: Relative step (in the scaled unknowns) of tau's central differences.
TAU_STEP = 1e-6


def test_value(kind: str, rm: ReturnMap, eta: float, threshold: float) -> float:
    """tau of ``kind`` for the return map rm from a section point (module docstring)."""
    if kind == "G":
        return float(rm.obs[K.O_G_MIN]) + eta
    if kind == "SO":
        return float(rm.obs[K.O_PD_MIN]) - threshold
    mu = np.linalg.eigvals(rm.jacobian)
    if kind == "NS":
        pairs = _pairs(mu)
        if not pairs.size:
            raise InputError("no complex pair of multipliers: not a Neimark-Sacker point")
        return float(np.prod(np.abs(pairs) ** 2 - 1.0))
    if kind == "PD":
        return float(np.prod(mu + 1.0).real)
    return float(np.prod(mu - 1.0).real)


@dataclass
class Curve:
    """A special point's locus: one row per point (SI)."""

    kind: str
    params: tuple[str, str]
    crossings: int
    values: list = field(default_factory=list)          # (lambda_1, lambda_2) [SI]
    points: list = field(default_factory=list)          # section point u [SI]
    periods: list = field(default_factory=list)         # [s]
    tau: list = field(default_factory=list)             # the test function there
    multipliers: list = field(default_factory=list)
    stick_slip: list = field(default_factory=list)
    bit_bounce: list = field(default_factory=list)
    stop_reason: str = ""
    reached: bool = False

    def arrays(self) -> dict[str, np.ndarray]:
        n = len(self.values)
        mult = np.array(self.multipliers, dtype=complex).reshape(n, 4)
        lam = np.array(self.values, dtype=float).reshape(n, 2)
        return {"parameter_1": lam[:, 0].copy(), "parameter_2": lam[:, 1].copy(),
                "section_point": np.array(self.points, dtype=float).reshape(n, 4),
                "period": np.array(self.periods, dtype=float),
                "tau": np.array(self.tau, dtype=float),
                "multipliers_real": mult.real.copy(), "multipliers_imag": mult.imag.copy(),
                "multipliers_abs": np.abs(mult),
                "stick_slip": np.array(self.stick_slip, dtype=np.int8),
                "bit_bounce": np.array(self.bit_bounce, dtype=np.int8)}


class _Extended:
    """The extended system (P^p(u) - u, tau) in z = (u / scales, lambda / |lambda_0|)."""

    def __init__(self, params: Params, settings: Settings, kind: str, names: tuple[str, str],
                 crossings: int):
        self.params, self.settings, self.kind, self.names, self.p = (params, settings, kind,
                                                                     names, crossings)
        self.base = Problem(params, settings)
        self.scales = self.base.scales.copy()
        self.lam_scale = np.array([abs(getattr(params, n)) for n in names])
        self.eta = params.eta
        self.threshold = self.base.settings.stick_threshold
        self._cache: dict[tuple[float, float], Problem] = {}

    def problem(self, lam) -> Problem:
        key = (float(lam[0]), float(lam[1]))
        if key not in self._cache:
            self._cache.clear()
            self._cache[key] = Problem(self.params.replace(**dict(zip(self.names, key))),
                                       self.settings)
        return self._cache[key]

    def split(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return z[:4] * self.scales, z[4:] * self.lam_scale

    def evaluate(self, z: np.ndarray, jacobian: bool) -> tuple[np.ndarray, ReturnMap]:
        """(G(z) = (F scaled, tau), the return map)."""
        u, lam = self.split(z)
        need = jacobian or self.kind in ("NS", "PD", "F")
        rm = self.problem(lam).evaluate(u, self.p, need)
        if not rm.ok:
            raise InputError("the return map failed")
        tau = test_value(self.kind, rm, self.eta, self.threshold)
        return np.r_[(rm.point - u) / self.scales, tau], rm

    def jacobian(self, z: np.ndarray, rm: ReturnMap) -> np.ndarray:
        """dG/dz (5 x 6): DP - I scaled and central differences for the rest."""
        a = np.empty((5, 6))
        a[:4, :4] = (rm.jacobian - np.eye(4)) * self.scales[None, :] / self.scales[:, None]
        for j in range(6):
            h = (DLAMBDA_REL if j >= 4 else TAU_STEP) * max(1.0, abs(z[j]))
            e = np.zeros(6)
            e[j] = h
            plus, _ = self.evaluate(z + e, False)
            minus, _ = self.evaluate(z - e, False)
            d = (plus - minus) / (2.0 * h)
            a[4, j] = d[4]
            if j >= 4:
                a[:4, j] = d[:4]
        return a

    def correct(self, z_pred: np.ndarray, tan: np.ndarray, ds: float):
        """Newton on (G(z), tan . (z - z_pred)) = 0 (:func:`drillsweep.periodic.arclength_newton`):
        (z, rm, a, iterations) or None."""
        return arclength_newton(z_pred, tan, CORRECTOR_REACH * max(ds, self.base.tolerance),
                                self.base.tolerance, self.system)

    def system(self, z: np.ndarray):
        """(G, rm, dG/dz) at z, or None where a return or the parameters fail."""
        try:
            g, rm = self.evaluate(z, True)
            return g, rm, self.jacobian(z, rm)
        except InputError:
            return None


def follow(kind: str, params: Params, settings: Settings, u, crossings: int, param_1: str,
           param_2: str, to: float, ds: float = 0.02, max_points: int = 100,
           progress=None) -> Curve:
    """Trace the special point ``kind`` of the orbit through u (SI section point, ``crossings``
    lobe passages) at ``params``, where it holds in ``param_1``, as ``param_2`` goes towards
    ``to`` (SI). The start is corrected onto the extended system at fixed param_2 first (an
    InputError if that fails: the start is not such a special point). Stops when param_2 passes
    ``to`` (the last point corrected there), when the corrector fails at the smallest step, when
    a parameter leaves the preset's validity, or after ``max_points``."""
    if kind not in KINDS:
        raise InputError(f"unknown special point kind {kind!r} (known: {', '.join(KINDS)})")
    if param_1 == param_2:
        raise InputError(f"the two parameters must differ, got {param_1!r} twice")
    if not ds > 0:
        raise InputError(f"ds must be positive, got {ds!r}")
    ext = _Extended(params, settings, kind, (param_1, param_2), crossings)
    lam0 = np.array([getattr(params, param_1), getattr(params, param_2)], dtype=float)
    if to == lam0[1]:
        raise InputError(f"--to equals the start value {lam0[1]:g} of {param_2}")
    direction = 1.0 if to > lam0[1] else -1.0
    z = np.r_[np.asarray(u, dtype=float) / ext.scales, lam0 / ext.lam_scale]
    fixed = np.r_[np.zeros(5), 1.0]                       # the start: param_2 held
    got = ext.correct(z, fixed, ds)
    if got is None:
        raise InputError(f"the start is not a {SPECIAL_KINDS[kind]} point of the orbit "
                         f"(Newton on the extended system failed at {param_2} = {lam0[1]:g})")
    z, rm, a, _ = got
    curve = Curve(kind=kind, params=(param_1, param_2), crossings=crossings)
    tan = null_tangent(a, np.r_[np.zeros(5), direction])
    _record(curve, ext, z, rm)
    step, ds_max = ds, 10.0 * ds
    while len(curve.values) < max_points:
        z_pred = z + step * tan
        if (z_pred[5] * ext.lam_scale[1] - to) * direction >= 0.0:
            return _finish(curve, ext, z, tan, to, ds)
        try:
            ext.problem(ext.split(z_pred)[1])
        except InputError as exc:
            curve.stop_reason = f"parameter outside the preset's validity: {exc}"
            return curve
        got = ext.correct(z_pred, tan, step)
        new_tan = null_tangent(got[2], tan) if got is not None else None
        if got is None or float(new_tan @ tan) < MIN_TURN_COS:
            step *= DS_SHRINK
            if step < DS_MIN_FACTOR * ds:
                lam = ext.split(z)[1]
                curve.stop_reason = (f"Newton corrector failed at ds = {step / DS_SHRINK:.3g} "
                                     f"near ({param_1}, {param_2}) = ({lam[0]:.6g}, "
                                     f"{lam[1]:.6g})")
                return curve
            continue
        z, rm, _, its = got
        tan = new_tan
        _record(curve, ext, z, rm)
        if progress:
            progress(curve)
        if its <= 3:
            step = min(step * DS_GROW, ds_max)
    curve.stop_reason = f"stopped after {max_points} points (--max-points)"
    return curve


def _finish(curve: Curve, ext: _Extended, z: np.ndarray, tan: np.ndarray, to: float,
            ds: float) -> Curve:
    """The last point at param_2 = to: the predictor to there, corrected at param_2 held."""
    w = (to / ext.lam_scale[1] - z[5]) / tan[5]
    try:
        got = ext.correct(z + w * tan, np.r_[np.zeros(5), 1.0], max(abs(w), ds))
    except InputError as exc:
        curve.stop_reason = f"parameter outside the preset's validity: {exc}"
        return curve
    if got is None:
        curve.stop_reason = f"the last point at {ext.names[1]} = {to:g} did not converge"
        return curve
    _record(curve, ext, got[0], got[1])
    curve.stop_reason = f"reached {ext.names[1]} = {to:g}"
    curve.reached = True
    return curve


def _record(curve: Curve, ext: _Extended, z: np.ndarray, rm: ReturnMap) -> None:
    u, lam = ext.split(z)
    curve.values.append((float(lam[0]), float(lam[1])))
    curve.points.append(u.copy())
    curve.periods.append(rm.time)
    curve.tau.append(test_value(ext.kind, rm, ext.eta, ext.threshold))
    curve.multipliers.append(np.linalg.eigvals(rm.jacobian))
    curve.stick_slip.append(bool(rm.obs[K.O_STICK_FLAG]))
    curve.bit_bounce.append(bool(rm.obs[K.O_BOUNCE_FLAG]))


def start_from_branch(branch: dict, point: int | None, kind: str | None) -> tuple[int, str]:
    """The row of a branch file (:func:`drillsweep.store.read_branch`) to start from: ``point``,
    or the first located point of ``kind``; (row, kind), or an InputError naming what is wrong."""
    special = [s.decode() if isinstance(s, bytes) else str(s) for s in branch["special"]]
    located = np.asarray(branch["located"], dtype=bool)
    n = len(special)
    if point is None:
        if kind is None:
            raise InputError("give --point or --kind: which special point to follow")
        rows = [k for k in range(n) if special[k] == kind and located[k]]
        if not rows:
            have = sorted({s for s, loc in zip(special, located) if s and loc})
            raise InputError(f"the branch has no located {kind} point (it has: "
                             f"{', '.join(have) or 'none'})")
        return rows[0], kind
    if not 0 <= point < n:
        raise InputError(f"--point {point} is outside the branch's 0..{n - 1}")
    if not (special[point] and located[point]):
        raise InputError(f"--point {point} is not a located special point (special "
                         f"{special[point]!r}, located {int(located[point])})")
    if kind is not None and kind != special[point]:
        raise InputError(f"--point {point} is a {special[point]} point, not {kind}")
    return point, special[point]


def describe(curve: Curve) -> str:
    lam = np.array(curve.values)
    return (f"{SPECIAL_KINDS[curve.kind]} curve, {len(curve.values)} points, {curve.params[1]} "
            f"{lam[0, 1]:g} -> {lam[-1, 1]:g}, {curve.params[0]} {lam[:, 0].min():.6g} .. "
            f"{lam[:, 0].max():.6g}; {curve.stop_reason}") if curve.values else curve.stop_reason


__all__ = ["Curve", "KINDS", "follow", "start_from_branch", "test_value", "describe"]
