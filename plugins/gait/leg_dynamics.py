"""Impedance control with dynamics compensation, seed 002 eqs. 21-22, for one leg.

Joints q = (hip flexion, knee flexion) in rad, flexion positive (the hip: thigh forward;
the knee: shank backward of the thigh). Whose dynamics: the exoskeleton's (seed 002: "the
dynamic model of the exoskeleton is required for this kind of impedance control"), by
default (``exo_models``): its thigh and shank links, its backpack frame and the drives'
reflected rotor inertia, as its datasheet gives them; the wearer walks on their own muscles
("allow the user to actively deviate from the desired trajectory to his comfortable way").
``leg_models`` (the wearer's segments from Winter's table plus the exo's, the stance leg
carrying the body the shoe measures) is the option ``gait_impedance`` ``carries: wearer``.

Swing model (the paper's two connecting rods): thigh and shank hanging from a fixed hip,
each a rigid link (mass m, centre of mass at l_c from its proximal joint, inertia I about
the centre of mass), gravity g, the rotors' N²J on each joint's own axis. Eq. 22:
τ_c = H(q) q̈ + C(q, q̇) q̇ + G(q) + τ_f with viscous friction τ_f = b_f q̇.

Control law, swing: the impedance target of eq. 21 (M = 1, B = 5, K = 10 per joint) is
imposed by evaluating eq. 22 at the acceleration the target demands,
q̈_ref = q̈_d + M⁻¹(B(q̇_d − q̇) + K(q_d − q)), τ_r = H q̈_ref + C q̇ + G + τ_f. With an exact
model and no wearer torque the closed loop is M ë + B ė + K e = 0 (e = q_d − q) on every
joint, the second-order system of eq. 21, ζ = B/(2√(MK)), ω_n = √(K/M); with H = M it is
eq. 21's τ_d plus the compensation τ_c − H q̈ literally.

Stance model (the paper's three connecting rods: "the dynamic model varies with different
gait phases. For the swing phase and standing phase, the models are simplified as two
connecting rods and three connecting rods respectively"): with the foot flat on the belt the
ankle is a pinned base (the belt moves at a constant speed, an inertial frame), and the rods
are the shank (ankle -> knee), the thigh (knee -> hip) and the upper rod above the hip, held
upright (the trunk's pitch is not measured on the rig; the sim's pelvis is guided without
pitch): for the exo its backpack frame, of which the leg carries the share its shoe's load is
of the whole weight; for the wearer-carrying option the upper body as the shoe's load cells
measure it (``StanceLeg.carried_mass``). Eq. 22 of that chain, τ_c = H q̈ + C q̇ + G for the
hip and knee, is evaluated by Newton-Euler from the upper rod down (``StanceLeg``). In
stance the command is the paper's sum τ_r = τ_d + τ_c, by default without τ_c's inertial
term (``ImpedanceLaw`` says why, and what the options are).
Which model applies, swing or stance, is the gait phase the shoe's load cells give (heel
strike to toe off: stance), never the simulator's contact state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

G_ACC = 9.81  # m/s²


@dataclass(frozen=True)
class Link:
    mass: float  # kg
    length: float  # m, proximal to distal joint
    com: float  # m, proximal joint to centre of mass
    inertia: float  # kg m², about the centre of mass


@dataclass(frozen=True)
class SwingLeg:
    """Two-link swing model of eq. 22 (defaults: a 70 kg adult plus exoskeleton segments)."""

    thigh: Link = Link(8.5, 0.42, 0.18, 0.15)
    shank: Link = Link(4.5, 0.43, 0.25, 0.08)
    friction: float = 0.0  # b_f, N m s/rad
    g: float = G_ACC
    #: the drives' reflected rotor inertia N²J (kg m²) added to each joint's own diagonal of
    #: H (hip, knee): the rotor turns N times the joint's relative rate (at the knee this
    #: neglects the thigh's own rotation, N times smaller)
    reflected: tuple[float, float] = (0.0, 0.0)

    def matrices(self, q: np.ndarray, dq: np.ndarray) -> tuple[np.ndarray, ...]:
        """H(q), C(q, q̇), G(q) in the flexion coordinates (eq. 22)."""
        t, s = self.thigh, self.shank
        a1, p2 = q[0], -q[1]  # absolute thigh angle, shank relative angle (ccw)
        d1, dp2 = dq[0], -dq[1]
        c2, s2 = math.cos(p2), math.sin(p2)
        h11 = (
            t.inertia
            + s.inertia
            + t.mass * t.com**2
            + s.mass * (t.length**2 + s.com**2 + 2 * t.length * s.com * c2)
        )
        h12 = s.inertia + s.mass * (s.com**2 + t.length * s.com * c2)
        h22 = s.inertia + s.mass * s.com**2
        h = s.mass * t.length * s.com * s2
        H = np.array([[h11, h12], [h12, h22]])
        C = np.array([[-h * dp2, -h * (d1 + dp2)], [h * d1, 0.0]])
        g1 = self.g * (
            (t.mass * t.com + s.mass * t.length) * math.sin(a1) + s.mass * s.com * math.sin(a1 + p2)
        )
        g2 = self.g * s.mass * s.com * math.sin(a1 + p2)
        Gv = np.array([g1, g2])
        T = np.diag([1.0, -1.0])  # (a1, φ2) -> (hip, knee flexion)
        Hq = T @ H @ T
        if self.reflected != (0.0, 0.0):
            Hq = Hq + np.diag(self.reflected)
        return Hq, T @ C @ T, T @ Gv

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        """τ_c of eq. 22 (N m)."""
        H, C, Gv = self.matrices(q, dq)
        return H @ ddq + C @ dq + Gv + self.friction * np.asarray(dq)


def _cross(r: np.ndarray, f: np.ndarray) -> float:
    """z component of the planar r × f (N m)."""
    return float(r[0] * f[1] - r[1] * f[0])


@dataclass(frozen=True)
class StanceLeg:
    """Three-rod stance model of eq. 22: the ankle pinned, shank and thigh links (``Link``:
    proximal joint = the upper one, the knee for the shank, the hip for the thigh) and the
    upper body, a point mass ``upper_com`` m above the hip that does not rotate (module doc).

    ``foot`` (kg) is the mass below the ankle (shoe, foot) that the load cells also carry;
    ``max_carried`` (kg) bounds the upper body's mass: everything of the wearer and the
    exoskeleton but this leg (the load cells read more than the body weight at a hard heel
    strike, inertia that the model's own accelerations account for)."""

    thigh: Link
    shank: Link
    upper_com: float  # m, hip to the upper body's centre of mass
    foot: float  # kg
    max_carried: float  # kg
    friction: float = 0.0  # b_f, N m s/rad
    g: float = G_ACC
    #: the total weight (N) the two shoes carry; set: the upper rod is a fixed mass
    #: (``max_carried``, the exo's backpack frame) of which this leg carries the share its
    #: shoe's load is of that weight (``carried_mass``)
    share_of: float | None = None
    reflected: tuple[float, float] = (0.0, 0.0)  # N²J (kg m²) per joint, as ``SwingLeg``

    def carried_mass(self, load: float) -> float:
        """The upper rod's mass (kg) from the shoe's vertical load (N).

        Without ``share_of`` (the wearer-carrying model): quasi-statically the ground carries
        everything above the foot, F = g (m_foot + m_shank + m_thigh + m_U), so m_U = F/g −
        (m_foot + m_shank + m_thigh), within [0, max_carried]. With it (the exoskeleton's
        own model): m_U = max_carried · F / share_of within [0, max_carried], the leg's share
        of the frame in double support, all of it in single support."""
        if self.share_of is not None:
            return self.max_carried * min(max(load / self.share_of, 0.0), 1.0)
        m = load / self.g - self.foot - self.shank.mass - self.thigh.mass
        return min(max(m, 0.0), self.max_carried)

    def inverse_dynamics(
        self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray, carried: float
    ) -> np.ndarray:
        """τ_c of eq. 22 (hip, knee; N m, flexion positive) with ``carried`` kg above the hip.

        World frame x forward, y up, ankle at the origin; absolute link angles from the
        downward vertical, forward positive: thigh a1 = q_hip (the upper body is upright),
        shank a2 = q_hip − q_knee; u(a) = (sin a, −cos a) points from a link's upper joint to
        its lower one. Newton-Euler from the top: the hip's force on the upper body
        F_H = m_U (p̈_H − g⃗), its torque τ_hip = d_U F_H,x (what keeps it from rotating);
        the thigh: F_K = m_t (p̈_T − g⃗) + F_H, τ_knee = I_t ä1 − τ_hip + (p_H − p_T) × F_H
        − (p_K − p_T) × F_K. Viscous friction b_f q̇ is added as in the swing model."""
        t, s = self.thigh, self.shank
        a1, a2 = q[0], q[0] - q[1]
        d1, d2 = dq[0], dq[0] - dq[1]
        dd1, dd2 = ddq[0], ddq[0] - ddq[1]
        u1 = np.array([math.sin(a1), -math.cos(a1)])
        u2 = np.array([math.sin(a2), -math.cos(a2)])
        n1, n2 = np.array([-u1[1], u1[0]]), np.array([-u2[1], u2[0]])  # du/da
        acc1 = dd1 * n1 - d1 * d1 * u1  # ü of the thigh's direction
        acc2 = dd2 * n2 - d2 * d2 * u2
        p_k = -s.length * u2  # knee; the ankle is the origin
        p_h = p_k - t.length * u1
        p_t = p_h + t.com * u1  # thigh COM
        a_k = -s.length * acc2
        a_h = a_k - t.length * acc1
        a_t = a_h + t.com * acc1
        up = np.array([0.0, self.g])  # −g⃗
        f_h = carried * (a_h + up)
        tau_hip = self.upper_com * f_h[0]
        f_k = t.mass * (a_t + up) + f_h
        tau_knee = t.inertia * dd1 - tau_hip + _cross(p_h - p_t, f_h) - _cross(p_k - p_t, f_k)
        tau = np.array([tau_hip, tau_knee]) + self.friction * np.asarray(dq)
        if self.reflected != (0.0, 0.0):
            tau = tau + np.asarray(self.reflected) * np.asarray(ddq, float)
        return tau


def combined(wearer: Link, exo: Link) -> Link:
    """One rigid link of a wearer's segment and the exoskeleton link strapped to it (same
    proximal joint): masses add, the COM is the mass-weighted one, inertias about it by the
    parallel-axis theorem; the length is the wearer's."""
    m = wearer.mass + exo.mass
    c = (wearer.mass * wearer.com + exo.mass * exo.com) / m
    i = wearer.inertia + wearer.mass * (wearer.com - c) ** 2
    i += exo.inertia + exo.mass * (exo.com - c) ** 2
    return Link(m, wearer.length, c, i)


@dataclass(frozen=True)
class ImpedanceLaw:
    """Eq. 21 target (per joint M, B, K) with eq. 22's compensation (see module doc).

    Swing: the target imposed through the swing model, τ_r = H q̈_ref + C q̇ + G + τ_f with
    q̈_ref = q̈_d + M⁻¹(B ė + K e) (the leg's own closed loop is eq. 21's). Stance (a stance
    load given): the paper's sum τ_r = τ_d + τ_c, τ_d = M(q̈_d − q̈) + B ė + K e (eq. 21, q̈
    the measured acceleration; None: 0, i.e. M q̈_d alone) and τ_c the stance model,
    C q̇ + G + τ_f, with its inertial term H q̈ as ``stance_inertia`` says: off (False), along
    the reference (True / "reference": H q̈_d) or at the measured q̈ ("measured": eq. 22
    literally). ``stance_form: "model"`` imposes the target through the stance model as in
    swing instead (no measured q̈).

    Why the defaults (measured on the sim leg, ``benchmarks/leg_impedance_terms.py``,
    docs/seed002.md): with the wearer-carrying model the stance H moves the whole body (up to
    ~40 N m s²/rad at the knee), so H M⁻¹ K (the swing form) would turn the 10 N m/rad
    target into hundreds and H q̈ would feed a delayed acceleration back through that H; with
    the exo's own model the stance H is small but its knee row is not a mass matrix's (the
    pinned ankle's torque is not modelled: ≈ (3.3, −1.5) N m s²/rad), which makes the model
    form a negative stiffness at the knee, and "measured" gives no fewer limited ticks. The
    measured-q̈ part of eq. 21 itself, −M q̈, is acceleration feedback of gain M = 1 kg m²
    through a delayed, low-passed estimate: a pure delay would make it unstable for any
    delay once M exceeds the driven inertia J (J ẍ + M ẍ(t − τ) = …: roots e^{−sτ} = −J/M);
    the estimate's low-pass lowers that bound (on a bare link at 100 Hz: unstable below J ≈
    0.59 kg m² with the 20 Hz estimate, 0.92 with 40 Hz, 0.09 with 5 Hz, whose 50 ms lag
    instead puts −M q̈ out of phase with M q̈_d). The exo's knee drives J ≈ 0.28 (its shank
    link and rotor; the wearer's limb is coupled through the cuff), and in the sessions the
    stance command oscillates at 9-17 Hz, bounded by the drive's ±25 N m.
    ``gait_impedance`` drops it."""

    leg: SwingLeg = SwingLeg()
    M: float = 1.0
    B: float = 5.0
    K: float = 10.0
    stance: StanceLeg | None = None
    #: τ_c's inertial term H q̈ in stance: "none" (False), "reference" (True: H q̈_d) or
    #: "measured" (H q̈ at the measured q̈: the paper's sum literally)
    stance_inertia: bool | str = False
    #: the stance law: "sum" (the paper's τ_d + τ_c above) or "model" (the swing form through
    #: the stance model, τ_r = H q̈_ref + C q̇ + G + τ_f: no measured q̈; ``stance_inertia``
    #: does not apply)
    stance_form: str = "sum"

    def _stance_acc(self, ddqd: np.ndarray, acc: np.ndarray) -> np.ndarray:
        mode = self.stance_inertia
        if mode is True or mode == "reference":
            return np.asarray(ddqd, float)
        if mode == "measured":
            return acc
        return np.zeros(2)

    def torque(
        self,
        qd: np.ndarray,
        dqd: np.ndarray,
        ddqd: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray,
        stance_load: float | None = None,
        ddq: np.ndarray | None = None,
    ) -> np.ndarray:
        """τ_r (N m); ``stance_load``: the shoe's load (N) in stance, None in swing; ``ddq``:
        the measured acceleration (rad/s², stance only; None: 0)."""
        if stance_load is None or self.stance is None:
            ddq_ref = ddqd + (self.B * (dqd - dq) + self.K * (qd - q)) / self.M
            return self.leg.inverse_dynamics(q, dq, ddq_ref)
        carried = self.stance.carried_mass(stance_load)
        if self.stance_form == "model":
            ddq_ref = ddqd + (self.B * (dqd - dq) + self.K * (qd - q)) / self.M
            return self.stance.inverse_dynamics(q, dq, ddq_ref, carried)
        acc = np.zeros(2) if ddq is None else np.asarray(ddq, float)
        tau_d = self.M * (ddqd - acc) + self.B * (dqd - dq) + self.K * (qd - q)
        return tau_d + self.stance.inverse_dynamics(q, dq, self._stance_acc(ddqd, acc), carried)

    def terms(
        self,
        qd: np.ndarray,
        dqd: np.ndarray,
        ddqd: np.ndarray,
        q: np.ndarray,
        dq: np.ndarray,
        stance_load: float | None = None,
        ddq: np.ndarray | None = None,
    ) -> dict[str, np.ndarray]:
        """``torque``'s command split into its terms (N m per joint; they sum to it up to
        rounding): ``K`` and ``B`` the stiffness and damping parts of eq. 21, ``M`` its
        inertial part, ``c`` eq. 22's compensation. Swing (the target through the model):
        K = H M⁻¹ K e, B = H M⁻¹ B ė, M = H q̈_d, c = C q̇ + G + τ_f. Stance (the paper's sum):
        K = K e, B = B ė, M = M (q̈_d − q̈), c = τ_c (with H q̈ as ``stance_inertia`` says);
        stance ``stance_form: model``: as swing with the stance model's H, C q̇ + G."""
        e, de = np.asarray(qd) - q, np.asarray(dqd) - dq
        if stance_load is None or self.stance is None:
            H, C, Gv = self.leg.matrices(q, dq)
            c = C @ dq + Gv + self.leg.friction * np.asarray(dq)
            return {
                "K": H @ (self.K * e) / self.M,
                "B": H @ (self.B * de) / self.M,
                "M": H @ np.asarray(ddqd, float),
                "c": c,
            }
        carried = self.stance.carried_mass(stance_load)
        if self.stance_form == "model":
            st, zero = self.stance, np.zeros(2)
            base = st.inverse_dynamics(q, zero, zero, carried)  # G

            def h(x: np.ndarray) -> np.ndarray:  # H x (the model is linear in q̈)
                return st.inverse_dynamics(q, zero, np.asarray(x, float), carried) - base

            return {
                "K": h(self.K * e / self.M),
                "B": h(self.B * de / self.M),
                "M": h(ddqd),
                "c": st.inverse_dynamics(q, dq, zero, carried),
            }
        acc = np.zeros(2) if ddq is None else np.asarray(ddq, float)
        acc_c = self._stance_acc(ddqd, acc)
        return {
            "K": self.K * e,
            "B": self.B * de,
            "M": self.M * (np.asarray(ddqd, float) - acc),
            "c": self.stance.inverse_dynamics(q, dq, acc_c, carried),
        }


def step_response(
    t: np.ndarray, step: float, M: float = 1.0, B: float = 5.0, K: float = 10.0
) -> np.ndarray:
    """Analytic q(t) of M q̈ + B q̇ + K q = K·step from rest at 0 (under-, critically or
    over-damped)."""
    wn = math.sqrt(K / M)
    z = B / (2.0 * math.sqrt(M * K))
    t = np.asarray(t, float)
    if z < 1.0:
        wd = wn * math.sqrt(1 - z * z)
        x = np.exp(-z * wn * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z) * np.sin(wd * t))
    elif z == 1.0:
        x = np.exp(-wn * t) * (1 + wn * t)
    else:
        r = wn * math.sqrt(z * z - 1)
        s1, s2 = -z * wn + r, -z * wn - r
        x = (s2 * np.exp(s1 * t) - s1 * np.exp(s2 * t)) / (s2 - s1)
    return step * (1.0 - x)


