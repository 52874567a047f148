"""arm3's shoulder muscles against MoBL-ARMS 4.1's model file (MOBL_ARMS_41.osim).

Two levels, as for Arm26: the numbers taken from the file and the OpenSim model rebuilt
from them (checked without OpenSim: the generated XML carries exactly the kept numbers),
and OpenSim 4.6 recomputing the tables and moment arms on that model (the optional extra
``exokit[opensim]``; skipped only when ``opensim`` is not installed).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from exokit_sim.muscle import force_length
from exokit_sim.musculoskeletal_mobl import (
    GIRDLE_COUPLING,
    MOBL_ARMS_MUSCLES,
    MOBL_ARMS_SOURCE,
    PARAMETER_CHECK,
    SHOULDER_MUSCLE_PATHS,
    SHOULDER_WRAPS,
    TRANSCRIBED_2005,
    lumped_latissimus,
)
from exokit_sim.musculoskeletal_mobl_model import write_shoulder_osim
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
    compute_shoulder_tables,
)
from exokit_sim.subjects import get_subject, max_torques
from exokit_sim.wearer import arm3_limb

_TABLES = {
    "flexion": SHOULDER_FLEXION,
    "extension": SHOULDER_EXTENSION,
    "abduction": SHOULDER_ABDUCTION,
    "adduction": SHOULDER_ADDUCTION,
    "flexor_arm": SHOULDER_FLEXOR_ARM,
    "extensor_arm": SHOULDER_EXTENSOR_ARM,
    "abductor_arm": SHOULDER_ABDUCTOR_ARM,
    "adductor_arm": SHOULDER_ADDUCTOR_ARM,
}


def test_parameters_are_the_mobl_arms_files() -> None:
    """The check table puts each of the 32 parameters carried before (Holzbaur et al. 2005
    from memory) beside MOBL_ARMS_41.osim's: 14 differed (seven of the eight forces, two
    slack lengths, coracobrachialis' pennation, LAT's lumped values); fibre lengths and
    pennation mostly matched. The wearer's tables now rest on the file's numbers only."""
    assert MOBL_ARMS_SOURCE["commit"] == "edc205d70577b3b3af832da2af494d71bf03bedc"
    rows = {(n, f): (was, now, ok) for n, f, was, now, ok in PARAMETER_CHECK}
    assert len(rows) == 4 * len(TRANSCRIBED_2005) == 32
    assert sum(not ok for *_, ok in PARAMETER_CHECK) == 14
    assert rows[("TMAJ", "F0")] == (425.4, 144.0, False)
    assert rows[("DELT1", "F0")] == (1142.6, 1218.9, False)
    assert rows[("DELT1", "l_opt")][2] and rows[("DELT3", "pennation")][2]
    assert lumped_latissimus()[0] == pytest.approx(290.5 + 317.5 + 189.0)
    assert rows[("LAT", "F0")][1] == pytest.approx(797.0)
    assert set(SHOULDER_MUSCLE_PATHS) == set(MOBL_ARMS_MUSCLES)
    # the eight, and the file's other glenohumeral muscles
    extra = {"PECM2", "PECM3", "INFSP", "SUBSC", "TMIN", "TRIlong"}
    assert (
        set(MOBL_ARMS_MUSCLES)
        == (set(TRANSCRIBED_2005) - {"LAT"})
        | {
            "LAT1",
            "LAT2",
            "LAT3",
        }
        | extra
    )


def test_the_rebuilt_model_carries_the_files_numbers(tmp_path: Path) -> None:
    """The OpenSim XML written from the kept numbers has the sixteen muscles with the file's
    four parameters each, every path point and wrap of their paths, the wrap objects on
    their bodies, and the seven girdle / glenohumeral joints and the elbow."""
    root = ET.parse(write_shoulder_osim(tmp_path / "s.osim")).getroot()
    muscles = {m.get("name"): m for m in root.iter("Millard2012EquilibriumMuscle")}
    assert set(muscles) == set(MOBL_ARMS_MUSCLES)
    for name, (f0, l_opt, l_ts, penn) in MOBL_ARMS_MUSCLES.items():
        m = muscles[name]
        got = [
            float(m.findtext(k) or "nan")
            for k in (
                "max_isometric_force",
                "optimal_fiber_length",
                "tendon_slack_length",
                "pennation_angle_at_optimal",
            )
        ]
        assert got == [f0, l_opt, l_ts, penn], name
        points, wraps = SHOULDER_MUSCLE_PATHS[name]
        assert len(m.find("GeometryPath/PathPointSet/objects")) == len(points), name
        assert [w.findtext("wrap_object") for w in m.iter("PathWrap")] == [w[0] for w in wraps]
    for body in root.iter("Body"):
        have = {w.get("name") for w in body.find("WrapObjectSet/objects")}
        assert have == {n for n, s in SHOULDER_WRAPS.items() if s[0] == body.get("name")}
    assert len(list(root.iter("CustomJoint"))) == 8


def test_girdle_follows_elevation_as_the_file_couples_it() -> None:
    """Each dependent girdle coordinate is the file's straight line in shoulder_elv, and the
    'unrotate' joints undo the clavicle's and scapula's rotations exactly (so the humerus'
    elevation is measured from the thorax). At 90 deg elevation the scapula has rotated
    upward by 1.03673 / 2.61799 x 90 deg = 35.6 deg: a scapulohumeral rhythm near the
    2:1 of Inman et al. (1944)."""
    for a, b in (("sternoclavicular", "unrotscap"), ("acromioclavicular", "unrothum")):
        for k in ("r1", "r2", "r3"):
            if f"{a}_{k}" in GIRDLE_COUPLING:
                assert GIRDLE_COUPLING[f"{a}_{k}"] == -GIRDLE_COUPLING[f"{b}_{k}"]
    upward = math.degrees(GIRDLE_COUPLING["acromioclavicular_r3"] * math.pi / 2)
    assert upward == pytest.approx(35.6, abs=0.1)
    assert 90.0 / upward == pytest.approx(2.5, abs=0.6)


def test_tables_are_opensims_on_the_file() -> None:
    """OpenSim 4.6 on the rebuilt MoBL-ARMS shoulder gives the stored tables: the max
    isometric flexion / extension / abduction / adduction torques within 0.01 N m and the
    groups' moment arms within 1e-5 m, over -0.4..2.0 rad."""
    pytest.importorskip("opensim", reason="optional extra exokit[opensim] not installed")
    t = compute_shoulder_tables()
    for key, stored in _TABLES.items():
        tol = 1e-5 if key.endswith("_arm") else 0.006
        assert np.allclose(t[key], stored, atol=tol), key


