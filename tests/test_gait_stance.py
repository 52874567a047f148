"""Seed 002 eq. 22's stance model (three rods above a pinned ankle): the exoskeleton's own
(exo shank, exo thigh, backpack frame; the default) and the wearer-carrying option (shank,
thigh, upper body from the wearer's anthropometry and the exo's masses); the exo's swing
model by hand; and the
switch between the swing and stance models on the shoe load cells' phase (heel strike to
toe off), with the command still bounded by the safety stage."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import ACTIVITY

from exokit.errors import ManifestError
from exokit.executive import CyclicExecutive
from exokit_plugins.gait.leg_dynamics import (
    G_ACC,
    UPPER_COM_FRACTION,
    ImpedanceLaw,
    StanceLeg,
    exo_models,
    exo_rod,
    leg_models,
)
from exokit_plugins.gait.stance_check import exo_stance, pymunk_hold, stance_rows

MASS, HEIGHT = 67.7, 1.77  # seed 002's subjects: 67.7 kg, 1.77 m on average
EXO = (2.0, 1.2, 6.0)  # exo thigh, exo shank, backpack (kg)


def test_models_from_winter_and_the_exo_masses():
    swing, stance = leg_models(MASS, HEIGHT, *EXO)
    # Winter Table 4.1 by hand: thigh 0.100 M, 0.245 H, COM 0.433 L; shank 0.0465 M;
    # shank + foot 0.061 M, COM 0.606 L; foot 0.0145 M. The exo links are rods (COM L/2).
    lt, ls = 0.245 * HEIGHT, 0.246 * HEIGHT
    mt = 0.100 * MASS
    assert math.isclose(stance.thigh.mass, mt + 2.0) and stance.thigh is swing.thigh
    assert math.isclose(stance.thigh.com, (mt * 0.433 * lt + 2.0 * lt / 2) / (mt + 2.0))
    assert math.isclose(stance.shank.mass, 0.0465 * MASS + 1.2)
    assert math.isclose(swing.shank.mass, 0.061 * MASS + 1.2)
    assert math.isclose(
        swing.shank.com, (0.061 * MASS * 0.606 * ls + 1.2 * ls / 2) / swing.shank.mass
    )
    assert math.isclose(stance.foot, 0.0145 * MASS)
    # the most the stance leg carries above the hip: all of the wearer and the exo but the leg
    total = MASS + 6.0 + 2 * (2.0 + 1.2)
    assert math.isclose(
        stance.max_carried, total - stance.foot - stance.shank.mass - stance.thigh.mass
    )
    assert math.isclose(stance.upper_com, UPPER_COM_FRACTION * HEIGHT)
    assert 0.10 * HEIGHT < stance.upper_com < 0.12 * HEIGHT


def test_stance_torque_against_a_hand_computation_for_a_fixed_posture_and_load():
    _, leg = leg_models(MASS, HEIGHT, *EXO)
    q = np.array([0.35, 0.12])  # rad: hip flexed (thigh forward), knee slightly flexed
    load = 600.0  # N on this shoe
    m_u = load / G_ACC - leg.foot - leg.shank.mass - leg.thigh.mass
    assert math.isclose(leg.carried_mass(load), m_u) and 40.0 < m_u < 50.0
    tau = leg.inverse_dynamics(q, np.zeros(2), np.zeros(2), m_u)
    # at rest: the hip only holds the upright upper body, whose COM is above the hip (0 N m);
    # the knee holds the upper body's weight at the hip, L_t sin(q_hip) behind the knee, and
    # the thigh's at (L_t − c_t) sin(q_hip): an extension (negative) torque; the shank's
    # angle does not enter (the ankle carries the shank)
    th = leg.thigh
    by_hand = -G_ACC * math.sin(q[0]) * (m_u * th.length + th.mass * (th.length - th.com))
    assert abs(tau[0]) < 1e-12
    assert math.isclose(tau[1], by_hand, rel_tol=1e-12)
    assert math.isclose(by_hand, -75.7, abs_tol=0.1)  # ≈ 76 N m of knee extension
    # no load on the shoe: nothing above the hip, the knee holds the thigh alone
    assert leg.carried_mass(0.0) == 0.0
    bare = leg.inverse_dynamics(q, np.zeros(2), np.zeros(2), 0.0)
    assert math.isclose(bare[1], -G_ACC * math.sin(q[0]) * th.mass * (th.length - th.com))
    # a hard heel strike reads above the body weight: the carried mass stops at the rest
    assert leg.carried_mass(3000.0) == leg.max_carried


EXO_LINKS = (exo_rod(2.0, 0.434), exo_rod(1.2, 0.435))  # leg_sim.yaml's exo thigh, shank
JR = 0.2025  # EC 60 flat rotor 810 g cm² × 50² (MODELS.md E1), kg m²
TOTAL = G_ACC * (MASS + 6.0 + 2 * (2.0 + 1.2))  # N: wearer and exo on the two shoes


def test_exo_stance_torque_against_a_hand_computation_for_a_fixed_posture_and_load():
    """The exoskeleton's own three rods: exo shank 1.2 kg, exo thigh 2.0 kg (uniform rods,
    0.435 / 0.434 m) and the 6 kg backpack frame, of which a shoe carrying 600 N of the
    wearer-and-exo's 786 N carries its share."""
    _, leg = exo_models(*EXO_LINKS, 6.0, 0.15, TOTAL, JR)
    q = np.array([0.35, 0.12])
    m_u = 6.0 * 600.0 / TOTAL
    assert math.isclose(leg.carried_mass(600.0), m_u) and 4.5 < m_u < 4.7
    assert leg.carried_mass(2 * TOTAL) == 6.0 and leg.carried_mass(-5.0) == 0.0  # clipped
    tau = leg.inverse_dynamics(q, np.zeros(2), np.zeros(2), m_u)
    # by hand at rest (module stance_check's formula with the exo's numbers): the knee holds
    # the frame at L_t sin q_hip behind it and the exo thigh's 2 kg at its middle
    by_hand = -G_ACC * math.sin(0.35) * (m_u * 0.434 + 2.0 * 0.434 / 2)
    assert abs(tau[0]) < 1e-12 and math.isclose(tau[1], by_hand, rel_tol=1e-12)
    assert math.isclose(by_hand, -8.15, abs_tol=0.01)  # against −75.7 carrying the wearer
    # the rotors' reflected inertia adds N²J q̈ on each joint's own axis
    acc = np.array([2.0, -3.0])
    plain = exo_models(*EXO_LINKS, 6.0, 0.15, TOTAL)[1].inverse_dynamics(q, np.zeros(2), acc, m_u)
    assert np.allclose(leg.inverse_dynamics(q, np.zeros(2), acc, m_u) - plain, JR * acc)
    (row, _) = stance_rows()
    assert row["model"] == "exo" and math.isclose(row["model_Nm"][1], by_hand, rel_tol=1e-9)
    assert exo_stance().share_of == pytest.approx(TOTAL)


