"""The shoulder muscles behind arm3's lumped shoulder agonists and antagonists.

Muscle parameters (max isometric force F0, optimal fibre length and pennation at optimum;
the tendon slack length is refitted to these paths, ``slack_length``) are MoBL-ARMS 4.1's
(Saul et al. 2015, built on Holzbaur, Murray & Delp 2005, Ann Biomed Eng 33:829, the model
OpenSim's Arm26 is cut from), read from its file ``MOBL_ARMS_41.osim`` [V: repository
aikkala/user-in-the-box, path UIB/envs/mobl_arms/models/MOBL_ARMS_41.osim, commit
edc205d70577b3b3af832da2af494d71bf03bedc; the numbers and the table of them beside the
values transcribed before are in ``exokit_sim.musculoskeletal_mobl``]: the three deltoid
parts (DELT1 anterior, DELT2 middle, DELT3 posterior), supraspinatus, clavicular pectoralis
major (PECM1), latissimus dorsi (LAT1-3 lumped: the three compartments' forces summed, their
fibre lengths averaged), teres major and coracobrachialis.

Geometry. The full Holzbaur model file is not in ``../shared``; the paths here are straight
lines from an origin on the thorax / scapula / clavicle to an insertion on the humerus,
wrapping over a sphere of the humeral head's radius (24 mm; Iannotti et al. 1992, J Bone
Joint Surg Am 74:491 [R]) when the straight line would cut through it. The attachment points are
placed at their anatomical landmarks relative to the glenohumeral centre (m, arm hanging,
x forward, y lateral, z up; the wearer's frame): an assumption, not Holzbaur's coordinates.
The moment arm is the virtual-work one, r = -dL/dq (An et al. 1984), the same definition
OpenSim's ``computeMomentArm`` uses; ``tests/test_musculoskeletal_shoulder.py`` checks this
path code against OpenSim on Arm26's BICshort, whose shoulder path is points only.

Force. Per muscle the fibre-tendon equilibrium at activation 1 (Thelen 2003 curves, as in
OpenSim's Thelen2003Muscle: active force-length exp(-(l-1)^2/0.45), passive
(exp(4 (l-1)/0.6) - 1)/(exp(4) - 1), tendon strain 0.033 at F0, constant-thickness pennation);
the active tendon force (at activation 1 minus at 0, as the knee's tables: the passive joint
torque is the wearer's ``JointSpec``) times the moment arm, summed over the muscles whose
moment arm has the joint's sign, gives the max isometric torque of the lumped agonist /
antagonist over the range (``SHOULDER_*`` tables; ``compute_shoulder_tables`` recomputes
them). Flexion / extension are taken with the arm in the sagittal plane (abduction 0),
abduction / adduction in the coronal plane (flexion 0).

Against measured strength: the flexion table gives 70.5 N m at 45 deg and 50.4 N m with the
arm at the side, where young men measure 68.6 and 89.9 N m static ("Dynamic shoulder flexion
strength for use in occupational risk analysis and clinical assessment", 26 men, KIN-COM,
seated): within 3 % at 45 deg (the fibres' optimum is put at the arm-at-side posture,
``SLACK_REFERENCE_POSTURE``, the better of the candidates 0-0.8 rad against that value), but
44 % low at 0 deg - the landmark deltoid's flexion moment arm grows with flexion (3 -> 4.6 cm
over 0-0.7 rad), the measured strength falls. arm3's reach (0.05 -> 0.7 rad) lies between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from exokit_sim.musculoskeletal import OsimMuscle
from exokit_sim.musculoskeletal_mobl import MOBL_ARMS_MUSCLES, lumped_latissimus

__all__ = [
    "HOLZBAUR_SHOULDER_MUSCLES",
    "HUMERAL_HEAD_RADIUS",
    "SHOULDER_ABDUCTION",
    "SHOULDER_ABDUCTOR_ARM",
    "SHOULDER_ADDUCTION",
    "SHOULDER_ADDUCTOR_ARM",
    "SHOULDER_EXTENSION",
    "SHOULDER_EXTENSOR_ARM",
    "SHOULDER_FLEXION",
    "SHOULDER_FLEXOR_ARM",
    "SHOULDER_GRID",
    "SHOULDER_PATHS",
    "MusclePath",
    "compute_shoulder_tables",
    "humerus_rotation",
    "moment_arms",
    "path_length",
    "tendon_force",
]

_D = math.pi / 180.0


def _mobl(name: str) -> OsimMuscle:
    """One of the eight muscles with MoBL-ARMS 4.1's parameters (musculoskeletal_mobl)."""
    f0, l_opt, l_ts, penn = lumped_latissimus() if name == "LAT" else MOBL_ARMS_MUSCLES[name]
    return OsimMuscle(name, f0, l_opt, l_ts, penn, "shoulder")


