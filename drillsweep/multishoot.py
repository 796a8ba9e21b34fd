"""Periodic orbits by multiple shooting: nodes at every lobe passage, and at the contact band.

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

Nodes sit at every lobe passage by default. With a :class:`NodeLayout` they sit on other
sections of the bit angle too, phi = phase (mod 2 pi / n_b): the return map then starts at phi =
phase_in and lands on the next passage of phase_out (:meth:`Problem.evaluate`; the section's
normal is e_phi either way, so DP is assembled as on the lobe-passage section).
:func:`band_nodes` places them where the seed orbit enters and leaves the contact band |g| <
eta, the stiff smoothed switch: a segment then ends at the band instead of integrating through
it and on. On the 400 m edge state (ten band crossings per revolution) that is what makes Newton
converge at rtol 1e-10, where nodes at the passages stall at ~1e-8 (tests/test_multishoot.py).
The stick band gets no nodes: on a section phi = const the flow is tangent there (phi_dot -> 0),
and a section on phi_dot, with its own landing and Jacobian, is not built.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import kernel as K
from .errors import InputError
from .floquet import product_eigenvalues
from .params import Params
from .periodic import (MAX_ITERATIONS, PeriodicOrbit, Problem, ReturnMap, _failure,
                       _map_failure, _orbit, damped_newton, newton_failure, newton_solve)
from .settings import Settings


def multishoot(params: Params, settings: Settings, nodes, max_iterations: int = MAX_ITERATIONS,
               layout: NodeLayout | None = None) -> PeriodicOrbit:
    """Newton on the p segment residuals P_k(u_k) - u_{k+1 mod p} from the seed ``nodes``.

    Args:
        params: the model (SI); settings: the integration settings used for every passage.
        nodes: float[p, 4], p >= 1 section points (x, x_dot, theta, phi_dot) [SI], in passage
            order (e.g. p consecutive lobe passages of a run: ``Result.sections[-p:, 1:]``), or
            the states at the layout's phases.
        max_iterations: Newton iterations before giving up.
        layout: where the nodes sit (:class:`NodeLayout`, e.g. :func:`band_nodes`); None: at
            every lobe passage.

    Returns:
        a :class:`~drillsweep.periodic.PeriodicOrbit` with ``crossings`` = its lobe passages and
        ``section_point`` = u_0; one that did not converge says why in ``reason``.
    """
    u = check_nodes(nodes)
    layout = layout or NodeLayout.passages(u.shape[0])
    if layout.size != u.shape[0]:
        raise InputError(f"{u.shape[0]} nodes for a layout of {layout.size}")
    return _multishoot(Problem(params, settings), u, int(max_iterations), layout)


@dataclass(frozen=True)
class NodeLayout:
    """Where multiple shooting's nodes sit on the orbit: node k on the section phi = phases[k]
    (mod 2 pi / n_b; phases[0] = 0, the lobe-passage section), and segment k runs from node k to
    the crossings[k]-th upward passage of node k+1's phase. All nodes at the lobe passages:
    phases 0, crossings 1 (:meth:`passages`)."""

    phases: tuple[float, ...]
    crossings: tuple[int, ...]

    @classmethod
    def passages(cls, p: int) -> NodeLayout:
        return cls((0.0,) * p, (1,) * p)

    @property
    def size(self) -> int:
        return len(self.phases)

    def segment(self, k: int) -> tuple[int, float, float]:
        """(crossings, phase_in, phase_out) of segment k."""
        return (self.crossings[k], self.phases[k], self.phases[(k + 1) % self.size])

    def lobe_passages(self, lobe: float) -> int:
        """The orbit's period in lobe passages: the angle its segments advance, in lobes."""
        total = 0.0
        for k in range(self.size):
            c, a, b = self.segment(k)
            step = (b - a) % lobe
            total += (c - 1) * lobe + (step if step > 0.0 else lobe)
        return int(round(total / lobe))