def test_moment_arms_over_the_range() -> None:
    """OpenSim's moment arms (-dL/dq) of the file's muscles are where cadaver studies put
    them (Kuechle et al. 1997; Ackland et al. 2008): over 0-1.2 rad the anterior deltoid
    flexes by 3-5 cm, the middle deltoid abducts by 2-3.5 cm, the posterior deltoid
    extends by 1.5-3 cm, latissimus and teres major extend by 2-5 cm. Measured: DELT1
    3.8-4.4, DELT2 2.4-3.0, DELT3 -2.9..-1.7, LAT2 -3.3..-4.4, TMAJ -2.4..-3.5 cm."""
    pytest.importorskip("opensim", reason="optional extra exokit[opensim] not installed")
    from exokit_sim.musculoskeletal_mobl_model import mobl_shoulder_moment_arms

    grid = (0.0, 0.3, 0.6, 0.9, 1.2)
    arm = mobl_shoulder_moment_arms(grid)
    assert all(0.03 < r < 0.05 for r in arm["DELT1"]["flexion"])
    assert all(0.02 < r < 0.035 for r in arm["DELT2"]["abduction"])
    assert all(-0.03 < r < -0.015 for r in arm["DELT3"]["flexion"])
    for n in ("LAT1", "LAT2", "LAT3", "TMAJ"):
        assert all(-0.055 < r < -0.02 for r in arm[n]["flexion"]), n
        assert all(r < 0 for r in arm[n]["abduction"][2:]), n
    # the stored group arms are these muscles' stiffness-weighted means
    assert 0.03 < SHOULDER_FLEXOR_ARM[SHOULDER_GRID.index(0.6)] < 0.04


def test_flexion_strength_against_measured_men() -> None:
    """Static shoulder flexion of young men at 45 deg: 68.6 N m ("Dynamic shoulder flexion
    strength for use in occupational risk analysis and clinical assessment", 26 men): the
    file's muscles give 70.8 N m at 0.8 rad, within 5 %; at the side 61.5 N m against 89.9
    (a stated limit of the model)."""
    i = SHOULDER_GRID.index(0.8)
    assert SHOULDER_FLEXION[i] == pytest.approx(68.6, rel=0.05)
    assert SHOULDER_FLEXION[SHOULDER_GRID.index(0.0)] < 0.7 * 89.9


def test_tables_drive_the_wearer() -> None:
    """S1's four lumped shoulder muscles follow the tables exactly (no per-rig factor) and
    its strengths are their peaks: 74.0 flexion, 108.1 extension (at 2.0 rad), 57.3
    abduction, 67.3 adduction N m."""
    mt = max_torques(get_subject("S1"))
    assert [round(mt[f"shoulder_{k}"], 2) for k in ("flexion", "extension")] == [74.0, 108.06]
    assert [round(mt[f"shoulder_{k}"], 2) for k in ("abduction", "adduction")] == [57.3, 67.34]
    mus = {m.name: m for m in arm3_limb(get_subject("S1")).muscles}
    for name, table in (
        ("medial_deltoid", SHOULDER_ABDUCTION),
        ("latissimus_dorsi", SHOULDER_ADDUCTION),
        ("anterior_deltoid", SHOULDER_FLEXION),
        ("posterior_deltoid", SHOULDER_EXTENSION),
    ):
        m = mus[name]
        for q, tau in zip(SHOULDER_GRID, table, strict=True):
            assert m.max_torque * force_length(m, q) == pytest.approx(tau, rel=1e-9)
