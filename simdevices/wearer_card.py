"""The simulated wearer's card: what it does on each rig's standard task, beside a person's.

    python -m exokit_sim.wearer_card [--rigs elbow_pam,arm3,knee] [--seed 0] [--json]

For each rig the card reads the shipped manifest (``manifests/<rig>_sim.yaml``: subject,
load, task, trials) and puts the wearer on an analytic limb (I(q) q'' = tau_human +
tau_exo - gravity_load(q) - 0.1 qd, the wearer's own LimbModel, 1 ms steps, sEMG at
1 kHz like the recordings) through one protocol:

1. the manifest's trials of the task, **unassisted** (tau_exo = 0), 1 s rest between;
2. **supported** for 3 s (tau_exo = gravity_load(q): the exoskeleton carries the limb);
3. unsupported hold 1.5 s, then a 0.5 s torque step of 5 % of the main joint's agonist
   strength (elbow 3.5 N m for S1) and 1 s after it (**impedance**: step / mean displacement
   150-350 ms after its onset from the hold's drift extrapolated linearly over the last
   0.5 s - intrinsic + reflex stiffness before voluntary correction);
4. elbow only, a separate session for **adaptation**: 5 unassisted trials, 10 with full
   gravity support, 10 unassisted (washout); measured by each trial's mean deviation from
   the reference, the washout after-effects over the first supported trial's error.

Every sEMG line is measured from the synthetic sEMG by ``exokit_sim.emg_measures`` - the
same code, windows and filters as the real recordings in ``../shared/data/emg`` whose
range (min..max over the recordings, widened 25 % for electrode/subject spread where
stated) is the reference. %MVC is the 250 ms RMS over the RMS of a 2 s maximal-drive
trial of the same channel (an ideal MVC trial). The other references are published values
(source beside each line). A line without a reference is printed but not judged.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from exokit_sim import emg_assist_loop as L
from exokit_sim import emg_measures as M
from exokit_sim import wearer as wm
from exokit_sim.semg import SEMGGenerator
from exokit_sim.subjects import get_subject

__all__ = [
    "CardLine",
    "card",
    "main",
    "real_references",
    "recording_stats",
    "smith_two_state",
    "task_mvc_reference",
    "task_torque",
]

ROOT = Path(__file__).resolve().parents[1]
EMG_DATA = ROOT / ".." / "shared" / "data" / "emg"
FS = 1000.0
DT = 0.001
B_JOINT = 0.1  # N m s/rad, exoskeleton joint friction of the analytic limb
RIGS = ("elbow_pam", "arm3", "knee")
LOW, HIGH = (0.1, 0.5), (0.6, 10.0)  # effort classes: window RMS / the record's p99

# Published references (value range, source).
ANTAGONIST = (
    0.054,
    0.120,
    "triceps co-activation in elbow flexor contractions 10-90 % "
    "of peak torque: 5.4-12.0 % of its MVC (Contraction mode and intensity effects "
    "on elbow antagonist co-activation, PMID 30553969, 2019)",
)
SEED001 = (
    0.08,
    0.23,
    "seed 001 (arm3 rig, 4 kg reach): normalised EMG 0.083-0.141 at the "
    "learned gains, +35-46 % at the low gains (sec. V, Figs. 4-6)",
)
RELAX = (
    0.1,
    1.0,
    "biceps relaxation after a voluntary contraction: EMG cessation to "
    "force end 366 +- 10 ms (Muscle Nerve 51:907, 2015); band 0.1-1 s",
)
IMPEDANCE = (
    12.0,
    None,
    "a lower bound: elbow stiffness during intentional sinusoidal tracking is ~25 N m/rad "
    "(Viviani, Soechting & Terzuolo 1976, J Physiol Paris 72:45, resonance at 0.8 Hz; "
    "docs/models.md D5), -50 %, and posture is stiffer than movement (Bennett et al. 1992, "
    "Exp Brain Res 88:433: peak stiffness in movement below the lowest in posture); no "
    "value for a static hold against a load 150-350 ms after a step was found",
)
#: Published max isometric joint torques for the task-torque %MVC reference: action -> sex ->
#: (weakest, strongest plausible strength in N m, or None where the source bounds one side
#: only; antagonist / agonist strength ratio; source).
STRENGTH: dict[str, dict[str, tuple[float | None, float | None, float, str]]] = {
    "elbow_flexion": {
        "male": (  # a concentric peak: below the isometric strength, so no upper strength
            58.5,
            None,
            1 / 1.19,
            "isometric elbow flexion >= the concentric peak of young men, 0.78 N m/kg x "
            "75 kg, flexion / extension 1.19 (Lategan & Kruger 2003, n = 199; "
            "docs/models.md D4 [V])",
        ),
        "female": (
            32.2,
            48.8,
            1 / 1.19,
            "isometric elbow flexion of young women 40.5 +- 8.3 N m (Pediatr Exerc Sci "
            "21:354, 2009), flexion / extension 1.19 (Lategan & Kruger 2003; docs/models.md "
            "D4 [V])",
        ),
    },
    "knee_extension": {
        "male": (
            152.5,
            247.1,
            89.8 / 199.8,
            "isometric knee extension / flexion of men 199.8 +- 47.3 / 89.8 N m at 80 deg "
            "(PMID 38288034; docs/models.md D4 [V])",
        ),
        "female": (
            109.1,
            177.9,
            66.8 / 143.5,
            "isometric knee extension / flexion of women 143.5 +- 34.4 / 66.8 N m at 80 deg "
            "(PMID 38288034; docs/models.md D4 [V])",
        ),
    },
    "shoulder_flexion": {
        "male": (
            47.3,
            99.5,
            5 / 4,
            "static shoulder flexion of young men at 45 deg 68.6 N m (Dynamic shoulder "
            "flexion strength for use in occupational risk analysis and clinical assessment, "
            "26 men) x/ 1.45, the factor-2.1 spread behind one arm load costing 10-21 % MVC "
            "across 40 adults (Mathiassen & Ahsberg 1999, Int J Ind Ergon 24:315); extension "
            "/ flexion 5:4 (Arch Phys Med Rehabil 66:384, 1985)",
        ),
        "female": (
            23.7,
            49.7,
            5 / 4,
            "static shoulder flexion of young women at 45 deg about half the men's 68.6 N m "
            "(Dynamic shoulder flexion strength for use in occupational risk analysis and "
            "clinical assessment, 25 women) x/ 1.45 (Mathiassen & Ahsberg 1999); extension / "
            "flexion 5:4 (Arch Phys Med Rehabil 66:384, 1985)",
        ),
    },
    "shoulder_abduction": {
        "male": (  # concentric isokinetic: below the isometric strength
            24.0,
            None,
            2.0,
            "isometric shoulder abduction >= the isokinetic peak of men, 48.0 N m adduction "
            "(Clin Biomech 4, 1989, doi 10.1016/0268-0033(89)90046-6) / 2 (adduction : "
            "abduction 2:1, Arch Phys Med Rehabil 66:384, 1985)",
        ),
        "female": (
            14.4,
            None,
            2.0,
            "isometric shoulder abduction >= the isokinetic peak of women, 28.8 N m adduction "
            "(Clin Biomech 4, 1989, doi 10.1016/0268-0033(89)90046-6) / 2 (Arch Phys Med "
            "Rehabil 66:384, 1985)",
        ),
    },
}
#: Antagonist co-activation allowed on top of the net torque (fraction of the antagonist's
#: MVC): the elbow's published 5.4-12.0 % (``ANTAGONIST``), borrowed for the shoulder and
#: knee, where none was found for these tasks.
ANTAGONIST_SHARE = 0.12
#: Lines a published value does not judge, and why (printed as the line's source).
NO_REFERENCE = {
    "knee co-activation": (
        "not judged: published hamstring co-activation is for maximal isokinetic knee "
        "extension (Aagaard et al. 2000, Scand J Med Sci Sports 10:58: ~30 N m antagonist "
        "moment) or for gait; none was found for an unloaded seated swing"
    ),
    "shoulder co-activation": (
        "not judged: no published posterior-deltoid / latissimus %MVC during a loaded "
        "reach was found in the tool library or ../shared"
    ),
    "shoulder_flexion stiffness": (
        "not judged: published shoulder stiffness is for relaxed muscles (Hwang et al. 2023, "
        "40 adults, exoskeleton perturbations) or for rotation / horizontal ab-adduction "
        "under contraction (Yahya et al. 2021, IEEE TBME: x2.8-4.6 at 16 N m); none for "
        "sagittal flexion while holding a load"
    ),
    "knee stiffness": (
        "not judged: published knee stiffness is from relaxed pendulum tests or gait "
        "quasi-stiffness (Shamaei et al. 2013, PLoS One 8:e59993); none for a seated hold "
        "against gravity"
    ),
    "gain margin": (
        "descriptive, not judged: a person has no gain margin of their own - it belongs to "
        "this wearer in the T = K EMG_n loop (seed 001 eq. 7, 8 Hz envelope; "
        "emg_assist_loop) and no study measures it; seed 001's participant was steady at "
        "54-68 N m on its rig, a different loop (valves, PAMs, cuffs)"
    ),
}
STABILITY_K_MAX = 90.0  # N m, the top of the bisection (seed 001 explored 25-130)
SMITH = {"A_f": 0.59, "B_f": 0.21, "A_s": 0.992, "B_s": 0.02}  # Smith et al. PLoS Biol 2006


@dataclass
class CardLine:
    """One line: measured value beside its reference range and source."""

    rig: str
    name: str
    value: float | None
    unit: str
    lo: float | None = None
    hi: float | None = None
    source: str = ""
    detail: dict[str, Any] = field(default_factory=dict)

    @property
    def status(self) -> str:
        if self.value is None or not math.isfinite(self.value):
            return "not measured"
        if self.hi is None and self.lo is None:
            return "no reference"
        lo = -math.inf if self.lo is None else self.lo
        hi = math.inf if self.hi is None else self.hi
        return "within" if lo <= self.value <= hi else "OUTSIDE"


# ---------------------------------------------------------------- sEMG statistics


def active_envelope_cv(y: np.ndarray, fs: float) -> float:
    """SD / mean of the 6 Hz envelope over the active samples (``emg_measures.active_mask``)
    of conditioned ``y``: how much the envelope varies while the muscle works. Over the
    whole record the CV is mostly the on/off pattern of the task (the recordings' bursts
    between rests give 0.8-1.9 whatever the signal within a burst), so it compares tasks,
    not signals; within the active samples both sides are contractions."""
    e = M.envelope(y, fs)
    act = M.active_mask(y, fs)
    return float(np.std(e[act]) / np.mean(e[act]))


def recording_stats(x: np.ndarray, fs: float, rest: slice | None = None) -> dict[str, float | None]:
    """The card's sEMG measures of one raw channel (V), processed as emg_measures says.
    ``rest``: the samples where the protocol rests, for the rest floor (default: the whole
    record, as for the recordings, whose 5th-percentile window lies in their rests: 13-88 %
    of their 100 ms windows are within twice of it)."""
    y = M.condition(x, fs)
    k, r = M.window_kurtosis(y, fs)
    floor = M.rest_floor(y if rest is None else y[rest], fs)
    rel = r / np.percentile(r, 99)

    def kclass(lo_hi: tuple[float, float]) -> float | None:
        m = (rel >= lo_hi[0]) & (rel < lo_hi[1])
        return float(np.median(k[m])) if m.sum() >= 5 else None

    return {
        "rest_floor_uV": floor * 1e6,
        "median_frequency_Hz": M.median_frequency_active(y, fs),
        "kurtosis_low": kclass(LOW),
        "kurtosis_high": kclass(HIGH),
        "envelope_cv": active_envelope_cv(y, fs),
        "power_above_450Hz_pct": M.power_above(x, fs, 450.0) * 100.0,
        "line_50Hz_dB": M.line_db(x, fs, 50.0),
    }


def load_recordings() -> dict[str, np.ndarray]:
    """The real recordings in volts at 1 kHz (``../shared/data/README.md``)."""
    out = {}
    bsn = EMG_DATA / "biosignalsnotebooks"
    for name in ("emg_bursts_1000Hz.csv", "emg_fatigue_1000Hz.csv"):
        p = bsn / name
        if p.exists():
            out[name.split("_1000")[0]] = np.loadtxt(p, delimiter=",", skiprows=1, usecols=2) * 1e-3
    p = EMG_DATA / "biosppy" / "emg_1.txt"
    if p.exists():  # 12-bit OpenSignals counts, PLUX EMG transfer function -> V
        out["biosppy_emg_1"] = (np.loadtxt(p, comments="#") / 4096.0 - 0.5) * 3e-3
    return out


def real_references() -> dict[str, dict[str, Any]]:
    """Per measure: each recording's value and the reference range (min..max; the rest
    floor and median frequency widened 25 % either side, the roll-off and line as upper
    bounds)."""
    recs = load_recordings()
    if not recs:
        raise FileNotFoundError(f"wearer card: no real sEMG recordings under {EMG_DATA}")
    per = {n: recording_stats(x, FS) for n, x in recs.items()}
    out: dict[str, dict[str, Any]] = {}
    for key in next(iter(per.values())):
        vals = {n: s[key] for n, s in per.items() if s[key] is not None}
        lo, hi = min(vals.values()), max(vals.values())
        if key in ("rest_floor_uV", "median_frequency_Hz"):
            lo, hi = 0.75 * lo, 1.25 * hi
        if key in ("power_above_450Hz_pct", "line_50Hz_dB"):
            vals = {n: v for n, v in vals.items() if n != "biosppy_emg_1"} or vals
            lo, hi = None, max(vals.values())  # an upper bound
        out[key] = {"lo": lo, "hi": hi, "recordings": vals}
    return out


# ---------------------------------------------------------------- the rigs' protocol


def _manifest(rig: str) -> dict[str, Any]:
    path = ROOT / "manifests" / f"{rig}_sim.yaml"
    m = yaml.safe_load(path.read_text())
    sim = m.get("sim", {})
    if "world" not in sim:
        raise ValueError(f"{path}: expected a sim.world, found none")
    return m


def _setup(rig: str, seed: int) -> tuple[wm.Wearer, dict[str, Any]]:
    m = _manifest(rig)
    p = dict(m["sim"].get("params", {}))
    s = get_subject(p.get("subject", "S1"))
    world = m["sim"]["world"]
    task_p = dict(p.get("task", {}))
    if world == "elbow":
        limb, task = wm.elbow_limb(s, load_mass=p.get("load_mass", 2.5)), wm.elbow_task(**task_p)
    elif world == "arm3":
        limb, task = wm.arm3_limb(s, load_mass=p.get("weight", 4.0)), wm.arm3_task(**task_p)
    elif world == "knee":
        limb, task = wm.knee_limb(s), wm.knee_task(**task_p)
    else:
        raise ValueError(
            f"manifests/{rig}_sim.yaml sim.world: expected elbow, arm3 or knee, found {world!r}"
        )
    w = wm.Wearer(s, limb, task, np.random.default_rng([seed, 0xCA4D]), emg_rate=FS)
    trials = m["session"].get("trials") or {}
    return w, {"trials": int(trials.get("count", 5)), "rest": float(trials.get("rest", 1.0))}


class _Limb:
    """Semi-implicit Euler of the wearer's limb with an exoskeleton torque; records."""

    def __init__(self, w: wm.Wearer) -> None:
        self.w = w
        self.q = np.array(w.task.start_pose(0), dtype=float)
        self.qd = np.zeros(w.n)
        self.t = 0.0
        self.k = 0
        self.emg: list[np.ndarray] = []
        self.log_q: list[np.ndarray] = []
        self.log_qd: list[np.ndarray] = []
        self.log_trial: list[int] = []
        self.trial = -1
        self._g = self._i = None

    def run(self, seconds: float, exo=None, trial: int = -1) -> None:
        w = self.w
        for _ in range(round(seconds / DT)):
            if self.k % 4 == 0:  # gravity and inertia every 4 ms (zero-order hold)
                self._g = w.limb.gravity_load(self.q)
                self._i = w.limb.inertia(self.q)
            tex = np.zeros(w.n) if exo is None else exo(self)
            self.t += DT
            tau = w.step(DT, self.t, self.q, self.qd, tex)
            self.qd = self.qd + DT * (tau + tex - self._g - B_JOINT * self.qd) / self._i
            self.q = self.q + DT * self.qd
            self.k += 1
            self.log_q.append(self.q.copy())
            self.log_qd.append(self.qd.copy())
            self.log_trial.append(trial)
            if self.k % 4 == 0:
                self.emg.append(w.emg(4))

    def trials(self, n: int, rest: float, assisted: range = range(0)) -> None:
        """``n`` trials, ``rest`` s after each; full gravity support in ``assisted``."""
        for j in range(n):
            exo = _support if j in assisted else None
            self.w.on_trial_start(j, self.t)
            self.run(self.w.task.trial_duration(j), exo, j)
            self.w.on_trial_end(j, self.t)
            self.run(rest, exo)

    def arrays(self) -> tuple[np.ndarray, ...]:
        x = np.concatenate(self.emg)
        n = len(x)
        q = np.array(self.log_q)[:n]
        qd = np.array(self.log_qd)[:n]
        tr = np.array(self.log_trial)[:n]
        return x, q, qd, tr


