"""The wearer card (exokit_sim.wearer_card): its real-data references and its measures.

Reference statistics of the recordings in ../shared/data/emg, processed by
exokit_sim.emg_measures (band-pass 20-450 Hz zero-phase, 100 ms RMS p5, Welch median
frequency of the active samples, 250 ms Pearson kurtosis by effort class = window RMS over
the record's 99th percentile, 6 Hz envelope CV over the active samples, Welch power above
450 Hz, 50 Hz line):

    recording        floor uV  MDF Hz  kurt low  kurt high  env CV  >450 Hz %  50 Hz dB
    emg_bursts         4.60     77.9     7.28      5.18     0.416    0.215      0.12
    emg_fatigue        3.74     64.0     3.96      2.83     0.195    0.055      0.39
    biosppy_emg_1      3.40     89.0     5.08      4.13     1.226    (15.2: unfiltered ADC)

(Over the whole record the envelope CVs are 1.254 / 0.781 / 1.945: mostly the recordings'
alternation of bursts and rest.)

The median frequencies agree within 1 Hz with tests/test_semg.py's table (77.7 / 63.7 /
89.5 Hz, the same Welch estimate without the zero-phase band-pass).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from exokit_sim import emg_measures as M
from exokit_sim import wearer_card as C
from exokit_sim.semg import SEMGGenerator

KNOWN = {
    "emg_bursts": {
        "rest_floor_uV": 4.60,
        "median_frequency_Hz": 77.9,
        "kurtosis_low": 7.28,
        "kurtosis_high": 5.18,
        "envelope_cv": 0.416,
        "power_above_450Hz_pct": 0.215,
        "line_50Hz_dB": 0.12,
    },
    "emg_fatigue": {
        "rest_floor_uV": 3.74,
        "median_frequency_Hz": 64.0,
        "kurtosis_low": 3.96,
        "kurtosis_high": 2.83,
        "envelope_cv": 0.195,
        "power_above_450Hz_pct": 0.055,
        "line_50Hz_dB": 0.39,
    },
    "biosppy_emg_1": {
        "rest_floor_uV": 3.40,
        "median_frequency_Hz": 89.0,
        "kurtosis_low": 5.08,
        "kurtosis_high": 4.13,
        "envelope_cv": 1.226,
    },
}
TOL = {
    "rest_floor_uV": 0.05,
    "median_frequency_Hz": 0.5,
    "kurtosis_low": 0.05,
    "kurtosis_high": 0.05,
    "envelope_cv": 0.005,
    "power_above_450Hz_pct": 0.005,
    "line_50Hz_dB": 0.05,
}

pytestmark = pytest.mark.skipif(not C.EMG_DATA.exists(), reason="shared EMG data not present")


def test_reference_statistics_of_the_real_recordings() -> None:
    refs = C.real_references()
    for key, r in refs.items():
        for name, known in KNOWN.items():
            if key in known:
                assert r["recordings"][name] == pytest.approx(known[key], abs=TOL[key]), (name, key)
    # ranges: min..max, the floor and median frequency widened 25 % either side
    assert refs["rest_floor_uV"]["lo"] == pytest.approx(0.75 * 3.40, abs=0.05)
    assert refs["rest_floor_uV"]["hi"] == pytest.approx(1.25 * 4.60, abs=0.07)
    assert refs["envelope_cv"]["lo"] == pytest.approx(0.195, abs=0.005)
    # the unfiltered biosppy ADC is left out of the roll-off and mains bounds
    assert "biosppy_emg_1" not in refs["power_above_450Hz_pct"]["recordings"]
    assert refs["power_above_450Hz_pct"]["lo"] is None


def test_synthetic_signal_measured_like_a_recording() -> None:
    """The same measures on the generator: a few uV of floor at rest, no mains line, the
    band-pass's roll-off, and deterministic for a seed."""
    fs = 1000.0
    t = np.arange(int(40 * fs)) / fs
    drive = (0.02 + 0.3 * np.clip(np.sin(2 * np.pi * 0.3 * t), 0, None) ** 2)[:, None]
    drive[: int(5 * fs)] = 0.0  # 5 s of rest
    a = SEMGGenerator(1, fs, np.random.default_rng(2)).generate(drive)[:, 0]
    b = SEMGGenerator(1, fs, np.random.default_rng(2)).generate(drive)[:, 0]
    s = C.recording_stats(a, fs)
    assert s == C.recording_stats(b, fs)
    assert 2.0 < s["rest_floor_uV"] < 8.0
    assert s["line_50Hz_dB"] < 1.5
    assert s["power_above_450Hz_pct"] < 0.1
    assert 72.0 < s["median_frequency_Hz"] < 108.0  # Krivickas et al. 1998: 90 +- 18 Hz
    y = M.condition(a, fs)
    act = M.active_mask(y, fs)
    e = M.envelope(y, fs)
    assert np.std(e[act]) / np.mean(e[act]) == pytest.approx(s["envelope_cv"])
    assert s["envelope_cv"] < M.envelope_cv(y, fs)  # the rest and the swings are left out


