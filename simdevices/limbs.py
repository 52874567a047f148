"""The person's limb for the simulated wearer: joints, muscles, bodies and kinematics.

``LimbModel`` holds joints (range, passive visco-elasticity with exponential end-stops),
lumped agonist/antagonist muscles (``exokit_sim.muscle``), bodies (Winter segments +
hand-held load) and their kinematics, from which ``gravity_load(q)`` (the torque the muscles
must supply to hold q, = dV/dq) and ``inertia(q)`` (diagonal of the joint-space mass matrix)
follow. Factories ``elbow_limb`` (seed 000), ``arm3_limb`` (seed 001), ``knee_limb``
(seed 003); docs/models.md sections B, C.

Angle conventions: elbow q = flexion from full extension with the upper arm vertical (so
gravity load = m g l sin q; seed 000 starts at 1.3 rad); knee q = shank angle from the
vertical, positive forward (extension), gravity load m g l sin q (seed 003 eq. 1);
arm3 q = (shoulder abduction, shoulder flexion, elbow flexion), 0 = arm hanging.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from exokit_models.passive_joint import WEARER_STOP_EXP_CAP, JointPassive
from exokit_sim.muscle import MuscleParams
from exokit_sim.musculoskeletal import (
    ARM26_ELBOW_EXTENSION,
    ARM26_ELBOW_FLEXION,
    ARM26_EXTENSOR_ARM,
    ARM26_FLEXOR_ARM,
    ELBOW_GRID,
    GAIT10_KNEE_EXTENSION,
    GAIT10_KNEE_EXTENSOR_ARM,
    GAIT10_KNEE_FLEXION,
    GAIT10_KNEE_FLEXOR_ARM,
    KNEE_GRID,
    TorqueAngle,
)
from exokit_sim.musculoskeletal_shoulder import (
    SHOULDER_ABDUCTION,
    SHOULDER_ABDUCTOR_ARM,
    SHOULDER_ADDUCTION,
    SHOULDER_ADDUCTOR_ARM,
    SHOULDER_EXTENSION,
    SHOULDER_EXTENSOR_ARM,
    SHOULDER_FLEXION,
    SHOULDER_FLEXOR_ARM,
    SHOULDER_GRID,
)
from exokit_sim.subjects import Subject, max_torques, segment

__all__ = ["Body", "JointSpec", "LimbModel", "arm3_limb", "elbow_limb", "knee_limb"]

G = 9.81  # m/s^2


@dataclass(frozen=True)
class JointSpec:
    """One joint: anatomical range and passive torque (docs/models.md defaults: K 1.5 N m/rad,
    B 0.2 N m s/rad mid-range, exponential end-stops, Riener & Edrich 1999 form [R])."""

    name: str
    q_min: float  # rad
    q_max: float  # rad
    q_rest: float = 0.0  # rad, passive neutral angle
    passive_k: float = 1.5  # N m/rad
    passive_b: float = 0.2  # N m s/rad
    stop_torque: float = 1.0  # N m at the range limit
    stop_slope: float = 10.0  # 1/rad

    @cached_property
    def passive_model(self) -> JointPassive:
        """The model layer's passive joint with these values (the wearer's exponent cap)."""
        return JointPassive.from_spec(self, stop_exp_cap=WEARER_STOP_EXP_CAP)

    def passive(self, q: float, qd: float) -> float:
        """Passive joint torque (N m) at angle q (rad) and velocity qd (rad/s)."""
        return self.passive_model.torque(q, qd)


@dataclass(frozen=True)
class Body:
    """A rigid body of the limb (segment or load). ``i_com`` about a transverse axis (kg m^2).
    ``moved_by[j]`` tells whether joint j moves it."""

    name: str
    mass: float
    i_com: float
    moved_by: tuple[bool, ...]


FK = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


class LimbModel:
    """A person's limb for the wearer's physics and internal model.

    ``fk(q)`` maps joint angles (..., n) to body COM positions (..., nb, 3) (m, z up),
    body long-axis directions (..., nb, 3) and joint axes (..., n, 3) in the world frame.
    """

    def __init__(
        self,
        name: str,
        joints: Sequence[JointSpec],
        muscles: Sequence[MuscleParams],
        bodies: Sequence[Body],
        fk: FK,
        load_mass: float = 0.0,
    ) -> None:
        self.name = name
        self.joints = tuple(joints)
        self.muscles = tuple(muscles)
        self.bodies = tuple(bodies)
        self.n = len(self.joints)
        self.fk = fk
        self.load_mass = load_mass
        self.joint_names = [j.name for j in self.joints]
        self.muscle_names = [m.name for m in self.muscles]
        for b in self.bodies:
            if len(b.moved_by) != self.n:
                raise ValueError(
                    f"LimbModel {name!r} body {b.name!r}.moved_by: expected {self.n} flags, "
                    f"found {len(b.moved_by)}"
                )
        self.pairs: list[tuple[int, int]] = []
        for j in range(self.n):
            ag = [i for i, m in enumerate(self.muscles) if m.joint == j and m.direction > 0]
            an = [i for i, m in enumerate(self.muscles) if m.joint == j and m.direction < 0]
            if len(ag) != 1 or len(an) != 1:
                raise ValueError(
                    f"LimbModel {name!r} joint {self.joints[j].name!r}: expected exactly one "
                    f"agonist (+) and one antagonist (-) muscle, found {len(ag)} and {len(an)}"
                )
            self.pairs.append((ag[0], an[0]))
        self._m = np.array([b.mass for b in self.bodies])
        self._i = np.array([b.i_com for b in self.bodies])
        self._moved = np.array([b.moved_by for b in self.bodies], dtype=float)  # (nb, n)

    def _q(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        a = np.asarray(q, dtype=float)
        if a.shape[-1:] != (self.n,):
            raise ValueError(
                f"LimbModel {self.name!r} q: expected last dimension {self.n}, "
                f"found shape {a.shape}"
            )
        return a

    def potential_energy(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        """Gravitational potential energy (J) at q (..., n), zero at the joint height."""
        pos, _, _ = self.fk(self._q(q))
        return G * np.sum(self._m * pos[..., 2], axis=-1)

    def _perturbed(self, qa: np.ndarray, h: float) -> np.ndarray:
        """q stacked with +-h steps per joint: shape (2n, ..., n)."""
        eye = np.eye(self.n) * h
        shape = (self.n,) + (1,) * (qa.ndim - 1) + (self.n,)
        d = eye.reshape(shape)
        return np.concatenate([qa[None] + d, qa[None] - d])

    def gravity_load(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        """Torque the muscles must supply to hold q static (N m), = dV/dq, shape like q.

        In I q'' = tau - gravity_load(q) this is the gravity term (central differences of
        the potential energy, step 1e-6 rad)."""
        qa = self._q(q)
        h = 1e-6
        v = self.potential_energy(self._perturbed(qa, h))  # (2n, ...)
        d = (v[: self.n] - v[self.n :]) / (2 * h)  # (n, ...)
        return np.moveaxis(d, 0, -1)

    def inertia(self, q: np.ndarray | Sequence[float]) -> np.ndarray:
        """Diagonal of the joint-space mass matrix (kg m^2) at q (..., n): translational part
        from COM Jacobians (central differences), rotational part I_com |axis x long-axis|^2."""
        qa = self._q(q)
        h = 1e-6
        n = self.n
        _, dirs, axes = self.fk(qa)
        pp, _, _ = self.fk(self._perturbed(qa, h))  # (2n, ..., nb, 3)
        out = np.empty(qa.shape)
        for j in range(n):
            v = (pp[j] - pp[n + j]) / (2 * h)  # (..., nb, 3)
            trans = np.sum(self._m * np.sum(v * v, axis=-1), axis=-1)
            ax = axes[..., j, :][..., None, :]
            perp = np.cross(ax, dirs)
            rot = np.sum(self._i * self._moved[:, j] * np.sum(perp * perp, axis=-1), axis=-1)
            out[..., j] = trans + rot
        return out

    def passive_torque(self, q: Sequence[float], qd: Sequence[float]) -> list[float]:
        """Passive joint torques (N m)."""
        return [jt.passive(q[i], qd[i]) for i, jt in enumerate(self.joints)]


def _planar_fk(lengths_com: Sequence[float], offset: float) -> FK:
    """FK of bodies on one link rotating about the y axis; angle from straight down."""
    d = np.asarray(lengths_com, dtype=float)

    def fk(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th = q[..., 0] + offset
        u = np.stack([np.sin(th), np.zeros_like(th), -np.cos(th)], axis=-1)  # (..., 3)
        pos = u[..., None, :] * d[:, None]
        dirs = np.broadcast_to(u[..., None, :], pos.shape)
        axes = np.broadcast_to(np.array([0.0, 1.0, 0.0]), (*q.shape[:-1], 1, 3))
        return pos, dirs, axes

    return fk


#: gait10dof18musc knee torque-angle curves, seated (exokit_sim.musculoskeletal).
_KNEE_EXTENSION_CURVE = TorqueAngle(KNEE_GRID, GAIT10_KNEE_EXTENSION)
_KNEE_FLEXION_CURVE = TorqueAngle(KNEE_GRID, GAIT10_KNEE_FLEXION)
#: Arm26 / Holzbaur et al. (2005) elbow torque-angle curves (exokit_sim.musculoskeletal).
_ELBOW_FLEXION_CURVE = TorqueAngle(ELBOW_GRID, ARM26_ELBOW_FLEXION)
_ELBOW_EXTENSION_CURVE = TorqueAngle(ELBOW_GRID, ARM26_ELBOW_EXTENSION)
#: MoBL-ARMS 4.1 shoulder muscles on the file's geometry (exokit_sim.musculoskeletal_shoulder).
_SHOULDER_CURVES = {
    "shoulder_abduction": (TorqueAngle(SHOULDER_GRID, SHOULDER_ABDUCTION), SHOULDER_ABDUCTOR_ARM),
    "shoulder_adduction": (TorqueAngle(SHOULDER_GRID, SHOULDER_ADDUCTION), SHOULDER_ADDUCTOR_ARM),
    "shoulder_flexion": (TorqueAngle(SHOULDER_GRID, SHOULDER_FLEXION), SHOULDER_FLEXOR_ARM),
    "shoulder_extension": (TorqueAngle(SHOULDER_GRID, SHOULDER_EXTENSION), SHOULDER_EXTENSOR_ARM),
}


def _shoulder_muscle(
    name: str, joint: int, direction: int, action: str, mt: dict[str, float]
) -> MuscleParams:
    """One lumped shoulder muscle: the subject's peak torque for ``action``, the shoulder
    model's torque-angle curve and its stiffness-weighted moment arm at the peak."""
    curve, arms = _SHOULDER_CURVES[action]
    return MuscleParams(
        name,
        joint,
        direction,
        mt[action],
        arms[SHOULDER_GRID.index(curve.q_peak)],
        q_opt=curve.q_peak,
        omega_max=20.0,
        torque_angle=curve,
    )