def _support(limb: _Limb) -> np.ndarray:
    return np.array(limb._g, dtype=float)


def _mvc_rms(w: wm.Wearer) -> np.ndarray:
    """RMS of each channel in a 2 s maximal-drive trial (conditioned like everything)."""
    g = SEMGGenerator(len(w.muscles), FS, np.random.default_rng(0xAC), w._semg.params)
    x = g.generate(np.ones((int(2 * FS), len(w.muscles))))
    return np.array(
        [np.sqrt(np.mean(M.condition(x[:, i], FS)[200:] ** 2)) for i in range(x.shape[1])]
    )


def _rms_windows(x: np.ndarray, n: int) -> np.ndarray:
    m = len(x) // n
    return np.sqrt(np.mean(x[: m * n].reshape(m, n, -1) ** 2, axis=1))


def _main_joint(w: wm.Wearer) -> int:
    return 1 if w.limb.name == "arm3" else 0


def _rig_lines(rig: str, seed: int, refs: dict[str, dict[str, Any]]) -> list[CardLine]:
    w, sess = _setup(rig, seed)
    limb = _Limb(w)
    limb.run(1.0)
    limb.trials(sess["trials"], sess["rest"])
    t_support = limb.k
    limb.run(3.0, _support)
    t_hold = limb.k
    limb.run(1.5)
    j = _main_joint(w)
    step = 0.05 * w.limb.muscles[w.limb.pairs[j][0]].max_torque
    # the hold's drift over its last 0.5 s, extrapolated under the step (linear fit)
    hold = np.array(limb.log_q)[-500:, j]
    drift = np.polyfit(np.arange(500) * DT, hold, 1)
    t_step = limb.k

    def push(lb: _Limb) -> np.ndarray:
        e = np.zeros(w.n)
        e[j] = step
        return e

    limb.run(0.5, push)
    limb.run(1.0)
    x, q, qd, tr = limb.arrays()
    ys = np.column_stack([M.condition(x[:, i], FS) for i in range(x.shape[1])])
    mvc = _mvc_rms(w)
    lines: list[CardLine] = []

    # sEMG lines: the main agonist over the whole protocol
    a_main = w.limb.pairs[j][0]
    # the rest floor where the protocol rests: the 3 s of full support (the manifest's
    # rests between trials are unsupported, the wearer holds its load through them)
    st = recording_stats(x[:, a_main], FS, rest=slice(t_support, t_hold))
    units = {
        "rest_floor_uV": "uV",
        "median_frequency_Hz": "Hz",
        "kurtosis_low": "",
        "kurtosis_high": "",
        "envelope_cv": "",
        "power_above_450Hz_pct": "%",
        "line_50Hz_dB": "dB",
    }
    where = {
        "rest_floor_uV": (
            ", supported rest",
            "; ours over the 3 s of support, theirs in their rests",
        ),
        "envelope_cv": (", active samples", "; both over the active samples"),
    }
    for key, unit in units.items():
        r = refs[key]
        tag, note = where.get(key, ("", ""))
        lines.append(
            CardLine(
                rig,
                f"sEMG {key} ({w.muscles[a_main]}{tag})",
                st[key],
                unit,
                r["lo"],
                r["hi"],
                "real recordings: "
                + ", ".join(f"{n} {v:.3g}" for n, v in r["recordings"].items())
                + note,
            )
        )
    # %MVC unassisted during the trials, per agonist, beside what the task's net muscle
    # torque costs a person of published strength
    in_trial = tr >= 0
    rms = _rms_windows(ys, 250)
    win_trial = _rms_windows(in_trial[:, None].astype(float), 250)[:, 0] > 0.99
    tau_task = task_torque(w, q, qd)
    for jj, (a, _) in enumerate(w.limb.pairs):
        val = float(np.mean(rms[win_trial, a]) / mvc[a])
        need = float(np.mean(np.maximum(w.limb.muscles[a].direction * tau_task[in_trial, jj], 0)))
        lo, hi, src = task_mvc_reference(w, jj, need)
        lines.append(
            CardLine(
                rig,
                f"%MVC unassisted, task ({w.muscles[a]})",
                val,
                "MVC",
                lo,
                hi,
                src,
                {"task_torque_Nm": need},
            )
        )
    # co-activation per movement phase: antagonist %MVC (100 ms windows)
    r100 = _rms_windows(ys, 100)
    m100 = len(r100)
    qd100 = qd[: m100 * 100].reshape(m100, 100, -1).mean(axis=1)
    tr100 = _rms_windows(in_trial[:, None].astype(float), 100)[:, 0] > 0.99
    for jj, (ag, an) in enumerate(w.limb.pairs):
        for phase, sel in (
            ("raising", qd100[:, jj] > 0.3),
            ("lowering", qd100[:, jj] < -0.3),
            ("holding", np.abs(qd100[:, jj]) < 0.05),
        ):
            m = sel & tr100
            if m.sum() < 3:
                continue
            val = float(np.mean(r100[m, an]) / mvc[an])
            name = w.limb.joint_names[jj]
            judged = name == "elbow"
            why = NO_REFERENCE["knee co-activation" if name == "knee" else "shoulder co-activation"]
            lines.append(
                CardLine(
                    rig,
                    f"co-activation {name} {phase} ({w.muscles[an]})",
                    val,
                    "MVC",
                    ANTAGONIST[0] if judged else None,
                    ANTAGONIST[1] if judged else None,
                    ANTAGONIST[2] if judged else why,
                    {"agonist": float(np.mean(r100[m, ag]) / mvc[ag])},
                )
            )
    # relaxation: agonist 100 ms RMS after the support starts
    r_ag = r100[:, a_main]
    i0 = t_support // 100
    i1 = t_hold // 100
    before = float(np.mean(r_ag[max(0, i0 - 5) : i0]))
    after = float(np.mean(r_ag[i1 - 5 : i1]))
    target = after + 0.2 * (before - after)
    below = np.flatnonzero(r_ag[i0:i1] <= target)
    relax = float((below[0] + 1) * 0.1) if before > 2 * after and below.size else None
    lines.append(
        CardLine(
            rig,
            f"relaxation time when supported ({w.muscles[a_main]})",
            relax,
            "s",
            *RELAX,
            {"before_uV": before * 1e6, "supported_uV": after * 1e6},
        )
    )
    # impedance of the main joint
    tt = (500 + np.arange(150, 350)) * DT
    dq = float(np.mean(q[t_step + 150 : t_step + 350, j] - np.polyval(drift, tt)))
    k_joint = step / dq if dq > 0 else None
    judged = w.limb.joint_names[j] == "elbow"
    lines.append(
        CardLine(
            rig,
            f"joint stiffness {w.limb.joint_names[j]}",
            k_joint,
            "N m/rad",
            IMPEDANCE[0] if judged else None,
            IMPEDANCE[1] if judged else None,
            IMPEDANCE[2] if judged else NO_REFERENCE[f"{w.limb.joint_names[j]} stiffness"],
            {"step_Nm": step, "displacement_rad": dq},
        )
    )
    if w.limb.name == "arm3":
        lines += _assisted_lines(rig, seed)
    if w.limb.name == "elbow":
        lines += _adaptation_lines(rig, seed)
    if w.limb.name in L.ASSISTED:
        lines += _stability_lines(rig, seed)
    return lines