def test_exo_swing_torque_against_a_hand_computation_for_a_fixed_posture():
    """Swing: the exo's two rods hanging from the hip, at rest and accelerating."""
    swing, _ = exo_models(*EXO_LINKS, 6.0, 0.15, TOTAL, JR)
    qh, qk = 0.4, 0.9  # thigh forward, knee flexed: the shank points back of the thigh
    q = np.array([qh, qk])
    mt, lt, ct, ms, cs = 2.0, 0.434, 0.217, 1.2, 0.2175
    it, is_ = mt * lt**2 / 12, ms * 0.435**2 / 12
    tau = swing.inverse_dynamics(q, np.zeros(2), np.zeros(2))
    # at rest: the hip holds both rods' moments about it, the knee the shank's about it
    # (shank absolute angle qh − qk from the downward vertical; holding it back of the
    # vertical takes a flexion torque)
    shank_arm = math.sin(qh - qk)
    hip = G_ACC * ((mt * ct + ms * lt) * math.sin(qh) + ms * cs * shank_arm)
    knee = -G_ACC * ms * cs * shank_arm
    assert np.allclose(tau, [hip, knee], rtol=1e-12)
    assert knee > 0  # the shank hangs behind: flexion holds it
    # H by hand (flexion coordinates, rotors on the diagonal)
    H = swing.matrices(q, np.zeros(2))[0]
    h11 = it + mt * ct**2 + is_ + ms * (lt**2 + cs**2 + 2 * lt * cs * math.cos(qk)) + JR
    h12 = -(is_ + ms * (cs**2 + lt * cs * math.cos(qk)))
    h22 = is_ + ms * cs**2 + JR
    assert np.allclose(H, [[h11, h12], [h12, h22]], rtol=1e-12)
    # the exo's own leg and rotor: a fraction of the wearer-carrying model's leg
    worn = leg_models(MASS, HEIGHT, *EXO)[0].matrices(q, np.zeros(2))[0]
    assert h11 - JR < 0.3 * worn[0, 0] and h22 - JR < 0.2 * worn[1, 1]


