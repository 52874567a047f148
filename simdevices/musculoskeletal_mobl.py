"""Shoulder-muscle parameters of the MoBL-ARMS upper-limb model, as numbers read from its file.

Source [V]: OpenSim model ``MOBL_ARMS_41.osim`` (MoBL-ARMS 4.1, the dynamic upper-limb model
of Saul et al., Comput Methods Biomech Biomed Engin 18:1445, 2015 [R; the file credits
"Comp Meth Biomech Biomed Eng 2014"], built on Holzbaur, Murray
& Delp, Ann Biomed Eng 33:829, 2005; credits in the file: K. R. Saul, W. M. Murray, C. M.
Goehler, M. Daly, M. E. Vidt, D. L. Crouch), the copy in repository ``aikkala/user-in-the-box``,
path ``UIB/envs/mobl_arms/models/MOBL_ARMS_41.osim``, commit
``edc205d70577b3b3af832da2af494d71bf03bedc`` (read with the tool library, 2026-12-20).
Each muscle there is a ``Millard2012EquilibriumMuscle``; the four numbers below are its
``max_isometric_force`` (N), ``optimal_fiber_length`` (m), ``tendon_slack_length`` (m) and
``pennation_angle_at_optimal`` (rad), copied digit for digit (the file's own 17-digit
spellings rounded to the digits it was written with, e.g. 1218.9000000000001 -> 1218.9).
Only the numbers are kept here, not the file.

``TRANSCRIBED_2005`` keeps, beside them, the values the shoulder model carried before it was
checked (transcribed from Holzbaur et al. 2005 from memory, tagged [R] then):
``PARAMETER_CHECK`` is the table of both, and ``tests/test_musculoskeletal_shoulder.py``
asserts that the wearer's muscles now carry the file's. The differences are in the forces
(MoBL-ARMS revised Holzbaur's 2005 forces; e.g. teres major 425.4 -> 144 N, latissimus
1059.9 -> 797 N in total, posterior deltoid 259.9 -> 201.6 N) and two small slack lengths;
coracobrachialis' pennation was 0 and is 27 deg in the file.
"""

from __future__ import annotations

__all__ = [
    "LATISSIMUS_PARTS",
    "MOBL_ARMS_MUSCLES",
    "MOBL_ARMS_SOURCE",
    "PARAMETER_CHECK",
    "TRANSCRIBED_2005",
    "lumped_latissimus",
]

#: Where the numbers come from (repository, path, commit) - cite these, as MODELS.md does.
MOBL_ARMS_SOURCE = {
    "repository": "aikkala/user-in-the-box",
    "path": "UIB/envs/mobl_arms/models/MOBL_ARMS_41.osim",
    "commit": "edc205d70577b3b3af832da2af494d71bf03bedc",
    "model": "MoBL-ARMS 4.1 (Saul et al. 2015; Holzbaur et al. 2005)",
}

#: name -> (max isometric force N, optimal fibre length m, tendon slack length m,
#: pennation at optimal fibre length rad), from MOBL_ARMS_41.osim [V]: the file's muscles
#: that cross the glenohumeral joint (the eight the shoulder model had first, then the
#: sternal pectoralis, the rest of the rotator cuff and the long head of triceps), not
#: biceps.
MOBL_ARMS_MUSCLES: dict[str, tuple[float, float, float, float]] = {
    "DELT1": (1218.9, 0.0976, 0.093, 0.38397244),
    "DELT2": (1103.5, 0.1078, 0.1095, 0.26179939),
    "DELT3": (201.6, 0.1367, 0.038, 0.31415927),
    "SUPSP": (499.2, 0.0682, 0.0395, 0.12217305),
    "PECM1": (444.3, 0.1442, 0.0028, 0.29670597),
    "LAT1": (290.5, 0.254, 0.12, 0.43633231),
    "LAT2": (317.5, 0.2324, 0.1765, 0.33161256),
    "LAT3": (189.0, 0.2789, 0.1403, 0.36651914),
    "TMAJ": (144.0, 0.1624, 0.02, 0.27925268),
    "CORB": (208.2, 0.0932, 0.097, 0.4712389),
    # the file's other muscles that cross only the glenohumeral joint
    "PECM2": (658.3, 0.1385, 0.089, 0.4537856),
    "PECM3": (498.1, 0.1385, 0.132, 0.43633231),
    "INFSP": (1075.8, 0.0755, 0.0308, 0.3316126),
    "SUBSC": (1306.9, 0.0873, 0.033, 0.34906585),
    "TMIN": (269.5, 0.0741, 0.0713, 0.41887902),
    # and the long head of triceps, which also extends the elbow (the tables hold the elbow
    # at ELBOW_FLEXION_OF_TABLES)
    "TRIlong": (771.8, 0.134, 0.143, 0.20943951),
}

