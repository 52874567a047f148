"""The simulated wearer inside real sessions: what assistance does to a person, as a rig
measures it (encoders, the sEMG ADC chain, the cuff torque sensor).

Every session runs a shipped manifest through manifest -> drivers -> exosim bus -> twins
-> world, with only its controller swapped or its gains changed, and is judged by the
``task_outcome`` sink and captured device signals, never the wearer's internals.

* elbow (seed 000 rig, S1, 4 trials of 4 s): unassisted, correct gravity compensation
  (``gravity_compensation`` -> ``pam_torque_command`` -> valve) and 2.5 x gravity;
* arm3 (seed 001 rig, S1, first trial): EMG-proportional gains K = 25, 55, 90, 130 N m
  (seed 001's explored range) on all three joints.

Measured numbers are in the tests' docstrings (issue 12 changed the wearer: reciprocal
activation, two-state adaptation, Arm26 elbow muscles).
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest
from helpers_rigs import captured, run, trial_mean

from exokit.manifest.model import ComponentConfig
from exokit_plugins.td3.reward import Seed001RewardConfig, overshoot, seed001_reward
from exokit_sim.rig_common import GRAVITY, Segment
from exokit_sim.rig_elbow import EXO_LINK_000
from exokit_sim.subjects import get_subject

LATER = slice(2, 4)  # the practised trials of a 4-trial elbow session


def _elbow_mgl(load: float = 2.5, load_distance: float = 0.35) -> float:
    """m g l of exo link + handle load + S1's forearm and hand (N m): the gravity torque
    -mgl sin(q) the elbow rig's wearer holds (rig_elbow: load on the exo link)."""
    s = get_subject("S1")
    fore = Segment.winter("forearm_hand", s.body_mass, s.height)
    return GRAVITY * (
        EXO_LINK_000.mass * EXO_LINK_000.com + load * load_distance + fore.mass * fore.com
    )


@cache
def _elbow(fraction: float) -> dict:
    """elbow_pam_sim with its EMG assist replaced by gravity compensation (0: none)."""

    def edit(m):
        m.components["assist"] = ComponentConfig(
            plugin="gravity_compensation",
            rate=250,
            inputs={"angle": "elbow.angle"},
            outputs={"out": "assist.torque"},
            params={"mgl": _elbow_mgl(), "fraction": fraction},
        )

    summary, _ = run("elbow_pam_sim", trials=4, edit=edit)
    assert summary["exit"] == "completed", summary["faults"]
    return summary


def _later(fraction: float, key: str) -> float:
    return trial_mean(_elbow(fraction), key, LATER)


ERR = "elbow tracking RMS error (rad)"


def test_unassisted_tracking_error_is_person_like():
    """Practised trials within 0.01-0.13 rad RMS, the bound test_wearer.py justifies
    (test_unassisted_tracking_error_is_person_like: 0.13 rad is a purely reactive operator
    with 0.1 s effective delay on this reference, 0.01 rad proprioceptive acuity and motor
    noise); here measured by the encoder through the CAN chain. The first trial is worse."""
    trials = [r[ERR] for r in _elbow(0.0)["components"]["outcome"]["trials"]]
    practised = _later(0.0, ERR)
    assert 0.01 <= practised <= 0.13, trials
    assert trials[0] > 1.5 * practised, trials


def test_gravity_compensation_lowers_biceps_activation():
    """Correct gravity compensation: the biceps envelope measured through ADC, band-pass,
    envelope and MVC normalisation falls by at least 30 % over the later trials."""
    none, grav = _later(0.0, "biceps mean activation"), _later(1.0, "biceps mean activation")
    assert grav <= 0.7 * none, (none, grav)
    assert _later(1.0, ERR) < 0.13  # and the person still tracks the task


def test_excessive_assistance_is_fought():
    """2.5 x gravity pushes the forearm up: the person fights it with the triceps and
    tracks worse than with the correct assistance."""
    tri = {f: _later(f, "triceps mean activation") for f in (0.0, 1.0, 2.5)}
    err = {f: _later(f, ERR) for f in (1.0, 2.5)}
    assert tri[2.5] >= 1.25 * tri[1.0] and tri[2.5] >= 1.5 * tri[0.0], tri
    assert err[2.5] >= 1.2 * err[1.0], err


