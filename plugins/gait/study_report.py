"""The seed-002 sections of ``exokit report`` (hook ``exokit_study_report``): per strategy
and subject the mismatch error and HRI force per gait step, the steps to steady state, the
paper's Table 1 (mean HRI force over steps 4-6 and 9-11) ours beside the paper's with the
test behind each comparison, and the impedance step response against its analytic solution.

From a study's tidy tables only: each trial row is one gait step, the ``gait_pibb``
learner's ``steps`` record (``components.learner.steps``): ``strategy``, ``step`` (0 = the
first complete step, the paper's step 1), ``mismatch_rad`` (eq. 15 at ε = 0: RMS over hip
and knee of the step's reference against the measured angles) and ``hri_Nm`` (mean |τ_HRI|
over the step and both joints, N m). A unit of replication is one session (``task_id``): a
subject walking one strategy with one seed (``repeat``).

Steps to steady state (the paper eyeballs it: "it is hard to tell which step the errors
converge to"; ours is stated, ``SteadyCriterion``): on a per-step curve e_1..e_n, step 1
left out as in the paper ("the value is random"), the steady level e_ss is the median of the
last ``window`` steps and its noise σ = 1.4826·MAD of them; the initial excess is
Δ = mean(e_2, e_3) − e_ss. No convergence when Δ ≤ max(``min_drop``·e_ss, 3σ) (the curve
does not fall by more than its own step-to-step noise); otherwise the steady step is the
first step s ≥ 2 from which every later step is below e_ss + max(``band``·Δ, ``noise``·σ).
A steady step inside the last window is not established (reported as none).

Steps to steady state beside the paper's (``steady_tests``): per strategy and subject, how
many repeats' steady steps fall in the paper's range (P-I: how many show no convergence),
and per pair of strategies and subject, a two-sided Mann-Whitney U test over the repeats'
steady steps, a walk without convergence ranked after every step of the walk (censored:
it steadied later than the walk lasted, if ever).

Table 1's comparisons (``table1_tests``): strategies against each other within a window and
each strategy's change from steps 4-6 to 9-11, (a) across subjects, a paired t-test on the
per-subject means (``exokit.study.stats.paired_subjects``; the subject is the unit, n = 3 as
in the paper, so only large effects can reach p < 0.05), run on our means and, the same test,
on the paper's Table 1; and (b) per subject, Welch's t-test over the seeded repeats (each a
session: independent walks of the same simulated person), or, with one repeat, over the
window's three steps (serially dependent, so its p is optimistic; said in the row).
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from exokit.study.stats import between_subjects, paired_subjects

__all__ = [
    "PAPER_STEADY",
    "PAPER_TABLE1",
    "SteadyCriterion",
    "gait_steps",
    "per_step",
    "sections",
    "steady_step",
    "steady_table",
    "steady_tests",
    "table1",
    "table1_tests",
]

STRATEGIES = ("P-I", "PP-I", "PIP-I")
WINDOWS = {"4-6": (4, 6), "9-11": (9, 11)}
PAPER_SUBJECTS = ("4#", "5#", "6#")
#: seed 002 Table 1: average HRI force (N m) per subject, window and strategy
PAPER_TABLE1: dict[str, dict[str, dict[str, float]]] = {
    "4-6": {
        "4#": {"P-I": 1.21, "PP-I": 1.20, "PIP-I": 0.74},
        "5#": {"P-I": 2.65, "PP-I": 1.10, "PIP-I": 0.62},
        "6#": {"P-I": 1.86, "PP-I": 0.78, "PIP-I": 0.55},
    },
    "9-11": {
        "4#": {"P-I": 2.09, "PP-I": 0.48, "PIP-I": 0.56},
        "5#": {"P-I": 2.12, "PP-I": 0.49, "PIP-I": 0.47},
        "6#": {"P-I": 1.93, "PP-I": 0.28, "PIP-I": 0.44},
    },
}
#: seed 002's steps to steady state (Figs. 10-11, text): None = no convergence
PAPER_STEADY: dict[str, tuple[int, int] | None] = {"P-I": None, "PP-I": (7, 10), "PIP-I": (3, 6)}
WHATS = ("mean curve", "repeats")
MEASURES = {
    "mismatch_rad": "mismatch error (rad)",
    "hri_Nm": "mean HRI force (N m)",
    "tracking_rad": "commanded q_d − q (rad)",
}


def present(df: Any) -> dict[str, str]:
    """The measures the study recorded (``tracking_rad`` only with the desired_* ports)."""
    return {m: label for m, label in MEASURES.items() if df[m].notna().any()}


@dataclass(frozen=True)
class SteadyCriterion:
    """The steady-state rule of the module docstring."""

    window: int = 5  # last steps that define the steady level
    start: int = 2  # first step considered (step 1 is random, seed 002)
    band: float = 0.2  # of the initial excess Δ
    noise: float = 2.0  # σ of the steady level's steps
    min_drop: float = 0.1  # of e_ss: a smaller fall is no convergence

    def text(self) -> str:
        return (
            f"steady level e_ss = median of the last {self.window} steps, σ = 1.4826·MAD of "
            f"them, Δ = mean(e_{self.start}, e_{self.start + 1}) − e_ss; no convergence when "
            f"Δ ≤ max({self.min_drop:g}·e_ss, 3σ); else the first step ≥ {self.start} from "
            f"which every later step is below e_ss + max({self.band:g}·Δ, {self.noise:g}σ); "
            f"one inside the last {self.window} steps is not established (none)"
        )


def steady_step(e: np.ndarray, crit: SteadyCriterion = SteadyCriterion()) -> int | None:
    """The steady step (1-based, the paper's numbering) of a per-step curve e (e[0] is
    step 1), or None (no convergence, too few steps, or not established)."""
    e = np.asarray(e, float)
    n = len(e)
    if n < crit.start + 1 + crit.window or not np.all(np.isfinite(e)):
        return None
    tail = e[-crit.window :]
    ss = float(np.median(tail))
    sigma = 1.4826 * float(np.median(np.abs(tail - ss)))
    drop = float(e[crit.start - 1 : crit.start + 1].mean()) - ss
    if drop <= max(crit.min_drop * abs(ss), 3.0 * sigma):
        return None
    thr = ss + max(crit.band * drop, crit.noise * sigma)
    above = [k for k in range(crit.start, n + 1) if e[k - 1] > thr]
    s = max(above) + 1 if above else crit.start
    return s if s <= n - crit.window else None


def gait_steps(trials: Any) -> Any:
    """The study's gait-step rows with ``step_no`` (1-based) and ``unit`` (the session), or
    None when the study has none (no ``strategy`` / ``mismatch_rad`` columns)."""
    import pandas as pd

    if trials is None or trials.empty or not {"strategy", "step", "mismatch_rad"} <= set(trials):
        return None
    df = trials[trials["strategy"].isin(STRATEGIES)].copy()
    if df.empty:
        return None
    df["step_no"] = pd.to_numeric(df["step"], errors="coerce").astype(int) + 1
    df["unit"] = df["task_id"] if "task_id" in df else df.index.astype(str)
    for m in MEASURES:
        df[m] = pd.to_numeric(df[m], errors="coerce") if m in df else np.nan
    return df


def paper_subject(name: str, names: list[str]) -> str | None:
    """The paper's subject (4#, 5#, 6#) a study subject stands for: by its trailing number
    when that is 4-6 (leg04 -> 4#), else by position when the study has three subjects."""
    m = re.search(r"(\d+)$", str(name))
    if m and 4 <= int(m.group(1)) <= 6:
        return f"{int(m.group(1))}#"
    ordered = sorted(names)
    return PAPER_SUBJECTS[ordered.index(name)] if len(ordered) == 3 else None


def per_step(df: Any, measure: str) -> Any:
    """Per (strategy, subject, step_no): mean, min, max and n over the units (sessions)."""
    g = df.groupby(["strategy", "subject", "step_no"])[measure]
    return g.agg(["mean", "min", "max", "count"]).reset_index()


def _curves(df: Any, measure: str) -> dict[tuple[str, str, str], np.ndarray]:
    """Per (strategy, subject, unit): the measure over steps 1..n (NaN where missing)."""
    out = {}
    for key, sub in df.groupby(["strategy", "subject", "unit"]):
        s = sub.set_index("step_no")[measure].sort_index()
        out[key] = s.reindex(range(1, int(s.index.max()) + 1)).to_numpy(float)
    return out


def _fmt_range(r: tuple[int, int] | None) -> str:
    return "none" if r is None else f"{r[0]}-{r[1]}"


def _fmt_steps(v: list[int | None]) -> str:
    ok = [x for x in v if x is not None]
    if not ok:
        return "none"
    txt = f"{np.median(ok):g}"
    rng = f" [{min(ok)}-{max(ok)}]" if len(v) > 1 else ""
    none = f", none in {len(v) - len(ok)} of {len(v)}" if len(ok) < len(v) else ""
    return txt + rng + none


def steady_table(df: Any, crit: SteadyCriterion = SteadyCriterion()) -> list[dict[str, Any]]:
    """Per strategy and subject: the steady step of the mean curve over the repeats, and of
    each repeat's own curve (median [min-max]), for the mismatch and the HRI force."""
    rows = []
    for strategy in [s for s in STRATEGIES if s in set(df["strategy"])]:
        for subject in sorted(set(df.loc[df["strategy"] == strategy, "subject"])):
            sub = df[(df["strategy"] == strategy) & (df["subject"] == subject)]
            row: dict[str, Any] = {"strategy": strategy, "subject": subject}
            for m in present(df):
                curves = [c for (_, _, _), c in _curves(sub, m).items()]
                n = min(len(c) for c in curves)
                mean = np.nanmean(np.array([c[:n] for c in curves]), axis=0)
                row[f"{m}_mean_curve"] = steady_step(mean, crit)
                row[f"{m}_repeats"] = [steady_step(c, crit) for c in curves]
            rows.append(row)
    return rows


def in_paper_range(strategy: str, steps: list[int | None]) -> tuple[int, int]:
    """(how many of ``steps`` agree with the paper, how many): in PAPER_STEADY's range, or
    None (no convergence) for P-I."""
    r = PAPER_STEADY[strategy]
    ok = [x is None if r is None else x is not None and r[0] <= x <= r[1] for x in steps]
    return sum(ok), len(ok)


def steady_tests(df: Any, steady: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per measure, pair of strategies and subject: the Mann-Whitney U test (two-sided) of
    the repeats' steady steps (None ranked after the walk's last step; module docstring)."""
    from scipy import stats

    by = {(r["strategy"], r["subject"]): r for r in steady}
    n_max = int(df["step_no"].max())
    out = []
    for m in present(df):
        for a, b in itertools.combinations([s for s in STRATEGIES if s in set(df["strategy"])], 2):
            row: dict[str, Any] = {"measure": m, "comparison": f"{b} vs {a}", "per_subject": {}}
            for subject in sorted(set(df["subject"])):
                ra, rb = by.get((a, subject)), by.get((b, subject))
                if ra is None or rb is None:
                    row["per_subject"][subject] = None
                    continue
                xa, xb = (
                    np.array([n_max + 1 if x is None else x for x in r[f"{m}_repeats"]], float)
                    for r in (ra, rb)
                )
                res: dict[str, Any] = {
                    "median_a": float(np.median(xa)),
                    "median_b": float(np.median(xb)),
                    "n": [len(xa), len(xb)],
                    "p": None,
                }
                if (
                    len(xa) >= 2
                    and len(xb) >= 2
                    and len(set(xa) | set(xb)) > 1  # all tied: nothing to rank
                ):
                    res["p"] = float(stats.mannwhitneyu(xb, xa, alternative="two-sided").pvalue)
                row["per_subject"][subject] = res
            out.append(row)
    return out


def _window_means(df: Any, window: str) -> Any:
    """Per (strategy, subject, unit): the mean HRI force over the window's steps."""
    lo, hi = WINDOWS[window]
    sel = df[(df["step_no"] >= lo) & (df["step_no"] <= hi)]
    return sel.groupby(["strategy", "subject", "unit"])["hri_Nm"].mean().reset_index()


def table1(df: Any) -> list[dict[str, Any]]:
    """Per window and subject: our mean HRI force per strategy (mean over the repeats of
    the window means) beside the paper's."""
    names = sorted(set(df["subject"]))
    rows = []
    for window in WINDOWS:
        wm = _window_means(df, window)
        for subject in names:
            ps = paper_subject(subject, names)
            row: dict[str, Any] = {"window": window, "subject": subject, "paper_subject": ps}
            for s in STRATEGIES:
                v = wm[(wm["strategy"] == s) & (wm["subject"] == subject)]["hri_Nm"]
                row[s] = float(v.mean()) if len(v) else None
                row[f"paper {s}"] = PAPER_TABLE1[window][ps][s] if ps else None
            rows.append(row)
    return rows


def _subject_test(a: np.ndarray, b: np.ndarray, what: str) -> dict[str, Any]:
    r = between_subjects(a, b)
    r["test"] = f"Welch's t-test over {what} (two-sided)"
    return r


def table1_tests(df: Any) -> list[dict[str, Any]]:
    """The comparisons behind Table 1 (see the module docstring): for each window and each
    pair of strategies, and for each strategy between the windows, the paired t-test across
    subjects on ours and on the paper's values, and the per-subject Welch test."""
    names = sorted(set(df["subject"]))
    papers = [paper_subject(s, names) for s in names]
    wms = {w: _window_means(df, w) for w in WINDOWS}

    def subject_means(window: str, strategy: str) -> np.ndarray:
        wm = wms[window]
        return np.array(
            [
                wm[(wm["strategy"] == strategy) & (wm["subject"] == s)]["hri_Nm"].mean()
                for s in names
            ]
        )

    def paper(window: str, strategy: str) -> np.ndarray | None:
        if None in papers:
            return None
        return np.array([PAPER_TABLE1[window][p][strategy] for p in papers if p is not None])

    def units(window: str, strategy: str, subject: str) -> tuple[np.ndarray, str]:
        wm = wms[window]
        v = wm[(wm["strategy"] == strategy) & (wm["subject"] == subject)]["hri_Nm"]
        if len(v) >= 2:
            return v.to_numpy(float), f"{len(v)} seeded repeats"
        lo, hi = WINDOWS[window]
        sel = df[
            (df["strategy"] == strategy)
            & (df["subject"] == subject)
            & (df["step_no"] >= lo)
            & (df["step_no"] <= hi)
        ]["hri_Nm"]
        return sel.to_numpy(float), "the window's steps of one walk (serially dependent)"

    present = [s for s in STRATEGIES if s in set(df["strategy"])]
    comparisons = [(w, a, w, b) for w in WINDOWS for a, b in itertools.combinations(present, 2)]
    comparisons += [("4-6", s, "9-11", s) for s in present]
    out = []
    for wa, a, wb, b in comparisons:
        xa, xb = subject_means(wa, a), subject_means(wb, b)
        both = np.isfinite(xa) & np.isfinite(xb)  # a subject without both arms is left out
        ours = paired_subjects(xa[both], xb[both])
        pa, pb = paper(wa, a), paper(wb, b)
        theirs = paired_subjects(pa, pb) if pa is not None and pb is not None else None
        per = {}
        for s in names:
            xa, what = units(wa, a, s)
            xb, _ = units(wb, b, s)
            per[s] = _subject_test(xa, xb, what)
        label = f"{b} − {a}, steps {wa}" if wa == wb else f"{a}: steps {wb} − {wa}"
        out.append({"comparison": label, "ours": ours, "paper": theirs, "per_subject": per})
    return out


def _f(x: Any, d: int = 3) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "–"
    return f"{x:.{d}g}" if isinstance(x, float) else str(x)


def _p(r: dict[str, Any] | None) -> str:
    """'difference (p = .., n = ..)' of a test result; n per group for a Welch test."""
    if r is None:
        return "–"
    if r.get("p") is None:
        return f"{_f(r.get('diff_mean'))} (not testable)"
    n = "+".join(map(str, r["n_groups"])) if "n_groups" in r else r["n_subjects"]
    return f"{_f(r['diff_mean'])} (p = {r['p']:.2g}, n = {n})"


def _steady_cell(r: dict[str, Any] | None) -> str:
    if r is None:
        return "–"
    p = "not testable" if r["p"] is None else f"p = {r['p']:.2g}"
    return f"{r['median_a']:g} → {r['median_b']:g} ({p}, n = {r['n'][0]}+{r['n'][1]})"


def _figure(df: Any) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    subjects = sorted(set(df["subject"]))
    measures = present(df)
    fig, axes = plt.subplots(
        len(measures),
        len(subjects),
        figsize=(3.6 * len(subjects), 2.8 * len(measures)),
        sharex=True,
        squeeze=False,
    )
    colours = dict(zip(STRATEGIES, ("tab:grey", "tab:blue", "tab:red"), strict=True))
    for r, m in enumerate(measures):
        ps = per_step(df, m)
        for c, subject in enumerate(subjects):
            ax = axes[r][c]
            for lo, hi in WINDOWS.values():
                ax.axvspan(lo - 0.5, hi + 0.5, color="0.92", lw=0)
            for s in STRATEGIES:
                d = ps[(ps["strategy"] == s) & (ps["subject"] == subject)]
                if d.empty:
                    continue
                ax.plot(d["step_no"], d["mean"], "o-", ms=3, color=colours[s], label=s)
                ax.fill_between(d["step_no"], d["min"], d["max"], color=colours[s], alpha=0.2)
            ax.set_title(f"{subject}" if r == 0 else "", fontsize=9)
            if c == 0:
                ax.set_ylabel(measures[m])
            if r == len(measures) - 1:
                ax.set_xlabel("gait step")
    axes[0][0].legend(fontsize=7)
    fig.suptitle("per step: mean over seeded repeats (band: min-max); grey: steps 4-6, 9-11")
    fig.tight_layout()
    return fig


def _per_step_table(df: Any, n_cols: int = 12) -> dict[str, Any]:
    steps = list(range(1, n_cols + 1))
    rows = []
    for m, label in present(df).items():
        ps = per_step(df, m)
        for s in STRATEGIES:
            for subject in sorted(set(df["subject"])):
                d = ps[(ps["strategy"] == s) & (ps["subject"] == subject)].set_index("step_no")
                if d.empty:
                    continue
                last = d["mean"].sort_index().iloc[-5:].mean()
                rows.append(
                    [label, s, subject]
                    + [_f(float(d["mean"].get(k, np.nan))) for k in steps]
                    + [_f(float(last))]
                )
    return {
        "header": ["measure", "strategy", "subject", *map(str, steps), "last 5"],
        "rows": rows,
    }


def _impedance_section() -> dict[str, Any]:
    from .impedance_check import (
        Q0,
        STEP,
        analytic_overshoot,
        analytic_settling_time,
        step_response_rows,
    )

    rows = step_response_rows()
    ov, ts = analytic_overshoot(), analytic_settling_time()
    return {
        "title": "Seed 002: impedance step response (M = 1, B = 5, K = 10) vs analytic",
        "text": (
            "Eq. 21 through eq. 22's swing-leg compensation on a pymunk thigh + shank hanging "
            f"from a fixed hip, from rest at q0 = {Q0} rad to q0 + {STEP} rad (hip, knee). "
            "Analytic: M ë + B ė + K e = 0 per joint, ζ = 0.79, overshoot "
            f"{100 * ov:.2f} %, 2 % settling {ts:.2f} s. Deviations are the largest "
            "|q − q0 − x(t)| as a fraction of the step, x the analytic continuous solution or "
            "the exact sampled one of a 100 Hz zero-order hold (tests/test_gait_impedance.py "
            "asserts these bounds)."
        ),
        "table": {
            "header": [
                "case",
                "joint",
                "overshoot (%)",
                "settling 2 % (s)",
                "max dev. from analytic (% of step)",
                "max dev. from sampled (% of step)",
            ],
            "rows": [
                [
                    r["case"],
                    r["joint"],
                    f"{100 * r['overshoot']:.2f}",
                    f"{r['settling_s']:.2f}",
                    f"{100 * r['dev_analytic']:.2f}",
                    f"{100 * r['dev_sampled']:.2f}",
                ]
                for r in rows
            ]
            + [["analytic", "both", f"{100 * ov:.2f}", f"{ts:.2f}", "0", "–"]],
        },
        "figures": [],
    }


def _stance_section() -> dict[str, Any]:
    from .stance_check import BACKPACK_COM, EXO, LOAD, WEARER, Q, stance_rows

    rows = stance_rows()
    carried = ", ".join(f"{r['model']} {r['carried_kg']:.1f} kg" for r in rows)
    return {
        "title": "Seed 002: eq. 22's stance model vs a hand computation and pymunk",
        "text": (
            "The three-rod stance model above a pinned ankle, in its two forms: the "
            f"exoskeleton's own (the default: exo shank {EXO[1]:g} kg, exo thigh {EXO[0]:g} kg "
            f"and the {EXO[2]:g} kg backpack frame, its COM {BACKPACK_COM:g} m above the hip, "
            "upright) and the wearer-carrying option (shank, thigh and upper body of a "
            f"{WEARER[0]:g} kg, {WEARER[1]:g} m wearer plus the exo's links), at q = {Q} rad "
            f"(hip, knee) with {LOAD:g} N on the shoe (carried above the hip: {carried}): the "
            "model's static torques beside the hand computation "
            "τ_knee = −g sin q_hip (m_U L_t + m_t (L_t − c_t)), τ_hip = 0, and a pymunk leg "
            "of the same rods held by them (drift after 1 s) or not (after 0.3 s). "
            "tests/test_gait_stance.py asserts these and the Lagrange equation in motion."
        ),
        "table": {
            "header": [
                "model",
                "joint",
                "model (N m)",
                "hand (N m)",
                "held drift (rad)",
                "unheld (rad)",
            ],
            "rows": [
                [
                    r["model"],
                    j,
                    f"{r['model_Nm'][k]:.3f}",
                    f"{r['hand_Nm'][k]:.3f}",
                    f"{r['held_drift_rad'][k]:.1e}",
                    f"{r['unheld_drift_rad'][k]:.3f}",
                ]
                for r in rows
                for k, j in enumerate(("hip", "knee"))
            ],
        },
        "figures": [],
    }


def sections(sessions: Any, trials: Any, meta: dict, impedance: bool = True) -> list[dict]:
    """The report sections of a study with gait steps (else [])."""
    df = gait_steps(trials)
    if df is None:
        return []
    crit = SteadyCriterion()
    n_units = df.groupby(["strategy", "subject"])["unit"].nunique()
    out: list[dict[str, Any]] = [
        {
            "title": "Seed 002: mismatch error and HRI force per gait step",
            "text": (
                f"{df['unit'].nunique()} sessions, {len(df)} gait steps; "
                f"{int(n_units.min())}-{int(n_units.max())} seeded repeat(s) per strategy "
                "and subject. Mismatch: eq. 15's RMS over hip and knee of the step's reference "
                "against the measured angles (rad); HRI: mean |τ| of the learner's hri_hip / "
                "hri_knee inputs over the step and both joints (N m; whatever the manifest "
                "wires there: leg_sim.yaml wires the cuff torque sensors); commanded q_d − q: "
                "RMS over the step of the reference the exoskeleton was given against the "
                "measured angles. Values: mean over the repeats; 'last 5': the mean of the "
                "last five steps."
            ),
            "table": _per_step_table(df),
            "figures": [
                {
                    "name": "seed002_per_step",
                    "figure": _figure(df),
                    "caption": "mismatch error and HRI force per gait step (cf. Figs. 10-11)",
                }
            ],
        }
    ]
    steady = steady_table(df, crit)
    shorts = {m: MEASURES[m].split(" (")[0] for m in present(df)}
    out.append(
        {
            "title": "Seed 002: steps to steady state",
            "text": "Criterion: " + crit.text() + ". 'Mean curve': on the mean over the "
            "repeats; 'repeats': each repeat's own curve, median [min-max]. The paper: PIP-I "
            "3-6 steps, PP-I 7-10, P-I no convergence (judged by eye on the mismatch).",
            "table": {
                "header": ["strategy", "subject"]
                + [f"{short}: {what}" for short in shorts.values() for what in WHATS]
                + ["paper"]
                + [f"{short}: repeats in the paper's" for short in shorts.values()],
                "rows": [
                    [r["strategy"], r["subject"]]
                    + [
                        cell
                        for m in shorts
                        for cell in (
                            "none" if r[f"{m}_mean_curve"] is None else str(r[f"{m}_mean_curve"]),
                            _fmt_steps(r[f"{m}_repeats"]),
                        )
                    ]
                    + [_fmt_range(PAPER_STEADY[r["strategy"]])]
                    + [
                        "{} of {}".format(*in_paper_range(r["strategy"], r[f"{m}_repeats"]))
                        for m in shorts
                    ]
                    for r in steady
                ],
            },
            "figures": [],
        }
    )
    subjects = sorted(set(df["subject"]))
    out.append(
        {
            "title": "Seed 002: steps to steady state, the tests behind each comparison",
            "text": "Per subject: the median steady step of each strategy's repeats (a walk "
            f"without convergence counts as step {int(df['step_no'].max()) + 1}, after the "
            "walk) and a two-sided Mann-Whitney U test over the repeats (each a session). The "
            "paper's claim: PIP-I steadies before PP-I, and P-I never.",
            "table": {
                "header": ["measure", "comparison"] + [f"{s}: medians (p)" for s in subjects],
                "rows": [
                    [shorts[t["measure"]], t["comparison"]]
                    + [_steady_cell(t["per_subject"][s]) for s in subjects]
                    for t in steady_tests(df, steady)
                ],
            },
            "figures": [],
        }
    )
    if df["hri_Nm"].notna().any():
        t1 = table1(df)
        out.append(
            {
                "title": "Seed 002 Table 1: mean HRI force (N m), steps 4-6 and 9-11",
                "text": "Ours (mean over the repeats of each session's window mean) beside the "
                "paper's Table 1 (its subjects 4#-6#).",
                "table": {
                    "header": ["steps", "subject", "paper subject"]
                    + [f"{s} {who}" for s in STRATEGIES for who in ("ours", "paper")],
                    "rows": [
                        [r["window"], r["subject"], r["paper_subject"] or "–"]
                        + [_f(r[f"{who}{s}"]) for s in STRATEGIES for who in ("", "paper ")]
                        for r in t1
                    ],
                },
                "figures": [],
            }
        )
        tests = table1_tests(df)
        subjects = sorted(set(df["subject"]))
        out.append(
            {
                "title": "Seed 002 Table 1: the tests behind each comparison",
                "text": (
                    "Difference of the mean HRI force (N m). Across subjects: paired t-test "
                    "on the per-subject means (the subject is the unit; n = 3 as in the paper's "
                    "Table 1 when every subject has both arms, a subject without one left "
                    "out), the same test on the paper's values beside ours. Per subject: "
                    "Welch's t-test over the seeded repeats (or the window's steps when there "
                    "is one repeat). Negative: the second strategy / later window has less "
                    "HRI force."
                ),
                "table": {
                    "header": ["comparison", "ours: across subjects", "paper: across subjects"]
                    + [f"{s} (per subject)" for s in subjects],
                    "rows": [
                        [t["comparison"], _p(t["ours"]), _p(t["paper"])]
                        + [_p(t["per_subject"][s]) for s in subjects]
                        for t in tests
                    ],
                },
                "figures": [],
            }
        )
    if impedance:
        out.append(_impedance_section())
        out.append(_stance_section())
    return out