def _elbow_muscles(mt: dict[str, float], joint: int) -> list[MuscleParams]:
    """Lumped elbow flexors ("biceps") and extensors ("triceps"): the subject's peak torques,
    Arm26's torque-angle curves, and Arm26's stiffness-weighted moment arm at the peak
    (flexors 4.0 cm, extensors 2.4 cm; Selen et al. 2009 use 3.16 / 2.67 cm)."""
    fl, ex = _ELBOW_FLEXION_CURVE, _ELBOW_EXTENSION_CURVE
    r_fl = ARM26_FLEXOR_ARM[ELBOW_GRID.index(fl.q_peak)]
    r_ex = ARM26_EXTENSOR_ARM[ELBOW_GRID.index(ex.q_peak)]
    return [
        MuscleParams(
            "biceps",
            joint,
            +1,
            mt["elbow_flexion"],
            r_fl,
            q_opt=fl.q_peak,
            omega_max=25.0,
            torque_angle=fl,
        ),
        MuscleParams(
            "triceps",
            joint,
            -1,
            mt["elbow_extension"],
            r_ex,
            q_opt=ex.q_peak,
            omega_max=25.0,
            torque_angle=ex,
        ),
    ]


def elbow_limb(
    subject: Subject,
    load_mass: float = 2.5,
    load_distance: float | None = None,
    upper_arm_elevation: float = 0.0,
) -> LimbModel:
    """Forearm + hand about the elbow with a hand-held load (seed 000: 2.5 kg default,
    3.75 kg heavy). Winter forearm+hand; load at forearm length + hand COM (~0.35 m).

    ``upper_arm_elevation`` (rad) tilts the upper arm forward from vertical; the gravity
    load is then m g l sin(q + elevation)."""
    fh = segment(subject, "forearm_hand")
    fa = segment(subject, "forearm")
    hand = segment(subject, "hand")
    if load_distance is None:
        load_distance = fa["length"] + 0.506 * hand["length"]
    if load_mass < 0 or load_distance <= 0:
        raise ValueError(
            f"elbow_limb: expected load_mass >= 0 kg and load_distance > 0 m, found "
            f"{load_mass}, {load_distance}"
        )
    mt = max_torques(subject)
    muscles = [
        *_elbow_muscles(mt, 0),
    ]
    bodies = [
        Body("forearm_hand", fh["mass"], fh["i_com"], (True,)),
        Body("load", load_mass, 0.0, (True,)),
    ]
    joints = [JointSpec("elbow", 0.0, 2.9, q_rest=1.4)]
    return LimbModel(
        "elbow",
        joints,
        muscles,
        bodies,
        _planar_fk([fh["com"], load_distance], upper_arm_elevation),
        load_mass,
    )


