"""Periodic orbits by multiple shooting on the lobe-passage section, nodes at every passage.

Single shooting (:func:`drillsweep.periodic.shoot`) solves P^p(u) - u = 0 with DP^p, the product
of the p one-passage Jacobians. For a saddle orbit that product grows like |mu_u| (the unstable
multiplier) and P^p is only as linear as its most stretched passage allows, so Newton's basin on
P^p shrinks with p and |mu_u|; through a stick phase the product also mixes a contraction of about
exp(-2e5 t_stick) with O(1) factors. Multiple shooting keeps the p passages apart: the unknowns are
the p section points U = (u_0, ..., u_{p-1}) (each (x [m], x_dot [m/s], theta [rad], phi_dot
[rad/s]) at psi = 0), and the residuals are

    R_k(U) = P(u_k) - u_{k+1 mod p},   k = 0 .. p-1,

each P a single lobe passage with its 4x4 Jacobian M_k = DP(u_k) (:meth:`Problem.evaluate` with
one crossing). The Newton matrix is block-cyclic: M_k on the diagonal block (k, k), -I on (k, k+1
mod p). It is solved as one dense 4p x 4p system in the scaled variables of
:attr:`Problem.scales` (as :func:`periodic._newton_step` does for p = 1): LU with pivoting on the
block system never forms the product M_{p-1} ... M_0, which is the point; for the periods used
here (p <= 16, 64 unknowns) the dense solve costs nothing beside one return.

Damping, convergence and failure are :func:`periodic._shoot`'s (one damped Newton,
:func:`periodic.damped_newton`) with the residual norm taken over all p blocks (scaled): a step is halved until the scaled residual decreases; converged when that
residual is below rtol and the scaled Newton correction below :func:`periodic.tolerance`, or,
where the damped Newton stalls, when both are within that tolerance (the return map's noise).
For p = 1 it is single shooting.

The multipliers are the eigenvalues of M_{p-1} ... M_0 from the periodic QR of the p factors at
the converged nodes (:func:`drillsweep.floquet.product_eigenvalues`), so a large unstable
multiplier and a stick phase's tiny one are both accurate. The observables over one period are
those of one P^p evaluation from u_0 (:func:`periodic._orbit`).

Nodes are at every lobe passage (the acceptable first version of issue 17, item 3); nodes at the
entries and exits of the stick and contact bands inside a passage (where an orbit hugging a
repelling slow manifold would need them) are not built.
"""

from __future__ import annotations

import time

import numpy as np

from . import kernel as K
from .errors import InputError
from .floquet import product_eigenvalues
from .params import Params
from .periodic import (MAX_ITERATIONS, PeriodicOrbit, Problem, ReturnMap, _failure,
                       _map_failure, _orbit, damped_newton, newton_failure, newton_solve)
from .settings import Settings


def multishoot(params: Params, settings: Settings, nodes, max_iterations: int = MAX_ITERATIONS
               ) -> PeriodicOrbit:
    """Newton on the p passage residuals P(u_k) - u_{k+1 mod p} from the seed ``nodes``.

    Args:
        params: the model (SI); settings: the integration settings used for every passage.
        nodes: float[p, 4], p >= 1 section points (x, x_dot, theta, phi_dot) [SI], in passage
            order (e.g. p consecutive lobe passages of a run: ``Result.sections[-p:, 1:]``).
        max_iterations: Newton iterations before giving up.

    Returns:
        a :class:`~drillsweep.periodic.PeriodicOrbit` with ``crossings`` = p and
        ``section_point`` = u_0; one that did not converge says why in ``reason``.
    """
    return _multishoot(Problem(params, settings), check_nodes(nodes), int(max_iterations))


def check_nodes(nodes) -> np.ndarray:
    """The seed nodes as float64[p, 4]; an InputError unless they are p >= 1 finite section points
    with phi_dot > 0 (a lobe passage)."""
    u = np.asarray(nodes, dtype=np.float64)
    if u.ndim != 2 or u.shape[0] < 1 or u.shape[1] != 4 or not np.all(np.isfinite(u)):
        raise InputError(f"nodes must be p >= 1 rows of four finite numbers (x, x_dot, theta, "
                         f"phi_dot), got shape {np.shape(u)}")
    if not np.all(u[:, 3] > 0.0):
        raise InputError("every node's phi_dot must be positive (a lobe passage)")
    return u.copy()


def nodes_from_point(prob: Problem, u, p: int) -> np.ndarray:
    """p nodes by single passages from u (the chain u, P(u), ..., P^{p-1}(u)): the seed single
    shooting from u would use, split at its passages. InputError when a passage fails."""
    pts = [np.asarray(u, dtype=np.float64)]
    for k in range(p - 1):
        rm = prob.evaluate(pts[-1], 1, jacobian=False)
        if not rm.ok:
            raise InputError(f"the seed's passage {k + 1} of {p} failed: {_map_failure(rm, 1)}")
        pts.append(rm.point.copy())
    return np.array(pts)