def _positions(leg: StanceLeg, carried: float, phi: np.ndarray) -> list[tuple[float, np.ndarray]]:
    """(mass, COM position) of the three rods for absolute angles φ = (a2 shank, a1 thigh,
    b upper body; from the downward vertical for the legs, ccw, the upper body from up)."""
    a2, a1, b = phi
    u1 = np.array([math.sin(a1), -math.cos(a1)])
    u2 = np.array([math.sin(a2), -math.cos(a2)])
    k = -leg.shank.length * u2
    h = k - leg.thigh.length * u1
    return [
        (leg.shank.mass, k + leg.shank.com * u2),
        (leg.thigh.mass, h + leg.thigh.com * u1),
        (carried, h + leg.upper_com * np.array([-math.sin(b), math.cos(b)])),
    ]


def _lagrange(leg: StanceLeg, carried: float, phi, dphi, ddphi) -> np.ndarray:
    """Q = H φ̈ + C φ̇ + G of the three rods by the Lagrange equation (eq. 22), H, C, G by
    central differences of the rods' positions and energies: independent of the Newton-Euler
    recursion under test."""
    e, n = 1e-6, 3
    inertias = (leg.shank.inertia, leg.thigh.inertia, 0.0)  # the upper body: a point mass

    def jac(p):
        cols = []
        for i in range(n):
            d = np.zeros(n)
            d[i] = e
            up, dn = _positions(leg, carried, p + d), _positions(leg, carried, p - d)
            cols.append([(a[1] - b[1]) / (2 * e) for a, b in zip(up, dn, strict=True)])
        return [np.array([c[r] for c in cols]).T for r in range(3)]  # (2, 3) per rod

    def mass_matrix(p):
        js = jac(p)
        hm = sum(m * j.T @ j for (m, _), j in zip(_positions(leg, carried, p), js, strict=True))
        rot = np.eye(3)  # the shank turns with a2, the thigh with a1 (the upper body: b)
        return hm + sum(i * np.outer(r, r) for i, r in zip(inertias, rot, strict=True))

    def potential(p):
        return sum(m * G_ACC * x[1] for m, x in _positions(leg, carried, p))

    H = mass_matrix(phi)
    dH = sum(
        (mass_matrix(phi + e * np.eye(n)[k]) - mass_matrix(phi - e * np.eye(n)[k]))
        / (2 * e)
        * dphi[k]
        for k in range(n)
    )
    dT = np.array(
        [
            (
                dphi @ mass_matrix(phi + e * np.eye(n)[k]) @ dphi
                - dphi @ mass_matrix(phi - e * np.eye(n)[k]) @ dphi
            )
            / (4 * e)
            for k in range(n)
        ]
    )
    G = np.array(
        [
            (potential(phi + e * np.eye(n)[k]) - potential(phi - e * np.eye(n)[k])) / (2 * e)
            for k in range(n)
        ]
    )
    return H @ ddphi + dH @ dphi - dT + G


def test_stance_dynamics_is_the_lagrange_equation_of_the_three_rods():
    """In motion (velocities and accelerations of a walking stance), the Newton-Euler hip
    and knee torques equal the Lagrange equation's generalised forces: with absolute angles
    (a2, a1, b), Q_b = −τ_hip (the hip acts between thigh and upper body) and
    Q_a1 = τ_hip + τ_knee, at b = ḃ = b̈ = 0 (the upright upper body)."""
    _, leg = leg_models(MASS, HEIGHT, *EXO)
    rng = np.random.default_rng(2)
    for _ in range(5):
        q = rng.uniform([-0.4, 0.0], [0.5, 0.6])
        dq = rng.uniform(-3.0, 3.0, 2)
        ddq = rng.uniform(-20.0, 20.0, 2)
        carried = rng.uniform(0.0, leg.max_carried)
        tau = leg.inverse_dynamics(q, dq, ddq, carried)
        phi = np.array([q[0] - q[1], q[0], 0.0])
        dphi = np.array([dq[0] - dq[1], dq[0], 0.0])
        ddphi = np.array([ddq[0] - ddq[1], ddq[0], 0.0])
        Q = _lagrange(leg, carried, phi, dphi, ddphi)
        assert np.allclose([-Q[2], Q[1] - (-Q[2])], tau, atol=1e-4 * (1 + np.abs(tau).max()))


