"""How the simulated walker lands and walks (``exokit_sim.walker`` on ``exokit_sim.rig_leg``),
per subject leg01-leg06, against published human gait (issue 16: soft heel strikes).

The rig and walker are stepped as the ``leg`` world steps them (walker every 10 ms, physics
every 1 ms), the exoskeleton unpowered (seed 002's zero-torque mode). Per subject:

* **heel-strike speed**: vertical speed (m/s) of the first sole point to touch the belt,
  at the physics step it touches (Winter 1992 and Millard et al. 2009: the heel's vertical
  velocity at contact is ≈ 0.05-0.2 m/s downward, its horizontal ≈ 0.4-0.9 m/s);
* **forefoot speed**: vertical speed (m/s) of the ball point when it comes down after the
  heel (foot flat; a person lowers the forefoot under the tibialis anterior's eccentric
  control, not with a slap);
* **GRF peak** (× body weight) of each stance and the **loading rate** (BW/s, the mean
  slope of the vertical force from 20 % to 80 % of its first peak; walking in shoes: peak
  1.1-1.3 BW, loading rate ≈ 7-15 BW/s, Perry 1992, Whittle 2007);
* **per-frame jumps** (10 ms, the sensors' frame) of the cuff torques (N m), the shoe's
  six-axis Fx (N, foot frame), the shoe's load cells (N), the back sensor's My (N m) and the
  shank IMU's specific force (m/s², also its extreme), against the drivers' default limits
  (torque sensor: 10 % of its ±500 N m range = 50 N m... see ``LIMITS``);
* **stride time** against the walker's intended period, **step length** (ankle-to-ankle at
  heel strike) against the intent's, and the **stance hip lag** (intended − actual hip
  flexion, mean over 15-45 % of the cycle, degrees).

    python -m benchmarks.leg_gait_measures [--seconds 20] [--subjects leg01,leg04]
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys

import numpy as np

from exokit_sim.rig_leg import LegRig, LegRigParams
from exokit_sim.walker import Walker
from exokit_sim.world_leg import LEG_SUBJECTS

G = 9.81
#: a contact lasting longer than this (s) is a stance (shorter: a toe scuff in swing)
STANCE_MIN = 0.2
JOINTS = ("hip_left", "knee_left", "hip_right", "knee_right")


def measure(
    name: str, seconds: float = 20.0, seed: int = 2, skip: float = 3.0, exo: bool = True
) -> dict:
    """Walk subject ``name`` for ``seconds`` (exo unpowered); the measures above, after
    ``skip`` s of settling."""
    subject, style = LEG_SUBJECTS[name]
    rig = LegRig(LegRigParams(body_mass=subject.body_mass, height=subject.height, with_exo=exo))
    w = Walker(subject, style, rig, np.random.default_rng([seed, 0x6A17]))
    rig.place(w.posture(), height=w.start_height() if hasattr(w, "start_height") else None)
    bw = subject.body_mass * G
    was_down = {s: True for s in ("left", "right")}
    onset: dict[str, dict | None] = {"left": None, "right": None}
    strikes: list[dict] = []
    frames: dict[str, list] = {
        k: [] for k in ("hri", "fx", "fz", "my", "cells", "back_my", "acc", "load")
    }
    stance_lag: list[float] = []
    ball_down = {s: True for s in ("left", "right")}
    ball_vy: list[float] = []
    n_ctrl = round(seconds * 100)
    for i in range(n_ctrl):
        w.step(0.01)
        t0 = i * 0.01
        for k in range(10):
            rig.step()
            for side in ("left", "right"):
                L = rig.legs[side]
                down = L.load > 0.0
                t = t0 + (k + 1) * 1e-3
                if down and not was_down[side] and t0 > skip:
                    onset[side] = _strike(rig, w, side, t)
                elif was_down[side] and not down and onset[side] is not None:
                    if t - onset[side]["t"] > STANCE_MIN:  # a stance, not a scuff
                        strikes.append(onset[side])
                    onset[side] = None
                was_down[side] = down
                b = _ball(rig, side)
                if b[0] < 0.0 and not ball_down[side] and t0 > skip and down:
                    ball_vy.append(b[1])
                ball_down[side] = b[0] < 0.0
        frames["hri"].append([rig.interaction_torque(j) for j in JOINTS] if exo else [0.0])
        frames["fx"].append([rig.wrench(f"shoe_{s}")[0] for s in ("left", "right")])
        frames["fz"].append([rig.wrench(f"shoe_{s}")[2] for s in ("left", "right")])
        frames["my"].append([rig.wrench(f"shoe_{s}")[4] for s in ("left", "right")])
        frames["cells"].append(np.concatenate([rig.shoe_load(s) for s in ("left", "right")]))
        frames["back_my"].append(rig.wrench("back")[4])
        frames["acc"].append(
            [rig.imu(f"shank_{s}", 0.1)[1:] for s in ("left", "right")] if exo else [0.0]
        )
        frames["load"].append([rig.legs[s].load for s in ("left", "right")])
        z = w.leg_phase("right")
        if t0 > skip and 0.15 <= z <= 0.45:
            stance_lag.append(w.angles(z)[0][0] - rig.leg_state("right")[0][0])
    s0 = round(skip * 100)
    arr = {k: np.asarray(v)[s0:] for k, v in frames.items()}
    jump = {k: np.abs(np.diff(v, axis=0)).max() for k, v in arr.items() if k != "load"}
    # heel strikes per side, strides and step length
    strikes.sort(key=lambda s: s["t"])
    right = [s for s in strikes if s["side"] == "right"]
    stride_t = np.diff([s["t"] for s in right])
    grf = _grf_peaks(arr["load"][:, 1], bw)
    return {
        "subject": name,
        "strike_vy": np.array([s["vy"] for s in strikes]),
        "strike_vx": np.array([s["vx"] for s in strikes]),
        "strike_point": [s["point"] for s in strikes],
        "ball_vy": np.array(ball_vy),
        "grf_peak_bw": grf[0],
        "loading_rate_bw_s": grf[1],
        "jump_hri": jump["hri"],
        "jump_fx": jump["fx"],
        "jump_fz": jump["fz"],
        "jump_my": jump["my"],
        "jump_cells": jump["cells"],
        "jump_back_my": jump["back_my"],
        "jump_acc": jump["acc"],
        "acc_extreme": np.abs(arr["acc"]).max(),
        "stride_ratio": float(np.median(stride_t)) / float(np.median(w.period_log)),
        "step_ratio": float(np.median([s["step"] for s in strikes]) / _intended_step(w, rig)),
        "stance_hip_lag_deg": math.degrees(float(np.mean(stance_lag))),
        "strides": w.strides,
    }


def _strike(rig: LegRig, w: Walker, side: str, t: float) -> dict:
    """The touching sole point's velocity (world, belt at rest: x relative to the ground)."""
    L = rig.legs[side]
    fb = L.foot.body
    low, pt = math.inf, None
    for n, (lx, ly, _) in enumerate(rig._sole):
        wp = fb.local_to_world(_foot_body_local(rig, L, lx, ly))
        if wp.y < low:
            low, pt, idx = wp.y, wp, n
    v = fb.velocity_at_world_point(pt)
    other = "left" if side == "right" else "right"
    step = rig.joint_points(side)[2][0] - rig.joint_points(other)[2][0]
    return {
        "side": side,
        "t": t,
        "vy": v.y,
        "vx": v.x,
        "point": ("heel", "ball", "toe")[idx],
        "step": step,
    }