# ------------------------------------------------------------------------------- arm3

GAINS = (25.0, 55.0, 90.0, 130.0)  # seed 001 explored 25..130 N m
JOINTS = ("shoulder_aa", "shoulder_fe", "elbow_fe")
AGONISTS = ("medial_deltoid", "anterior_deltoid", "biceps")
START, TARGET = (0.05, 0.05, 0.3), (0.6, 0.7, 1.4)  # arm3_sim's x-task
TRIAL = 4.9


@cache
def _arm3_run(gain: float) -> dict:
    def edit(m):
        for c in ("assist_aa", "assist_fe", "assist_elbow"):
            m.components[c].params["gain"] = gain

    summary, s = run("arm3_sim", trials=1, edit=edit, capture=True)
    assert summary["exit"] == "completed", summary["faults"]
    return captured(s)


def _hold_oscillation(gain: float) -> tuple[np.ndarray, np.ndarray]:
    """(RMS (rad), dominant frequency (Hz)) per joint of the encoder angle about its mean in
    the hold (3.0-4.9 s of the trial: the reach ends at 2.2 s)."""
    c = _arm3_run(gain)
    amp, freq = [], []
    for j in JOINTS:
        t, q = c[f"{j}.angle"]
        x = q[(t > 3.0) & (t < TRIAL)]
        x = x - x.mean()
        f = np.fft.rfftfreq(x.size, d=float(np.median(np.diff(t))))
        p = np.abs(np.fft.rfft(x))
        amp.append(float(x.std()))
        freq.append(float(f[1 + np.argmax(p[1:])]))
    return np.array(amp), np.array(freq)


@cache
def _arm3(gain: float) -> tuple[np.ndarray, np.ndarray]:
    """(overshoot per joint (rad), trial-mean EMG_n per agonist) of the first trial with
    T_i = K EMG_n,i on every joint, from the encoders and the normalised envelopes."""
    c = _arm3_run(gain)
    over, emg = [], []
    for j, m, q0, q1 in zip(JOINTS, AGONISTS, START, TARGET, strict=True):
        t, q = c[f"{j}.angle"]
        over.append(overshoot(q[t < TRIAL], q1, q0))
        t, a = c[f"{m}.activation"]
        emg.append(float(np.mean(a[t < TRIAL])))
    return np.array(over), np.array(emg)


@pytest.fixture(scope="module")
def sweep() -> tuple[np.ndarray, np.ndarray]:
    rows = [_arm3(k) for k in GAINS]
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])  # (gain, joint)


def test_arm3_gain_sweep_trades_emg_for_overshoot(sweep):
    """Seed 001 Figs. 4-6: a higher assistive gain lowers the agonist's EMG and raises the
    overshoot of its joint. With MoBL-ARMS's shoulder muscles (issue 12) the shoulder-FE
    agonist's EMG falls up to K = 90 and not beyond: at K = 130 the FE hold oscillation
    (characterised below) costs more than the assistance saves (S1, seed 0: EMG_n 0.336 /
    0.315 / 0.269 / 0.287 at K = 25 / 55 / 90 / 130); shoulder AA and the elbow keep
    falling."""
    over, emg = sweep
    assert np.all(np.diff(emg[:3], axis=0) < 0), emg  # EMG falls with every step to K = 90
    assert np.all(np.diff(emg[:, [0, 2]], axis=0) < 0), emg  # AA, elbow: up to K = 130
    assert np.all(emg[-1, [0, 2]] <= 0.8 * emg[0, [0, 2]]), emg
    assert emg[-1, 1] < emg[0, 1] and emg[2, 1] <= 0.85 * emg[0, 1], emg
    assert np.all(np.diff(over[:3], axis=0) > 0), over  # rises up to K = 90 ...
    # ... and the high gains overshoot more. Not 2x everywhere: with the reciprocal wearer
    # the lowest gain already starts the hold oscillation characterised below, which sets
    # part of the lowest gain's "overshoot", and on shoulder FE it saturates (measured S1:
    # AA 0.03 -> 0.30, FE 0.10 -> 0.15 at K = 90 -> 0.14, elbow 0.13 -> 0.26 rad).
    assert np.all(over[1:].max(axis=0) >= 1.4 * over[0]), over
    assert over[-1, 0] >= 2.0 * over[0, 0] and over[-1, 2] >= 1.5 * over[0, 2], over


