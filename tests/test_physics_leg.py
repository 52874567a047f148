"""Physics of the seed 002 leg rig and its walker (``exokit_sim.rig_leg``, ``exokit_sim.walker``).

Checked against mechanics, not against the code's own numbers: a hanging leg swings with
its analytic compound-pendulum period and keeps its energy without damping; walking, the
legs carry the body's weight to the belt and the gait period is the subject's cadence; a
transparent exoskeleton exchanges (almost) no torque with the walker and an exoskeleton
that imposes a mismatched trajectory pushes the limb the way of the mismatch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from exokit_models.anthropometry import winter_segment
from exokit_models.passive_joint import JointPassive
from exokit_plugins.gait.phase_detection import HeelStrikeDetector
from exokit_sim.motor import MotorParams
from exokit_sim.rig_leg import LegRig, LegRigParams
from exokit_sim.subjects import Subject
from exokit_sim.walker import GaitStyle, Walker

G = 9.81
FREE = JointPassive(0.0, 0.0)  # no tissue spring, damper or stops
#: an exoskeleton of 0.2 kg in all with frictionless, inertia-free drives: transparent
TRANSPARENT = dict(
    exo_thigh_mass=0.05,
    exo_shank_mass=0.05,
    backpack_mass=0.1,
    cuff_stiffness=2e3,
    cuff_damping=15.0,
    strap_stiffness=1e4,
    strap_damping=100.0,
    motor=MotorParams(rotor_inertia=1e-8, coulomb_out=0.0, viscous_out=0.0),
)
K_LOCK = (3000.0, 300.0)  # knee, ankle: N m/rad holding the hanging leg straight


def hanging_rig(hip: float) -> LegRig:
    """No exo, no passive joints, knee and ankle held straight by stiff springs; the pelvis
    held 0.5 m above a straight-leg stance by a stiff guide (the feet never touch the belt);
    the right leg released from ``hip`` rad."""
    rig = LegRig(
        LegRigParams(
            with_exo=False,
            hip=FREE,
            knee=FREE,
            ankle=FREE,
            guide_stiffness=1e7,
            guide_damping=2e4,
        )
    )
    for side in ("left", "right"):
        rig.set_impedance(side, "knee", K_LOCK[0], 0.0, 0.0, 0.0, 0.0)
        rig.set_impedance(side, "ankle", K_LOCK[1], 0.0, 0.0, 0.0, 0.0)
    height = rig.hip_height0 + 0.5
    rig.place({"right": (hip, 0.0, 0.0)}, height=height)
    return rig


def rigid_leg_about_hip() -> tuple[float, float, float, float]:
    """Mass (kg), COM distance from the hip (m), inertia about the hip (kg m²) of the straight
    leg and its hanging angle (rad: the foot's COM lies ahead of the ankle), from Winter's
    table (independently of the rig's bodies)."""
    m, h = 75.0, 1.75
    th, sh, ft = (winter_segment(n, m, h) for n in ("thigh", "shank", "foot"))
    ankle = th.length + sh.length
    # foot COM: half way along the foot from the heel (a quarter of it behind the ankle),
    # half the ankle height (0.039 H) below the ankle
    fx, fy = 0.5 * ft.length - 0.25 * ft.length, ankle + 0.5 * 0.039 * h
    mass = th.mass + sh.mass + ft.mass
    my = th.mass * th.com + sh.mass * (th.length + sh.com) + ft.mass * fy
    mx = ft.mass * fx
    inertia = (
        th.i_prox
        + sh.i_com
        + sh.mass * (th.length + sh.com) ** 2
        + ft.i_com
        + ft.mass * (fx**2 + fy**2)
    )
    return mass, math.hypot(mx, my) / mass, inertia, -math.atan2(mx, my)


def test_hanging_leg_swings_with_the_compound_pendulum_period():
    """T = 2π √(I_hip / (m g d)) for the straight leg released 0.1 rad from straight down
    (≈ 0.12 rad from its hanging angle: amplitude correction 1 + θ²/16 < 0.1 %), within 1 %;
    the swing keeps its amplitude."""
    rig = hanging_rig(0.1)
    m, d, inertia, rest = rigid_leg_about_hip()
    expected = 2 * math.pi * math.sqrt(inertia / (m * G * d)) * (1 + (0.1 - rest) ** 2 / 16)
    q, t = [], []
    for _ in range(6500):
        rig.step()
        q.append(rig.limb_angle("hip_right") - rest)
        t.append(rig.t)
    q = np.array(q)
    up = np.nonzero((q[:-1] < 0) & (q[1:] >= 0))[0]  # upward crossings of the hanging angle
    crossings = [t[i] + (t[i + 1] - t[i]) * (-q[i]) / (q[i + 1] - q[i]) for i in up]
    assert len(crossings) >= 3
    assert float(np.mean(np.diff(crossings))) == pytest.approx(expected, rel=0.01)
    half = len(q) // 2
    assert np.ptp(q[half:]) == pytest.approx(np.ptp(q[:half]), rel=0.02)
    assert np.ptp(q) == pytest.approx(2 * (0.1 - rest), rel=0.02)


def test_hanging_leg_keeps_its_energy_without_damping():
    """Kinetic + potential energy (with the locking springs' energy) over 3 s of a 0.3 rad
    swing stays within 1 % of the swing's energy m g d (1 − cos θ0) (what Chipmunk's hinge
    correction on the knee and ankle takes)."""
    rig = hanging_rig(0.3)
    m, d, _, rest = rigid_leg_about_hip()
    swing = m * G * d * (1 - math.cos(0.3 - rest))

    def energy() -> float:
        e = rig.energy()
        for side in ("left", "right"):
            _, qk, qa = rig.leg_state(side)[0]
            e += 0.5 * K_LOCK[0] * qk**2 + 0.5 * K_LOCK[1] * qa**2
        return e

    for _ in range(100):  # the pelvis settles onto its guide (its spring energy is not counted)
        rig.step()
    e0 = energy()
    drift = []
    for _ in range(3000):
        rig.step()
        drift.append(energy() - e0)
    assert max(abs(x) for x in drift) < 0.01 * swing


def walk(params: dict | None = None, seconds: float = 12.0, drive=None, style=None):
    """Walk the default subject (75 kg, 1.75 m) for ``seconds``: per control step (10 ms)
    the loads, the right leg's HRI torques, the walker's stride log."""
    rig = LegRig(LegRigParams(**(params or {})))
    w = Walker(Subject(name="t"), style or GaitStyle(), rig, np.random.default_rng(7))
    rig.place(w.posture())
    out = {"t": [], "load": [], "hri": []}
    for i in range(round(seconds * 100)):
        w.step(0.01)
        if drive is not None:
            drive(rig, w)
        rig.step(0.01)
        out["t"].append((i + 1) * 0.01)
        out["load"].append([rig.shoe_load(s).sum() for s in ("left", "right")])
        out["hri"].append([rig.interaction_torque(j) for j in ("hip_right", "knee_right")])
    return {k: np.array(v) for k, v in out.items()}, w, rig


@pytest.fixture(scope="module")
def barefoot():
    return walk({"with_exo": False})


def test_the_legs_carry_the_body_weight_to_the_belt(barefoot):
    """Over whole strides (after 3 s) the load cells of both shoes sum to the body weight
    within 12 % (the rest is on the soft pelvis guide); in single support the loaded shoe
    alone carries on average at least 60 % of it (real gait: the mid-stance valley of the
    vertical ground reaction is ~70-80 % of the body weight, its peaks 110-120 %)."""
    data, _, _ = barefoot
    weight = 75.0 * G
    load = data["load"][300:]
    assert load.sum(axis=1).mean() == pytest.approx(weight, rel=0.12)
    single = (load.min(axis=1) < 1.0) & (load.max(axis=1) > 100.0)
    assert single.mean() > 0.4  # most of a stride is single support
    assert load[single].max(axis=1).mean() > 0.6 * weight


def strike_intervals(data: dict) -> np.ndarray:
    """Intervals (s) between the right shoe's heel strikes after 2 s, found in its load
    cells by the heel_strike filter's detector (250 N on, 50 N off, 0.2 s swing)."""
    strikes = HeelStrikeDetector(250.0, 50.0, 0.2).process(data["t"], data["load"][:, 1])
    return np.diff(strikes[strikes > 2.0])


def test_the_gait_period_is_the_subjects_cadence(barefoot):
    """Heel strikes come once per stride at the subject's cadence: for a 1.1 s stride the
    median interval is within 8 % of it (the walker's clock resets at the heel strike it
    feels, a little before the intended end of the cycle: ≈ 6 % short; before issue 16's
    foot placement ≈ 15 %), and a subject with 1.35 s strides walks with intervals longer in
    proportion (ratio within 10 %)."""
    data, _, _ = barefoot
    base = strike_intervals(data)
    assert len(base) >= 6
    assert np.all(base > 0.6) and np.all(base < 1.6)
    assert float(np.median(base)) == pytest.approx(1.1, rel=0.08)
    slow, _, _ = walk({"with_exo": False}, style=GaitStyle(stride_period=1.35))
    ratio = float(np.median(strike_intervals(slow)) / np.median(base))
    assert ratio == pytest.approx(1.35 / 1.1, rel=0.10)


def test_a_transparent_exoskeleton_exchanges_almost_no_torque():
    """A 0.2 kg exo with ideal drives, unpowered: the cuff torques are the exo's own inertia
    and weight, RMS below 0.6 N m at hip and knee, < 5 % of the default exo's (2 kg + 1.2 kg
    links, 50:1 drives with 0.2 kg m² reflected inertia and 1.5 N m friction) in zero-torque
    mode."""
    light, _, _ = walk(TRANSPARENT, seconds=6.0)
    heavy, _, _ = walk({}, seconds=6.0)
    rms_light = np.sqrt(np.mean(light["hri"][200:] ** 2, axis=0))
    rms_heavy = np.sqrt(np.mean(heavy["hri"][200:] ** 2, axis=0))
    assert np.all(rms_light < 0.6)
    assert np.all(rms_light < 0.05 * rms_heavy)


def pd_to_intent(offset: float):
    """The exo's motors track the walker's intended hip and knee angles plus ``offset``."""

    def drive(rig: LegRig, w: Walker) -> None:
        mp = rig.params.motor
        for side in ("left", "right"):
            qi = w.angles(w.leg_phase(side))[0]
            for j, name in ((0, "hip"), (1, "knee")):
                m = f"{name}_{side}"
                tau = 40.0 * (qi[j] + offset - rig.exo_angle(m)) - 1.0 * rig.exo_velocity(m)
                rig.set_motor_current(tau / (mp.ratio * mp.kt * mp.eta_forward), m)

    return drive


def test_hri_grows_with_an_imposed_trajectory_mismatch():
    """The exo imposes the walker's trajectory shifted by 0, 0.1, 0.2 rad: the walker keeps
    its own gait, so the mean cuff torque on it grows with the mismatch, towards it (the exo
    pushes the limb to +q), by at least 20 N m/rad at the hip and 10 at the knee."""
    means = []
    for offset in (0.0, 0.1, 0.2):
        data, w, _ = walk({}, seconds=6.0, drive=pd_to_intent(offset))
        means.append(data["hri"][200:].mean(axis=0))
        assert w.strides >= 4  # it still walks
    means = np.array(means)
    assert np.all(np.diff(means, axis=0) > 0)
    slope = (means[2] - means[0]) / 0.2
    assert slope[0] > 20.0 and slope[1] > 10.0


# -- issue 16: how the walker lands (benchmarks/leg_gait_measures.py measures the same) ------
@pytest.fixture(scope="module")
def landings():
    """Every seed 002 subject walking 12 s in the default exoskeleton, unpowered."""
    from conftest import REPO, import_source

    measure = import_source(REPO / "benchmarks" / "leg_gait_measures.py").measure

    from exokit_sim.world_leg import LEG_SUBJECTS

    return {name: measure(name, 12.0) for name in LEG_SUBJECTS}


def test_every_subject_lands_heel_first_at_its_stride(landings):
    """Each stance of leg01-leg06 starts on the heel (people land heel first, the foot toe
    up: Perry 1992), strides last 0.9-1.05 of the intended period (the walker no longer
    lands early: the issue measured 10-15 % short), and the stance hip follows the intent
    within 4° (the issue: 10-15° behind)."""
    for name, m in landings.items():
        assert len(m["strike_point"]) >= 12, name
        assert set(m["strike_point"]) == {"heel"}, (name, m["strike_point"])
        assert 0.9 < m["stride_ratio"] < 1.05, (name, m["stride_ratio"])
        assert abs(m["stance_hip_lag_deg"]) < 4.0, (name, m["stance_hip_lag_deg"])


def test_heel_strikes_are_soft_enough_for_the_shoe_and_cuff_sensors(landings):
    """The heel meets the belt at a median vertical speed below 0.5 m/s (the issue measured
    ≈ 0.7; people: ≈ 0.05-0.2 m/s, Winter 1992 — not reached yet, see the issue note), the
    vertical ground reaction peaks at 1.1-1.7 body weights (walking: 1.1-1.3, Perry 1992),
    and per 10 ms frame the shoe's six-axis Fx and load cells stay under the drivers'
    default plausibility steps (300 N, 510 N)."""
    for name, m in landings.items():
        assert np.median(-m["strike_vy"]) < 0.5, name
        assert 1.1 < m["grf_peak_bw"] < 1.7, (name, m["grf_peak_bw"])
        assert m["jump_fx"] < 300.0, (name, m["jump_fx"])
        assert m["jump_cells"] < 510.0, (name, m["jump_cells"])


def test_the_c2_slope_joins_two_cubics_without_an_acceleration_step():
    """``_c2_slope`` gives the junction slope at which the two Hermite cubics of the landing's
    descent have the same second derivative there (a C² spline), checked by finite
    differences of the cubics themselves."""
    from exokit_sim.walker import _c2_slope, _hermite

    za, zg, zb, ya, sa, yg, yb, sb = 0.8, 0.93, 1.0, 0.08, -0.9, 0.03, 0.0, -0.11
    sg = _c2_slope(za, zg, zb, ya, sa, yg, yb, sb)
    h = 1e-4
    left = (
        _hermite(zg, za, zg, ya, sa, yg, sg)
        - 2 * _hermite(zg - h, za, zg, ya, sa, yg, sg)
        + _hermite(zg - 2 * h, za, zg, ya, sa, yg, sg)
    ) / h**2
    right = (
        _hermite(zg + 2 * h, zg, zb, yg, sg, yb, sb)
        - 2 * _hermite(zg + h, zg, zb, yg, sg, yb, sb)
        + _hermite(zg, zg, zb, yg, sg, yb, sb)
    ) / h**2
    assert left == pytest.approx(right, abs=0.05 * max(abs(left), 1.0))
    # and each cubic still meets its end values and slopes
    assert _hermite(zg, za, zg, ya, sa, yg, sg) == pytest.approx(yg)
    assert _hermite(zb, zg, zb, yg, sg, yb, sb) == pytest.approx(yb)


@pytest.mark.parametrize("name", ["leg02", "leg05"])
def test_the_landing_reference_accelerations_stay_within_a_persons(name):
    """Over terminal swing (z 0.85-0.97: the foot turning from toe-lowest to heel-lowest at
    ≈ 0.92 and the glide joint at ``LAND_GLIDE``) the walker's intended hip and knee
    accelerations stay within 150 rad/s² (walking: within ≈ 100-200 rad/s², Winter 2009;
    before issue 16's third pass the knee's spiked to 200-245 rad/s² at the toe-heel
    switch), and they do not step at the glide joint (< 15 rad/s² across ±2.5e-3 of the
    cycle; before: up to 170)."""
    from exokit_sim.walker import LAND_GLIDE
    from exokit_sim.world_leg import LEG_SUBJECTS

    subject, style = LEG_SUBJECTS[name]
    rig = LegRig(LegRigParams(body_mass=subject.body_mass, height=subject.height))
    w = Walker(subject, style, rig, np.random.default_rng([2, 0x6A17]))
    acc = np.array([w.angles(z)[2][:2] for z in np.arange(0.85, 0.97, 5e-4)])
    assert np.abs(acc).max() < 150.0, np.abs(acc).max(axis=0)
    step = np.subtract(w.angles(LAND_GLIDE + 2.5e-3)[2], w.angles(LAND_GLIDE - 2.5e-3)[2])
    assert np.abs(step).max() < 15.0, step