def test_impedance_law_switches_models_on_the_stance_load():
    swing, stance = leg_models(MASS, HEIGHT, *EXO)
    law = ImpedanceLaw(swing, stance=stance)
    args = (np.array([0.3, 0.2]), np.zeros(2), np.zeros(2), np.array([0.25, 0.1]), np.zeros(2))
    in_swing = law.torque(*args)
    assert np.allclose(in_swing, law.torque(*args, stance_load=None))
    ddq_ref = 10.0 * (args[0] - args[3])  # K (q_d − q) / M, at rest
    assert np.allclose(in_swing, swing.inverse_dynamics(args[3], np.zeros(2), ddq_ref))
    in_stance = law.torque(*args, stance_load=650.0)
    m_u = stance.carried_mass(650.0)
    # the paper's sum: eq. 21's τ_d (here K (q_d − q), at rest) + eq. 22's τ_c (here G)
    tau_c = stance.inverse_dynamics(args[3], np.zeros(2), np.zeros(2), m_u)
    assert np.allclose(in_stance, 10.0 * (args[0] - args[3]) + tau_c)
    assert in_stance[1] < -20.0 < in_swing[1]  # the knee holds the body, not the hanging shank
    # in motion: τ_d = M (q̈_d − q̈) + B (q̇_d − q̇) + K (q_d − q), τ_c = C q̇ + G (default),
    # + H q̈_d along the reference with stance_inertia
    dqd, ddqd, dq, ddq = (np.array(v) for v in ([0.5, -1.0], [3.0, 8.0], [0.2, 0.4], [1.0, -2.0]))
    moving = law.torque(args[0], dqd, ddqd, args[3], dq, stance_load=650.0, ddq=ddq)
    tau_d = (ddqd - ddq) + 5.0 * (dqd - dq) + 10.0 * (args[0] - args[3])
    assert np.allclose(moving, tau_d + stance.inverse_dynamics(args[3], dq, np.zeros(2), m_u))
    full = ImpedanceLaw(swing, stance=stance, stance_inertia=True)
    moving = full.torque(args[0], dqd, ddqd, args[3], dq, stance_load=650.0, ddq=ddq)
    assert np.allclose(moving, tau_d + stance.inverse_dynamics(args[3], dq, ddqd, m_u))
    assert np.allclose(ImpedanceLaw(swing).torque(*args, stance_load=650.0), in_swing)


def run(build, text):
    s = build(text)
    summary = CyclicExecutive(s).run()
    assert summary["exit"] == "completed", summary["faults"]
    return s, summary


SESSION = """
session: {duration: 3.0}
devices:
  hip_act: {driver: t_spy, rate: 100, commands: {cmd: {signal: tau_hip, min: -25, max: 25, safe: 0}}}
  knee_act: {driver: t_spy, rate: 100, commands: {cmd: {signal: tau_knee, min: -25, max: 25, rate: 500, safe: 0}}}
components:
  load: {plugin: sine, rate: 100, outputs: {out: load}, params: {amplitude: 400, frequency: 1.0, offset: 300, unit: N}}
  hs: {plugin: heel_strike, rate: 100, inputs: {in: load}, outputs: {out: hs, stance: stance}}
  qd: {plugin: constant, rate: 100, outputs: {out: qd}, params: {value: 0.3, unit: rad}}
  q: {plugin: constant, rate: 100, outputs: {out: q}, params: {value: 0.25, unit: rad}}
  imp: {plugin: gait_impedance, rate: 100,
        inputs: {desired_hip: qd, desired_knee: qd, hip: q, knee: q, stance: stance, load: load},
        outputs: {hip: tau_hip, knee: tau_knee},
        params: {wearer: {body_mass: 67.7, height: 1.77}}}
  keep: {plugin: zero_order_hold, rate: 0.2, inputs: {in: stance}, outputs: {out: kept}}
  keep2: {plugin: zero_order_hold, rate: 0.2, inputs: {in: load}, outputs: {out: kept2}}
  keep3: {plugin: zero_order_hold, rate: 0.2, inputs: {in: tau_knee}, outputs: {out: kept3}}
  keep4: {plugin: zero_order_hold, rate: 0.2, inputs: {in: hs}, outputs: {out: kept4}}
"""