#: Winter Fig. 4.1: the hip (greater trochanter) at 0.530 H and the shoulder at 0.818 H; the
#: HAT's COM (Table 4.1: 0.678 M, 0.626 of that length from the shoulder) lies 0.374 of the
#: 0.288 H between them above the hip, 0.108 H (with the legs' COM it puts the whole body's
#: at 0.55 H, as measured).
UPPER_COM_FRACTION = 0.374 * (0.818 - 0.530)


def exo_rod(mass: float, length: float) -> Link:
    """An exoskeleton link as a uniform rod along the wearer's segment (COM at L/2)."""
    return Link(mass, length, length / 2, mass * length**2 / 12)


def _winter(name: str, body_mass: float, height: float) -> Link:
    from exokit_models.anthropometry import winter_segment

    w = winter_segment(name, body_mass, height)
    return Link(w.mass, w.length, w.com, w.i_com)


def leg_models(
    body_mass: float,
    height: float,
    exo_thigh: float,
    exo_shank: float,
    backpack: float,
    friction: float = 0.0,
    upper_com_fraction: float = UPPER_COM_FRACTION,
) -> tuple[SwingLeg, StanceLeg]:
    """Eq. 22's swing and stance models of one leg from what a rig knows: the wearer's body
    mass (kg) and height (m) through Winter's Table 4.1, and the exoskeleton's own link
    masses (kg; uniform rods as long as the wearer's segments, the backpack on the trunk).

    Swing: thigh + exo thigh, shank and foot + exo shank, hanging from the hip. Stance: shank
    + exo shank and thigh + exo thigh above the pinned ankle (the foot is on the ground), the
    upper body at ``upper_com_fraction`` × height above the hip, carrying at most the rest of
    the body: the trunk, head and arms, the backpack and the other leg with its exo links."""
    th = _winter("thigh", body_mass, height)
    sh = _winter("shank", body_mass, height)
    sh_ft = _winter("shank_foot", body_mass, height)
    foot = _winter("foot", body_mass, height).mass
    thigh = combined(th, exo_rod(exo_thigh, th.length))
    swing = SwingLeg(thigh, combined(sh_ft, exo_rod(exo_shank, sh.length)), friction)
    stance_shank = combined(sh, exo_rod(exo_shank, sh.length))
    total = body_mass + backpack + 2 * (exo_thigh + exo_shank)
    rest = total - (foot + stance_shank.mass + thigh.mass)
    stance = StanceLeg(thigh, stance_shank, upper_com_fraction * height, foot, rest, friction)
    return swing, stance