#: Elbow flexion (rad) at which the shoulder tables are computed: 90 deg, the posture of
#: isometric shoulder strength tests; it sets the long head of triceps' length.
ELBOW_FLEXION_OF_TABLES = 1.5707963267948966

#: The three latissimus compartments the wearer lumps into one "LAT".
LATISSIMUS_PARTS = ("LAT1", "LAT2", "LAT3")


def lumped_latissimus() -> tuple[float, float, float, float]:
    """LAT1+LAT2+LAT3 as one muscle: the forces summed, fibre length, slack length and
    pennation averaged (the lumping rule the shoulder model states)."""
    parts = [MOBL_ARMS_MUSCLES[n] for n in LATISSIMUS_PARTS]
    n = len(parts)
    return (
        sum(p[0] for p in parts),
        sum(p[1] for p in parts) / n,
        sum(p[2] for p in parts) / n,
        sum(p[3] for p in parts) / n,
    )


_D = 3.141592653589793 / 180.0

#: The values carried before the check (Holzbaur et al. 2005 from memory) [R].
TRANSCRIBED_2005: dict[str, tuple[float, float, float, float]] = {
    "DELT1": (1142.6, 0.0976, 0.0930, 22 * _D),
    "DELT2": (1142.6, 0.1078, 0.1100, 15 * _D),
    "DELT3": (259.9, 0.1367, 0.0380, 18 * _D),
    "SUPSP": (487.8, 0.0682, 0.0400, 7 * _D),
    "PECM1": (364.4, 0.1442, 0.0028, 17 * _D),
    "LAT": (1059.9, 0.2554, 0.1457, 21.7 * _D),
    "TMAJ": (425.4, 0.1624, 0.0200, 16 * _D),
    "CORB": (242.5, 0.0932, 0.0970, 0.0),
}

_FIELDS = ("F0", "l_opt", "l_ts", "pennation")


def _file_row(name: str) -> tuple[float, float, float, float]:
    return lumped_latissimus() if name == "LAT" else MOBL_ARMS_MUSCLES[name]


def _check_rows() -> tuple[tuple[str, str, float, float, bool], ...]:
    rows = []
    for name, old in TRANSCRIBED_2005.items():
        for field, was, now in zip(_FIELDS, old, _file_row(name), strict=True):
            rows.append((name, field, was, now, abs(was - now) <= 5e-4 * max(abs(now), 1e-3)))
    return tuple(rows)


#: (muscle, parameter, transcribed value, MOBL_ARMS_41.osim value, matched within 0.05 %).
PARAMETER_CHECK: tuple[tuple[str, str, float, float, bool], ...] = _check_rows()


if __name__ == "__main__":
    print(f"{'muscle':7} {'param':9} {'transcribed':>12} {'file':>12}  match")
    for name, field, was, now, ok in PARAMETER_CHECK:
        print(f"{name:7} {field:9} {was:12.5g} {now:12.5g}  {'yes' if ok else 'NO'}")