def task_torque(w: wm.Wearer, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    """Net muscle torque (N m, samples x joints) the record took on the analytic limb with
    no exoskeleton torque: I(q) q'' + gravity_load(q) + B qd (q'' by central differences;
    the passive joint torque, <= 1.5 N m/rad mid-range, is left in)."""
    qdd = np.gradient(qd, DT, axis=0)
    return w.limb.inertia(q) * qdd + w.limb.gravity_load(q) + B_JOINT * qd


def task_mvc_reference(
    w: wm.Wearer, joint: int, need: float
) -> tuple[float | None, float | None, str]:
    """Bounds on the agonist's %MVC for a mean agonist torque ``need`` (N m) at ``joint``
    from published strength, EMG taken as proportional to torque (biceps and deltoid EMG
    rise somewhat faster, Lawrence & De Luca 1983): at least need / the strongest plausible
    strength (no co-activation), at most need / the weakest plus the torque of an antagonist
    co-activated at ``ANTAGONIST_SHARE`` of its MVC (antagonist / agonist strength ratio x
    0.12). A side the source does not bound is None. (lo, hi, source)."""
    name = w.limb.joint_names[joint]
    action = {"elbow": "elbow_flexion", "knee": "knee_extension"}.get(name, name)
    ref = STRENGTH.get(action, {}).get(w.subject.sex)
    if ref is None:
        return None, None, f"not judged: no published {w.subject.sex} {action} strength found"
    t_lo, t_hi, ratio, src = ref
    lo = need / t_hi if t_hi else None
    hi = need / t_lo + ANTAGONIST_SHARE * ratio if t_lo else None
    src = (
        f"task torque {need:.3g} N m over published strength, plus antagonist co-activation "
        f"up to {ANTAGONIST_SHARE:.0%} of its MVC (the elbow's, PMID 30553969"
        + ("" if action == "elbow_flexion" else ", borrowed")
        + f"): {src}"
    )
    return lo, hi, src


def manifest_emg_gains(rig: str) -> dict[str, tuple[float, float]]:
    """The manifest's ``emg_assist`` components: muscle -> (gain N m, deadband)."""
    out = {}
    for c in _manifest(rig).get("components", {}).values():
        if c.get("plugin") == "emg_assist":
            muscle = str(c["inputs"]["emg"]).split(".")[0]
            p = c.get("params", {})
            out[muscle] = (float(p.get("gain", 0.0)), float(p.get("deadband", 0.0)))
    return out


def _assisted_lines(rig: str, seed: int) -> list[CardLine]:
    """Seed 001's measure: the mean EMG_n of each agonist over the trials with T = K EMG_n at
    the manifest's (seed 001's learned) gains, EMG_n = 8 Hz envelope / its MVC envelope."""
    w, sess = _setup(rig, seed)
    gains = manifest_emg_gains(rig)
    joint = L.ASSISTED[w.limb.name]
    assist = L.EMGProportionalAssist(
        w,
        {m: (joint[m], k) for m, (k, _) in gains.items()},
        L.mvc_envelope(w, FS),
        FS,
        deadband=max((d for _, d in gains.values()), default=0.0),
    )
    limb = _Limb(w)
    fed = [0]
    sums = np.zeros(len(gains))
    count = [0]

    def exo(lb: _Limb) -> np.ndarray:
        while fed[0] < len(lb.emg):
            assist.feed(lb.emg[fed[0]])
            fed[0] += 1
        if w.in_trial:
            sums[:] += assist.emg_n
            count[0] += 1
        return assist.torque()

    limb.run(1.0, exo)
    for k in range(sess["trials"]):
        w.on_trial_start(k, limb.t)
        limb.run(w.task.trial_duration(k), exo, k)
        w.on_trial_end(k, limb.t)
        limb.run(sess["rest"], exo)
    mean = sums / max(count[0], 1)
    lo, hi, src = SEED001
    return [
        CardLine(
            rig,
            f"EMG_n with seed 001's learned gains, task ({m}, K {gains[m][0]:g} N m)",
            float(v),
            "MVC",
            lo,
            hi,
            src,
        )
        for m, v in zip(gains, mean, strict=True)
    ]


def _stability_lines(rig: str, seed: int) -> list[CardLine]:
    """EMG-proportional assistance on every assisted joint: the gain at which a kicked hold
    stops decaying (bisection, ``exokit_sim.emg_assist_loop``) and its frequency."""
    gm = L.gain_margin(rig, k_max=STABILITY_K_MAX, seed=seed)
    src = NO_REFERENCE["gain margin"]
    above = gm.get("above") or {}
    return [
        CardLine(
            rig,
            "EMG-assist gain margin (the hold oscillation starts)",
            gm["margin"],
            "N m",
            source=src,
            detail={"bracket": gm["bracket"], "runs": gm["runs"]},
        ),
        CardLine(
            rig,
            "EMG-assist hold oscillation just above the margin",
            above.get("frequency"),
            "Hz",
            source=src,
            detail={"above": above, "below": gm.get("below")},
        ),
    ]


def smith_two_state(n_base: int, n_assist: int, n_wash: int) -> np.ndarray:
    """Smith et al. (2006) two-state model, x = x_f + x_s per trial, perturbation 1 during
    the assisted trials: x <- A x + B (f - x). The learned reliance x is what an
    unassisted trial shows as a deficit."""
    xf = xs = 0.0
    out = []
    for n in range(n_base + n_assist + n_wash):
        f = 1.0 if n_base <= n < n_base + n_assist else 0.0
        out.append(xf + xs)
        e = f - (xf + xs)
        xf = SMITH["A_f"] * xf + SMITH["B_f"] * e
        xs = SMITH["A_s"] * xs + SMITH["B_s"] * e
    return np.array(out)


def washout_measures(deficit: np.ndarray) -> dict[str, float | None]:
    """Of a washout sequence of deficits (learned reliance per unassisted trial): the first,
    the per-trial retention (geometric mean of d[k+1] / d[k] over the first 4 trials) and
    the trials until the deficit is below a third of the first."""
    d = np.asarray(deficit, dtype=float)
    d0 = float(d[0])
    ratios = d[1:5] / d[:4]
    ok = ratios[(ratios > 0) & np.isfinite(ratios)]
    below = np.flatnonzero(d <= d0 / 3.0) if d0 > 0 else np.array([], int)
    return {
        "first": d0,
        "retention": float(np.exp(np.mean(np.log(ok)))) if d0 > 0 and ok.size else None,
        "trials_to_third": float(below[0]) if below.size else None,
    }


def trial_deviation(w: wm.Wearer, q: np.ndarray, tr: np.ndarray, joint: int) -> np.ndarray:
    """Per trial, the mean signed deviation (rad) of the encoder angle from the displayed
    reference of ``joint``: what a rig measures of a trial's error (the after-effect)."""
    out = []
    for k in range(int(tr.max()) + 1):
        idx = np.flatnonzero(tr == k)
        t = (idx - idx[0] + 1) * DT
        qr, _, _ = w.task.reference(k)(t)
        out.append(float(np.mean(q[idx, joint] - qr[:, joint])))
    return np.array(out)


def _adaptation_lines(rig: str, seed: int) -> list[CardLine]:
    """Support adaptation as Smith et al. (2006) measure it: the error of each trial. The
    first supported trial's error (against the practised baseline) is the perturbation f
    (nothing learned yet: e = f - x, x = 0); the after-effect of washout trial k, of the
    opposite sign, is -x_k, so x_k / f = -(d_k - base) / (d_first_supported - base) is the
    learned fraction the two-state model predicts, whatever the feedback gain (both errors
    pass through the same closed loop)."""
    w, sess = _setup(rig, seed + 1)
    limb = _Limb(w)
    limb.run(1.0)
    nb, na, nw = 5, 10, 10
    limb.trials(nb + na + nw, sess["rest"], assisted=range(nb, nb + na))
    _, q, _, tr = limb.arrays()
    dev = trial_deviation(w, q, tr, 0)
    base = float(np.mean(dev[2:nb]))  # practised unassisted trials
    f = float(dev[nb] - base)  # the support's push in its first trial
    ours = washout_measures(-(dev[nb + na :] - base) / f)
    smith = washout_measures(smith_two_state(nb, na, nw)[nb + na :])
    src = (
        f"Smith et al. 2006 two-state (A_f {SMITH['A_f']}, B_f {SMITH['B_f']}, A_s "
        f"{SMITH['A_s']}, B_s {SMITH['B_s']}; docs/models.md B6) on the same 5/10/10 protocol"
    )
    detail = {"baseline_rad": base, "first_supported_rad": f, "per_trial_rad": dev.tolist()}
    detail["smith"] = smith

    def band(v: float | None, lo: float, hi: float) -> tuple[float | None, float | None]:
        return (None, None) if v is None else (lo, hi)

    s0, sr, st = smith["first"], smith["retention"], smith["trials_to_third"]
    return [
        CardLine(
            rig,
            "carry-over: first washout trial's after-effect / first supported trial's error",
            ours["first"],
            "",
            *band(s0, 0.5 * s0, 1.5 * s0),
            src + f": learned fraction {s0:.2f} (+-50 %)",
            detail,
        ),
        CardLine(
            rig,
            "washout retention per trial (after-effect ratio)",
            ours["retention"],
            "",
            *band(sr, sr - 0.15, min(1.0, sr + 0.15)),
            src + f": {_fmt(sr)} (+-0.15)",
        ),
        CardLine(
            rig,
            "washout: trials until the after-effect is below 1/3",
            ours["trials_to_third"],
            "trials",
            *band(st, max(0.0, st - 2), st + 3),
            src + f": {_fmt(st)} trials (-2..+3)",
        ),
    ]


def card(rigs: tuple[str, ...] = RIGS, seed: int = 0) -> dict[str, Any]:
    """Every line of the card for ``rigs``, and the isometric sEMG checks."""
    refs = real_references()
    lines: list[CardLine] = []
    for rig in rigs:
        lines += _rig_lines(rig, seed, refs)
    # isometric constant-drive kurtosis of the wearer's biceps channel (the generator)
    w, _ = _setup(rigs[0], seed)
    for d, lo, hi, what in (
        (0.1, 3.8, 6.0, "super-Gaussian at low force"),
        (0.8, 2.8, 3.4, "near-Gaussian at high force"),
    ):
        g = SEMGGenerator(1, FS, np.random.default_rng(seed), w._semg.params[0])
        y = M.condition(g.generate(np.full((int(60 * FS), 1), d))[:, 0], FS)
        k, _ = M.window_kurtosis(y, FS)
        lines.append(
            CardLine(
                "isometric",
                f"250 ms kurtosis at {d:.0%} MVC",
                float(np.median(k)),
                "",
                lo,
                hi,
                f"Nazarpour et al. 2013 (PMID 23047056): {what}; "
                "real low-effort windows 4-5.5 (this card)",
            )
        )
    return {
        "seed": seed,
        "rigs": list(rigs),
        "references": refs,
        "lines": [asdict(ln) | {"status": ln.status} for ln in lines],
    }


def _fmt(v: float | None) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.3g}"


