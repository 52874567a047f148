"""Seed 002 eq. 22's stance model (``leg_dynamics.StanceLeg``) against a hand computation and
against physics: what the test (tests/test_gait_stance.py) and the seed 002 report
(``study_report``) both use.

Two models are checked: the exoskeleton's own (the default: exo shank, exo thigh and the
backpack frame, ``leg_dynamics.exo_models``) and the wearer-carrying option (``leg_models``).
Hand computation, at rest: the upper rod's COM is above the hip, so the hip holds nothing;
the knee holds the carried mass m_U at the hip, L_t sin q_hip behind the knee, and the
thigh's mass at (L_t − c_t) sin q_hip: τ_knee = −g sin q_hip (m_U L_t + m_t (L_t − c_t)).
Physics: a pymunk shank held at its angle above the ankle (the foot on the ground), a thigh
on a knee pivot and a non-rotating upper body of m_U on a hip pivot; the model's static hip
and knee torques hold that posture, and without them the knee folds.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .leg_dynamics import G_ACC, StanceLeg, exo_models, exo_rod, leg_models

#: the checked case: seed 002's mean subject (67.7 kg, 1.77 m) in leg_sim.yaml's exo
#: (thigh 2.0 kg, shank 1.2 kg, backpack 6.0 kg; links 0.434 and 0.435 m, the backpack's COM
#: 0.15 m above the hip), hip 0.35 rad and knee 0.12 rad flexed, 600 N on the shoe
WEARER = (67.7, 1.77)
EXO = (2.0, 1.2, 6.0)
EXO_LENGTHS = (0.434, 0.435)
BACKPACK_COM = 0.15
Q = (0.35, 0.12)
LOAD = 600.0


def exo_stance() -> StanceLeg:
    """The checked case's exoskeleton stance model (``exo_models``)."""
    total = G_ACC * (WEARER[0] + EXO[2] + 2 * (EXO[0] + EXO[1]))
    thigh, shank = exo_rod(EXO[0], EXO_LENGTHS[0]), exo_rod(EXO[1], EXO_LENGTHS[1])
    return exo_models(thigh, shank, EXO[2], BACKPACK_COM, total)[1]


def hand_torques(leg: StanceLeg, q: np.ndarray, carried: float) -> np.ndarray:
    """(τ_hip, τ_knee) at rest by the module docstring's formula (N m)."""
    th = leg.thigh
    knee = -G_ACC * math.sin(q[0]) * (carried * th.length + th.mass * (th.length - th.com))
    return np.array([0.0, knee])


def pymunk_hold(
    leg: StanceLeg, q: np.ndarray, carried: float, torques: np.ndarray, seconds: float = 1.0
) -> np.ndarray:
    """(hip, knee) angles (rad) of the pymunk three-rod leg (module docstring) after
    ``seconds`` at 1 kHz with constant joint torques (hip, knee; N m, flexion positive)."""
    import pymunk

    space = pymunk.Space()
    space.gravity = (0.0, -leg.g)
    a1, a2 = q[0], q[0] - q[1]
    u1 = np.array([math.sin(a1), -math.cos(a1)])
    u2 = np.array([math.sin(a2), -math.cos(a2)])
    knee = -leg.shank.length * u2
    hip = knee - leg.thigh.length * u1
    shank = pymunk.Body(leg.shank.mass, leg.shank.inertia)
    shank.position = tuple(knee + leg.shank.com * u2)
    shank.angle = a2
    thigh = pymunk.Body(leg.thigh.mass, leg.thigh.inertia)
    thigh.position = tuple(hip + leg.thigh.com * u1)
    thigh.angle = a1
    upper = pymunk.Body(carried, math.inf)  # upright: it does not rotate
    upper.position = (hip[0], hip[1] + leg.upper_com)
    static = space.static_body
    space.add(shank, thigh, upper)
    space.add(
        pymunk.PivotJoint(static, shank, (0.0, 0.0)),
        pymunk.GearJoint(static, shank, a2, 1.0),  # the shank held (the ankle's share)
        pymunk.PivotJoint(shank, thigh, tuple(knee)),
        pymunk.PivotJoint(thigh, upper, tuple(hip)),
    )
    for c in space.constraints:
        c.collide_bodies = False
    dt = 1e-3
    for _ in range(round(seconds / dt)):
        # hip flexion: the thigh ccw against the upper body; knee flexion: the thigh ccw
        # against the shank (q_knee = a1 − a2), so the shank takes the knee's reaction
        thigh.torque = float(torques[0] + torques[1])
        shank.torque = float(-torques[1])
        upper.torque = float(-torques[0])
        space.step(dt)
    return np.array([thigh.angle, thigh.angle - shank.angle])


def stance_rows() -> list[dict[str, Any]]:
    """The checked case (module constants) for the exo's model and the wearer-carrying one:
    the model's and the hand's torques, and the pymunk posture's drift after 1 s with the
    model's torques and after 0.3 s without."""
    q = np.array(Q)
    rows = []
    for name, leg in (("exo", exo_stance()), ("wearer", leg_models(*WEARER, *EXO)[1])):
        carried = leg.carried_mass(LOAD)
        tau = leg.inverse_dynamics(q, np.zeros(2), np.zeros(2), carried)
        hand = hand_torques(leg, q, carried)
        held = pymunk_hold(leg, q, carried, tau) - q
        free = pymunk_hold(leg, q, carried, np.zeros(2), 0.3) - q
        rows.append(
            {
                "model": name,
                "carried_kg": carried,
                "model_Nm": tau.tolist(),
                "hand_Nm": hand.tolist(),
                "held_drift_rad": held.tolist(),
                "unheld_drift_rad": free.tolist(),
            }
        )
    return rows
