"""The dynamics GP's E[f_a f_b] block of ``rollout_gradient`` against its definition.

``se_moments_fwd`` forms the (n, n) matrices Q of every output pair (a, b) as log Q = an
outer sum plus a rank-D cross term in reused buffers, keeps only n-vectors of them (ρ, κ,
νᵀ G ν), and takes small Cholesky factors through LAPACK one by one.  Here the same moments
are formed the way PILCO's ``gp0d.m`` writes them, one (n, n) Q per pair from
z_ij = Λ_a⁻¹ν_i + Λ_b⁻¹ν_j, and compared on random inputs (1e-12 relative); the reverse pass
is checked against central finite differences of the forward; the large-n block equals the
small-n (dense, kept) one; and the Cholesky helper equals numpy's log-determinant and inverse.
"""

from __future__ import annotations

import numpy as np
import pytest

from exokit_plugins.pilco import rollout_gradient as rg
from exokit_plugins.pilco.moment_matching import _LOG_Q_MIN

RTOL = 1e-12


def _relative(new: np.ndarray, ref: np.ndarray) -> float:
    new, ref = np.asarray(new), np.asarray(ref)
    return float(np.abs(new - ref).max() / max(np.abs(ref).max(), 1e-300))


def _gp(rng: np.random.Generator, n: int = 70, d: int = 5, e: int = 4) -> rg.GpArrays:
    x = rng.standard_normal((n, d)) * np.array([0.5, 1.0, 0.1, 0.05, 0.3])[:d]
    ell = x.std(0) * rng.uniform(0.7, 2.0, (e, d))
    sf2 = rng.uniform(0.05, 0.2, e) ** 2
    sn2 = rng.uniform(0.005, 0.02, e) ** 2
    k_inv = np.empty((e, n, n))
    beta = np.empty((e, n))
    y = np.tanh(x @ rng.standard_normal((d, e))) * 0.1
    for a in range(e):
        diff = (x[:, None, :] - x[None, :, :]) / ell[a]
        kmat = sf2[a] * np.exp(-0.5 * (diff * diff).sum(-1)) + sn2[a] * np.eye(n)
        k_inv[a] = np.linalg.inv(kmat)
        k_inv[a] = 0.5 * (k_inv[a] + k_inv[a].T)
        beta[a] = k_inv[a] @ y[:, a]
    return rg.GpArrays(x=x, beta=beta, lengthscales=ell, signal_var=sf2, k_inv=k_inv, noise_var=sn2)


def _psd(rng: np.random.Generator, d: int, scale: float) -> np.ndarray:
    a = rng.standard_normal((d, d)) * scale
    return a @ a.T + 1e-4 * scale**2 * np.eye(d)


def _definition(gp: rg.GpArrays, m: np.ndarray, s: np.ndarray, noise: bool):
    """μ, Σ, cov[x, f] as gp0d.m forms them: one dense (n, n) Q per output pair."""
    d = gp.x.shape[1]
    e = gp.beta.shape[0]
    nu = gp.x - m
    lam = 1.0 / gp.lengthscales**2
    mu = np.empty(e)
    cov = np.empty((d, e))
    for a in range(e):
        ia = np.linalg.inv(s + np.diag(1.0 / lam[a]))
        q = gp.signal_var[a] / np.sqrt(np.linalg.det(s * lam[a][None, :] + np.eye(d)))
        q = q * np.exp(-0.5 * np.einsum("id,de,ie->i", nu, ia, nu))
        mu[a] = gp.beta[a] @ q
        cov[:, a] = s @ ia @ ((gp.beta[a] * q) @ nu)
    sig = np.empty((e, e))
    for a in range(e):
        for b in range(a, e):
            r = s @ np.diag(lam[a] + lam[b]) + np.eye(d)
            za, zb = nu * lam[a], nu * lam[b]
            z = za[:, None, :] + zb[None, :, :]  # (n, n, D)
            logk = np.log(gp.signal_var[a]) - 0.5 * (nu * za).sum(1)
            logk_b = np.log(gp.signal_var[b]) - 0.5 * (nu * zb).sum(1)
            quad = 0.5 * np.einsum("ijd,de,ije->ij", z, np.linalg.solve(r, s), z)
            logq = logk[:, None] + logk_b[None, :] + quad - 0.5 * np.log(np.linalg.det(r))
            qm = np.exp(np.maximum(logq, _LOG_Q_MIN))
            val = gp.beta[a] @ qm @ gp.beta[b]
            if a == b:
                val += gp.signal_var[a] - np.sum(gp.k_inv[a] * qm)
                if noise:
                    val += gp.noise_var[a]
            sig[a, b] = sig[b, a] = val - mu[a] * mu[b]
    return mu, sig, cov


