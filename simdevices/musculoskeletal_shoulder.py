"""The shoulder torque-angle tables behind arm3's lumped shoulder agonists and antagonists.

Source [V]: MoBL-ARMS 4.1 (Saul et al., Comput Methods Biomech Biomed Engin 18:1445, 2015
[R; the file credits "Comp Meth Biomech Biomed Eng 2014"], built on Holzbaur, Murray &
Delp, Ann Biomed Eng 33:829, 2005 - the model OpenSim's Arm26 is cut from), its file
``MOBL_ARMS_41.osim`` in repository aikkala/user-in-the-box, path
UIB/envs/mobl_arms/models/MOBL_ARMS_41.osim, commit edc205d70577b3b3af832da2af494d71bf03bedc.
Its numbers for the fourteen muscles that cross the glenohumeral joint - the three deltoid
parts (DELT1 anterior, DELT2 middle, DELT3 posterior), the rotator cuff (SUPSP, INFSP, SUBSC,
TMIN), pectoralis major (PECM1 clavicular, PECM2-3 sternal), latissimus dorsi (LAT1-3),
teres major, coracobrachialis and the long head of triceps (TRIlong; the elbow held at 90
deg, ``ELBOW_FLEXION_OF_TABLES``); not the two heads of biceps, whose paths run to the
radius - are kept in ``exokit_sim.musculoskeletal_mobl`` (parameters, the girdle's and the
elbow's joints and couplings, wrap objects, path points; beside them the values transcribed
before for the eight the model had, ``PARAMETER_CHECK``), and
``exokit_sim.musculoskeletal_mobl_model`` rebuilds that part of the model for OpenSim.

The tables were computed with OpenSim 4.6 on it (``python -m exokit_sim.musculoskeletal_shoulder``
prints them again when ``opensim`` is installed, the optional extra ``exokit[opensim]``),
every 0.1 rad over SHOULDER_GRID: flexion / extension with the arm elevated in the sagittal
plane, abduction / adduction in the coronal plane, axial rotation 0, the scapula and clavicle
following the elevation as the file couples them. Per angle, the max isometric active torque
of the muscles whose moment arm (-dL/dq) has the action's sign (tendon force at activation
1 minus at 0, OpenSim's fibre-tendon equilibrium of the file's Millard2012 muscles; the
passive joint torque is the wearer's ``JointSpec``), and the group's stiffness-weighted
moment arm sum F r^2 / sum F r. Below 0 rad (arm behind the trunk / across it) the file
changes its plane of elevation and switches conditional path points on (LAT, TMAJ), so its
path lengths jump at 0: the tables hold the arm-at-side values there.

Against measured strength: flexion is 70.8 N m at 45 deg (0.8 rad) and 61.5 N m with the arm
at the side, where young men measure 68.6 and 89.9 N m static ("Dynamic shoulder flexion
strength for use in occupational risk analysis and clinical assessment", 26 men, KIN-COM,
seated): 3 % high at 45 deg, 32 % low at the side (biceps, a shoulder flexor, is not in the
tables). Extension is the weak action at the side (39.1 N m; 47-59 N m over arm3's 0.3-0.7
rad; 108 N m with the arm raised to 2.0 rad, where the sternal pectoralis and latissimus
extend).

Before the check (issue 12) the model had eight of these muscles on landmark-placed straight
paths over a humeral-head sphere, with forces transcribed from memory: peaks 71.3 / 66.2 /
65.8 / 73.6 N m flexion / extension / abduction / adduction, against 74.0 / 108.1 / 57.3 /
67.3 now (extension at the grid's end, 2.0 rad; at 0.5 rad: 73.3 / 51.5 / 53.3 / 64.3
against 69.8 / 63.4 / 51.7 / 72.9 before). With the file's geometry and only those eight
the peaks would be 68.3 / 46.0 / 44.4 / 37.1: the other six (sternal pectoralis, the rest
of the cuff, the long head of triceps) carry much of the extension, abduction and adduction.
"""

from __future__ import annotations

__all__ = [
    "SHOULDER_ABDUCTION",
    "SHOULDER_ABDUCTOR_ARM",
    "SHOULDER_ADDUCTION",
    "SHOULDER_ADDUCTOR_ARM",
    "SHOULDER_EXTENSION",
    "SHOULDER_EXTENSOR_ARM",
    "SHOULDER_FLEXION",
    "SHOULDER_FLEXOR_ARM",
    "SHOULDER_GRID",
    "compute_shoulder_tables",
]

#: Shoulder angles of the tables (rad): -0.4, -0.3, ..., 2.0 (flexion) / abduction.
SHOULDER_GRID: tuple[float, ...] = tuple(round(-0.4 + 0.1 * i, 1) for i in range(25))