# --- Geometry: the shoulder's kinematic chain, wrap objects and the muscles' paths, ---
# --- numbers from the same file (bodies thorax .. humerus; OpenSim frames, m and rad). ---

#: The shoulder girdle's rotations follow the arm's elevation (``shoulder_elv``) through the
#: file's CoordinateCouplerConstraints, every one a two-point SimmSpline through (0, 0), i.e.
#: a straight line: dependent coordinate = slope x shoulder_elv (slope = y1 / x1 of the
#: file's spline). ``shoulder1_r2`` is -elv_angle (spline (-1.5708, 1.5708)..(3.14159,
#: -3.14159)), which keeps the humerus' axial rotation independent of the plane of elevation.
GIRDLE_COUPLING: dict[str, float] = {
    "sternoclavicular_r2": -0.633555 / 2.61799,
    "sternoclavicular_r3": 0.322013 / 3.14159,
    "unrotscap_r2": 0.633555 / 2.61799,
    "unrotscap_r3": -0.322013 / 3.14159,
    "acromioclavicular_r1": 0.466003 / 2.61799,
    "acromioclavicular_r2": -0.128282 / 2.61799,
    "acromioclavicular_r3": 1.03673 / 2.61799,
    "unrothum_r1": -0.466003 / 2.61799,
    "unrothum_r2": 0.128282 / 2.61799,
    "unrothum_r3": -1.03673 / 2.61799,
}

_X, _Y, _Z = (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)
_GH_Y = (0.0048, 0.99908918, 0.04240001)  # humerus long axis (elv_angle, shoulder_rot)

#: CustomJoints from the thorax to the humerus: (name, parent body, child body, translation
#: of the joint frame in the parent (m), three rotation axes (coordinate or None = constant
#: 0, axis in the parent frame)). The joint frames have no orientation offset, the child
#: frames no offset at all; the joints have no translations.
SHOULDER_JOINTS: tuple[
    tuple[str, str, str, tuple[float, float, float], tuple[tuple[str | None, tuple], ...]], ...
] = (
    (
        "sternoclavicular",
        "thorax",
        "clavicle",
        (0.006325, 0.00693, 0.025465),
        (
            ("sternoclavicular_r2", (0.0153, 0.9892987, -0.14509996)),
            ("sternoclavicular_r3", (-0.99447254, 0.0, -0.10499695)),
            (None, (-0.10387335, 0.14590438, 0.98383039)),
        ),
    ),
    (
        "unrotscap",
        "clavicle",
        "clavphant",
        (-0.01433, 0.02007, 0.135535),
        (
            ("unrotscap_r3", (-0.99447254, 0.0, -0.10499695)),
            ("unrotscap_r2", (0.0153, 0.9892987, -0.14509996)),
            (None, (0.10387335, -0.14590438, -0.98383039)),
        ),
    ),
    (
        "acromioclavicular",
        "clavphant",
        "scapula",
        (0.0, 0.0, 0.0),
        (
            ("acromioclavicular_r2", (0.15709493, 0.94726859, -0.27929088)),
            ("acromioclavicular_r3", (-0.75408404, 0.29759402, 0.58548703)),
            ("acromioclavicular_r1", (0.63769985, 0.11859997, 0.76109982)),
        ),
    ),
    (
        "unrothum",
        "scapula",
        "scapphant",
        (-0.00955, -0.034, 0.009),
        (
            ("unrothum_r1", (0.63769985, 0.11859997, 0.76109982)),
            ("unrothum_r3", (-0.75408404, 0.29759402, 0.58548703)),
            ("unrothum_r2", (0.15709493, 0.94726859, -0.27929088)),
        ),
    ),
    (
        "shoulder0",
        "scapphant",
        "humphant",
        (0.0, 0.0, 0.0),
        (("elv_angle", _GH_Y), (None, _Y), (None, (0.04240001, 0.0, -0.0048))),
    ),
    (
        "shoulder1",
        "humphant",
        "humphant1",
        (0.0, 0.0, 0.0),
        (
            ("shoulder_elv", (-0.99826136, 0.0023, 0.05889802)),
            ("shoulder1_r2", _GH_Y),
            (None, (-0.05874685, 0.042609, -0.99736316)),
        ),
    ),
    (
        "shoulder2",
        "humphant1",
        "humerus",
        (0.0, 0.0, 0.0),
        (("shoulder_rot", _GH_Y), (None, _Y), (None, (0.0424, 0.0, -0.0048))),
    ),
    (
        "elbow",
        "humerus",
        "ulna",
        (0.0061, -0.2904, -0.0123),
        (
            ("elbow_flexion", (0.04940001, 0.03660001, 0.99810825)),
            (None, _Y),
            (None, (0.99810825, 0.0, -0.04940001)),
        ),
    ),
)