@pytest.mark.parametrize("carries", ["exo", "wearer"])
def test_the_model_follows_the_load_cells_heel_strike_and_toe_off(build, carries):
    s, _ = run(build, SESSION.replace("height: 1.77}", f"height: 1.77}}, carries: {carries}"))
    _, stance = s.signals["stance"].since(0)[:2]
    _, load = s.signals["load"].since(0)[:2]
    tau = s.signals["tau_knee"].since(0)[1]
    # the phase is the detector's: swing once the load fell below 50 N (toe off), stance
    # again from the heel strike at 150 N after ≥ 0.2 s of swing; starts loaded
    assert stance[0] == 1.0
    off = np.flatnonzero(np.diff(stance) < 0) + 1
    on = np.flatnonzero(np.diff(stance) > 0) + 1
    assert len(off) == 3 and len(on) == 3  # toe offs at 0.61 + k s, strikes at 0.94 + k s
    assert np.all(load[off] < 50.0) and np.all(load[off - 1] >= 50.0)
    assert np.all(load[on] >= 150.0) and np.all(load[on - 1] < 150.0)
    hs = s.signals["hs"].since(0)[1]
    assert np.array_equal(np.flatnonzero(hs > 0.5), on)  # every stance starts at a strike
    # the torque is the stance model in stance (at the shoe's load), the swing model in swing
    if carries == "wearer":
        swing, stance_leg = leg_models(67.7, 1.77, *EXO)
    else:  # the manifest's default exo: no rotors given (reflected 0)
        swing, stance_leg = exo_models(*EXO_LINKS, 6.0, 0.15, TOTAL)
    law = ImpedanceLaw(swing, stance=stance_leg)
    args = (np.full(2, 0.3), np.zeros(2), np.zeros(2), np.full(2, 0.25), np.zeros(2))
    expect = np.array(
        [
            law.torque(*args, stance_load=f if st else None)[1]
            for f, st in zip(load, stance, strict=True)
        ]
    )
    assert np.allclose(tau[5:], expect[5:], atol=1e-9)  # after the filters' start-up
    # the safety stage bounds it: ±25 N m and 500 N m/s (5 N m per 10 ms tick)
    sent = np.array([w[1] for name, what, w in ACTIVITY if name == "knee_act" and what == "write"])
    assert sent.min() >= -25.0 and (tau.min() < -25.0 or carries == "exo")
    assert np.abs(np.diff(sent)).max() <= 5.0 + 1e-9


def test_the_stance_model_needs_its_phase_its_load_and_the_wearer(build):
    no_load = SESSION.replace(", load: load}", "}")
    with pytest.raises(ManifestError, match="stance model needs"):
        build(no_load)
    no_wearer = SESSION.replace("params: {wearer: {body_mass: 67.7, height: 1.77}}", "params: {}")
    with pytest.raises(ManifestError, match="stance model needs"):
        build(no_wearer)
    both = SESSION.replace(
        "params: {wearer:",
        "params: {thigh: {mass: 8, length: 0.4, com: 0.2, inertia: 0.1}, wearer:",
    )
    with pytest.raises(ManifestError, match="the wearer or the thigh/shank"):
        build(both)


def test_the_stance_torques_hold_a_pymunk_leg_still():
    """Physics, not the model's own algebra (``stance_check.pymunk_hold``): with the stance
    model's static hip and knee torques a pymunk three-rod leg holds its posture for a
    second; without them the knee folds within 0.3 s. The report's rows are the same."""
    _, leg = leg_models(MASS, HEIGHT, *EXO)
    q = np.array([0.3, 0.2])
    carried = leg.carried_mass(550.0)
    tau = leg.inverse_dynamics(q, np.zeros(2), np.zeros(2), carried)
    held = pymunk_hold(leg, q, carried, tau)
    assert np.abs(held - q).max() < 2e-3  # rad, after 1 s
    assert abs(tau[1]) > 30.0  # a real load: ≈ 50 N m of knee extension
    folded = pymunk_hold(leg, q, carried, np.zeros(2), 0.3)
    assert folded[1] - q[1] > 0.2  # the knee flexes under the body's weight
    for row in stance_rows():  # the report's rows: the exo's model and the wearer's
        assert np.allclose(row["model_Nm"], row["hand_Nm"], atol=1e-9)
        assert np.abs(row["held_drift_rad"]).max() < 2e-3 < row["unheld_drift_rad"][1]