#: The eight muscles with MoBL-ARMS 4.1's parameters [V: MOBL_ARMS_41.osim, repository
#: aikkala/user-in-the-box, commit edc205d; exokit_sim.musculoskeletal_mobl, which keeps the
#: file's numbers and the table of them beside the values transcribed before]: F0 (N),
#: optimal fibre length (m), tendon slack length (m; the file's, unused by the landmark
#: tables: ``slack_length``), pennation (rad). LAT is LAT1+LAT2+LAT3 (290.5 + 317.5 + 189.0 N;
#: fibre, slack length and pennation averaged).
HOLZBAUR_SHOULDER_MUSCLES: tuple[OsimMuscle, ...] = tuple(
    _mobl(n) for n in ("DELT1", "DELT2", "DELT3", "SUPSP", "PECM1", "LAT", "TMAJ", "CORB")
)

#: Humeral-head radius (m): the sphere the deltoid and cuff paths wrap over.
HUMERAL_HEAD_RADIUS = 0.024


@dataclass(frozen=True)
class MusclePath:
    """Origin (trunk frame) and insertion (humerus frame, arm hanging), m from the
    glenohumeral centre, x forward, y lateral, z up; ``wraps``: over the humeral head."""

    name: str
    origin: tuple[float, float, float]
    insertion: tuple[float, float, float]
    wraps: bool = True


#: Landmark-placed paths (assumed; see the module docstring). Insertions: deltoid tuberosity
#: ~14 cm below the joint centre (DELT1 anterior, DELT3 posterior of it); greater tubercle
#: (SUPSP); crest of the greater tubercle (PECM1); floor / medial lip of the intertubercular
#: groove (LAT, TMAJ); medial mid-shaft (CORB).
SHOULDER_PATHS: dict[str, MusclePath] = {
    "DELT1": MusclePath("DELT1", (0.035, -0.015, 0.030), (0.010, 0.012, -0.140)),
    "DELT2": MusclePath("DELT2", (0.000, 0.025, 0.035), (0.003, 0.014, -0.140)),
    "DELT3": MusclePath("DELT3", (-0.050, -0.010, 0.030), (-0.005, 0.012, -0.140)),
    "SUPSP": MusclePath("SUPSP", (-0.030, -0.080, 0.035), (0.005, 0.022, 0.012)),
    "PECM1": MusclePath("PECM1", (0.060, -0.140, 0.020), (0.015, 0.010, -0.060), wraps=False),
    "LAT": MusclePath("LAT", (-0.100, -0.150, -0.330), (0.010, 0.000, -0.050), wraps=False),
    "TMAJ": MusclePath("TMAJ", (-0.085, -0.120, -0.150), (0.010, -0.005, -0.050), wraps=False),
    "CORB": MusclePath("CORB", (0.030, -0.025, 0.000), (0.000, -0.010, -0.140), wraps=False),
}