def exo_models(
    thigh: Link,
    shank: Link,
    backpack: float,
    backpack_com: float,
    total_weight: float,
    reflected: float = 0.0,
    friction: float = 0.0,
) -> tuple[SwingLeg, StanceLeg]:
    """Eq. 22's swing and stance models of the exoskeleton's own leg (seed 002: "the dynamic
    model of the exoskeleton is required for this kind of impedance control"), from what its
    datasheet gives: the exo thigh and shank links (``Link``: mass kg, length m, COM m from
    the proximal joint, inertia kg m² about the COM), the backpack frame on the pelvis
    (``backpack`` kg, its COM ``backpack_com`` m above the hip axis) and the drives' reflected
    rotor inertia N²J (kg m², each joint). The wearer's segments are not in it: the wearer
    walks on their own muscles (the paper's assistive mode lets the user "actively deviate
    from the desired trajectory to his comfortable way").

    Swing: the two exo links hanging from the hip. Stance: the exo shank, thigh and the
    backpack frame held upright (three rods) above the exo shank's lower end, pinned with the
    wearer's foot flat on the belt; this leg carries the frame's share its shoe's load is of
    ``total_weight`` (N, wearer and exo: ``StanceLeg.share_of``)."""
    rot = (reflected, reflected)
    swing = SwingLeg(thigh, shank, friction, reflected=rot)
    stance = StanceLeg(
        thigh, shank, backpack_com, 0.0, backpack, friction, share_of=total_weight, reflected=rot
    )
    return swing, stance
