"""Floquet multipliers of a periodic orbit from its segment factors, without their explicit product.

A periodic orbit of p lobe passages has the monodromy DP^p(u) = M_p ... M_1, M_k = DP^1(u_{k-1})
the one-passage Jacobians along the chain u_k = P^1(u_{k-1}) (:func:`segment_factors`). The
explicit product mixes scales: a stick phase contracts one direction by about exp(-2e5 t_stick)
inside a factor, an unstable orbit grows another by 1e1-1e3, and eigenvalues of the product are
then only accurate to eps x its norm (the small ones are lost, the product may overflow).

:func:`periodic_schur` works on the factors instead, by orthogonal (simultaneous) iteration over
the cycle, M_k Q_{k-1} = Q_k R_k (R_k upper triangular with diag >= 0), one cycle after the other
with Q_0 of the next cycle = Q_p of the last, so that Q_0^T (M_p ... M_1) Q_0 = Z R_p ... R_1 with
Z = Q_0^T Q_p. The leading j columns converge to the dominant j-dimensional invariant subspace at
the rate |mu_{j+1} / mu_j| per cycle; where the leak ``max |Z[j:, :j]|`` is below ``tol`` the
spectrum splits at j. The products of diag(R_k) are the volume growths of the nested subspaces, so
a multiplier of its own (a 1 x 1 block) is exp(sum_k log R_k[i, i]) with the sign of Z[i, i], to
relative accuracy ~ the leak whatever the other multipliers are (1e-300 beside 1e3). A complex
pair, whose 2 x 2 block never becomes triangular, and multipliers of nearly equal modulus, which
split slowly, form blocks b: their multipliers are the eigenvalues of Z[b, b] R_p[b, b] ... R_1[b, b],
the product of the blocks formed with a rescaling per factor (log norms accumulated). That is an
explicit product only among multipliers of similar modulus, where it loses nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .kernel import layout as K
from .settings import Status

#: The spectrum splits between the leading j and the other columns when the leak, the largest
#: entry of Z[j:, :j] (Z = Q_0^T Q_p, orthogonal, so scale-free), is at most this.
TOL = 1e-13
#: A block of several multipliers is accepted (the iteration has converged) when their moduli
#: lie within this factor of one another (min / max): its explicit block product then loses at
#: most a digit. Real multipliers further apart split in a few cycles.
BLOCK_SPREAD = 0.1
#: Cycles over the p factors before giving up (then ``converged`` is False, see periodic_schur).
MAX_CYCLES = 1000


@dataclass(frozen=True)
class PeriodicSchur:
    """The multipliers of a product of factors, from :func:`periodic_schur`.

    ``multipliers`` (complex) are ordered by modulus, descending, a complex pair with the
    positive imaginary part first; ``log_moduli`` are their ln |mu| (finite where the multiplier
    under- or overflows as a float; -inf for an exact zero); ``blocks`` the sizes of the diagonal
    blocks, in the iteration's order; ``cycles`` the cycles iterated; ``leak`` the largest leak at
    the splits used.
    """

    multipliers: np.ndarray
    log_moduli: np.ndarray
    blocks: tuple[int, ...]
    cycles: int
    converged: bool
    leak: float


def segment_factors(prob, u, p: int) -> np.ndarray:
    """The p one-passage Jacobians DP^1(u_k), k = 0 .. p-1, along u_{k+1} = P^1(u_k), u_0 = u.

    ``prob`` is a :class:`drillsweep.periodic.Problem`. Returns float64[p, 4, 4], factor k
    applied k-th (DP^p(u) = F[p-1] @ ... @ F[0]). Raises InputError when a return fails.
    """
    if isinstance(p, bool) or not isinstance(p, (int, np.integer)) or p < 1:
        raise InputError(f"p must be a positive integer, got {p!r}")
    uk = np.asarray(u, dtype=np.float64)
    if uk.shape != (4,) or not np.all(np.isfinite(uk)):
        raise InputError(f"u must be four finite numbers (x, x_dot, theta, phi_dot), got {u!r}")
    out = np.empty((int(p), 4, 4))
    for k in range(int(p)):
        rm = prob.evaluate(uk, 1)
        if not rm.ok:
            why = (f"no lobe passage within {rm.time:.4g} s" if rm.status == K.STATUS_NO_RETURN
                   else Status(rm.status).message)
            raise InputError(f"the return from passage {k} of {p} failed: {why}")
        out[k] = rm.jacobian
        uk = rm.point
    return out


def product_eigenvalues(factors) -> np.ndarray:
    """The eigenvalues of factors[-1] @ ... @ factors[0] without forming the product: the
    ``multipliers`` of :func:`periodic_schur` (complex[n], by modulus, descending)."""
    return periodic_schur(factors).multipliers


def periodic_schur(factors, tol: float = TOL, max_cycles: int = MAX_CYCLES) -> PeriodicSchur:
    """The eigenvalues of the product of ``factors`` (n x n each, factors[0] applied first) by
    orthogonal iteration over the cycle (module docstring).

    Converged when every block between splits (leak <= ``tol``) is a single multiplier or its
    multipliers' moduli lie within BLOCK_SPREAD of one another. When ``max_cycles`` pass first,
    the last cycle's blocks are used as they are and ``converged`` is False: a block that did not
    split has its multipliers from its explicit (rescaled) block product, as accurate as
    np.linalg.eigvals of the full product is for them, no worse.
    """
    m = np.asarray(factors, dtype=np.float64)
    if m.ndim != 3 or m.shape[0] < 1 or m.shape[1] != m.shape[2] or m.shape[1] < 1:
        raise InputError(f"factors must be p >= 1 square matrices of one size, got shape "
                         f"{m.shape}")
    if not np.all(np.isfinite(m)):
        raise InputError("factors must be finite")
    n = m.shape[1]
    q0 = np.eye(n)
    for cycle in range(1, max_cycles + 1):
        q, rs = q0, np.empty_like(m)
        for k in range(m.shape[0]):
            q, rs[k] = _qr_positive(m[k] @ q)
        z = q0.T @ q
        splits, leak = _splits(z, tol)
        blocks = [(a, b) for a, b in zip(splits[:-1], splits[1:], strict=True)]
        values = [_block_values(z, rs, a, b) for a, b in blocks]
        if all(b - a == 1 or _spread(lm) >= BLOCK_SPREAD for (a, b), (lm, _) in
               zip(blocks, values, strict=True)):
            return _result(values, blocks, cycle, True, leak)
        q0 = q
    return _result(values, blocks, max_cycles, False, leak)


def _qr_positive(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """QR with diag(R) >= 0, so that Q does not flip sign from one cycle to the next."""
    q, r = np.linalg.qr(a)
    s = np.where(np.diag(r) < 0.0, -1.0, 1.0)
    return q * s, r * s[:, None]


def _splits(z: np.ndarray, tol: float) -> tuple[list[int], float]:
    """The block boundaries 0 = j_0 < ... = n where the leak max |Z[j:, :j]| <= tol, and the
    largest leak among them."""
    n = z.shape[0]
    splits, worst = [0], 0.0
    for j in range(1, n):
        leak = float(np.max(np.abs(z[j:, :j])))
        if leak <= tol:
            splits.append(j)
            worst = max(worst, leak)
    splits.append(n)
    return splits, worst


def _block_values(z: np.ndarray, rs: np.ndarray, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    """(ln |mu|, mu / |mu|) of the block a:b: from the log-sum of diag(R_k) for a single
    multiplier, else from the eigenvalues of Z[b, b] times the rescaled product of the blocks."""
    if b - a == 1:
        d = rs[:, a, a]
        log_mod = -math.inf if np.any(d == 0.0) else float(np.sum(np.log(d)))
        return np.array([log_mod]), np.array([1.0 if z[a, a] >= 0.0 else -1.0], dtype=complex)
    prod, log_scale = np.eye(b - a), 0.0
    for r in rs[:, a:b, a:b]:
        prod = r @ prod
        s = float(np.linalg.norm(prod))
        if s == 0.0:
            return np.full(b - a, -math.inf), np.ones(b - a, dtype=complex)
        prod /= s
        log_scale += math.log(s)
    mu = np.linalg.eigvals(z[a:b, a:b] @ prod).astype(complex)
    mod = np.abs(mu)
    with np.errstate(divide="ignore"):
        log_mod = np.log(mod) + log_scale
    phase = np.where(mod > 0.0, mu / np.where(mod > 0.0, mod, 1.0), 1.0)
    return log_mod, phase


def _spread(log_mod: np.ndarray) -> float:
    """min |mu| / max |mu| of a block."""
    return math.exp(float(np.min(log_mod) - np.max(log_mod))) if np.all(np.isfinite(log_mod)) \
        else 0.0


def _result(values, blocks, cycles: int, converged: bool, leak: float) -> PeriodicSchur:
    log_mod = np.concatenate([v[0] for v in values])
    phase = np.concatenate([v[1] for v in values])
    order = np.lexsort((-phase.imag, -log_mod))
    log_mod, phase = log_mod[order], phase[order]
    with np.errstate(over="ignore", invalid="ignore"):      # inf x 0 where a part is zero
        r = np.exp(log_mod)
        mu = np.where(phase.real == 0.0, 0.0, r * phase.real) + \
            1j * np.where(phase.imag == 0.0, 0.0, r * phase.imag)
    return PeriodicSchur(multipliers=mu, log_moduli=log_mod,
                         blocks=tuple(b - a for a, b in blocks), cycles=cycles,
                         converged=converged, leak=leak)