def humerus_rotation(abduction: float, flexion: float) -> list[list[float]]:
    """Rotation of the humerus, R = Rx(abduction) Ry(-flexion) (``limbs.arm3_limb``)."""
    ca, sa = math.cos(abduction), math.sin(abduction)
    cf, sf = math.cos(-flexion), math.sin(-flexion)
    rx = [[1.0, 0.0, 0.0], [0.0, ca, -sa], [0.0, sa, ca]]
    ry = [[cf, 0.0, sf], [0.0, 1.0, 0.0], [-sf, 0.0, cf]]
    return [[sum(rx[i][k] * ry[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def _norm(v: tuple[float, ...] | list[float]) -> float:
    return math.sqrt(sum(x * x for x in v))


def wrapped_length(o: list[float], i: list[float], radius: float) -> float:
    """Shortest path from ``o`` to ``i`` not entering a sphere of ``radius`` at the origin:
    the straight line if it clears the sphere, else tangent - great-circle arc - tangent
    (the path lies in the plane through o, i and the centre)."""
    d = [b - a for a, b in zip(o, i, strict=True)]
    dd = sum(x * x for x in d)
    t = -sum(a * b for a, b in zip(o, d, strict=True)) / dd if dd > 0 else 0.0
    if not 0.0 < t < 1.0:
        return math.sqrt(dd)
    closest = [a + t * b for a, b in zip(o, d, strict=True)]
    if _norm(closest) >= radius:
        return math.sqrt(dd)
    ro, ri = _norm(o), _norm(i)
    cos_oi = sum(a * b for a, b in zip(o, i, strict=True)) / (ro * ri)
    theta = math.acos(max(-1.0, min(1.0, cos_oi)))
    arc = theta - math.acos(radius / ro) - math.acos(radius / ri)
    return (
        math.sqrt(ro * ro - radius * radius)
        + math.sqrt(ri * ri - radius * radius)
        + radius * max(arc, 0.0)
    )


def path_length(path: MusclePath, abduction: float, flexion: float) -> float:
    """Musculotendon length (m) of ``path`` at the shoulder angles (rad)."""
    r = humerus_rotation(abduction, flexion)
    ins = [sum(r[k][j] * path.insertion[j] for j in range(3)) for k in range(3)]
    org = list(path.origin)
    if path.wraps:
        return wrapped_length(org, ins, HUMERAL_HEAD_RADIUS)
    return _norm([b - a for a, b in zip(org, ins, strict=True)])


def moment_arms(path: MusclePath, abduction: float, flexion: float) -> tuple[float, float]:
    """Virtual-work moment arms -dL/dq (m) about abduction and flexion (central differences,
    1 mrad): > 0 abducts / flexes."""
    h = 1e-3
    r_ab = -(path_length(path, abduction + h, flexion) - path_length(path, abduction - h, flexion))
    r_fl = -(path_length(path, abduction, flexion + h) - path_length(path, abduction, flexion - h))
    return r_ab / (2 * h), r_fl / (2 * h)


def _active_fl(lf: float) -> float:
    return math.exp(-((lf - 1.0) ** 2) / 0.45)


def _passive_fl(lf: float) -> float:
    return (math.exp(4.0 * (lf - 1.0) / 0.6) - 1.0) / (math.exp(4.0) - 1.0) if lf > 1.0 else 0.0


#: Posture (abduction, flexion; rad) at which a muscle's fibres are at optimal length: the
#: tendon slack length is refitted to the assumed paths there (``slack_length``).
SLACK_REFERENCE_POSTURE = (0.0, 0.0)


def slack_length(m: OsimMuscle) -> float:
    """Tendon slack length (m) for these paths: the musculotendon length at
    SLACK_REFERENCE_POSTURE less the optimal fibre length along the tendon. Holzbaur's own
    slack lengths belong to Holzbaur's paths; refitted to these (DELT1 0.083 m against
    Holzbaur's 0.093, DELT2 0.071 / 0.110, DELT3 0.047 / 0.038, LAT 0.099 / 0.146), while F0,
    optimal fibre length and pennation, which set the force and its spread over the range,
    are Holzbaur's."""
    l_ref = path_length(SHOULDER_PATHS[m.name], *SLACK_REFERENCE_POSTURE)
    return l_ref - m.optimal_fiber_length * math.cos(m.pennation_angle)


def tendon_force(
    m: OsimMuscle, l_mt: float, activation: float, slack: float | None = None
) -> float:
    """Static fibre-tendon equilibrium (Thelen 2003 curves, linear tendon of strain 0.033 at
    F0, constant-thickness pennation): the tendon force (N) at musculotendon length ``l_mt``
    (tendon slack ``slack``, default the muscle's own)."""
    lts = m.tendon_slack_length if slack is None else slack
    h = m.optimal_fiber_length * math.sin(m.pennation_angle)  # fibre "thickness"
    f_t = 0.5  # normalised tendon force, fixed-point iteration
    for _ in range(60):
        l_t = lts * (1.0 + 0.033 * f_t)
        along = max(l_mt - l_t, 1e-4)  # fibre length projected on the tendon
        lf = math.sqrt(along * along + h * h)
        cos_a = along / lf
        lfn = lf / m.optimal_fiber_length
        f_new = (activation * _active_fl(lfn) + _passive_fl(lfn)) * cos_a
        f_t = 0.5 * f_t + 0.5 * f_new
    return f_t * m.max_isometric_force


#: Shoulder angles of the tables (rad): -0.4, -0.3, ..., 2.0 (flexion) / abduction.
SHOULDER_GRID: tuple[float, ...] = tuple(round(-0.4 + 0.1 * i, 1) for i in range(25))


# fmt: off
#: Max isometric active shoulder flexion torque (abduction 0) over SHOULDER_GRID (N m).
SHOULDER_FLEXION: tuple[float, ...] = (
    41.10, 42.30, 45.20, 48.72, 52.55, 58.10, 62.81, 66.65, 69.72, 71.83, 72.93, 73.01, 72.09,
    70.23, 67.50, 65.60, 63.86, 60.00, 55.45, 50.54, 45.57, 41.71, 38.72, 35.76, 32.85,
)
#: Max isometric active shoulder extension torque (abduction 0) (N m).
SHOULDER_EXTENSION: tuple[float, ...] = (
    26.06, 27.49, 28.76, 29.49, 30.41, 33.35, 35.90, 38.00, 39.62, 40.91, 42.25, 43.06, 43.33,
    42.95, 41.20, 37.64, 36.67, 35.37, 33.79, 31.97, 30.10, 28.93, 28.12, 27.20, 26.18,
)
#: Max isometric active shoulder abduction torque (flexion 0) (N m).
SHOULDER_ABDUCTION: tuple[float, ...] = (
    35.98, 36.38, 36.61, 36.69, 36.74, 38.23, 40.72, 43.13, 45.93, 50.58, 54.65, 58.25, 61.17,
    63.26, 64.53, 65.01, 64.72, 64.34, 64.36, 63.84, 62.85, 61.66, 60.29, 58.61, 56.67,
)
#: Max isometric active shoulder adduction torque (flexion 0) (N m).
SHOULDER_ADDUCTION: tuple[float, ...] = (
    53.02, 55.08, 56.46, 57.16, 57.19, 56.49, 55.21, 53.62, 52.26, 52.68, 52.53, 51.81, 50.55,
    48.78, 46.51, 43.80, 40.68, 37.78, 35.60, 33.16, 30.50, 27.87, 25.27, 22.57, 19.81,
)
#: Stiffness-weighted moment arms of the four groups over SHOULDER_GRID (m).
SHOULDER_FLEXOR_ARM: tuple[float, ...] = (
    0.02000, 0.02073, 0.02248, 0.02472, 0.02655, 0.02731, 0.02829, 0.02931, 0.03028, 0.03118,
    0.03197, 0.03263, 0.03314, 0.03351, 0.03374, 0.03327, 0.03297, 0.03283, 0.03268, 0.03264,
    0.03273, 0.03252, 0.03229, 0.03234, 0.03270,
)
SHOULDER_EXTENSOR_ARM: tuple[float, ...] = (
    0.02457, 0.02319, 0.02382, 0.02629, 0.02974, 0.03155, 0.03360, 0.03572, 0.03777, 0.03967,
    0.04132, 0.04253, 0.04330, 0.04363, 0.04376, 0.04523, 0.04390, 0.04217, 0.04009, 0.03768,
    0.03482, 0.03088, 0.02671, 0.02298, 0.01981,
)
SHOULDER_ABDUCTOR_ARM: tuple[float, ...] = (
    0.02345, 0.02352, 0.02356, 0.02358, 0.02359, 0.02474, 0.02676, 0.02856, 0.02978, 0.02970,
    0.02989, 0.03025, 0.03064, 0.03099, 0.03125, 0.03141, 0.03145, 0.03111, 0.03034, 0.02969,
    0.02920, 0.02880, 0.02858, 0.02865, 0.02908,
)
SHOULDER_ADDUCTOR_ARM: tuple[float, ...] = (
    0.03383, 0.03101, 0.02928, 0.02851, 0.02863, 0.02958, 0.03133, 0.03367, 0.03615, 0.03727,
    0.03841, 0.03949, 0.04049, 0.04139, 0.04220, 0.04296, 0.04375, 0.04396, 0.04274, 0.04121,
    0.03939, 0.03704, 0.03420, 0.03111, 0.02778,
)
# fmt: on


def compute_shoulder_tables() -> dict[str, list[float]]:
    """Per SHOULDER_GRID angle, the max isometric active torque (N m) of the muscles
    flexing / extending (abduction 0) and abducting / adducting (flexion 0) the shoulder,
    and each group's stiffness-weighted moment arm sum F r^2 / sum F r (m)."""
    out: dict[str, list[float]] = {
        k: []
        for k in (
            "flexion",
            "extension",
            "abduction",
            "adduction",
            "flexor_arm",
            "extensor_arm",
            "abductor_arm",
            "adductor_arm",
        )
    }
    for q in SHOULDER_GRID:
        acc = {k: [0.0, 0.0] for k in ("flexion", "extension", "abduction", "adduction")}
        for m in HOLZBAUR_SHOULDER_MUSCLES:
            p = SHOULDER_PATHS[m.name]
            lts = slack_length(m)
            for dof, (ab, fl) in (("fe", (0.0, q)), ("aa", (q, 0.0))):
                r = moment_arms(p, ab, fl)[1 if dof == "fe" else 0]
                l_mt = path_length(p, ab, fl)
                f = tendon_force(m, l_mt, 1.0, lts) - tendon_force(m, l_mt, 0.0, lts)
                pos, neg = ("flexion", "extension") if dof == "fe" else ("abduction", "adduction")
                a = acc[pos if r > 0 else neg]
                a[0] += f * abs(r)
                a[1] += f * r * r
        for k, (t, s) in acc.items():
            out[k].append(t)
            arm = {
                "flexion": "flexor_arm",
                "extension": "extensor_arm",
                "abduction": "abductor_arm",
                "adduction": "adductor_arm",
            }[k]
            out[arm].append(s / t if t > 0 else 0.0)
    return out


if __name__ == "__main__":
    for k, v in compute_shoulder_tables().items():
        print(k, ", ".join(f"{x:.4g}" for x in v))