class _Chain:
    """The p one-passage returns at nodes U (with their Jacobians, or without): the residuals,
    their scaled norm and the factors."""

    def __init__(self, prob: Problem, u: np.ndarray, jacobian: bool = True):
        self.u = u
        self.returns: list[ReturnMap] = []
        self.rhs = 0
        for k in range(u.shape[0]):
            rm = prob.evaluate(u[k], 1, jacobian=jacobian)
            self.rhs += int(rm.obs[K.O_N_RHS])
            self.returns.append(rm)
            if not rm.ok:
                break

    @property
    def ok(self) -> bool:
        return len(self.returns) == self.u.shape[0] and self.returns[-1].ok

    @property
    def failed(self) -> ReturnMap:
        return self.returns[-1]

    @property
    def sticks(self) -> bool:
        return any(bool(rm.obs[K.O_STICK_FLAG]) for rm in self.returns)

    def residual(self) -> np.ndarray:
        """R[k] = P(u_k) - u_{k+1 mod p}, float[p, 4] (SI)."""
        return np.array([rm.point for rm in self.returns]) - np.roll(self.u, -1, axis=0)

    def factors(self) -> np.ndarray:
        return np.array([rm.jacobian for rm in self.returns])


class _Multiple:
    """The p passage residuals for :func:`drillsweep.periodic.damped_newton`."""

    def __init__(self, prob: Problem):
        self.prob = prob

    def evaluate(self, u: np.ndarray, jacobian: bool) -> _Chain:
        return _Chain(self.prob, u, jacobian)

    @staticmethod
    def rhs(chain: _Chain) -> int:
        return chain.rhs

    def residual(self, chain: _Chain, u: np.ndarray) -> float:
        return _scaled_norm(self.prob, chain.residual())

    def step(self, chain: _Chain, u: np.ndarray) -> np.ndarray | None:
        return _newton_step(self.prob, chain)

    def norm(self, d: np.ndarray) -> float:
        return _scaled_norm(self.prob, d)

    @staticmethod
    def valid(u: np.ndarray) -> bool:
        return bool(np.all(u[:, 3] > 0.0))


def _scaled_norm(prob: Problem, v: np.ndarray) -> float:
    """The norm over all blocks of v / scales (v float[p, 4])."""
    return float(np.linalg.norm(v / prob.scales[None, :]))


def newton_matrix(factors: np.ndarray, scales: np.ndarray) -> np.ndarray:
    """The block-cyclic Jacobian of the scaled residuals in the scaled nodes, float[4p, 4p]:
    S^-1 M_k S on block (k, k) and -I on block (k, k+1 mod p) (for p = 1 the single block
    S^-1 (M_0 - I) S of single shooting)."""
    p, n = factors.shape[0], factors.shape[1]
    a = np.zeros((n * p, n * p))
    for k in range(p):
        rows = slice(n * k, n * (k + 1))
        a[rows, rows] += factors[k] * scales[None, :] / scales[:, None]
        nxt = slice(n * ((k + 1) % p), n * ((k + 1) % p + 1))
        a[rows, nxt] -= np.eye(n)
    return a


def _newton_step(prob: Problem, chain: _Chain) -> np.ndarray | None:
    """The correction D (float[p, 4], SI) of the block system J D = -R in scaled variables; None
    when J is singular (the product has a multiplier at +1: a fold)."""
    sc = prob.scales
    d = newton_solve(newton_matrix(chain.factors(), sc), -(chain.residual() / sc[None, :]).ravel())
    return None if d is None else d.reshape(-1, 4) * sc[None, :]


def _multishoot(prob: Problem, seed: np.ndarray, max_iterations: int = MAX_ITERATIONS
                ) -> PeriodicOrbit:
    start = time.perf_counter()
    tol = prob.tolerance
    p = seed.shape[0]
    out = damped_newton(_Multiple(prob), seed.copy(), prob.settings.rtol, tol, max_iterations)
    chain = out.state
    if out.kind == "converged":
        return _converged(prob, chain, out.residual, out.iterations, seed, start, out.rhs)
    why = (_map_failure(chain.failed, 1) if out.kind == "no_map"
           else newton_failure(out, chain.sticks, tol))
    return _failure(why, p, out.x[0], out.residual, out.iterations, tol, seed[0],
                    time.perf_counter() - start, out.rhs)


def _converged(prob: Problem, chain: _Chain, r: float, it: int, seed: np.ndarray, start: float,
               rhs: int) -> PeriodicOrbit:
    """The orbit through the converged nodes: multipliers from the periodic QR of the p factors,
    observables from one P^p evaluation at u_0 (its return failing is a failure)."""
    p = chain.u.shape[0]
    rm = prob.evaluate(chain.u[0], p, jacobian=False)
    rhs += int(rm.obs[K.O_N_RHS])
    wall = time.perf_counter() - start
    if not rm.ok:
        return _failure(f"the converged nodes' P^{p} failed: {_map_failure(rm, p)}", p,
                        chain.u[0], r, it, prob.tolerance, seed[0], wall, rhs)
    return _orbit(rm, chain.u[0].copy(), p, r, it, prob.tolerance, seed[0], wall, rhs, prob,
                  multipliers=product_eigenvalues(chain.factors()))