# fmt: off
#: Max isometric active shoulder flexion torque (sagittal plane) over SHOULDER_GRID (N m).
SHOULDER_FLEXION: tuple[float, ...] = (
    61.53, 61.53, 61.53, 61.53, 61.53, 65.66, 69.58, 72.86, 74.00, 73.27, 73.68, 72.78, 70.76,
    68.35, 66.43, 63.76, 60.28, 55.62, 49.32, 43.96, 39.27, 34.95, 31.01, 27.54, 25.12,
)
#: Max isometric active shoulder extension torque (sagittal plane) (N m).
SHOULDER_EXTENSION: tuple[float, ...] = (
    39.14, 39.14, 39.14, 39.14, 39.14, 42.96, 45.34, 47.40, 49.40, 51.48, 55.38, 59.36, 63.38,
    67.80, 72.39, 77.75, 82.80, 87.49, 91.97, 93.71, 99.60, 102.13, 100.31, 103.95, 108.06,
)
#: Max isometric active shoulder abduction torque (coronal plane) (N m).
SHOULDER_ABDUCTION: tuple[float, ...] = (
    56.98, 56.98, 56.98, 56.98, 56.98, 57.30, 57.26, 56.51, 55.14, 53.29, 51.07, 48.49, 46.30,
    44.11, 41.20, 38.23, 35.72, 34.75, 34.58, 34.57, 34.89, 36.15, 38.88, 42.59, 45.93,
)
#: Max isometric active shoulder adduction torque (coronal plane) (N m).
SHOULDER_ADDUCTION: tuple[float, ...] = (
    53.53, 53.53, 53.53, 53.53, 53.53, 55.45, 58.30, 60.75, 62.71, 64.29, 65.47, 66.45, 66.87,
    67.34, 67.32, 66.40, 65.67, 65.43, 65.49, 65.31, 64.56, 64.43, 64.86, 65.71, 66.36,
)
#: Stiffness-weighted moment arms of the four groups over SHOULDER_GRID (m).
SHOULDER_FLEXOR_ARM: tuple[float, ...] = (
    0.02929, 0.02929, 0.02929, 0.02929, 0.02929, 0.02906, 0.02956, 0.03062, 0.03177, 0.03300,
    0.03349, 0.03381, 0.03405, 0.03402, 0.03311, 0.03184, 0.03017, 0.02806, 0.02549, 0.02219,
    0.01909, 0.01653, 0.01467, 0.01361, 0.01330,
)
SHOULDER_EXTENSOR_ARM: tuple[float, ...] = (
    0.01869, 0.01869, 0.01869, 0.01869, 0.01869, 0.02131, 0.02292, 0.02440, 0.02568, 0.02672,
    0.02709, 0.02798, 0.02940, 0.03110, 0.03281, 0.03485, 0.03712, 0.03947, 0.04211, 0.04441,
    0.04578, 0.04737, 0.04791, 0.04879, 0.04922,
)
SHOULDER_ABDUCTOR_ARM: tuple[float, ...] = (
    0.01843, 0.01843, 0.01843, 0.01843, 0.01843, 0.01988, 0.02088, 0.02159, 0.02204, 0.02227,
    0.02232, 0.02222, 0.02156, 0.02038, 0.01918, 0.01821, 0.01760, 0.01772, 0.01827, 0.01947,
    0.02143, 0.02379, 0.02601, 0.02804, 0.03001,
)
SHOULDER_ADDUCTOR_ARM: tuple[float, ...] = (
    0.02812, 0.02812, 0.02812, 0.02812, 0.02812, 0.02853, 0.02848, 0.02865, 0.02900, 0.02945,
    0.02997, 0.03048, 0.03068, 0.03044, 0.03027, 0.03029, 0.03029, 0.03008, 0.02975, 0.02956,
    0.02932, 0.02915, 0.02869, 0.02810, 0.02767,
)
# fmt: on


def compute_shoulder_tables() -> dict[str, list[float]]:
    """Recompute the tables with OpenSim on the MoBL-ARMS excerpt (needs ``opensim``): per
    SHOULDER_GRID angle the four actions' max isometric active torque (N m) and
    stiffness-weighted moment arms (m); below 0 rad the arm-at-side values."""
    from exokit_sim.musculoskeletal_mobl_model import compute_mobl_shoulder_tables

    up = tuple(q for q in SHOULDER_GRID if q >= 0)
    t = compute_mobl_shoulder_tables(up)
    below = len(SHOULDER_GRID) - len(up)
    return {k: [v[0]] * below + v for k, v in t.items()}


if __name__ == "__main__":
    for k, v in compute_shoulder_tables().items():
        print(k, ", ".join(f"{x:.4g}" for x in v))