def band_nodes(prob: Problem, u, p: int, samples_per_lobe: int = 2000
               ) -> tuple[np.ndarray, NodeLayout]:
    """Nodes for the period-p orbit through the section point u: a node at every lobe passage
    and wherever the seed's own trajectory enters or leaves the contact band |g| < eta (the
    smoothed switch of Eqs 13-15; at eta = 1 um it is crossed within one sample, so a traversal
    is one node, at g = 0). A crossing's node sits on the section of the bit angle where the
    seed crosses (located on samples of its trajectory, so the node is at the band to the
    samples' resolution); its state is the seed's, by the segment maps from u. The stick band
    gets no node: on a section phi = const the flow there is nearly tangent (phi_dot -> 0).
    Returns the nodes and their layout; InputError when a segment of the seed fails."""
    from .simulate import simulate

    u = np.asarray(u, dtype=np.float64)
    c = prob.coefficients
    lobe = 2.0 * np.pi / c.n_b
    seed = prob.evaluate(u, p, jacobian=False)
    if not seed.ok:
        raise InputError(f"the seed's P^{p} failed: {_map_failure(seed, p)}")
    dt = prob.lobe_time / samples_per_lobe
    run = simulate(prob.params, settings=prob.settings.replace(t_end=seed.time, transient=0.0,
                                                                 classify=False),
                   initial_state=(u[0], u[1], 0.0, u[3]), phi_mr0=float(u[2]), sample_dt=dt,
                   tangent=False)
    tr = run.trajectory
    phi = tr.phi
    marks = []                       # (sample index, phase) of the nodes after u
    side = np.sign(tr.gap)           # the band |g| < eta (1 um) is crossed within a sample
    for i in np.flatnonzero(side[1:] * side[:-1] < 0) + 1:
        marks.append((int(i), float(phi[i] % lobe)))
    n_lobe = np.floor(phi / lobe)
    for i in np.flatnonzero(n_lobe[1:] > n_lobe[:-1]) + 1:
        marks.append((int(i), 0.0))
    marks.sort()
    marks = [m for m in marks if m[0] < phi.size - 1] + [(phi.size - 1, 0.0)]
    phases, crossings, prev = [0.0], [], 0.0
    for i, ph in marks:
        n = int(np.floor((phi[i] - ph) / lobe) - np.floor((prev - ph) / lobe))
        crossings.append(max(n, 1))
        phases.append(ph)
        prev = phi[i]
    phases = phases[:-1]                 # the last mark is the return to u's section
    layout = NodeLayout(tuple(phases), tuple(crossings))
    return nodes_from_point(prob, u, layout.size, layout), layout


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


def nodes_from_point(prob: Problem, u, p: int, layout: NodeLayout | None = None) -> np.ndarray:
    """p nodes by the segments from u: with the default layout the chain u, P(u), ...,
    P^{p-1}(u) (the seed single shooting from u would use, split at its passages), else along
    ``layout``'s segments. InputError when one fails."""
    what = "passage" if layout is None else "segment"
    layout = layout or NodeLayout.passages(p)
    pts = [np.asarray(u, dtype=np.float64)]
    for k in range(p - 1):
        n, a, b = layout.segment(k)
        rm = prob.evaluate(pts[-1], n, jacobian=False, phase_in=a, phase_out=b)
        if not rm.ok:
            raise InputError(f"the seed's {what} {k + 1} of {p} failed: {_map_failure(rm, n)}")
        pts.append(rm.point.copy())
    return np.array(pts)


class _Chain:
    """The p segment maps at nodes U (with their Jacobians, or without): the residuals, their
    scaled norm and the factors."""

    def __init__(self, prob: Problem, u: np.ndarray, jacobian: bool, layout: NodeLayout):
        self.u = u
        self.returns: list[ReturnMap] = []
        self.rhs = 0
        for k in range(u.shape[0]):
            n, a, b = layout.segment(k)
            rm = prob.evaluate(u[k], n, jacobian=jacobian, phase_in=a, phase_out=b)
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
    """The p segment residuals for :func:`drillsweep.periodic.damped_newton`."""

    def __init__(self, prob: Problem, layout: NodeLayout):
        self.prob, self.layout = prob, layout

    def evaluate(self, u: np.ndarray, jacobian: bool) -> _Chain:
        return _Chain(self.prob, u, jacobian, self.layout)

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


def _multishoot(prob: Problem, seed: np.ndarray, max_iterations: int = MAX_ITERATIONS,
                layout: NodeLayout | None = None) -> PeriodicOrbit:
    start = time.perf_counter()
    tol = prob.tolerance
    layout = layout or NodeLayout.passages(seed.shape[0])
    p = layout.lobe_passages(2.0 * np.pi / prob.coefficients.n_b)
    out = damped_newton(_Multiple(prob, layout), seed.copy(), prob.settings.rtol, tol,
                        max_iterations)
    chain = out.state
    if out.kind == "converged":
        return _converged(prob, chain, out.residual, out.iterations, seed, start, out.rhs, p)
    why = (_map_failure(chain.failed, 1) if out.kind == "no_map"
           else newton_failure(out, chain.sticks, tol))
    return _failure(why, p, out.x[0], out.residual, out.iterations, tol, seed[0],
                    time.perf_counter() - start, out.rhs)


def _converged(prob: Problem, chain: _Chain, r: float, it: int, seed: np.ndarray, start: float,
               rhs: int, p: int) -> PeriodicOrbit:
    """The orbit through the converged nodes (p lobe passages): multipliers from the periodic
    QR of the segments' factors, observables from one P^p evaluation at u_0 (its return failing
    is a failure)."""
    rm = prob.evaluate(chain.u[0], p, jacobian=False)
    rhs += int(rm.obs[K.O_N_RHS])
    wall = time.perf_counter() - start
    if not rm.ok:
        return _failure(f"the converged nodes' P^{p} failed: {_map_failure(rm, p)}", p,
                        chain.u[0], r, it, prob.tolerance, seed[0], wall, rhs)
    return _orbit(rm, chain.u[0].copy(), p, r, it, prob.tolerance, seed[0], wall, rhs, prob,
                  multipliers=product_eigenvalues(chain.factors()))
