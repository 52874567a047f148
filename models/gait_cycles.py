"""Gait cycles of real walking from OpenSim inverse kinematics (hip_flexion, knee_angle).

In the model layer because both sides use them: the gait learners' offline demonstrations
(``exokit_plugins.gait``) and the simulated walker's intent (``exokit_sim.walker``).

Heel strike rule (kinematic; the files carry no ground reaction forces): initial contact is
taken at the terminal-swing knee extension, the knee's most extended sample within 0.35 s
after its swing flexion peak (a local maximum of knee flexion above 40 deg, at least 0.6 s
after the previous one). In level walking the knee reaches near full extension at initial
contact and flexes again in loading response, so this marks every cycle at the same event.
Knee angles are converted from OpenSim's sign (negative in flexion) to flexion-positive.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from exokit_models.opensim_storage import read_storage

GAIT_DIR = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "gait" / "opensim"
FILES = ("gait10dof18musc_subject01_walk_IK.mot", "gait2392_subject01_walk1_ik.mot")


def heel_strikes(
    t: np.ndarray,
    knee_flexion: np.ndarray,
    min_interval: float = 0.6,
    window: float = 0.35,
    swing_peak: float = 40.0,
) -> np.ndarray:
    """Times (s) of heel strike by the terminal-swing rule (see module docstring); knee
    flexion in degrees, flexion positive. A peak whose window runs past the end gives none."""
    from scipy.signal import find_peaks  # here: scipy.signal costs ≈ 0.7-1 s CPU to import,
    # and the sim plugin imports this module (walker) for every session, the elbow's too

    dt = float(np.median(np.diff(t)))
    peaks, _ = find_peaks(
        knee_flexion, height=swing_peak, distance=max(1, round(min_interval / dt))
    )
    n = round(window / dt)
    return np.array(
        [t[p + int(np.argmin(knee_flexion[p : p + n + 1]))] for p in peaks if p + n < len(t)]
    )


def gait_cycles(
    path: str | Path, side: str, deg: bool = True, ankle: bool = False
) -> list[tuple[np.ndarray, ...]]:
    """Complete cycles of one leg: each (t − t_HS (s), z ∈ [0, 1), [hip, knee] (T, 2))
    in rad (deg=False) or degrees, knee flexion-positive; z = (t − t_HS)/T (eq. 2).
    ``ankle``: a third column, ``ankle_angle`` (OpenSim's sign: dorsiflexion positive)."""
    d = read_storage(path)
    # OpenSim's knee_angle is negative in flexion: flexion-positive here
    t, hip, knee = d["time"], d[f"hip_flexion_{side}"], -d[f"knee_angle_{side}"]
    hs = heel_strikes(t, knee)
    out: list[tuple[np.ndarray, ...]] = []
    for a, b in itertools.pairwise(hs):
        sel = (t >= a) & (t < b)
        cols = [hip[sel], knee[sel]] + ([d[f"ankle_angle_{side}"][sel]] if ankle else [])
        y = np.column_stack(cols)
        out.append((t[sel] - a, (t[sel] - a) / (b - a), y if deg else np.deg2rad(y)))
    return out


def subject01_cycles(deg: bool = False) -> list[tuple[np.ndarray, ...]]:
    """All complete cycles of both legs in both OpenSim subject01 walking files."""
    return [c for f in FILES for s in "rl" for c in gait_cycles(GAIT_DIR / f, s, deg)]