def render(c: dict[str, Any]) -> str:
    """Markdown table of a card."""
    out = ["| rig | line | value | reference | status | source |", "|---|---|---|---|---|---|"]
    for ln in c["lines"]:
        lo, hi = ln["lo"], ln["hi"]
        if hi is None:
            ref = "-" if lo is None else f">= {_fmt(lo)}"
        else:
            ref = f"<= {_fmt(hi)}" if lo is None else f"{_fmt(lo)}..{_fmt(hi)}"
        out.append(
            f"| {ln['rig']} | {ln['name']} | {_fmt(ln['value'])} {ln['unit']} | {ref} | "
            f"{ln['status']} | {ln['source']} |"
        )
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m exokit_sim.wearer_card", description="the simulated wearer's card"
    )
    ap.add_argument("--rigs", default=",".join(RIGS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print the card as JSON")
    a = ap.parse_args(argv)
    rigs = tuple(r for r in a.rigs.split(",") if r)
    bad = [r for r in rigs if r not in RIGS]
    if bad:
        print(
            f"wearer-card --rigs: expected some of {', '.join(RIGS)}, found {bad[0]!r}",
            file=sys.stderr,
        )
        return 2
    c = card(rigs, a.seed)
    if a.json:
        print(json.dumps(c, indent=1, default=lambda v: None))
    else:
        print(render(c))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
