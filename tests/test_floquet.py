"""drillsweep.floquet: eigenvalues of a product of factors without the explicit product.

Synthetic factors M_k = Q_k T_k Q_{k-1}^T (Q_k random orthogonal, Q_p = Q_0, T_k upper
triangular) have the product Q_0 (T_p ... T_1) Q_0^T, whose eigenvalues are the products of the
diagonals of the T_k, known exactly. Each factor carries its rounding, eps x ||M_k||, so the
exact values are only as sharp as the factors' conditioning allows; the tolerances say so.
"""

from __future__ import annotations

import numpy as np
import pytest

from drillsweep.errors import InputError
from drillsweep.floquet import periodic_schur, product_eigenvalues


def _orth(rng, n):
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def _factors(rng, diags, blocks=None, off=0.3):
    """Factors with T_k = diag(diags[k]) + a random strictly upper part; ``blocks`` maps a
    position i to 2x2 blocks T_k[i:i+2, i:i+2] (replacing the diagonal there)."""
    p, n = len(diags), len(diags[0])
    qs = [_orth(rng, n) for _ in range(p)]
    qs.append(qs[0])
    out = np.empty((p, n, n))
    for k in range(p):
        t = np.triu(off * rng.standard_normal((n, n)), 1) + np.diag(diags[k])
        for i, bs in (blocks or {}).items():
            t[i:i + 2, i:i + 2] = bs[k]
        out[k] = qs[k + 1] @ t @ qs[k].T
    return out


def _explicit(factors):
    prod = np.eye(factors.shape[1])
    for m in factors:
        prod = m @ prod
    return prod


def _by_modulus(mu):
    mu = np.asarray(mu, dtype=complex)
    return mu[np.lexsort((-mu.imag, -np.abs(mu)))]


def test_an_extreme_range_over_many_factors_keeps_every_multiplier():
    """1e-250, 1e-3, 0.7 and 5 spread over 250 factors: the explicit product loses the two small
    ones (absolute error eps x 5); the iteration has each to relative 1e-12."""
    rng = np.random.default_rng(3)
    exact = np.array([5.0, 0.7, 1e-3, 1e-250])
    p = 250
    f = _factors(rng, [exact ** (1.0 / p)] * p)
    got = product_eigenvalues(f)
    assert got.dtype == complex and got.shape == (4,)
    np.testing.assert_allclose(got.real, exact, rtol=1e-12, atol=0.0)
    assert np.all(got.imag == 0.0)
    lost = np.sort(np.abs(np.linalg.eigvals(_explicit(f))))[::-1]
    assert abs(lost[3] / exact[3] - 1.0) > 1.0         # the explicit product cannot see 1e-250


def test_a_multiplier_beyond_a_float_keeps_its_log_modulus_and_the_others():
    """1e400 (an unstable direction growing by 100 per factor over 200 factors) beside 0.7, 1e-3
    and 1e-250: the explicit product overflows; the iteration gives ln 1e400 and the other three
    (each factor spans 1e-250^(1/200) .. 100 in scale, so its rounding allows 1e-9)."""
    rng = np.random.default_rng(4)
    log_exact = np.log([1e300, 0.7, 1e-3, 1e-250]) + [np.log(1e100), 0.0, 0.0, 0.0]
    p = 200
    f = _factors(rng, [np.exp(log_exact / p)] * p)
    with np.errstate(over="ignore", invalid="ignore"):
        assert not np.all(np.isfinite(_explicit(f)))
    res = periodic_schur(f)
    assert res.converged
    np.testing.assert_allclose(res.log_moduli, log_exact, rtol=0, atol=1e-9)
    assert res.multipliers[0] == np.inf
    np.testing.assert_allclose(res.multipliers[1:].real, np.exp(log_exact[1:]), rtol=1e-9, atol=0)


def test_a_complex_pair_beside_a_tiny_multiplier():
    """A rotation by 0.3 rad per factor with modulus 0.9^(1/p) (the pair 0.9 e^{±i 0.3 p}) beside
    real 50 and 1e-200, over 40 factors (each its own block)."""
    rng = np.random.default_rng(5)
    p, theta = 40, 0.3
    rho = 0.9 ** (1.0 / p)
    rot = rho * np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    diags = [np.r_[50.0 ** (1.0 / p), 0.0, 0.0, 1e-200 ** (1.0 / p)]] * p
    f = _factors(rng, diags, blocks={1: [rot] * p})
    res = periodic_schur(f)
    pair = 0.9 * np.exp(1j * theta * p)
    exact = _by_modulus([50.0, pair, np.conj(pair), 1e-200])
    assert res.converged and res.blocks == (1, 2, 1)
    np.testing.assert_allclose(res.multipliers[:3], exact[:3], rtol=1e-12, atol=0.0)
    # 1e-5 per factor beside 1.1: each factor's rounding allows 1e-9 there
    np.testing.assert_allclose(res.multipliers[3], exact[3], rtol=1e-9, atol=0.0)
    assert res.multipliers[1].imag > 0.0                     # the documented order


def test_a_defective_pair_and_a_close_pair():
    """A Jordan block (0.7, 0.7) is as sensitive as ever (sqrt(eps)); its mean and product are
    exact. A pair 0.7, 0.7 (1 + 1e-6) is resolved to eps / 1e-6."""
    rng = np.random.default_rng(6)
    p = 8
    jordan = np.array([[0.7 ** (1.0 / p), 0.5], [0.0, 0.7 ** (1.0 / p)]])
    diags = [np.r_[2.0 ** (1.0 / p), 0.0, 0.0, 1e-30 ** (1.0 / p)]] * p
    got = product_eigenvalues(_factors(rng, diags, blocks={1: [jordan] * p}))
    assert abs(got[0] - 2.0) < 1e-13 and abs(got[3] / 1e-30 - 1.0) < 1e-12
    np.testing.assert_allclose(got[1:3], 0.7, rtol=1e-6)
    assert abs(0.5 * (got[1] + got[2]) - 0.7) < 1e-12
    assert abs(got[1] * got[2] - 0.49) < 1e-12

    close = np.array([2.0, 0.7 * (1.0 + 1e-6), 0.7, 1e-30])
    got = product_eigenvalues(_factors(rng, [close ** (1.0 / p)] * p))
    np.testing.assert_allclose(got.real, close, rtol=1e-9, atol=0.0)


@pytest.mark.parametrize("seed", range(10))
def test_well_scaled_random_factors_agree_with_the_explicit_product(seed):
    rng = np.random.default_rng(seed)
    p = int(rng.integers(1, 13))
    f = rng.standard_normal((p, 4, 4))
    want = _by_modulus(np.linalg.eigvals(_explicit(f)))
    got = product_eigenvalues(f)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want[0]))


def test_not_converged_says_so_and_still_answers():
    """One cycle only: the close moduli have not split; the blocks answer as the explicit
    product would, and ``converged`` is False."""
    rng = np.random.default_rng(7)
    exact = np.array([1.0, 0.5, 0.45, 0.05])
    f = _factors(rng, [exact ** 0.25] * 4)
    res = periodic_schur(f, max_cycles=1)
    assert not res.converged and res.cycles == 1
    np.testing.assert_allclose(res.multipliers.real, exact, rtol=1e-12)


@pytest.mark.parametrize("bad", [np.zeros((0, 4, 4)), np.zeros((2, 4, 3)), np.zeros((4, 4)),
                                 np.full((1, 2, 2), np.nan)])
def test_bad_factors_are_refused(bad):
    with pytest.raises(InputError):
        product_eigenvalues(bad)