def _ball(rig: LegRig, side: str) -> tuple[float, float]:
    """Height (m) and vertical velocity (m/s) of leg ``side``'s ball sole point."""
    L = rig.legs[side]
    fb = L.foot.body
    lx, ly, _ = rig._sole[1]
    wp = fb.local_to_world(_foot_body_local(rig, L, lx, ly))
    return wp.y, fb.velocity_at_world_point(wp).y


def _foot_body_local(rig: LegRig, L, lx: float, ly: float) -> tuple[float, float]:
    fx, fy = L.foot_com
    return lx - fx, ly - fy


def _intended_step(w: Walker, rig: LegRig) -> float:
    """Ankle-to-ankle distance at heel strike in the intent (this leg at z=0, the other at
    0.5), the walker's current amplitude."""

    def ankle_x(z: float) -> float:
        q = w.angles(z)[0]
        return rig.thigh_length * math.sin(q[0]) + rig.shank_length * math.sin(q[0] - q[1])

    return ankle_x(0.0) - ankle_x(0.5)


def _grf_peaks(load: np.ndarray, bw: float) -> tuple[float, float]:
    """Median over stances of the peak vertical force (BW) and of the loading rate (BW/s)."""
    on = np.nonzero((load[:-1] <= 0) & (load[1:] > 0))[0] + 1
    peaks, rates = [], []
    for a, b in itertools.pairwise(on):
        f = load[a:b] / bw
        off = np.nonzero(f <= 0)[0]
        f = f[: off[0]] if len(off) else f
        if len(f) < 10:
            continue
        first = f[: len(f) // 2]
        pk = int(np.argmax(first))
        peaks.append(f.max())
        i20 = np.nonzero(first >= 0.2 * first[pk])[0][0]
        i80 = np.nonzero(first >= 0.8 * first[pk])[0][0]
        rates.append((first[i80] - first[i20]) / max(i80 - i20, 1) / 0.01)
    return float(np.median(peaks)), float(np.median(rates))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--subjects", default=",".join(LEG_SUBJECTS))
    ap.add_argument("--no-exo", action="store_true", help="the walker without the exoskeleton")
    a = ap.parse_args()
    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", file=sys.stderr)
    print(
        "| subject | strike vy m/s (median, max) | strike vx | point | GRF peak BW | "
        "loading BW/s | forefoot vy m/s | jump cuff N m | jump shoe Fx N | jump shoe Fz N | "
        "jump cell N | jump back My | "
        "jump shank acc | |acc| max | stride/intent | step/intent | stance hip lag ° |"
    )
    print("|" + "---|" * 17)
    for name in a.subjects.split(","):
        m = measure(name, a.seconds, exo=not a.no_exo)
        vy = -m["strike_vy"]
        pts = {p: m["strike_point"].count(p) for p in set(m["strike_point"])}
        print(
            f"| {name} | {np.median(vy):.3f}, {vy.max():.3f} | {np.median(m['strike_vx']):.2f} |"
            f" {pts} | {m['grf_peak_bw']:.2f} | {m['loading_rate_bw_s']:.1f} |"
            f" {np.median(-m['ball_vy']):.3f} | {m['jump_hri']:.1f} | {m['jump_fx']:.0f} |"
            f" {m['jump_fz']:.0f} | {m['jump_cells']:.0f} |"
            f" {m['jump_back_my']:.1f} | {m['jump_acc']:.1f} | {m['acc_extreme']:.1f} |"
            f" {m['stride_ratio']:.3f} | {m['step_ratio']:.3f} | {m['stance_hip_lag_deg']:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
