"""Simulated-wearer subjects: anthropometry, strength, delays, noise, adaptation (S1..S5).

A ``Subject`` is a plain parameter set; ``exokit_sim.wearer`` turns it into a limb and a
neuromuscular controller. Sources (docs/models.md, tags kept):

* segment masses / lengths / COM / radii of gyration: Winter, Table 4.1 (docs/models.md D1) [V],
  the table of ``exokit_models.anthropometry``;
* strength per kg body mass: elbow 66.6/42.8 N m flexion/extension at 75 kg, the peaks of
  OpenSim Arm26's Holzbaur et al. (2005) muscles (docs/models.md D4: men 60-80 N m isometric
  flexion [R]); knee 204.7/93.2 N m, gait10dof18musc's peaks (PMID 38288034 measures
  199.8/89.8 N m in men) [V]; shoulder abduction/adduction/flexion/extension, the peaks of
  the shoulder model's tables (MoBL-ARMS 4.1 muscles, exokit_sim.musculoskeletal_shoulder);
* delays: short/long-latency reflex 25/60 ms, visual 120 ms, new-target RT 220 ms (B3);
  electromechanical delay 20 ms on top of activation (B2); tau_act/deact 15/50 ms (B1);
* co-activation: reciprocal, with the antagonist at ``coactivation_ratio`` (default 0.2) of
  the agonist's activation in a steady contraction: antagonist co-activation of ~10-30 % is
  the usual range in submaximal elbow and knee contractions (Kellis 1998, Sports Med
  25:37, knee; the arm recordings behind issue 12 give a co-activation index of 0.42, a ratio
  of ~0.27) [R]; no tonic co-contraction floor (a supported, relaxed limb rests at the
  muscles' 1 % minimum activation), more in older adults (S4: floor 0.02, ratio 0.3;
  Hortobagyi & DeVita 2000) [R]; extra co-contraction from error and surprise decays with
  practice (Franklin et al. 2008, docs/models.md B4/B6);
* trial-by-trial adaptation: two-state model of Smith, Ghazizadeh & Shadmehr (PLoS Biol
  4:e179, 2006), the parameter set of their simulations A_f 0.92, B_f 0.03, A_s 0.996,
  B_s 0.004 [R: as quoted in the issue and the follow-up literature; docs/models.md B6 quotes a
  different fit, 0.59/0.21/0.992/0.02]; per-subject spread of the learning rates ~25 %
  [assumption];
* sEMG: RMS at MVC 0.5 mV, gamma 1-1.3, Shwedyk 60/120 Hz scaled by ``emg_spectral_scale``
  (C1/C3).

The five named subjects span plausible variation (sex, size, strength, delays, noise,
learning rate); ``random_subject`` draws a new plausible one from a Generator.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Literal

import numpy as np

from exokit_models.anthropometry import WINTER, WinterSegment, winter_segment
from exokit_sim.musculoskeletal_shoulder import (
    SHOULDER_ABDUCTION,
    SHOULDER_ADDUCTION,
    SHOULDER_EXTENSION,
    SHOULDER_FLEXION,
)

__all__ = [
    "SUBJECTS",
    "WINTER",
    "Subject",
    "WinterSegment",
    "get_subject",
    "max_torques",
    "random_subject",
    "segment",
]


#: Max isometric joint torque per kg body mass (N m/kg), male reference values.
_STRENGTH_MALE = {
    # Peak max isometric elbow torques of OpenSim's Arm26 (Holzbaur et al. 2005 muscles),
    # taken as the 75 kg male reference (exokit_sim.musculoskeletal): 66.6 / 42.8 N m
    "elbow_flexion": 66.64 / 75.0,
    "elbow_extension": 42.83 / 75.0,
    # Peak active knee torques of OpenSim's gait10dof18musc, seated (musculoskeletal.py);
    # men measure 199.8 / 89.8 N m (PMID 38288034) [V]
    "knee_extension": 204.7 / 75.0,
    "knee_flexion": 93.15 / 75.0,
    # Peak active shoulder torques of the shoulder model (MoBL-ARMS 4.1 muscle parameters,
    # exokit_sim.musculoskeletal_shoulder; abduction / adduction at flexion 0, flexion /
    # extension at abduction 0), the 75 kg male reference
    "shoulder_abduction": max(SHOULDER_ABDUCTION) / 75.0,
    "shoulder_adduction": max(SHOULDER_ADDUCTION) / 75.0,
    "shoulder_flexion": max(SHOULDER_FLEXION) / 75.0,
    "shoulder_extension": max(SHOULDER_EXTENSION) / 75.0,
}
#: Female / male strength per kg (elbow: 40.5 N m young women ~60 kg [V]; knee PMID 38288034).
_FEMALE_FACTOR = {
    "elbow_flexion": 0.72,
    "elbow_extension": 0.72,
    "knee_extension": 0.86,
    "knee_flexion": 0.90,
    "shoulder_abduction": 0.65,
    "shoulder_adduction": 0.65,
    "shoulder_flexion": 0.65,
    "shoulder_extension": 0.65,
}


@dataclass(frozen=True)
class Subject:
    """One simulated person. SI units (kg, m, s, rad, N m, V); activations are 0..1."""

    name: str
    sex: Literal["male", "female"] = "male"
    body_mass: float = 75.0
    height: float = 1.75
    age: float = 30.0
    strength_scale: float = 1.0  # x population strength per kg for the sex
    # muscle
    tau_act: float = 0.015
    tau_deact: float = 0.050
    emd: float = 0.020
    # delays (s)
    delay_short: float = 0.025
    delay_long: float = 0.060
    delay_visual: float = 0.120
    reaction_time: float = 0.220
    # feedback (bandwidths in rad/s, scaled by the believed joint inertia)
    feedback_bandwidth: float = 5.0
    feedback_damping: float = 0.8
    short_latency_gain: float = 2.0  # 1/s x inertia -> N m s/rad
    visual_bandwidth: float = 2.5
    # stretch-reflex gains scale with the pair's summed activation up to this level, full
    # above (automatic gain scaling, Matthews 1986, Pruszynski et al. 2009; level: assumption)
    reflex_gain_activation: float = 0.05
    # online (within-movement) adaptation of the descending command (load estimate)
    fast_time: float = 0.6  # s, integration time of the corrective torque
    fast_leak: float = 4.0  # s, effort-driven decay
    # posture tolerance between trials (rad): at rest or supported, a person leaves drift of
    # the limb within this band uncorrected (minimum intervention: Todorov & Jordan 2002, Nat
    # Neurosci 5:1226, task-irrelevant deviations are not corrected; the band: assumption)
    rest_tolerance: float = 0.05
    # antagonist co-activation per unit of agonist activation in a steady contraction
    # (reciprocal activation with a load-proportional antagonist share: 0.1-0.3, see wearer.py)
    coactivation_ratio: float = 0.2
    # internal model at the first trial (1 = exact)
    im_gravity: float = 0.80
    im_inertia: float = 0.70
    # trial-by-trial adaptation: two-state model (Smith, Ghazizadeh & Shadmehr 2006, PLoS Biol
    # 4:e179): fast state retention A_f / learning rate B_f, slow state A_s / B_s, the values
    # fitted to their force-field data (A_f 0.59, B_f 0.21, A_s 0.992, B_s 0.02; docs/models.md B6)
    adapt_fast_retention: float = 0.59
    adapt_fast_rate: float = 0.21
    adapt_slow_retention: float = 0.992
    adapt_slow_rate: float = 0.02
    learning_lead: float = 0.10  # s
    learning_smooth: float = 0.03  # s (Gaussian sigma over trial time)
    anticipation_min: float = 0.0  # s lag behind a learned reference
    sync_time: float = 1.0  # s, within-trial catch-up of a rhythmic reference
    anticipation_decay: float = 0.5  # per trial
    anticipation_jitter: float = 0.015  # s SD per trial
    # co-contraction (activation units, both muscles of a joint); none at rest
    cc_floor: float = 0.0
    cc_novice: float = 0.05
    cc_max: float = 0.5
    cc_retention: float = 0.80  # per trial, of the learned extra
    cc_error_gain: float = 0.25  # per rad of trial RMS error beyond the dead-band
    cc_error_deadband: float = 0.04  # rad
    cc_surprise_gain: float = 0.5  # per unit (N m / max torque) of haptic surprise
    cc_within_error_gain: float = 0.3  # per rad of filtered visual error
    cc_within_surprise_gain: float = 0.8  # per unit of filtered haptic surprise
    expectation_rate: float = 0.5  # learning rate of the expected interaction torque
    haptic_habituation: float = 0.5  # s, a steady unexpected push stops surprising
    # noise
    motor_noise_cv: float = 0.08  # signal-dependent (Harris & Wolpert / Todorov 2005)
    motor_noise_floor: float = 0.004
    motor_noise_bandwidth: float = 10.0  # Hz
    proprio_noise_q: float = 0.005  # rad
    proprio_noise_qd: float = 0.03  # rad/s
    haptic_noise: float = 0.2  # N m
    # sEMG
    emg_rms_mvc: float = 0.5e-3  # V
    emg_gamma: float = 1.1
    emg_spectral_scale: float = 1.0
    emg_noise_floor: float = 4e-6  # V RMS electrode/amplifier noise (exokit_sim.semg)
    emg_mains_amp: float = 0.0  # V at 50 Hz; off unless a manifest asks (sim.params.emg_mains)

    def __post_init__(self) -> None:
        def bad(f: str, expected: str) -> ValueError:
            return ValueError(
                f"Subject {self.name!r}.{f}: expected {expected}, found {getattr(self, f)!r}"
            )

        if self.sex not in ("male", "female"):
            raise bad("sex", "'male' or 'female'")
        positive = (
            "body_mass",
            "height",
            "strength_scale",
            "tau_act",
            "tau_deact",
            "feedback_bandwidth",
            "reflex_gain_activation",
            "fast_time",
            "fast_leak",
            "haptic_habituation",
            "sync_time",
            "emg_spectral_scale",
        )
        for f in positive:
            if not getattr(self, f) > 0:
                raise bad(f, "> 0")
        unit = (
            "adapt_fast_retention",
            "adapt_fast_rate",
            "adapt_slow_retention",
            "adapt_slow_rate",
            "coactivation_ratio",
            "cc_retention",
            "anticipation_decay",
            "expectation_rate",
        )
        for f in unit:
            if not 0.0 <= getattr(self, f) <= 1.0:
                raise bad(f, "a value in [0, 1]")
        for f in ("delay_short", "delay_long", "delay_visual", "reaction_time", "emd"):
            if not 0.0 <= getattr(self, f) <= 0.5:
                raise bad(f, "0..0.5 s")
        if not (
            self.adapt_slow_retention > self.adapt_fast_retention
            and self.adapt_fast_rate > self.adapt_slow_rate
        ):
            raise bad(
                "adapt_slow_retention",
                "A_s > A_f and B_f > B_s (a slow and a fast "
                f"process; A_f={self.adapt_fast_retention}, B_f={self.adapt_fast_rate}, "
                f"B_s={self.adapt_slow_rate})",
            )
        if not 0.0 <= self.rest_tolerance <= 0.5:
            raise bad("rest_tolerance", "0..0.5 rad")
        if not 0.0 <= self.cc_floor < self.cc_max <= 1.0:
            raise bad("cc_floor", f"0 <= cc_floor < cc_max ({self.cc_max}) <= 1")

    def with_(self, **changes: object) -> Subject:
        """Copy with some parameters changed."""
        return replace(self, **changes)

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def segment(subject: Subject, name: str) -> dict[str, float]:
    """Winter segment of ``subject`` (``exokit_models.anthropometry``): mass (kg), length (m),
    com (m from proximal joint), i_com and i_prox (kg m^2)."""
    return asdict(winter_segment(name, subject.body_mass, subject.height))


def max_torques(subject: Subject) -> dict[str, float]:
    """Max isometric joint torques (N m) of ``subject`` by action (elbow_flexion, ...)."""
    out = {}
    for k, v in _STRENGTH_MALE.items():
        f = _FEMALE_FACTOR[k] if subject.sex == "female" else 1.0
        out[k] = v * f * subject.body_mass * subject.strength_scale
    return out


#: Five named subjects spanning plausible variation.
SUBJECTS: dict[str, Subject] = {
    # The docs/models.md reference adult: 75 kg, 1.75 m male, average everything.
    "S1": Subject(name="S1"),
    # Smaller, weaker woman; more co-contraction, slower learner, more subcutaneous fat
    # (lower sEMG amplitude), slightly lower spectrum.
    "S2": Subject(
        name="S2",
        sex="female",
        body_mass=60.0,
        height=1.64,
        age=26,
        strength_scale=0.95,
        coactivation_ratio=0.25,
        cc_novice=0.08,
        adapt_fast_rate=0.175,
        adapt_slow_rate=0.0175,
        im_gravity=0.75,
        motor_noise_cv=0.10,
        emg_rms_mvc=0.35e-3,
        emg_spectral_scale=0.92,
        emg_gamma=1.2,
    ),
    # Tall, strong man; quick, low co-contraction, fast adaptation and more slacking.
    "S3": Subject(
        name="S3",
        body_mass=90.0,
        height=1.86,
        age=34,
        strength_scale=1.15,
        delay_long=0.055,
        delay_visual=0.110,
        reaction_time=0.200,
        coactivation_ratio=0.15,
        cc_novice=0.05,
        adapt_fast_rate=0.28,
        adapt_slow_rate=0.025,
        im_gravity=0.85,
        im_inertia=0.8,
        motor_noise_cv=0.07,
        emg_rms_mvc=0.6e-3,
        emg_spectral_scale=1.05,
    ),
    # Older man: slower delays, noisier, stiffer (more co-contraction), slower learner.
    "S4": Subject(
        name="S4",
        body_mass=78.0,
        height=1.72,
        age=62,
        strength_scale=0.8,
        tau_act=0.018,
        tau_deact=0.060,
        emd=0.025,
        delay_long=0.070,
        delay_visual=0.140,
        reaction_time=0.280,
        feedback_bandwidth=4.5,
        cc_floor=0.02,
        coactivation_ratio=0.3,
        cc_novice=0.07,
        cc_retention=0.85,
        adapt_fast_rate=0.14,
        adapt_slow_rate=0.015,
        im_gravity=0.70,
        im_inertia=0.6,
        motor_noise_cv=0.12,
        proprio_noise_q=0.008,
        emg_rms_mvc=0.4e-3,
        emg_spectral_scale=0.85,
        emg_gamma=1.25,
    ),
    # Athletic woman: precise, low noise, good internal model.
    "S5": Subject(
        name="S5",
        sex="female",
        body_mass=66.0,
        height=1.72,
        age=29,
        strength_scale=1.1,
        delay_long=0.058,
        reaction_time=0.210,
        coactivation_ratio=0.15,
        cc_novice=0.04,
        adapt_fast_rate=0.245,
        im_gravity=0.9,
        im_inertia=0.8,
        motor_noise_cv=0.06,
        proprio_noise_q=0.004,
        emg_rms_mvc=0.45e-3,
        emg_spectral_scale=0.97,
    ),
}


def get_subject(name: str) -> Subject:
    """Named subject S1..S5."""
    try:
        return SUBJECTS[name]
    except KeyError:
        raise ValueError(f"subject: expected one of {sorted(SUBJECTS)}, found {name!r}") from None


def random_subject(rng: np.random.Generator, name: str = "random") -> Subject:
    """A plausible random subject (all draws from ``rng``; truncated normals / uniforms)."""

    def tn(mu: float, sd: float, lo: float, hi: float) -> float:
        return float(np.clip(rng.normal(mu, sd), lo, hi))

    female = bool(rng.random() < 0.5)
    if female:
        mass, height = tn(64.0, 9.0, 45.0, 95.0), tn(1.64, 0.065, 1.50, 1.80)
    else:
        mass, height = tn(78.0, 11.0, 55.0, 115.0), tn(1.77, 0.07, 1.60, 1.95)
    d_long = tn(0.060, 0.006, 0.045, 0.080)
    return Subject(
        name=name,
        sex="female" if female else "male",
        body_mass=mass,
        height=height,
        age=tn(35.0, 12.0, 18.0, 75.0),
        strength_scale=tn(1.0, 0.15, 0.65, 1.4),
        tau_act=tn(0.015, 0.002, 0.010, 0.022),
        tau_deact=tn(0.050, 0.006, 0.035, 0.070),
        emd=tn(0.020, 0.004, 0.010, 0.035),
        delay_short=tn(0.025, 0.003, 0.018, 0.035),
        delay_long=d_long,
        delay_visual=tn(0.120, 0.012, 0.095, 0.160),
        reaction_time=tn(0.220, 0.025, 0.170, 0.300),
        feedback_bandwidth=tn(5.0, 0.5, 4.0, 6.0),
        coactivation_ratio=tn(0.2, 0.05, 0.1, 0.35),
        im_gravity=tn(0.8, 0.07, 0.6, 0.95),
        im_inertia=tn(0.7, 0.08, 0.5, 0.9),
        adapt_fast_rate=tn(0.21, 0.05, 0.105, 0.315),
        adapt_slow_rate=tn(0.02, 0.005, 0.01, 0.03),
        cc_novice=tn(0.06, 0.02, 0.02, 0.10),
        motor_noise_cv=tn(0.08, 0.02, 0.04, 0.14),
        proprio_noise_q=tn(0.005, 0.0015, 0.002, 0.01),
        emg_rms_mvc=tn(0.5e-3, 0.12e-3, 0.25e-3, 0.9e-3),
        emg_gamma=tn(1.1, 0.08, 1.0, 1.3),
        emg_spectral_scale=tn(0.95, 0.07, 0.8, 1.1),
    )