def test_emg_proportional_assist_hold_oscillation_is_characterised():
    """T = K EMG_n closes a loop through the wearer's delayed feedback (60 ms long-latency,
    120 ms visual), the 8 Hz envelope and the valve/PAM lag: the human's corrective torque
    is amplified by ~(1 + K/T_max). Unassisted the hold is steady; from the lowest explored
    gain on, the sagittal joints oscillate in the hold at a frequency set by the delays
    (3-4.5 Hz measured, the PAM-loaded frontal pendulum lower), growing with the gain.
    Characterised here, not suppressed (S1, seed 0; issue 12). Measured RMS (rad) at
    K = 0/25 with the motor-unit sEMG: FE 0.009/0.054, elbow 0.011/0.085, AA 0.012/0.021
    (the frontal AA pendulum only grows with the gain: 0.147 at K = 90 before that sEMG)."""
    a0, _ = _hold_oscillation(0.0)
    a1, f1 = _hold_oscillation(25.0)
    a3, f3 = _hold_oscillation(90.0)
    assert np.all(a0 < 0.02), a0  # steady unassisted hold (sensorimotor noise only)
    assert np.all(a1[1:] > 2.0 * a0[1:]), (a0, a1)  # sagittal: the lowest gain oscillates
    assert np.all(a3 > a1), (a1, a3)  # ... more with more gain
    assert np.all((f1[1:] > 2.5) & (f1[1:] < 5.0)), f1  # shoulder FE, elbow
    assert np.all((f3[1:] > 2.5) & (f3[1:] < 5.0)), f3


def test_arm3_gain_sweep_has_an_interior_optimum_of_the_seed001_reward(sweep):
    """Eq. 8 (plugins/td3/reward.py) over the sweep has its maximum inside the explored
    range, per joint and summed, when lambda is balanced the way reward.py balances its
    default: the EMG term and the overshoot term change by the same amount between the
    lowest and the highest gain. (With the default lambda = 10, tuned on the paper's EMG_n
    of ~0.14, S1's shoulder flexion EMG_n of 0.3-0.5 makes the EMG term dominate and the
    summed reward grows up to K_max: the optimum depends on the person, which is why seed
    001 learns it.) The balanced ends tie by construction, so an interior maximum means
    diminishing returns: the EMG saving flattens while the overshoot keeps growing."""
    over, emg = sweep
    mu = Seed001RewardConfig().mu
    totals = np.zeros(len(GAINS))
    interior = []
    for i in range(len(JOINTS)):
        lam = mu * (over[-1, i] ** 2 - over[0, i] ** 2) / (emg[0, i] ** 4 - emg[-1, i] ** 4)
        assert lam > 0
        cfg = Seed001RewardConfig(lam=lam)
        r = np.array(
            [seed001_reward([over[g, i]], [emg[g, i]], [k], cfg).total for g, k in enumerate(GAINS)]
        )
        best = int(np.argmax(r))
        interior.append(0 < best < len(GAINS) - 1 and r[best] > r[0] + 0.1 * abs(r[0]))
        totals += r
    # Per joint the optimum is interior where the overshoot keeps growing with the gain (the
    # frontal AA pendulum); on the sagittal joints the hold oscillation, present from the
    # lowest gain (test above), sets the overshoot, which then saturates (S1: FE 0.18 rad
    # at K = 90, 0.17 at 130), so their per-joint optimum is not interior. The summed reward
    # the learner maximises still is. (With the Holzbaur shoulder muscles, s12b, the summed
    # reward is -0.195 / -0.187 / -0.199 / -0.195 at K = 25 / 55 / 90 / 130: the maximum at
    # 55 N m is 4.3 % above the ends, where it had been more than 5 %.)
    assert any(interior), interior
    best = int(np.argmax(totals))
    assert 0 < best < len(GAINS) - 1 and totals[best] > totals[0] + 0.03 * abs(totals[0]), totals
