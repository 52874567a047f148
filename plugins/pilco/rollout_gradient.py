"""J(θ) and dJ/dθ of PILCO's moment-matched rollout by hand-written forward and reverse passes.

The same maths as ``moment_matching`` + ``optimise.rollout_moments`` (seed 000 eqs. 12-20,
PILCO's ``gp0d``/``gp2d``/``gSat``/``propagated``/``lossSat``), in numpy, with the chain rule
through the H steps written out as ``value.m`` does: every block has a forward function that
returns its outputs and what its reverse needs, and a reverse function that maps the
cotangents of its outputs to those of its inputs.  Why: autograd over the torch path spends
two thirds of a J + dJ/dθ evaluation in dispatch and graph overhead on ≈ 350 tiny tensors per
step (issue 14); here an evaluation is the (P, n, n) block of E[f_a f_b] (its two products in
``torch.mm`` on the numpy memory, faster than numpy's BLAS for those shapes) plus a few hundred
small numpy calls: 1.9x less CPU per policy search (BENCHMARKS.md).
``tests/test_pilco_rollout_gradient.py`` checks J and dJ/dθ against the torch path (autograd)
and finite differences.

Conventions: a covariance input S is used as ½(S + Sᵀ) and its cotangent is returned
symmetric; Λ_a = diag(ℓ_a²) and λ_a = diag(Λ_a⁻¹) as vectors.  Matrix calculus used below
(A = (S + Λ)⁻¹, R = S D + I with D = Λ_a⁻¹ + Λ_b⁻¹, P = R⁻¹S = (D + S⁻¹)⁻¹):
dA = −A (dS + dΛ) A,  d log|R| = tr((D R⁻¹) dS) + tr(P dD),  dP = R⁻¹ dS R⁻ᵀ − P dD P.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
import torch
from scipy.linalg.lapack import dpotrf as _potrf
from scipy.linalg.lapack import dpotri as _potri

from .cost import SaturatingCost
from .moment_matching import _LOG_Q_MIN, POLICY_JITTER  # the floor of log Q, gp2d's jitter
from .policy import SINE_TERMS, RbfPolicy


def _sym(a: np.ndarray) -> np.ndarray:
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def _diag(v: np.ndarray) -> np.ndarray:
    """Diagonal matrices (…, D, D) from vectors (…, D)."""
    out = np.zeros(v.shape + v.shape[-1:])
    np.einsum("...ii->...i", out)[...] = v
    return out


def _chol_logdet_inv(mats: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """log|M| and M⁻¹ (by Cholesky) of a stack of symmetric positive definite matrices
    (…, D, D).  Up to 4 matrices go one by one through LAPACK's potrf/potri (3 + 10 µs each,
    measured, against 20 + 23 µs for one ``np.linalg`` cholesky + inv call), more batched.
    The one-by-one log|M| is 2 log Π_k L_kk in Python floats (≈ 0.3 µs against 5 µs for
    numpy's log-sum on a 5-vector; every M here is I + a PSD matrix, so L_kk ≥ 1 and the
    product cannot underflow)."""
    flat = mats.reshape(-1, mats.shape[-2], mats.shape[-1])
    if flat.shape[0] > 4:
        lo = np.linalg.cholesky(flat)
        logdet = 2.0 * np.log(np.diagonal(lo, axis1=-2, axis2=-1)).sum(-1)
        lo_inv = np.linalg.inv(lo)  # (triangular, tiny)
        inv = np.swapaxes(lo_inv, -1, -2) @ lo_inv
    else:
        logdet = np.empty(flat.shape[0])
        inv = np.empty_like(flat)
        step = flat.shape[-1] + 1  # the diagonal's stride in .flat
        for k, mat in enumerate(flat):
            lo, info = _potrf(mat, lower=1)  # upper triangle zeroed (clean=1)
            if info != 0:
                raise np.linalg.LinAlgError("Matrix is not positive definite")
            logdet[k] = 2.0 * math.log(math.prod(lo.diagonal().tolist()))
            low, info = _potri(lo, lower=1)  # lower triangle of M⁻¹, upper still zero
            if info != 0:
                raise np.linalg.LinAlgError("Matrix is singular")
            sym = inv[k]
            np.add(low, low.T, out=sym)
            sym.flat[::step] = low.flat[::step]
    return logdet.reshape(mats.shape[:-2]), inv.reshape(mats.shape)


@dataclass
class GpArrays:
    """An SE-ARD GP as numpy arrays: ``x`` (n, D), ``beta`` (E, n), ``lengthscales`` (E, D),
    ``signal_var`` (E,); for a probabilistic GP (``gp0``) ``k_inv`` (E, n, n) and
    ``noise_var`` (E,), whose weights W_aa = β_a β_aᵀ − K_a⁻¹ are formed once."""

    x: np.ndarray
    beta: np.ndarray
    lengthscales: np.ndarray
    signal_var: np.ndarray
    k_inv: np.ndarray | None = None
    noise_var: np.ndarray | None = None
    w_diag: np.ndarray | None = None
    _scratch: tuple | None = None
    _const: dict | None = None

    def __post_init__(self) -> None:
        if self.k_inv is not None and self.w_diag is None:
            self.w_diag = self.beta[:, :, None] * self.beta[:, None, :] - self.k_inv

    def scratch(self, n: int, rows: int) -> tuple[np.ndarray, torch.Tensor, torch.Tensor]:
        """A reused (n, n) buffer (a fresh one per step costs page faults), the same memory
        as a tensor, and a reused (P, D + 1, n) tensor of products; so one instance must
        not be used by two threads at once."""
        shape = (self.beta.shape[0] * (self.beta.shape[0] + 1) // 2, rows, n)
        if self._scratch is None or self._scratch[0].shape != (n, n):
            buf = np.empty((n, n))
            self._scratch = (buf, torch.from_numpy(buf), torch.empty(shape, dtype=torch.float64))
        return self._scratch

    def const(self) -> dict:
        """What every step's moments use of the hyper-parameters alone, formed once:
        Λ, λ, ℓ⁻¹, log σ_f², the output pairs a <= b and their λ_a, λ_b, λ_a + λ_b."""
        if self._const is None:
            e, d = self.lengthscales.shape
            pairs = _pairs(e)
            ia = np.array([a for a, _ in pairs])
            ib = np.array([b for _, b in pairs])
            lam_big = self.lengthscales**2
            lam = 1.0 / lam_big
            dd = lam[ia] + lam[ib]
            self._const = {
                "lam_big": lam_big,
                "lam": lam,
                "inv_ell": 1.0 / self.lengthscales,
                "log_sf2": np.log(self.signal_var),
                "pairs": pairs,
                "ia": ia,
                "ib": ib,
                "off": ia != ib,
                "lam_a": lam[ia],
                "lam_b": lam[ib],
                "diag_lam_a": _diag(lam[ia]),
                "diag_lam_b": _diag(lam[ib]),
                "dd": dd,
                "sq": np.sqrt(dd),
                "scale": np.concatenate([1.0 / self.lengthscales, np.sqrt(dd)]),
                "eye": np.eye(d),
            }
        return self._const

    @classmethod
    def from_model(cls, model) -> GpArrays:
        """From a fitted ``gp.GpModel`` (torch tensors, read as numpy)."""
        return cls(
            x=model.x.detach().numpy(),
            beta=model.beta.detach().numpy(),
            lengthscales=model.lengthscales.detach().numpy(),
            signal_var=model.signal_var.detach().numpy(),
            k_inv=model.k_inv.detach().numpy(),
            noise_var=model.noise_var.detach().numpy(),
        )


def _pairs(e: int) -> list[tuple[int, int]]:
    """Output pairs a <= b, row-major (moment_matching._pairs order)."""
    return [(a, b) for a in range(e) for b in range(a, e)]


# --------------------------------------------------------------- GP moments (eq. 14)
def _pair_sums_small(
    gp: GpArrays, pairs: list, left: np.ndarray, right: np.ndarray, floor: list, nu: np.ndarray
) -> tuple[np.ndarray, dict]:
    """eff_p = Σ_ij W_ij Q_ij with log Q = left rightᵀ, keeping Q and G = W ∘ Q (small n:
    the policy GP, whose data and weights get gradients too)."""
    logq = left @ np.swapaxes(right, 1, 2)
    qm = np.exp(np.where(np.array(floor)[:, None, None], np.maximum(logq, _LOG_Q_MIN), logq))
    cst = gp.const()
    w = gp.beta[cst["ia"]][:, :, None] * gp.beta[cst["ib"]][:, None, :]
    if gp.w_diag is not None:
        for k, (a, b) in enumerate(pairs):
            if a == b:
                w[k] = gp.w_diag[a]
    gm = w * qm
    blocks = {"q": qm, "g": gm, "rho": gm.sum(2), "kappa": gm.sum(1), "ngn": nu.T @ gm @ nu}
    return gm.sum((1, 2)), blocks


def _pair_sums_large(
    gp: GpArrays, pairs: list, left: np.ndarray, right: np.ndarray, floor: list, nu: np.ndarray
) -> tuple[np.ndarray, dict]:
    """eff_p = Σ_ij W_ij Q_ij and what the reverse pass needs of G = W ∘ Q (ρ = G 1,
    κ = Gᵀ 1, νᵀ G ν), one (n, n) block at a time in a reused buffer, nothing (n, n) kept.

    Speed (measured on this machine, one thread, n = 300): the two (n, n) products run in
    torch.mm on the numpy memory (40 and 49 µs against numpy's 53 and 73 µs); exp in numpy
    (58 µs; torch's exp_ was 400 µs)."""
    n, d = nu.shape
    buf, tbuf, mrow = gp.scratch(n, d + 1)
    mrow_np = mrow.numpy()
    tleft, tright = torch.from_numpy(left), torch.from_numpy(right)
    nu1t = np.empty((d + 1, n))  # [ν, 1]ᵀ
    nu1t[:d] = nu.T
    nu1t[d] = 1.0
    bnu1t = torch.from_numpy(nu1t[None] * gp.beta[:, None, :])  # [β_a ∘ ν, β_a]ᵀ
    tnu1t = torch.from_numpy(nu1t)
    rho = np.empty((len(pairs), n))
    kappa = np.empty((len(pairs), n))
    for k, (a, b) in enumerate(pairs):
        torch.mm(tright[k], tleft[k].T, out=tbuf)  # log Qᵀ: (j, i) = ua_i + vb_j + ν_iᵀ C ν_j
        if floor[k]:
            np.maximum(buf, _LOG_Q_MIN, out=buf)
        np.exp(buf, out=buf)  # Qᵀ
        if a == b:  # G = W ∘ Q symmetric: ρ = κ = G 1
            ba = gp.beta[a]
            w = ba[:, None] * ba[None, :] if gp.w_diag is None else gp.w_diag[a]
            np.multiply(buf, w, out=buf)
            torch.mm(tnu1t, tbuf, out=mrow[k])  # [ν, 1]ᵀ Gᵀ = (G [ν, 1])ᵀ
            rho[k] = mrow_np[k, d]
        else:  # G = diag(β_a) Q diag(β_b)
            torch.mm(bnu1t[b], tbuf, out=mrow[k])  # [β_b ∘ ν, β_b]ᵀ Qᵀ = (Q [β_b ∘ ν, β_b])ᵀ
            rho[k] = mrow_np[k, d]
            np.matmul(buf, gp.beta[a], out=kappa[k])  # Qᵀ β_a
    # for a != b: ρ = β_a ∘ Q β_b, κ = β_b ∘ Qᵀ β_a, νᵀ G ν = (β_a ∘ ν)ᵀ (Q (β_b ∘ ν))
    cst = gp.const()
    ia, ib, off = cst["ia"], cst["ib"], cst["off"]
    ba = np.where(off[:, None], gp.beta[ia], 1.0)  # (P, n)
    rho *= ba
    kappa = np.where(off[:, None], gp.beta[ib] * kappa, rho)
    ngn = np.swapaxes((mrow_np[:, :d] * ba[:, None, :]) @ nu, 1, 2)
    return rho.sum(1), {"rho": rho, "kappa": kappa, "ngn": ngn}


def se_moments_fwd(
    gp: GpArrays, m: np.ndarray, s: np.ndarray, include_noise: bool, data_grads: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """μ (E,), Σ (E, E), cov[x̃, f] (D, E) of the GP output at N(m, S) (``gp0``/``gp2``).

    ``data_grads`` keeps what the reverse pass needs for gradients with respect to x, β and
    the length-scales (the policy GP); without it only m and S get gradients (the dynamics
    GP, whose data are constant), and the (n, n) blocks are not kept."""
    n, d = gp.x.shape
    e = gp.beta.shape[0]
    s = _sym(s)
    nu = gp.x - m  # (n, D)
    cst = gp.const()
    lam_big, lam = cst["lam_big"], cst["lam"]  # Λ (E, D), λ = diag Λ⁻¹
    inv_ell, log_sf2 = cst["inv_ell"], cst["log_sf2"]

    # ---- mean and input-output covariance: log q_ai = log σ_f² − ½ log|B_a| − ½ ν_iᵀ A_a ν_i
    # one Cholesky call for B_a = Λ_a^-½ S Λ_a^-½ + I and the pairs' G = I + D^½ S D^½ below
    scale = cst["scale"]  # [ℓ_a⁻¹; (λ_a + λ_b)^½] (E + P, D)
    logdet_all, inv_all = _chol_logdet_inv(
        scale[:, :, None] * s[None] * scale[:, None, :] + cst["eye"]
    )
    logdet_b, b_inv = logdet_all[:e], inv_all[:e]
    amat = _sym(inv_ell[:, :, None] * b_inv * inv_ell[:, None, :])  # A = (S + Λ)⁻¹
    t_l = nu[None] @ amat  # A_a ν_i (E, n, D)
    lq = log_sf2[:, None] - 0.5 * logdet_b[:, None] - 0.5 * (t_l * nu[None]).sum(-1)
    q = np.exp(lq)
    bq = gp.beta * q
    mu = bq.sum(-1)
    r = bq @ nu  # Σ_i β q ν_i (E, D)
    ar = np.einsum("ade,ae->ad", amat, r)  # A r (E, D)
    cov_in_out = s @ ar.T  # (D, E)

    # ---- E[f_a f_b], pairs a <= b: geometry of all pairs batched
    pairs, ia, ib = cst["pairs"], cst["ia"], cst["ib"]
    dd, sq = cst["dd"], cst["sq"]  # diag(Λ_a⁻¹ + Λ_b⁻¹) (P, D) and its square root
    logdet_r, g_inv = logdet_all[e:], inv_all[e:]
    r_inv = g_inv * (sq[:, None, :] / sq[:, :, None])  # G = I + D^½ S D^½
    pmat = _sym(r_inv @ s)  # P = R⁻¹ S, R⁻¹ = D^-½ G⁻¹ D^½
    # log Q_ij = ua_i + vb_j + ν_iᵀ C ν_j (z = Λa⁻¹ν_i + Λb⁻¹ν_j in ½ zᵀ P z) with
    # C = Λa⁻¹ P Λb⁻¹ and ua, vb quadratic forms (log k included) on φ_i = vec(ν_i ν_iᵀ):
    # three matmuls for all pairs, no (P, n, D) products
    lam_a, lam_b = cst["lam_a"], cst["lam_b"]
    cmat = lam_a[:, :, None] * pmat * lam_b[:, None, :]
    qa = 0.5 * (lam_a[:, :, None] * pmat * lam_a[:, None, :] - cst["diag_lam_a"])
    qb = 0.5 * (lam_b[:, :, None] * pmat * lam_b[:, None, :] - cst["diag_lam_b"])
    p_n = len(pairs)
    phi = (nu[:, :, None] * nu[:, None, :]).reshape(n, d * d)
    quad = phi @ np.concatenate([qa.reshape(p_n, d * d), qb.reshape(p_n, d * d)]).T
    ua = quad[:, :p_n] + (log_sf2[ia] - 0.5 * logdet_r)  # (n, P)
    vb = quad[:, p_n:] + log_sf2[ib]
    left = np.empty((p_n, n, d + 2))  # [ν C, ua, 1]
    left[:, :, :d] = (
        (nu @ np.swapaxes(cmat, 0, 1).reshape(d, p_n * d)).reshape(n, p_n, d).transpose(1, 0, 2)
    )
    left[:, :, d] = ua.T
    left[:, :, d + 1] = 1.0
    right = np.empty((p_n, n, d + 2))  # [ν, 1, vb]
    right[:, :, :d] = nu
    right[:, :, d] = 1.0
    right[:, :, d + 1] = vb.T
    # the floor is needed only where log Q can reach it: log Q_ij >= min ua + min vb
    # − ‖C‖_F max_i |ν_i|²; near the data it is skipped
    c_norm = np.sqrt((cmat * cmat).sum((1, 2)))
    low = ua.min(0) + vb.min(0) - c_norm * (nu * nu).sum(1).max()
    floor = (low < _LOG_Q_MIN).tolist()
    if data_grads:
        eff, blocks = _pair_sums_small(gp, pairs, left, right, floor, nu)
    else:
        eff, blocks = _pair_sums_large(gp, pairs, left, right, floor, nu)
    sig = np.empty((e, e))
    for k, (a, b) in enumerate(pairs):
        sig[a, b] = sig[b, a] = eff[k]
    if gp.k_inv is not None:
        extra = gp.signal_var.copy()
        if include_noise and gp.noise_var is not None:
            extra = extra + gp.noise_var
        sig = sig + np.diag(extra)
    sig = sig - np.outer(mu, mu)
    cache = {
        "s": s,
        "nu": nu,
        "lam": lam,
        "lam_big": lam_big,
        "amat": amat,
        "t_l": t_l,
        "q": q,
        "bq": bq,
        "r": r,
        "ar": ar,
        "mu": mu,
        "blocks": blocks,
        "pairs": pairs,
        "ia": ia,
        "ib": ib,
        "dd": dd,
        "r_inv": r_inv,
        "pmat": pmat,
        "phi": phi,
        "data_grads": data_grads,
    }
    return mu, sig, cov_in_out, cache


def se_moments_bwd(
    gp: GpArrays, cache: dict, g_mu: np.ndarray, g_sig: np.ndarray, g_cov: np.ndarray
) -> dict[str, np.ndarray]:
    """Cotangents of m, S (and, with ``data_grads``, x, β, log ℓ) from those of μ, Σ, cov."""
    s, nu, lam, lam_big = cache["s"], cache["nu"], cache["lam"], cache["lam_big"]
    amat, t_l, q, bq, r, ar, mu = (cache[k] for k in ("amat", "t_l", "q", "bq", "r", "ar", "mu"))
    data_grads = cache["data_grads"]
    n, d = nu.shape
    g_sig = _sym(g_sig)
    g_mu = g_mu - 2.0 * g_sig @ mu  # Σ = … − μ μᵀ
    g_s = np.zeros((d, d))
    g_nu_sum = np.zeros(d)  # Σ_i ∂/∂ν_i (all m needs)
    g_nu = np.zeros((n, d))  # per point, with data_grads only
    g_lam = np.zeros_like(lam)  # ∂/∂λ (second moments), with data_grads only
    g_beta = np.zeros_like(gp.beta)  # with data_grads only

    # ---- second moments: eff_p = Σ_ij W_ij Q_ij, its cotangent g_sig_ab + g_sig_ba;
    # all pairs batched (ρ = ∂/∂ua, κ = ∂/∂vb, νᵀ G ν, each linear in G, scaled by it)
    pairs, blocks = cache["pairs"], cache["blocks"]
    ia, ib = cache["ia"], cache["ib"]
    cst = gp.const()
    ge = g_sig[ia, ib] * np.where(cst["off"], 2.0, 1.0)  # (P,)
    dd, r_inv, pmat = cache["dd"], cache["r_inv"], cache["pmat"]
    lam_a, lam_b = cst["lam_a"], cst["lam_b"]
    rho, kappa = ge[:, None] * blocks["rho"], ge[:, None] * blocks["kappa"]
    ngn = ge[:, None, None] * blocks["ngn"]
    p_n = len(pairs)
    # νᵀ diag(ρ) ν and νᵀ diag(κ) ν on the features φ_i = vec(ν_i ν_iᵀ)
    nrn = (np.concatenate([rho, kappa]) @ cache["phi"]).reshape(2 * p_n, d, d)
    # ∂/∂P of ½ ζaᵀ P ζa (ua), ½ ζbᵀ P ζb (vb), ζa_iᵀ P ζb_j (cross), ζ = Λ⁻¹ν
    h = (
        0.5 * lam_a[:, :, None] * nrn[:p_n] * lam_a[:, None, :]
        + 0.5 * lam_b[:, :, None] * nrn[p_n:] * lam_b[:, None, :]
        + _sym(lam_a[:, :, None] * ngn * lam_b[:, None, :])
    )
    c_r = -0.5 * rho.sum(1)  # ∂/∂log|R|
    g_s += (np.swapaxes(r_inv, 1, 2) @ h @ r_inv).sum(0)
    g_s += np.einsum("p,pd,pde->de", c_r, dd, r_inv)
    s_rho, s_kappa = rho @ nu, kappa @ nu  # (P, D)
    y = np.einsum("pde,pe->pd", pmat, lam_a * s_rho + lam_b * s_kappa)
    g_nu_sum += (-lam_a * s_rho - lam_b * s_kappa + dd * y).sum(0)
    if data_grads:  # per-point terms (the policy GP: n, P small)
        g_dd = -np.einsum("pij,pjk,pki->pi", pmat, h, pmat) + c_r[:, None] * np.diagonal(
            pmat, axis1=-2, axis2=-1
        )
        for k, (a, b) in enumerate(pairs):
            gm = ge[k] * blocks["g"][k]
            za, zb = nu * lam[a], nu * lam[b]
            g_za = (rho[k][:, None] * za + gm @ zb) @ pmat[k]
            g_zb = (kappa[k][:, None] * zb + gm.T @ za) @ pmat[k]
            g_nu += lam[a] * (g_za - rho[k][:, None] * nu)
            g_nu += lam[b] * (g_zb - kappa[k][:, None] * nu)
            g_lam[a] += -0.5 * (rho[k] @ nu**2) + (g_za * nu).sum(0) + g_dd[k]
            g_lam[b] += -0.5 * (kappa[k] @ nu**2) + (g_zb * nu).sum(0) + g_dd[k]
            if gp.k_inv is None:  # W = β_a β_bᵀ
                qm = ge[k] * blocks["q"][k]
                g_beta[a] += qm @ gp.beta[b]
                g_beta[b] += qm.T @ gp.beta[a]

    # ---- mean and input-output covariance: C_a = S A_a r_a
    g_s += g_cov @ ar  # direct S
    u = g_cov.T @ s  # u_a = S g_C,a (E, D)
    w = np.einsum("ade,ae->ad", amat, u)  # ∂/∂r_a = A_a u_a
    g_bq = g_mu[:, None] + w @ nu.T  # (E, n)
    gam = g_bq * bq  # ∂/∂log q
    g_a = _sym(u[:, :, None] * r[:, None, :]) - 0.5 * np.einsum("ai,id,ie->ade", gam, nu, nu)
    g_logdet_b = -0.5 * gam.sum(-1)  # log|B| = log|S + Λ| − log|Λ|
    aga = amat @ g_a @ amat
    g_s += (g_logdet_b[:, None, None] * amat - aga).sum(0)
    g_nu_pt = -np.einsum("ai,aid->id", gam, t_l) + bq.T @ w  # (n, D)
    g_nu_sum += g_nu_pt.sum(0)
    out = {"m": -g_nu_sum, "s": _sym(g_s)}
    if data_grads:
        g_lam_big = -np.diagonal(aga, axis1=-2, axis2=-1) + g_logdet_b[:, None] * (
            np.diagonal(amat, axis1=-2, axis2=-1) - lam
        )
        g_beta += g_bq * q
        g_nu += g_nu_pt
        out["x"] = g_nu
        out["beta"] = g_beta
        # Λ = ℓ², λ = ℓ⁻²: ∂/∂log ℓ = 2Λ ∂/∂Λ − 2λ ∂/∂λ
        out["log_ell"] = 2.0 * lam_big * g_lam_big - 2.0 * lam * g_lam
    return out


# ------------------------------------------------------------- squashing (eq. 13)
@lru_cache(maxsize=16)
def _squash_maps(f: int, u_max: float, kind: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """u_max/2 (F,), the frequencies A (K F, F) and the weights W (F, K F) of u = (u_max/2)
    (1 + W sin(A ũ)), built once per (F, u_max, squash) and read-only."""
    terms = SINE_TERMS[kind]
    half = 0.5 * u_max * np.ones(f)
    eye = np.eye(f)
    amat = np.concatenate([freq * eye for freq, _ in terms], 0)
    wmat = half[:, None] * np.concatenate([wt * eye for _, wt in terms], 1)
    for arr in (half, amat, wmat):
        arr.flags.writeable = False
    return half, amat, wmat


def squash_fwd(
    m: np.ndarray, s: np.ndarray, u_max: float, kind: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict]:
    """Mean (F,), covariance (F, F) and G = E[∂u/∂ũ] (F, F) of u = (u_max/2)(1 + Σ_k w_k
    sin(a_k ũ)) for ũ ~ N(m, S) (``gSat``/``gSin``; moment_matching.squash_moments)."""
    half, amat, wmat = _squash_maps(m.shape[0], float(u_max), kind)
    mz = amat @ m
    sz = amat @ s @ amat.T
    vz = np.diagonal(sz).copy()
    ez = np.exp(-0.5 * vz)
    mean = half + wmat @ (ez * np.sin(mz))
    qq = np.exp(-0.5 * (vz[:, None] + vz[None, :]))
    ep, em = qq * np.exp(sz), qq * np.exp(-sz)
    dm = mz[:, None] - mz[None, :]
    pm = mz[:, None] + mz[None, :]
    csin = 0.5 * ((ep - qq) * np.cos(dm) - (em - qq) * np.cos(pm))
    cov = _sym(wmat @ csin @ wmat.T)
    gain = (wmat * (ez * np.cos(mz))[None, :]) @ amat
    cache = dict(amat=amat, wmat=wmat, mz=mz, ez=ez, qq=qq, ep=ep, em=em, dm=dm, pm=pm, csin=csin)
    return mean, cov, gain, cache


def squash_bwd(
    cache: dict, g_mean: np.ndarray, g_cov: np.ndarray, g_gain: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Cotangents of m and S from those of the mean, covariance and G."""
    amat, wmat, mz, ez = cache["amat"], cache["wmat"], cache["mz"], cache["ez"]
    qq, ep, em, dm, pm, csin = (cache[k] for k in ("qq", "ep", "em", "dm", "pm", "csin"))
    g_cs = wmat.T @ _sym(g_cov) @ wmat  # symmetric (K F, K F)
    g_sz = g_cs * 0.5 * (ep * np.cos(dm) + em * np.cos(pm))
    gc = g_cs * csin
    g_vz = -0.5 * (gc.sum(0) + gc.sum(1))  # lq = −½(vz_i + vz_j) multiplies both terms
    # ∂csin_ij/∂mz_i and ∂csin_ij/∂mz_j
    d_i = 0.5 * (-(ep - qq) * np.sin(dm) + (em - qq) * np.sin(pm))
    d_j = 0.5 * ((ep - qq) * np.sin(dm) + (em - qq) * np.sin(pm))
    g_mz = (g_cs * d_i).sum(1) + (g_cs * d_j).sum(0)
    g_es = wmat.T @ g_mean  # ∂/∂(ez ∘ sin mz)
    g_h = np.einsum("fk,fg,kg->k", wmat, g_gain, amat)  # ∂/∂(ez ∘ cos mz)
    g_ez = g_es * np.sin(mz) + g_h * np.cos(mz)
    g_mz = g_mz + ez * (g_es * np.cos(mz) - g_h * np.sin(mz))
    g_vz = g_vz - 0.5 * ez * g_ez
    g_sz = g_sz + np.diag(g_vz)
    return amat.T @ g_mz, _sym(amat.T @ g_sz @ amat)


# ---------------------------------------------------------- saturating cost (17-19)
def cost_fwd(cost: SaturatingCost, m: np.ndarray, s: np.ndarray) -> tuple[float, tuple]:
    """E[c(x)] for x ~ N(m, S) (cost.SaturatingCost.expected)."""
    sw = np.sqrt(np.asarray(cost.weights) / cost.sigma_c**2)
    r = sw * (m - np.asarray(cost.target))
    logdet, a_inv = _chol_logdet_inv(sw[:, None] * _sym(s) * sw[None, :] + np.eye(sw.size))
    air = a_inv @ r
    lval = np.exp(-0.5 * logdet - 0.5 * r @ air)
    return 1.0 - lval, (sw, a_inv, air, lval)


def cost_bwd(cache: tuple, g_c: float) -> tuple[np.ndarray, np.ndarray]:
    """Cotangents of m and S from that of E[c]."""
    sw, a_inv, air, lval = cache
    gam = -g_c * lval  # ∂/∂(−½ log|A| − ½ rᵀA⁻¹r)
    g_a = gam * (-0.5 * a_inv + 0.5 * np.outer(air, air))
    return sw * (-gam * air), _sym(sw[:, None] * g_a * sw[None, :])


# ------------------------------------------------------------------ the RBF policy
@dataclass
class PolicyParams:
    """The RBF policy of eq. 12 at parameters θ (``RbfPolicy.flat`` order), unvalidated:
    the optimiser's trial points need no ``RbfPolicy`` (its checks and its α)."""

    centres: np.ndarray  # (N, D)
    targets: np.ndarray  # (N, F)
    log_lengthscales: np.ndarray  # (F, D)
    u_max: float
    noise_std: float
    squash: str

    @classmethod
    def of(cls, policy: RbfPolicy, theta: np.ndarray | None = None) -> PolicyParams:
        th = policy.flat() if theta is None else np.asarray(theta, dtype=float)
        nc, nt = policy.centres.size, policy.targets.size
        return cls(
            th[:nc].reshape(policy.centres.shape),
            th[nc : nc + nt].reshape(policy.targets.shape),
            th[nc + nt :].reshape(policy.log_lengthscales.shape),
            policy.u_max,
            policy.noise_std,
            policy.squash,
        )


def _policy_gp(policy: PolicyParams) -> tuple[GpArrays, list]:
    """The policy's deterministic GP (eq. 12): α_f = (K_f + σ_π² I)⁻¹ t_f."""
    c, t = policy.centres, policy.targets
    ell = np.exp(policy.log_lengthscales)  # (F, D)
    n = c.shape[0]
    alphas, caches = [], []
    for f in range(t.shape[1]):
        diff = (c[:, None, :] - c[None, :, :]) / ell[f]
        kmat = np.exp(-0.5 * (diff * diff).sum(-1))
        fac = scipy.linalg.cho_factor(kmat + policy.noise_std**2 * np.eye(n), lower=True)
        alpha = scipy.linalg.cho_solve(fac, t[:, f])
        alphas.append(alpha)
        caches.append((kmat, fac, alpha))
    gp = GpArrays(x=c, beta=np.stack(alphas), lengthscales=ell, signal_var=np.ones(t.shape[1]))
    return gp, caches


def _policy_gp_bwd(
    policy: PolicyParams, caches: list, g: dict[str, np.ndarray]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """∂/∂(centres, targets, log ℓ) from the cotangents of the policy GP's x, β, log ℓ."""
    c = policy.centres
    lam = np.exp(-2.0 * policy.log_lengthscales)
    g_c = g["x"].copy()
    g_t = np.empty_like(policy.targets)
    g_ll = g["log_ell"].copy()
    diff = c[:, None, :] - c[None, :, :]
    for f, (kmat, fac, alpha) in enumerate(caches):
        g_t[:, f] = scipy.linalg.cho_solve(fac, g["beta"][f])  # α = K⁻¹t: ∂/∂t = K⁻¹ ∂/∂α
        g_logk = -np.outer(g_t[:, f], alpha) * kmat  # ∂/∂(−½ Σ_d (c_i − c_j)² λ_d)
        g_c -= lam[f] * ((g_logk + g_logk.T)[:, :, None] * diff).sum(1)
        g_lam = -0.5 * np.einsum("ij,ijd->d", g_logk, diff * diff)
        g_ll[f] += -2.0 * lam[f] * g_lam
    return g_c, g_t, g_ll


# ---------------------------------------------------------------------- rollout
@dataclass
class RolloutTape:
    """What :func:`rollout_backward` needs of one :func:`rollout_forward`."""

    policy: PolicyParams
    policy_gp: GpArrays
    policy_cache: list
    steps: list


def rollout_forward(
    dynamics: GpArrays,
    policy: PolicyParams,
    cost: SaturatingCost,
    m0: np.ndarray,
    s0: np.ndarray,
    horizon: int,
    include_noise: bool = False,
) -> tuple[float, RolloutTape]:
    """J = Σ_{t=1}^{H} E[c(x_t)] of PILCO's H-step rollout, and the tape for the reverse pass.

    Each step: x_t -> policy moments (``gp2d`` + jitter, then ``gSat``/``gSin``) -> joint
    [x, u] -> dynamics GP (``gp0d``; latent unless ``include_noise``) -> x_{t+1} (eqs. 15-16).
    """
    dim = m0.shape[0]
    pgp, pcache = _policy_gp(policy)
    f = pgp.beta.shape[0]
    m, s = np.asarray(m0, dtype=float), np.asarray(s0, dtype=float)
    steps = []
    j = 0.0
    jitter = POLICY_JITTER * np.eye(f)
    for _ in range(horizon):
        mu_t, s_t, c_xt, c_pol = se_moments_fwd(pgp, m, s, False, True)
        mu_u, s_u, gain, c_sq = squash_fwd(mu_t, s_t + jitter, policy.u_max, policy.squash)
        c_xu = c_xt @ gain.T  # cov[x, u] = cov[x, ũ] Gᵀ
        mj = np.concatenate([m, mu_u])
        sj = np.empty((dim + f, dim + f))
        sj[:dim, :dim] = s
        sj[:dim, dim:] = c_xu
        sj[dim:, :dim] = c_xu.T
        sj[dim:, dim:] = s_u
        mu_d, s_d, c_jd, c_dyn = se_moments_fwd(dynamics, mj, _sym(sj), include_noise, False)
        c_xd = c_jd[:dim]
        m = m + mu_d
        s = _sym(s + s_d + c_xd + c_xd.T)
        ec, c_cost = cost_fwd(cost, m, s)
        j += ec
        steps.append((c_pol, c_sq, c_xt, gain, c_dyn, c_cost))
    return float(j), RolloutTape(policy, pgp, pcache, steps)


def rollout_backward(dynamics: GpArrays, tape: RolloutTape) -> np.ndarray:
    """dJ/dθ (``RbfPolicy.flat`` order): the steps of :func:`rollout_forward` in reverse,
    accumulating the policy parameters' cotangents over t (``value.m``'s chain rule)."""
    pol, pgp = tape.policy, tape.policy_gp
    dim = pol.centres.shape[1]
    f = pgp.beta.shape[0]
    g_px = {
        "x": np.zeros_like(pol.centres),
        "beta": np.zeros_like(pgp.beta),
        "log_ell": np.zeros_like(pol.log_lengthscales),
    }
    g_m, g_s = np.zeros(dim), np.zeros((dim, dim))  # cotangent of x_{t+1}
    g_cjd = np.zeros((dim + f, dim))
    for c_pol, c_sq, c_xt, gain, c_dyn, c_cost in reversed(tape.steps):
        dm, ds = cost_bwd(c_cost, 1.0)
        g_m, g_s = g_m + dm, g_s + ds
        # x_{t+1} = x_t + μ_Δ, S_{t+1} = S_t + Σ_Δ + C_xΔ + C_xΔᵀ
        g_cjd[:dim] = 2.0 * g_s
        gd = se_moments_bwd(dynamics, c_dyn, g_m, g_s, g_cjd)
        g_mj, g_sj = gd["m"], gd["s"]
        g_mj[:dim] += g_m
        g_sj[:dim, :dim] += g_s
        # joint [x, u] -> x_t, policy mean / covariance / cov[x, u]
        g_cxu = 2.0 * g_sj[:dim, dim:]
        g_gain = g_cxu.T @ c_xt
        g_mut, g_st = squash_bwd(c_sq, g_mj[dim:], g_sj[dim:, dim:], g_gain)
        gp_ = se_moments_bwd(pgp, c_pol, g_mut, g_st, g_cxu @ gain)
        g_m = g_mj[:dim] + gp_["m"]
        g_s = g_sj[:dim, :dim] + gp_["s"]
        for k in g_px:
            g_px[k] += gp_[k]
    g_c, g_t, g_ll = _policy_gp_bwd(pol, tape.policy_cache, g_px)
    return np.concatenate([g_c.ravel(), g_t.ravel(), g_ll.ravel()])


def rollout_value_and_grad(
    dynamics: GpArrays,
    policy: RbfPolicy,
    cost: SaturatingCost,
    m0: np.ndarray,
    s0: np.ndarray,
    horizon: int,
    include_noise: bool = False,
    theta: np.ndarray | None = None,
) -> tuple[float, np.ndarray]:
    """J and dJ/dθ of ``policy`` (at parameters ``theta`` if given) over ``horizon`` steps."""
    j, tape = rollout_forward(
        dynamics, PolicyParams.of(policy, theta), cost, m0, s0, horizon, include_noise
    )
    return j, rollout_backward(dynamics, tape)