@pytest.mark.parametrize("noise", [False, True])
@pytest.mark.parametrize("far", [False, True])
def test_dynamics_moments_equal_gp0d_definition(noise, far, monkeypatch):
    """Near the data and far from it (``far``: the floor of log Q is applied); E[f_a f_b]
    of the pairs a != b is compared on its own scale too (far away it is tiny)."""
    rng = np.random.default_rng(11 + far)
    gp = _gp(rng)
    m = np.array([0.1, -0.2, 0.03, 0.01, 0.2]) * (12.0 if far else 1.0)
    s = _psd(rng, 5, 0.05)
    seen: list = []
    block = rg._pair_sums_large

    def spy(gp_, pairs, left, right, floor, nu):
        seen.append(list(floor))
        return block(gp_, pairs, left, right, floor, nu)

    monkeypatch.setattr(rg, "_pair_sums_large", spy)
    mu, sig, cov, _ = rg.se_moments_fwd(gp, m, s, noise, False)
    if far:
        assert any(seen[0])
    ref = _definition(gp, m, s, noise)
    for new, old in zip((mu, sig, cov), ref, strict=True):
        assert _relative(new, old) <= RTOL
    off = ~np.eye(4, dtype=bool)
    cross, cross_ref = (sig + np.outer(mu, mu))[off], (ref[1] + np.outer(ref[0], ref[0]))[off]
    assert np.abs(cross_ref).max() > 0.0
    assert _relative(cross, cross_ref) <= RTOL


def test_dynamics_reverse_equals_finite_differences():
    rng = np.random.default_rng(12)
    gp = _gp(rng)
    m = np.array([0.1, -0.2, 0.03, 0.01, 0.2])
    s = _psd(rng, 5, 0.05)
    g_out = [rng.standard_normal(4), _psd(rng, 4, 1.0), rng.standard_normal((5, 4))]

    def scalar(mm: np.ndarray, ss: np.ndarray) -> float:
        out = rg.se_moments_fwd(gp, mm, ss, False, False)[:3]
        return float(sum((o * g).sum() for o, g in zip(out, g_out, strict=True)))

    cache = rg.se_moments_fwd(gp, m, s, False, False)[3]
    back = rg.se_moments_bwd(gp, cache, *g_out)
    h = 1e-6
    for k in range(5):
        dm = np.zeros(5)
        dm[k] = h
        fd = (scalar(m + dm, s) - scalar(m - dm, s)) / (2 * h)
        assert abs(back["m"][k] - fd) <= 1e-6 * max(np.abs(back["m"]).max(), 1e-3)
    for _ in range(6):  # random symmetric directions of S
        ds = rng.standard_normal((5, 5)) * 0.01
        ds = ds + ds.T
        fd = (scalar(m, s + h * ds) - scalar(m, s - h * ds)) / (2 * h)
        assert abs((back["s"] * ds).sum() - fd) <= 1e-6 * max(abs(fd), 1e-3)


def test_large_block_equals_the_dense_block():
    """``_pair_sums_large`` (buffers, n-vectors only) equals ``_pair_sums_small`` (every Q
    and G kept) on the same factors, diagonal and off-diagonal pairs, floored or not."""
    rng = np.random.default_rng(13)
    gp = _gp(rng, n=90)
    n, d = gp.x.shape
    pairs = rg._pairs(4)
    nu = rng.standard_normal((n, d)) * 0.3
    p_n = len(pairs)
    left = np.empty((p_n, n, d + 2))  # [ν C, ua, 1], as se_moments_fwd lays it out
    left[:, :, :d] = rng.standard_normal((p_n, n, d)) * 0.2
    left[:, :, d] = -3.0 - rng.random((p_n, n))
    left[:, :, d + 1] = 1.0
    right = np.empty((p_n, n, d + 2))  # [ν, 1, vb]
    right[:, :, :d] = nu
    right[:, :, d] = 1.0
    right[:, :, d + 1] = -2.0 - rng.random((p_n, n))
    for pa in range(len(pairs)):  # a diagonal pair's log Q is symmetric, as in the rollout
        a, b = pairs[pa]
        if a == b:
            left[pa, :, :d] = nu @ (lambda c: c + c.T)(rng.standard_normal((d, d)) * 0.05)
            right[pa, :, d + 1] = left[pa, :, d]
    floor = [k % 3 == 0 for k in range(len(pairs))]
    eff, blocks = rg._pair_sums_large(gp, pairs, left, right, floor, nu)
    eff_ref, ref = rg._pair_sums_small(gp, pairs, left, right, floor, nu)
    assert _relative(eff, eff_ref) <= RTOL
    for key in ("rho", "kappa", "ngn"):
        assert _relative(blocks[key], ref[key]) <= RTOL


@pytest.mark.parametrize("count", [1, 4, 5, 10])
@pytest.mark.parametrize("dim", [1, 2, 5])
def test_cholesky_log_determinant_and_inverse_equal_numpy(count, dim):
    """Both paths (one by one through potrf/potri up to 4 matrices, batched above)."""
    rng = np.random.default_rng(14)
    mats = np.stack([_psd(rng, dim, 1.0) + np.eye(dim) for _ in range(count)])
    logdet, inv = rg._chol_logdet_inv(mats)
    assert _relative(logdet, np.linalg.slogdet(mats)[1]) <= RTOL
    assert _relative(inv, np.linalg.inv(mats)) <= 1e-11
    assert np.array_equal(inv, np.swapaxes(inv, 1, 2)) or count > 4  # the loop is symmetric