#: Wrap objects the muscles use: name -> (body, kind, xyz body rotation (rad),
#: translation (m), quadrant, size: ellipsoid radii / (cylinder radius, length) / sphere
#: radius / (torus inner, outer radius)).
SHOULDER_WRAPS: dict[str, tuple[str, str, tuple, tuple, str, tuple[float, ...]]] = {
    "Thorax": (
        "thorax",
        "ellipsoid",
        (0.0434587, -0.331962, 0.189892),
        (-0.0386, -0.1273, 0.0709),
        "all",
        (0.1, 0.135, 0.08),
    ),
    "Deltoid2": (
        "scapula",
        "ellipsoid",
        (3.13042, -1.54881, -1.31423),
        (-0.0058, -0.0378, 0.0096),
        "-y",
        (0.033, 0.04, 0.035),
    ),
    "Delt3": (
        "scapula",
        "torus",
        (0.620988, 0.32882, -0.560774),
        (-0.0973, -0.0428, -0.037),
        "all",
        (0.04, 0.06),
    ),
    "DELT1hh": (
        "humerus",
        "ellipsoid",
        (0.0584685, 1.00461, 0.570374),
        (-0.0139, -0.0127, -0.0262),
        "z",
        (0.03, 0.1, 0.05),
    ),
    "delt2hum": (
        "humerus",
        "cylinder",
        (1.55093, -0.0199582, 0.0596618),
        (0.0017, -0.0958, 0.0011),
        "all",
        (0.0109, 0.12),
    ),
    "delt3hum": (
        "humerus",
        "ellipsoid",
        (1.72735, 0.0759218, -2.74313),
        (0.0019, -0.0592, 0.0011),
        "x",
        (0.01, 0.01, 0.05),
    ),
    "SUPSP": (
        "humerus",
        "ellipsoid",
        (0.0380482, 0.00855211, -1.30673),
        (0.0002, 0.0077, 0.0043),
        "all",
        (0.02, 0.02, 0.02),
    ),
    "TMAJ_LAThum": (
        "humerus",
        "cylinder",
        (1.53641, -0.0637045, 1.41424),
        (0.0007, -0.0443, -0.0055),
        "-x",
        (0.007, 0.04),
    ),
    "PEC12hum": (
        "humerus",
        "cylinder",
        (1.55928, -0.0774926, -0.925897),
        (0.002, -0.0508, -0.0017),
        "x",
        (0.009, 0.07),
    ),
    "PEC1hh": (
        "humerus",
        "ellipsoid",
        (-0.620465, -0.310494, 0.363727),
        (-0.0037, 0.0005, -0.0025),
        "-z",
        (0.03, 0.02, 0.02),
    ),
    "LAT_TMAJhh": (
        "humerus",
        "cylinder",
        (-0.305084, -0.018326, -0.686613),
        (-0.0224, 0.0102, 0.0094),
        "-y",
        (0.007, 0.045),
    ),
    "LAT_TMAJ2hh": (
        "humerus",
        "sphere",
        (-0.127235, 0.276111, 0.0197222),
        (-0.0016, 0.0092, 0.0052),
        "all",
        (0.03,),
    ),
    "TMAJ_LAT_PEC_CORBhh": (
        "humerus",
        "sphere",
        (0.0, 0.0, 0.0),
        (0.0007, 0.0, 0.006),
        "all",
        (0.03,),
    ),
    "DELT_TMAJ_LAT_PEC_CORBhh": (
        "humerus",
        "sphere",
        (0.0, 0.0, 0.0),
        (0.0007, 0.0, 0.006),
        "all",
        (0.03,),
    ),
    "CORBhum": (
        "humerus",
        "cylinder",
        (-1.60832, 0.0959931, 0.875283),
        (0.0027, -0.1202, -0.0059),
        "x",
        (0.008, 0.1),
    ),
    "TRI": (
        "humerus",
        "cylinder",
        (-0.14015, -0.00628319, 0.154985),
        (0.0028, -0.2919, -0.0119),
        "all",
        (0.016, 0.1),
    ),
    "TRIlonghh": (
        "humerus",
        "ellipsoid",
        (3.00162, -0.853466, 2.57419),
        (-0.0078, -0.0041, -0.0014),
        "z",
        (0.035, 0.02, 0.02),
    ),
    "TRIlongglen": (
        "scapula",
        "cylinder",
        (1.37532, -0.294612, 2.43596),
        (-0.0359, -0.0309, -0.0132),
        "x",
        (0.003, 0.03),
    ),
    "PEC23hh": ("humerus", "sphere", (0.0, 0.0, 0.0), (-0.0086, 0.0021, -0.0004), "all", (0.02,)),
    "PEC3hum": (
        "humerus",
        "cylinder",
        (1.44094, -0.0561996, 1.75196),
        (0.0009, -0.0551, -0.0004),
        "-x",
        (0.008, 0.1),
    ),
    "INFSP": (
        "scapula",
        "torus",
        (0.0253073, 0.58835, 0.151844),
        (-0.0561, -0.0199, -0.0112),
        "all",
        (0.008, 0.019),
    ),
    "infsp_new": (
        "humerus",
        "cylinder",
        (1.52911, -0.345, -0.65966),
        (-0.0019, -0.019, 0.0022),
        "-x",
        (0.0235, 0.115),
    ),
    "SUBSCAP": (
        "humerus",
        "ellipsoid",
        (-0.924501, 0.288852, 0.381529),
        (-0.0025, 0.0007, -0.0045),
        "all",
        (0.02, 0.017, 0.028),
    ),
    "TMIN": (
        "scapula",
        "ellipsoid",
        (-2.09754, -0.280823, -1.76348),
        (-0.0418, -0.0519, -0.0359),
        "x",
        (0.03, 0.03, 0.05),
    ),
    "INFSP_and_TMIN_hum_head": (
        "humerus",
        "ellipsoid",
        (-0.286583, -0.00907571, -0.0684169),
        (-0.0003, 0.0026, 0.0038),
        "all",
        (0.02, 0.025, 0.02),
    ),
    "TMINhum": (
        "humerus",
        "cylinder",
        (1.47353, 0.0229, 3.21463),
        (0.003, -0.0255, 0.0013),
        "x",
        (0.022, 0.113),
    ),
}

