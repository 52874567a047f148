"""Seed-001 trial reward: EMG effort, overshoot and a gain-range penalty (seed 001 eqs. 8-9).

    R = -sum_i ( mu |e_i|^2 + lambda EMG_n,i^4 + R_p,i )                          (eq. 8)
    R_p,i = P if K_i < K_min or K_i > K_max, else 0                               (eq. 9)

per joint i: e_i the overshoot of the joint's response beyond its target (rad), EMG_n,i the
normalised EMG activity of the muscle assisting it, K_i the assistive gain (N m) of
T_a,i = K_i EMG_n,i (eq. 7).

What seed 001 leaves unspecified, and what exokit chooses (all are parameters):

* mu, lambda, P, K_min, K_max: no values are given. Defaults: mu = 1 rad^-2, lambda = 10,
  P = 1 and [K_min, K_max] = [25, 130] N m, the range the paper explored ("assistive gains
  from 25 to 130 Nm"). mu and lambda are balanced on the paper's own numbers: going from a
  low gain to the learned one cut EMG_n from ~0.22 to ~0.14 (Figs. 4, 6: -35 %, -46 %), a
  change of ~0.002 in EMG_n^4, while a high gain gave ~14 % overshoot, ~0.14 rad on a reach
  of ~1 rad, i.e. ~0.02 in e^2. lambda = 10 makes the two comparable, so the optimum lies
  between the extremes as in the paper; P = 1 exceeds both terms by far, the "high penalty"
  of sec. III-A. These are only the code's defaults: the shipped arm3 manifests take mu,
  lambda and P from the rule in ``weights.equal_range_weights`` applied to a pilot subject
  not in the study (``pilot``; on the wearer with the shoulder model mu = 5.336 rad^-2,
  lambda = 13.74, P = 10; issue 14).
* Eq. 9 includes the thresholds in both the penalised and the free case; exokit penalises
  strictly outside the closed interval [K_min, K_max], so K_min and K_max themselves are
  admissible gains (the paper tests 25..125 N m). For the penalty to act where the paper
  applies it, on a *suggested* gain outside the thresholds, the learner's proposal box must
  be wider than [K_min, K_max] (the shipped TD3 manifest: [14.5, 140.5] N m); with the box
  equal to the thresholds eq. 9 can never fire (see ``learner``'s docstring).
* Overshoot: "final overshoot from the target position was measured using the positional
  data" (sec. IV-B), the overshoot of the reach onto its target that Figs. 4-6 show (Fig. 4b:
  14 % at K_a = 98 N m). exokit takes the reach's first excursion beyond the target in the
  movement direction (start -> target): from the first sample at or past the target to the
  first sample that has receded from that excursion's peak by more than ``band`` (default 1 %
  of |target - start|, above the encoder's quantisation), the peak's distance past the target
  in rad, zero if the trace never reaches the target (``reach_overshoot``). Oscillation later
  in the hold is not the reach's overshoot and is not scored (until issue 14 it was: the
  maximum over the whole trial, ``overshoot``, kept for comparison). The paper quotes
  overshoot in percent; ``relative_overshoot`` gives that fraction if preferred (then mu is
  dimensionless).
* EMG normalisation: the paper says "normalized EMG activity" and reports trial averages
  (0.141, 0.083, 0.127, "less than 15 % of the muscle contraction level"), i.e. the envelope
  (rectified, 2nd-order Butterworth low-pass at 8 Hz, sec. IV-A) divided by the maximum
  voluntary contraction envelope, averaged over the trial. exokit uses that trial mean
  (``normalized_emg``) as EMG_n,i and raises it to the 4th power (not the mean of the 4th
  power).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike
from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "RewardTerms",
    "Seed001RewardConfig",
    "gain_penalty",
    "normalized_emg",
    "overshoot",
    "reach_overshoot",
    "relative_overshoot",
    "seed001_reward",
    "trial_reward",
]


class Seed001RewardConfig(BaseModel):
    """Coefficients of seed 001 eqs. 8-9 (values are exokit's choices; the paper gives none)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mu: float = Field(1.0, ge=0, description="overshoot weight mu (1/rad^2 for e in rad)")
    lam: float = Field(10.0, ge=0, description="EMG weight lambda (EMG_n dimensionless)")
    penalty: float = Field(1.0, ge=0, description="gain-range penalty P per joint (eq. 9)")
    k_min: float | tuple[float, ...] = Field(25.0, description="lowest free gain K_min, N m")
    k_max: float | tuple[float, ...] = Field(130.0, description="highest free gain K_max, N m")

    @model_validator(mode="after")
    def _check_range(self) -> Seed001RewardConfig:
        lo, hi = np.atleast_1d(self.k_min), np.atleast_1d(self.k_max)
        if lo.shape != hi.shape and lo.size != 1 and hi.size != 1:
            raise ValueError(
                f"Seed001RewardConfig: k_min and k_max need matching lengths, "
                f"found {lo.size} and {hi.size}"
            )
        if np.any(~np.isfinite(lo)) or np.any(~np.isfinite(hi)) or np.any(lo >= hi):
            raise ValueError(
                f"Seed001RewardConfig: expected finite k_min < k_max, found {self.k_min}, "
                f"{self.k_max}"
            )
        return self


@dataclass(frozen=True)
class RewardTerms:
    """Eq. 8 split into its per-joint terms (all >= 0; the reward is minus their sum)."""

    total: float
    overshoot: np.ndarray  # mu e_i^2
    emg: np.ndarray  # lambda EMG_n,i^4
    penalty: np.ndarray  # R_p,i


def _trace(x: ArrayLike, what: str) -> np.ndarray:
    a = np.asarray(x, np.float64)
    if a.ndim != 1 or a.size == 0:
        raise ValueError(f"{what}: expected a non-empty 1-D trace, found shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what}: expected finite samples, found NaN/inf")
    return a


def overshoot(angle: ArrayLike, target: float, start: float | None = None) -> float:
    """Maximum excursion of ``angle`` beyond ``target`` in the movement direction over the
    whole trace, rad (>= 0); includes the hold (eq. 8 uses ``reach_overshoot``).

    ``angle``: the encoder trace of one trial (rad). ``start``: the movement's start angle,
    default the trace's first sample; the movement direction is sign(target - start).
    """
    a = _trace(angle, "overshoot: angle")
    x0 = float(a[0]) if start is None else float(start)
    direction = np.sign(float(target) - x0)
    if direction == 0:
        raise ValueError(
            f"overshoot: target {target} equals the start angle {x0}; the direction is undefined"
        )
    return float(max(0.0, np.max(direction * (a - float(target)))))


def reach_overshoot(
    angle: ArrayLike, target: float, start: float | None = None, band: float | None = None
) -> float:
    """The reach's overshoot past ``target``, rad (>= 0): the peak of its first excursion.

    ``angle``: the encoder trace of one trial (rad); ``start``: the movement's start angle
    (default the first sample); the direction is sign(target - start). The excursion begins
    at the first sample at or past the target and ends at the first sample ``band`` rad
    (default 1 % of |target - start|) short of the excursion's running peak, so oscillation
    in the hold after the reach has receded from its peak is not counted. Zero if the target
    is never reached. Limitation: a reach that stops short of the target and only crosses it
    in the hold scores that crossing (no reach on the arm3 twin does: all pass the target).
    """
    a = _trace(angle, "reach_overshoot: angle")
    x0 = float(a[0]) if start is None else float(start)
    amp = float(target) - x0
    if amp == 0:
        raise ValueError(
            f"reach_overshoot: target {target} equals the start angle {x0}; "
            "the direction is undefined"
        )
    h = 0.01 * abs(amp) if band is None else float(band)
    if not (np.isfinite(h) and h >= 0):
        raise ValueError(f"reach_overshoot: band must be finite and >= 0, found {band}")
    d = np.sign(amp) * (a - float(target))  # > 0: past the target
    past = np.flatnonzero(d >= 0)
    if past.size == 0:
        return 0.0
    seg = d[past[0] :]
    peak = np.maximum.accumulate(seg)
    receded = np.flatnonzero(seg < peak - h)
    end = receded[0] if receded.size else seg.size
    return float(max(0.0, peak[end - 1]))


def relative_overshoot(angle: ArrayLike, target: float, start: float | None = None) -> float:
    """``reach_overshoot`` as a fraction of the movement amplitude |target - start| (0.14 =
    14 %, seed 001 Fig. 4b's unit)."""
    a = _trace(angle, "relative_overshoot: angle")
    x0 = float(a[0]) if start is None else float(start)
    return reach_overshoot(a, target, x0) / abs(float(target) - x0)


def normalized_emg(envelope: ArrayLike, mvc: float) -> float:
    """Trial-mean EMG envelope over the MVC envelope (dimensionless, ~0.1 in seed 001)."""
    e = _trace(envelope, "normalized_emg: envelope")
    if not (np.isfinite(mvc) and mvc > 0):
        raise ValueError(f"normalized_emg: mvc must be a positive envelope value, found {mvc}")
    return float(np.mean(e) / mvc)


def gain_penalty(
    gains: ArrayLike,
    k_min: float | Sequence[float],
    k_max: float | Sequence[float],
    penalty: float,
) -> np.ndarray:
    """R_p per joint (eq. 9): ``penalty`` where K_i < K_min or K_i > K_max, else 0."""
    k = np.atleast_1d(np.asarray(gains, np.float64))
    lo = np.broadcast_to(np.asarray(k_min, np.float64), k.shape)
    hi = np.broadcast_to(np.asarray(k_max, np.float64), k.shape)
    return np.where((k < lo) | (k > hi), float(penalty), 0.0)


def seed001_reward(
    overshoots: ArrayLike,
    emg_n: ArrayLike,
    gains: ArrayLike,
    config: Seed001RewardConfig | None = None,
) -> RewardTerms:
    """Eq. 8 for one trial from per-joint overshoot e_i (rad), EMG_n,i and gains K_i (N m)."""
    cfg = config if config is not None else Seed001RewardConfig()
    e = np.atleast_1d(np.asarray(overshoots, np.float64))
    m = np.atleast_1d(np.asarray(emg_n, np.float64))
    k = np.atleast_1d(np.asarray(gains, np.float64))
    if not (e.ndim == m.ndim == k.ndim == 1 and e.size == m.size == k.size):
        raise ValueError(
            "seed001_reward: overshoots, emg_n and gains need one value per joint, found "
            f"shapes {e.shape}, {m.shape}, {k.shape}"
        )
    n = k.size
    for name, lim in (("k_min", cfg.k_min), ("k_max", cfg.k_max)):
        if np.atleast_1d(lim).size not in (1, n):
            raise ValueError(
                f"seed001_reward: config.{name} has {np.atleast_1d(lim).size} values for {n} joints"
            )
    if not (np.all(np.isfinite(e)) and np.all(np.isfinite(m)) and np.all(np.isfinite(k))):
        raise ValueError(f"seed001_reward: non-finite input e={e}, emg_n={m}, gains={k}")
    t_e = cfg.mu * e**2
    t_m = cfg.lam * m**4
    t_p = gain_penalty(k, cfg.k_min, cfg.k_max, cfg.penalty)
    return RewardTerms(float(-(t_e + t_m + t_p).sum()), t_e, t_m, t_p)


def trial_reward(
    angles: Sequence[ArrayLike],
    targets: ArrayLike,
    envelopes: Sequence[ArrayLike],
    mvc: ArrayLike,
    gains: ArrayLike,
    config: Seed001RewardConfig | None = None,
    starts: ArrayLike | None = None,
) -> RewardTerms:
    """Eq. 8 straight from one trial's per-joint encoder traces (rad) and EMG envelopes."""
    n = len(angles)
    tg = np.broadcast_to(np.asarray(targets, np.float64), (n,))
    mv = np.broadcast_to(np.asarray(mvc, np.float64), (n,))
    st = [None] * n if starts is None else list(np.broadcast_to(np.asarray(starts, float), (n,)))
    if len(envelopes) != n:
        raise ValueError(f"trial_reward: {n} angle traces but {len(envelopes)} EMG envelopes")
    e = [reach_overshoot(angles[i], tg[i], st[i]) for i in range(n)]
    m = [normalized_emg(envelopes[i], mv[i]) for i in range(n)]
    return seed001_reward(e, m, gains, config)