def test_smith_two_state_washout() -> None:
    """With the slow process off, the fast one is x <- (A - B) x + B f: after n trials of
    f = 1, x = B / (1 - A + B) (1 - (A - B)^n); in washout it decays by A - B per trial."""
    saved = dict(C.SMITH)
    try:
        C.SMITH.update(A_s=0.0, B_s=0.0)
        x = C.smith_two_state(2, 6, 5)
        a, b = saved["A_f"], saved["B_f"]
        assert x[8] == pytest.approx(b / (1 - a + b) * (1 - (a - b) ** 6))
        m = C.washout_measures(x[8:])
        assert m["retention"] == pytest.approx(a - b)
        assert m["trials_to_third"] == math.ceil(math.log(1 / 3) / math.log(a - b))
    finally:
        C.SMITH.clear()
        C.SMITH.update(saved)
    full = C.washout_measures(C.smith_two_state(5, 10, 10)[15:])
    assert 0.35 < full["first"] < 0.5 and 0.5 < full["retention"] < 0.8  # slow part holds


def test_card_line_status() -> None:
    assert C.CardLine("r", "x", 1.0, "", 0.5, 2.0).status == "within"
    assert C.CardLine("r", "x", 3.0, "", 0.5, 2.0).status == "OUTSIDE"
    assert C.CardLine("r", "x", 3.0, "", None, 4.0).status == "within"  # upper bound only
    assert C.CardLine("r", "x", 3.0, "").status == "no reference"
    assert C.CardLine("r", "x", None, "", 0.0, 1.0).status == "not measured"


def test_bad_rig_is_a_one_line_error(capsys) -> None:
    assert C.main(["--rigs", "elbow_pam,hovercraft"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "hovercraft" in err and "expected" in err


def test_knee_card_runs_and_prints_json(capsys) -> None:
    assert C.main(["--rigs", "knee", "--json"]) == 0
    c = json.loads(capsys.readouterr().out)
    names = [ln["name"] for ln in c["lines"] if ln["rig"] == "knee"]
    assert any(n.startswith("sEMG rest_floor_uV") for n in names)
    assert any(n.startswith("%MVC unassisted") for n in names)
    assert any(n.startswith("joint stiffness knee") for n in names)
    for ln in c["lines"]:
        assert ln["status"] in ("within", "OUTSIDE", "no reference", "not measured")
        assert ln["source"]
        if ln["status"] == "no reference":  # every unjudged line says why
            assert ln["source"].startswith(("not judged:", "descriptive, not judged:")), ln
    mvc = next(ln for ln in c["lines"] if ln["name"].startswith("%MVC unassisted"))
    assert mvc["hi"] is not None and mvc["detail"]["task_torque_Nm"] > 0


def test_task_torque_and_strength_reference() -> None:
    """A static hold takes exactly the gravity load; the %MVC bounds are the torque over the
    published strength (at least over the strongest, at most over the weakest plus a 12 %
    MVC antagonist): knee men 199.8 +- 47.3 N m, flexion 89.8; elbow >= 58.5 N m (only an
    upper %MVC bound), flexion / extension 1.19; shoulder flexion 68.6 x/ 1.45, ext 5:4."""
    from exokit_sim import wearer as wm
    from exokit_sim.subjects import get_subject

    s1 = get_subject("S1")
    rng = np.random.default_rng(0)
    w = wm.Wearer(s1, wm.knee_limb(s1), wm.knee_task(), rng, emg_rate=C.FS)
    q = np.full((50, 1), 0.7)
    tau = C.task_torque(w, q, np.zeros((50, 1)))
    assert np.allclose(tau, w.limb.gravity_load(q))
    lo, hi, src = C.task_mvc_reference(w, 0, 20.0)
    assert lo == pytest.approx(20.0 / 247.1)
    assert hi == pytest.approx(20.0 / 152.5 + 0.12 * 89.8 / 199.8)
    assert "38288034" in src and "borrowed" in src
    we = wm.Wearer(s1, wm.elbow_limb(s1), wm.elbow_task(), rng, emg_rate=C.FS)
    lo, hi, src = C.task_mvc_reference(we, 0, 10.0)
    assert lo is None and hi == pytest.approx(10.0 / 58.5 + 0.12 / 1.19)
    assert "borrowed" not in src
    wa = wm.Wearer(s1, wm.arm3_limb(s1), wm.arm3_task(), rng, emg_rate=C.FS)
    lo, hi, _ = C.task_mvc_reference(wa, 1, 10.0)  # shoulder flexion
    assert lo == pytest.approx(10.0 / 99.5) and hi == pytest.approx(10.0 / 47.3 + 0.15)
    lo, hi, _ = C.task_mvc_reference(wa, 0, 10.0)  # abduction: an upper bound only
    assert lo is None and hi == pytest.approx(10.0 / 24.0 + 0.24)
    female = wm.Wearer(get_subject("S2"), wm.arm3_limb(get_subject("S2")), wm.arm3_task(), rng)
    lo, hi, _ = C.task_mvc_reference(female, 1, 10.0)  # women: about half the men's
    assert lo == pytest.approx(10.0 / 49.7) and hi == pytest.approx(10.0 / 23.7 + 0.15)
    wk = wm.Wearer(s1, wm.knee_limb(s1), wm.knee_task(), rng)
    wk.limb.joint_names[0] = "ankle"  # a joint without a published strength
    lo, hi, src = C.task_mvc_reference(wk, 0, 10.0)
    assert lo is None and hi is None and src.startswith("not judged:")
    assert C.CardLine("r", "x", 0.3, "", 0.2, None).status == "within"  # a lower bound
    assert C.CardLine("r", "x", 0.1, "", 0.2, None).status == "OUTSIDE"
