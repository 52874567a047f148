"""Probabilistic movement primitives for rhythmic gait, seed 002 eqs. 1-9.

Phase z ∈ [0, 1) per gait step (eq. 2: z = α t, α = 1/T of the step), von Mises basis
b_i(z) = exp(cos(2π(z − c_i))/h) normalised over i (eqs. 4-5, N = 15, h = 0.05, centres
c_i = i/N), one weight block of N per joint (DoF); weights per demonstration by ridge
regression (eq. 7, λ = 0.1), μ_ω and Σ_ω by maximum likelihood (eq. 8, the 1/(M−1)
covariance), and the trajectory distribution N(Φ_t μ_ω, Φ_t Σ_ω Φ_tᵀ + Σ_y) (eq. 9).
Angles in whatever unit the demonstrations use (the components use rad).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class VonMisesBasis:
    """Normalised periodic von Mises basis (eqs. 4-5) on the gait phase z."""

    n: int = 15
    width: float = 0.05  # h of eq. 4

    @property
    def centres(self) -> np.ndarray:
        return np.arange(self.n) / self.n

    def _b(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        arg = 2.0 * np.pi * (np.asarray(z, float)[:, None] - self.centres[None, :])
        # exp(cos/h) overflows nowhere for h >= 0.002; subtract the max (cancels in eq. 5)
        e = np.cos(arg) / self.width
        b = np.exp(e - e.max(axis=1, keepdims=True))
        return b, arg

    def phi(self, z: np.ndarray) -> np.ndarray:
        """(T, N) matrix of φ_i(z_t), eq. 5; each row sums to 1."""
        b, _ = self._b(z)
        return b / b.sum(axis=1, keepdims=True)

    def dphi(self, z: np.ndarray) -> np.ndarray:
        """(T, N) dφ_i/dz (per unit phase; times α = 1/T for per-second velocity, eq. 1)."""
        b, arg = self._b(z)
        db = b * (-np.sin(arg) * 2.0 * np.pi / self.width)
        s, ds = b.sum(axis=1, keepdims=True), db.sum(axis=1, keepdims=True)
        return (db * s - b * ds) / s**2

    def ddphi(self, z: np.ndarray) -> np.ndarray:
        """(T, N) d²φ_i/dz² (per unit phase²; times α² for per-second² acceleration)."""
        return self.derivatives(z)[2]

    def derivatives(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """φ, dφ/dz and d²φ/dz² (each (T, N)) from one evaluation of the unnormalised basis:
        the second derivative of eq. 5 from b_i' = −b_i (2π/h) sin, b_i'' = b_i ((2π/h sin)²
        − (2π)²/h cos). φ is ``phi``'s to the bit."""
        b, arg = self._b(z)
        k = 2.0 * np.pi / self.width
        sin = np.sin(arg)
        db = -b * k * sin
        ddb = b * ((k * sin) ** 2 - (2.0 * np.pi) ** 2 / self.width * np.cos(arg))
        s, ds = b.sum(axis=1, keepdims=True), db.sum(axis=1, keepdims=True)
        return b / s, (db * s - b * ds) / s**2, normalised_second_derivative(b, db, ddb)


def normalised_second_derivative(b: np.ndarray, db: np.ndarray, ddb: np.ndarray) -> np.ndarray:
    """d²/dz² of b_i / Σ_j b_j given b, b', b'' (rows: phases): (b''S − bS'')/S² −
    2 S'(b'S − bS')/S³, S = Σ b."""
    s = b.sum(axis=1, keepdims=True)
    ds, dds = db.sum(axis=1, keepdims=True), ddb.sum(axis=1, keepdims=True)
    return (ddb * s - b * dds) / s**2 - 2.0 * ds * (db * s - b * ds) / s**3


def block_basis(phi: np.ndarray, n_dof: int) -> np.ndarray:
    """(D·T, D·N) block-diagonal Φ for D joints sharing one phase: rows joint-major."""
    return np.kron(np.eye(n_dof), phi)


def ridge_weights(phi: np.ndarray, y: np.ndarray, lam: float = 0.1) -> np.ndarray:
    """ω_m = (ΦᵀΦ + λI)⁻¹ Φᵀ Y_m (eq. 7) for one joint: phi (T, N), y (T,) -> (N,)."""
    n = phi.shape[1]
    return np.linalg.solve(phi.T @ phi + lam * np.eye(n), phi.T @ y)


@dataclass
class ProMP:
    """A learned gait ProMP: D joints, weights ω ∈ R^{D·N} (joint-major blocks)."""

    basis: VonMisesBasis
    n_dof: int
    mean: np.ndarray  # μ_ω, (D·N,)
    cov: np.ndarray  # Σ_ω, (D·N, D·N)
    sigma_y: float = 0.0  # observation noise std of eq. 6/9 (same unit as y)
    weights: np.ndarray | None = None  # the ω_m of the demonstrations, (M, D·N)

    @classmethod
    def fit(
        cls,
        demos: list[tuple[np.ndarray, np.ndarray]],
        basis: VonMisesBasis | None = None,
        lam: float = 0.1,
    ) -> ProMP:
        """Learn from M demonstrations, each (z (T_m,), y (T_m, D)) on its own phase grid:
        eq. 7 per demonstration and joint, eq. 8 over the demonstrations, Σ_y from the
        residuals of eq. 7's fits (maximum likelihood of eq. 6)."""
        basis = basis or VonMisesBasis()
        if len(demos) < 2:
            raise ValueError(
                f"a ProMP needs at least 2 demonstrations for Σ_ω (eq. 8), found {len(demos)}"
            )
        n_dof = np.asarray(demos[0][1]).reshape(len(demos[0][0]), -1).shape[1]
        ws, res = [], []
        for z, y in demos:
            y = np.asarray(y, float).reshape(len(z), -1)
            if y.shape[1] != n_dof:
                raise ValueError(f"demonstrations have {n_dof} and {y.shape[1]} joints")
            phi = basis.phi(z)
            w = np.concatenate([ridge_weights(phi, y[:, d], lam) for d in range(n_dof)])
            ws.append(w)
            res.append((y - (phi @ w.reshape(n_dof, -1).T)).ravel())
        w = np.array(ws)
        mean = w.mean(axis=0)  # eq. 8
        d = w - mean
        cov = d.T @ d / (len(w) - 1)  # eq. 8
        sigma_y = float(np.sqrt(np.mean(np.concatenate(res) ** 2)))
        return cls(basis, n_dof, mean, cov, sigma_y, w)

    def trajectory(self, z: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
        """(T, D) positions Φ_tᵀ ω (eq. 1 without noise), ω = μ_ω unless given."""
        w = self.mean if weights is None else np.asarray(weights, float)
        return self.basis.phi(z) @ w.reshape(self.n_dof, -1).T

    def distribution(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 9 over positions: mean (T, D) and covariance (D·T, D·T) of y (joint-major),
        Φ Σ_ω Φᵀ + Σ_y."""
        big = block_basis(self.basis.phi(z), self.n_dof)
        mean = (big @ self.mean).reshape(self.n_dof, -1).T
        cov = big @ self.cov @ big.T + self.sigma_y**2 * np.eye(big.shape[0])
        return mean, cov