def knee_limb(subject: Subject, load_mass: float = 0.0) -> LimbModel:
    """Shank + foot about the knee, seated swing (seed 003 eq. 1); optional ankle load."""
    sf = segment(subject, "shank_foot")
    sh = segment(subject, "shank")
    mt = max_torques(subject)
    ex, fl = _KNEE_EXTENSION_CURVE, _KNEE_FLEXION_CURVE
    muscles = [  # gait10dof18musc torque-angle curves, moment arms at the peak (3.9 / 2.9 cm)
        MuscleParams(
            "quadriceps",
            0,
            +1,
            mt["knee_extension"],
            GAIT10_KNEE_EXTENSOR_ARM[KNEE_GRID.index(ex.q_peak)],
            q_opt=ex.q_peak,
            omega_max=30.0,
            torque_angle=ex,
        ),
        MuscleParams(
            "hamstrings",
            0,
            -1,
            mt["knee_flexion"],
            GAIT10_KNEE_FLEXOR_ARM[KNEE_GRID.index(fl.q_peak)],
            q_opt=fl.q_peak,
            omega_max=30.0,
            torque_angle=fl,
        ),
    ]
    bodies = [
        Body("shank_foot", sf["mass"], sf["i_com"], (True,)),
        Body("load", load_mass, 0.0, (True,)),
    ]
    # Seated: knee flexed 90 deg when the shank hangs; range -0.6 (tucked) .. 1.5 (extended).
    joints = [JointSpec("knee", -0.6, 1.5, q_rest=0.0, passive_k=2.0, passive_b=0.3)]
    return LimbModel(
        "knee", joints, muscles, bodies, _planar_fk([sf["com"], sh["length"]], 0.0), load_mass
    )