_PI = 3.14159  # the file's x range of its shoulder_elv path-point functions


def _lin(y0: float, y1: float) -> tuple[str, tuple[float, ...], tuple[float, ...]]:
    return ("linear", (0.0, _PI), (y0, y1))


_LAT_WRAPS = (("TMAJ_LAThum", -1, -1), ("LAT_TMAJhh", 1, 4), ("LAT_TMAJ2hh", -1, -1))
_ROT_ON = "shoulder_rot"
_ELV = "elv_angle"

#: Paths: muscle -> (points, wraps). A point is ("fixed", body, xyz), ("conditional", body,
#: xyz, coordinate, (lo, hi)) - on the path only while the coordinate is in range - or
#: ("moving", body, coordinate, fx, fy, fz) with f = (kind, x, y): "linear" is the file's
#: PiecewiseLinearFunction, "spline" its SimmSpline. Wraps: (object, range start, end),
#: all with the file's "hybrid" method.
SHOULDER_MUSCLE_PATHS: dict[str, tuple[tuple[tuple, ...], tuple[tuple[str, int, int], ...]]] = {
    "DELT1": (
        (
            ("fixed", "humerus", (0.00896, -0.11883, 0.00585)),
            ("fixed", "humerus", (0.01623, -0.11033, 0.00412)),
            ("fixed", "scapula", (0.04347, -0.03202, 0.00499)),
            ("fixed", "clavicle", (-0.014, 0.01106, 0.08021)),
        ),
        (("delt2hum", -1, -1), ("DELT1hh", 2, 3)),
    ),
    "DELT2": (
        (
            ("fixed", "humerus", (0.00461, -0.13611, 0.0056)),
            (
                "moving",
                "humerus",
                _ROT_ON,
                ("linear", (-1.5708, 0.349066), (0.03804, 0.0)),
                ("linear", (-1.5708, 0.349066), (-0.0619, -0.06012)),
                ("spline", (-1.5708, -0.851248, 0.349066), (0.00208, 0.0203027, 0.02532)),
            ),
            ("fixed", "scapula", (5e-05, 0.00294, 0.02233)),
            ("fixed", "scapula", (-0.01078, -0.00034, 0.0062)),
        ),
        (("Deltoid2", -1, -1), ("delt2hum", -1, -1), ("DELT_TMAJ_LAT_PEC_CORBhh", -1, -1)),
    ),
    "DELT3": (
        (
            ("fixed", "scapula", (-0.05573, 0.00122, -0.02512)),
            ("fixed", "scapula", (-0.07247, -0.03285, 0.01233)),
            ("fixed", "humerus", (0.00206, -0.07602, 0.01045)),
        ),
        (("Delt3", 1, 2), ("delt3hum", -1, -1), ("DELT_TMAJ_LAT_PEC_CORBhh", -1, -1)),
    ),
    "SUPSP": (
        (
            ("fixed", "humerus", (0.00256, 0.01063, 0.02593)),
            ("fixed", "scapula", (-0.01918, 0.00127, -0.01271)),
            ("fixed", "scapula", (-0.044, -0.01512, -0.05855)),
        ),
        (("SUPSP", -1, -1),),
    ),
    "PECM1": (
        (
            ("fixed", "humerus", (0.01169, -0.04191, 0.0078)),
            (
                "moving",
                "humerus",
                "shoulder_elv",
                _lin(0.01615, 0.02205),
                _lin(-0.04045, -0.01975),
                _lin(-0.00577, 0.00863),
            ),
            (
                "moving",
                "thorax",
                "shoulder_elv",
                _lin(0.00958, -0.00972),
                _lin(-0.01509, 0.03151),
                _lin(0.12664, 0.08244),
            ),
            ("fixed", "clavicle", (0.00321, -0.00013, 0.05113)),
        ),
        (("Thorax", -1, -1), ("PEC12hum", 2, 3), ("PEC1hh", -1, -1)),
    ),
    "LAT1": (
        (
            ("fixed", "humerus", (0.0105, -0.03415, -0.00653)),
            ("conditional", "humerus", (0.01, -0.035, -0.00889323), _ROT_ON, (0.523599, 2.0944)),
            ("conditional", "humerus", (0.01, -0.035, -0.009), _ELV, (-1.65806, -0.174533)),
            (
                "moving",
                "scapula",
                "shoulder_elv",
                _lin(-0.07947, -0.08157),
                _lin(-0.08581, -0.05061),
                _lin(-0.02188, -0.03628),
            ),
            (
                "moving",
                "scapula",
                "shoulder_elv",
                _lin(-0.11215, -0.10635),
                _lin(-0.09779, -0.04699),
                _lin(-0.05322, -0.09522),
            ),
            ("fixed", "thorax", (-0.11828, -0.10118, 0.03316)),
            ("fixed", "thorax", (-0.09578, -0.11724, 0.00882)),
        ),
        _LAT_WRAPS,
    ),
    "LAT2": (
        (
            ("fixed", "humerus", (0.00968, -0.04071, -0.00611)),
            ("conditional", "humerus", (0.008, -0.043, -0.01), _ROT_ON, (0.349066, 2.0944)),
            (
                "conditional",
                "humerus",
                (0.00799949, -0.0433861, -0.0100971),
                _ELV,
                (-1.65806, -0.174533),
            ),
            (
                "moving",
                "scapula",
                "shoulder_elv",
                _lin(-0.0764, -0.0905),
                _lin(-0.1022, -0.0717),
                _lin(-0.01808, -0.03098),
            ),
            (
                "moving",
                "scapula",
                "shoulder_elv",
                _lin(-0.10054, -0.12994),
                _lin(-0.13969, -0.07529),
                _lin(-0.05258, -0.12468),
            ),
            ("fixed", "thorax", (-0.10992, -0.16908, 0.02878)),
            ("fixed", "thorax", (-0.07186, -0.18818, 0.00815)),
        ),
        _LAT_WRAPS,
    ),
    "LAT3": (
        (
            ("fixed", "humerus", (0.01208, -0.03922, -0.00416)),
            ("conditional", "humerus", (0.01, -0.041, -0.009), _ROT_ON, (0.174533, 2.0944)),
            ("conditional", "humerus", (0.01, -0.041, -0.009), _ELV, (-1.65806, -0.0872665)),
            (
                "moving",
                "scapula",
                "shoulder_elv",
                _lin(-0.05678, -0.11198),
                _lin(-0.13303, -0.09893),
                _lin(-0.0213, -0.0386),
            ),
            (
                "moving",
                "scapula",
                "shoulder_elv",
                _lin(-0.09449, -0.13109),
                _lin(-0.17553, -0.10113),
                _lin(-0.04406, -0.13416),
            ),
            ("fixed", "thorax", (-0.11157, -0.19387, 0.05532)),
            ("fixed", "thorax", (-0.07117, -0.24858, 0.00907)),
        ),
        _LAT_WRAPS,
    ),
    "TMAJ": (
        (
            ("fixed", "humerus", (0.00998, -0.05419, -0.00568)),
            ("conditional", "humerus", (0.009, -0.054, -0.009), _ROT_ON, (0.261799, 2.0944)),
            ("conditional", "humerus", (0.009, -0.054, -0.009), _ELV, (-1.65806, -0.174533)),
            ("fixed", "scapula", (-0.10264, -0.10319, -0.05829)),
            ("fixed", "scapula", (-0.10489, -0.10895, -0.07117)),
        ),
        _LAT_WRAPS,
    ),
    "CORB": (
        (
            ("fixed", "scapula", (0.0125, -0.04127, -0.02652)),
            ("fixed", "scapula", (0.00483, -0.06958, -0.01563)),
            ("fixed", "humerus", (0.00743, -0.15048, -0.00782)),
        ),
        (("CORBhum", -1, -1), ("TMAJ_LAT_PEC_CORBhh", -1, -1)),
    ),
    "PECM2": (
        (
            ("fixed", "humerus", (0.01274, -0.04289, 0.00785)),
            (
                "moving",
                "humerus",
                "shoulder_elv",
                _lin(0.01453, 0.02043),
                _lin(-0.04568, -0.02498),
                _lin(-0.00687, 0.00753),
            ),
            (
                "moving",
                "thorax",
                "shoulder_elv",
                _lin(0.02018, 0.02148),
                _lin(-0.04165, 0.00155),
                _lin(0.1269, 0.1042),
            ),
            ("fixed", "thorax", (0.03091, -0.03922, 0.09705)),
            ("fixed", "thorax", (0.02769, -0.04498, 0.02271)),
        ),
        (
            ("Thorax", -1, -1),
            ("PEC12hum", 2, 3),
            ("TMAJ_LAT_PEC_CORBhh", -1, -1),
            ("PEC23hh", -1, -1),
        ),
    ),
    "PECM3": (
        (
            ("fixed", "humerus", (0.01269, -0.04375, 0.0075)),
            (
                "moving",
                "humerus",
                "shoulder_elv",
                ("spline", (0.0, 0.747517, 3.14159), (0.01243, 0.014912, 0.01833)),
                ("linear", (0.0, 3.13149), (-0.05157, -0.040096)),
                (
                    "spline",
                    (0.0, 0.623056, 2.29124, 3.12533),
                    (-0.01807, -0.008102, 0.000123, -0.000324),
                ),
            ),
            (
                "moving",
                "thorax",
                "shoulder_elv",
                _lin(0.02984, 0.02984),
                ("spline", (0.0101016, 1.59605, 3.14159), (-0.070778, -0.059781, -0.0269)),
                _lin(0.1151, 0.1151),
            ),
            ("fixed", "thorax", (0.0525, -0.08417, 0.08935)),
            ("fixed", "thorax", (0.05724, -0.11654, 0.03787)),
        ),
        (("Thorax", -1, -1), ("PEC3hum", 2, 3), ("PEC23hh", -1, -1)),
    ),
    "INFSP": (
        (
            ("fixed", "humerus", (-0.00887, 0.00484, 0.02448)),
            ("fixed", "scapula", (-0.07382, -0.05476, -0.04781)),
        ),
        (("INFSP", -1, -1), ("infsp_new", -1, -1)),
    ),
    "SUBSC": (
        (
            ("fixed", "humerus", (0.01403, 0.0084, -0.01331)),
            ("fixed", "scapula", (-0.01831, -0.05223, -0.02457)),
            ("fixed", "scapula", (-0.07246, -0.03943, -0.06475)),
        ),
        (("SUBSCAP", -1, -1),),
    ),
    "TMIN": (
        (
            ("fixed", "humerus", (-0.00127, -0.01259, 0.022)),
            ("fixed", "scapula", (-0.09473, -0.07991, -0.04737)),
            ("fixed", "scapula", (-0.09643, -0.08121, -0.05298)),
        ),
        (("TMIN", 1, 2), ("INFSP_and_TMIN_hum_head", 1, 2), ("TMINhum", 1, 2)),
    ),
    "TRIlong": (
        (
            ("fixed", "scapula", (-0.04565, -0.04073, -0.01377)),
            ("fixed", "humerus", (-0.02714, -0.11441, -0.00664)),
            ("fixed", "humerus", (-0.03184, -0.22637, -0.01217)),
            ("fixed", "humerus", (-0.01743, -0.26757, -0.01208)),
            ("fixed", "ulna", (-0.0219, 0.01046, -0.00078)),
        ),
        (("TRI", -1, -1), ("TRIlonghh", -1, -1), ("TRIlongglen", 1, 2)),
    ),
}

#: The file's Millard2012 curve parameters, the same for every one of these muscles: active
#: force-length (min, transition, max normalised length, shallow slope, minimum value),
#: force-velocity, passive fibre (strain at 0 and 1 force, stiffness low / at 1, curviness),
#: tendon (strain at 1 force, stiffness at 1, force at toe end, curviness).
MILLARD_CURVES = {
    "active": (0.4327, 0.728, 1.595, 0.4613, 0.0),
    "velocity": (0.0, 0.25, 5.0, 0.0, 0.15, 1.4),
    "fiber": (0.0, 0.6405, 0.0751, 6.3163, 0.6658),
    "tendon": (0.033, 37.393, 0.2255, 0.4504),
}
#: PECM1 is the one of these muscles whose tendon the file holds rigid.
RIGID_TENDON = frozenset({"PECM1"})
