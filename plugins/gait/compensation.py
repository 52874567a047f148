"""Interaction compensation, seed 002 eqs. 10-12.

The HRI torque τ_I measured over the last gait step (period T_L) is held in N equal phase
bins (zero-order hold, eq. 11: τ_I^D = τ_I (1(t) − 1(t − T_L/N)) per bin, the bin mean of the
samples), ω_I = α_I τ_I^D (eq. 12), and the trajectory gains Ψ_tᵀ ω_I (eq. 10), Ψ a
normalised Gaussian basis on the phase with the same N centres (the paper: "Gaussian
function is adopted"). Units: τ in N m, α_I in rad per N m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .promp import normalised_second_derivative


@dataclass(frozen=True)
class GaussianBasis:
    """ψ_i(z) ∝ exp(−(z − c_i)² / (2 w²)), c_i = (i + ½)/N (bin centres), normalised."""

    n: int = 15
    width: float | None = None  # w; default one bin (1/N)

    def _g(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        c = (np.arange(self.n) + 0.5) / self.n
        w = self.width or 1.0 / self.n
        d = np.asarray(z, float)[:, None] - c[None, :]
        return np.exp(-(d**2) / (2.0 * w * w)), d, w

    def psi(self, z: np.ndarray) -> np.ndarray:
        g, _, _ = self._g(z)
        return g / g.sum(axis=1, keepdims=True)

    def dpsi(self, z: np.ndarray) -> np.ndarray:
        """(T, N) dψ_i/dz."""
        return self.derivatives(z)[1]

    def ddpsi(self, z: np.ndarray) -> np.ndarray:
        """(T, N) d²ψ_i/dz²."""
        return self.derivatives(z)[2]

    def derivatives(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """ψ, dψ/dz, d²ψ/dz² from one evaluation: g_i' = −g_i (z − c_i)/w², g_i'' = g_i
        (((z − c_i)/w²)² − 1/w²), normalised as ``psi`` (ψ is ``psi``'s to the bit)."""
        g, d, w = self._g(z)
        dg = -g * d / (w * w)
        ddg = g * ((d / (w * w)) ** 2 - 1.0 / (w * w))
        s, ds = g.sum(axis=1, keepdims=True), dg.sum(axis=1, keepdims=True)
        return g / s, (dg * s - g * ds) / s**2, normalised_second_derivative(g, dg, ddg)


def zoh_bins(z: np.ndarray, tau: np.ndarray, n: int) -> np.ndarray:
    """Eq. 11: the N zero-order-hold values of τ_I over the last step, (N,) or (N, D).

    Sample j lies in bin floor(z_j N); a bin without samples holds the previous bin's value
    (the hold), the first one 0."""
    z = np.asarray(z, float)
    tau = np.asarray(tau, float)
    idx = np.clip((z * n).astype(int), 0, n - 1)
    out = np.zeros((n, *tau.shape[1:]))
    last = np.zeros(tau.shape[1:])
    for i in range(n):
        sel = idx == i
        last = tau[sel].mean(axis=0) if sel.any() else last
        out[i] = last
    return out


def compensation_weights(z: np.ndarray, tau: np.ndarray, n: int, alpha: float) -> np.ndarray:
    """ω_I = α_I τ_I^D (eq. 12), joint-major (D·N,) for τ of shape (T, D)."""
    tau = np.asarray(tau, float).reshape(len(z), -1)
    return (alpha * zoh_bins(z, tau, n)).T.ravel()