def _rx(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2
    )


def _ry(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2
    )


def arm3_limb(subject: Subject, load_mass: float = 4.0) -> LimbModel:
    """Upper arm + forearm/hand with a 4 kg hand-held weight (seed 001): joints shoulder
    abduction (medial deltoid / adductors), shoulder flexion (anterior / posterior deltoid),
    elbow flexion (biceps / triceps). World frame x forward, y lateral, z up; R =
    Rx(abduction) Ry(-flexion); elbow flexes about the upper arm's lateral axis."""
    ua = segment(subject, "upper_arm")
    fh = segment(subject, "forearm_hand")
    fa = segment(subject, "forearm")
    hand = segment(subject, "hand")
    d_load = fa["length"] + 0.506 * hand["length"]
    lu = ua["length"]
    mt = max_torques(subject)
    muscles = [  # Holzbaur et al. (2005) shoulder muscles, lumped per action
        _shoulder_muscle("medial_deltoid", 0, +1, "shoulder_abduction", mt),
        _shoulder_muscle("latissimus_dorsi", 0, -1, "shoulder_adduction", mt),
        _shoulder_muscle("anterior_deltoid", 1, +1, "shoulder_flexion", mt),
        _shoulder_muscle("posterior_deltoid", 1, -1, "shoulder_extension", mt),
        *_elbow_muscles(mt, 2),
    ]
    bodies = [
        Body("upper_arm", ua["mass"], ua["i_com"], (True, True, False)),
        Body("forearm_hand", fh["mass"], fh["i_com"], (True, True, True)),
        Body("load", load_mass, 0.0, (True, True, True)),
    ]
    down = np.array([0.0, 0.0, -1.0])
    ey = np.array([0.0, 1.0, 0.0])
    ex = np.array([1.0, 0.0, 0.0])

    def fk(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ra = _rx(q[..., 0])
        r = ra @ _ry(-q[..., 1])
        u = r @ down
        e = q[..., 2]
        f_local = np.stack([np.sin(e), np.zeros_like(e), -np.cos(e)], -1)
        f = np.einsum("...ij,...j->...i", r, f_local)
        elbow = lu * u
        pos = np.stack([ua["com"] * u, elbow + fh["com"] * f, elbow + d_load * f], -2)
        dirs = np.stack([u, f, f], -2)
        axes = np.stack([np.broadcast_to(ex, u.shape), ra @ ey, r @ ey], -2)
        return pos, dirs, axes

    joints = [
        JointSpec("shoulder_abduction", -0.2, 2.0, q_rest=0.1),
        JointSpec("shoulder_flexion", -0.6, 2.5, q_rest=0.1),
        JointSpec("elbow", 0.0, 2.6, q_rest=1.2),
    ]
    return LimbModel("arm3", joints, muscles, bodies, fk, load_mass)
