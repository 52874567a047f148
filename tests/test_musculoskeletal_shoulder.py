"""arm3's shoulder muscles (Holzbaur et al. 2005 parameters on landmark paths) against
OpenSim's Arm26 where Arm26 has the muscle, and against the published parameters."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from exokit_sim.muscle import force_length
from exokit_sim.musculoskeletal import ARM26_PATH
from exokit_sim.musculoskeletal_mobl import (
    MOBL_ARMS_MUSCLES,
    MOBL_ARMS_SOURCE,
    PARAMETER_CHECK,
    TRANSCRIBED_2005,
    lumped_latissimus,
)
from exokit_sim.musculoskeletal_shoulder import (
    HOLZBAUR_SHOULDER_MUSCLES,
    HUMERAL_HEAD_RADIUS,
    SHOULDER_ABDUCTION,
    SHOULDER_ADDUCTION,
    SHOULDER_EXTENSION,
    SHOULDER_FLEXION,
    SHOULDER_GRID,
    SHOULDER_PATHS,
    MusclePath,
    compute_shoulder_tables,
    moment_arms,
    path_length,
    slack_length,
    tendon_force,
    wrapped_length,
)
from exokit_sim.subjects import get_subject
from exokit_sim.wearer import arm3_limb

#: Arm26's shoulder joint centre in its base frame and BICshort's two points either side
#: of the shoulder (base, humerus; OpenSim frame x forward, y up, z lateral).
_GH = (-0.017545, -0.007, 0.17)


def _arm26_points(name: str) -> list[tuple[str, tuple[float, ...]]]:
    root = ET.parse(ARM26_PATH).getroot()
    m = next(x for x in root.iter("Thelen2003Muscle") if x.get("name") == name)
    out = []
    for p in m.iter("PathPoint"):
        body = p.findtext("body") or p.findtext("socket_parent_frame") or ""
        out.append(
            (body.rsplit("/", 1)[-1], tuple(float(v) for v in p.findtext("location").split()))
        )
    return out


def _bicshort_path() -> MusclePath:
    """BICshort's shoulder-crossing segment (last base point -> first humerus point) in
    this module's frame (x forward, y lateral, z up, from the joint centre)."""
    pts = _arm26_points("BICshort")
    base = [p for b, p in pts if b == "base"][-1]
    hum = next(p for b, p in pts if b == "r_humerus")
    o = tuple(a - g for a, g in zip(base, _GH, strict=True))
    return MusclePath("BICshort", (o[0], o[2], o[1]), (hum[0], hum[2], hum[1]), wraps=False)


def test_parameters_are_the_mobl_arms_files() -> None:
    """Every parameter of the eight muscles is MOBL_ARMS_41.osim's (MoBL-ARMS 4.1, numbers
    kept in musculoskeletal_mobl with repository, path and commit): F0, optimal fibre length,
    tendon slack length, pennation; LAT is the three compartments lumped (forces summed,
    the rest averaged). The check table lists each beside the value carried before: 14 of
    the 32 differed (seven of the eight forces; fibre lengths and pennation mostly matched)."""
    by = {m.name: m for m in HOLZBAUR_SHOULDER_MUSCLES}
    assert set(by) == set(TRANSCRIBED_2005)
    for name, m in by.items():
        f0, l_opt, l_ts, penn = lumped_latissimus() if name == "LAT" else MOBL_ARMS_MUSCLES[name]
        assert (m.max_isometric_force, m.optimal_fiber_length) == (f0, l_opt), name
        assert (m.tendon_slack_length, m.pennation_angle) == (l_ts, penn), name
        assert name in SHOULDER_PATHS
    assert lumped_latissimus()[0] == pytest.approx(290.5 + 317.5 + 189.0)
    assert MOBL_ARMS_SOURCE["commit"] == "edc205d70577b3b3af832da2af494d71bf03bedc"
    rows = {(n, f): (was, now, ok) for n, f, was, now, ok in PARAMETER_CHECK}
    assert len(rows) == 4 * len(TRANSCRIBED_2005)
    assert rows[("TMAJ", "F0")] == (425.4, 144.0, False)
    assert rows[("DELT1", "l_opt")][2] and rows[("DELT3", "pennation")][2]
    assert sum(not ok for *_, ok in PARAMETER_CHECK) == 14


def test_sphere_wrap_is_the_shortest_path() -> None:
    """A path clearing the sphere is its straight line; one through it is longer than the
    chord and equals tangent + arc + tangent (points on opposite sides: pi R + 2 sqrt(d^2-R^2)
    minus the two tangent angles' arcs)."""
    r = HUMERAL_HEAD_RADIUS
    assert wrapped_length([0.1, 0.05, 0.0], [0.1, -0.05, 0.0], r) == pytest.approx(0.1)
    d = 0.05
    got = wrapped_length([d, 0.0, 0.0], [-d, 0.0, 0.0], r)
    tangent = math.sqrt(d * d - r * r)
    assert got == pytest.approx(2 * tangent + r * (math.pi - 2 * math.acos(r / d)))
    assert got > 2 * d


def test_moment_arm_is_minus_dl_dq() -> None:
    """Virtual work: the length change over a finite rotation is minus the integral of the
    moment arm (trapezoid over 0.01 rad steps), for every path and both axes."""
    for p in SHOULDER_PATHS.values():
        qs = np.linspace(0.1, 1.5, 141)
        for axis in (0, 1):
            post = [(q, 0.3) if axis == 0 else (0.3, q) for q in qs]
            r = np.array([moment_arms(p, *x)[axis] for x in post])
            dl = path_length(p, *post[-1]) - path_length(p, *post[0])
            assert dl == pytest.approx(-np.trapezoid(r, qs), abs=2e-4), (p.name, axis)


def test_path_code_matches_opensim_on_arm26_bicshort() -> None:
    """Arm26's BICshort has a points-only shoulder path: this module's moment arm from its
    two points matches OpenSim's computeMomentArm about r_shoulder_elev within 2.5 mm over
    -0.4..2.0 rad (Arm26's axis is tilted 3.4 deg from the lateral axis used here).
    Measured: 25.4/26.8, 7.4/9.4, -15.1/-13.7, -29.2/-28.9, -33.5/-33.9 mm, ..."""
    osim = pytest.importorskip("opensim", reason="optional extra exokit[opensim] not installed")
    model = osim.Model(str(ARM26_PATH))
    state = model.initSystem()
    shoulder = model.getCoordinateSet().get("r_shoulder_elev")
    model.getCoordinateSet().get("r_elbow_flex").setValue(state, 1.0)
    muscle = model.getMuscles().get("BICshort")
    path = _bicshort_path()
    for q in (-0.4, 0.0, 0.4, 0.8, 1.2, 1.6, 2.0):
        shoulder.setValue(state, q)
        model.realizePosition(state)
        assert moment_arms(path, 0.0, q)[1] == pytest.approx(
            muscle.computeMomentArm(state, shoulder), abs=2.5e-3
        ), q


def test_moment_arms_and_fibre_lengths_over_the_range() -> None:
    """The deltoid parts are elevators where the cadaver studies find them (Kuechle et al.
    1997; Ackland et al. 2008): the anterior deltoid flexes, the middle abducts, the
    posterior extends, each by 1-5 cm at mid-range; latissimus and teres major adduct and
    extend. Fibres stay within 0.5-1.5 of optimal over 0-1.0 rad in both planes (arm3's
    reach spans 0.05-0.7 rad)."""
    arm = {n: moment_arms(p, 0.6, 0.7) for n, p in SHOULDER_PATHS.items()}
    assert 0.01 < arm["DELT1"][1] < 0.05
    assert 0.01 < arm["DELT2"][0] < 0.05
    assert -0.05 < arm["DELT3"][1] < -0.01
    for n in ("LAT", "TMAJ"):
        assert arm[n][0] < -0.01 and arm[n][1] < -0.01, n
    for m in HOLZBAUR_SHOULDER_MUSCLES:
        p, lts = SHOULDER_PATHS[m.name], slack_length(m)
        assert lts > 0, m.name
        for q in np.linspace(0.0, 1.0, 6):
            for post in ((0.0, q), (q, 0.0)):
                lf = (path_length(p, *post) - lts) / m.optimal_fiber_length
                assert 0.5 < lf < 1.5, (m.name, post, lf)


def test_flexion_strength_against_measured_men() -> None:
    """Static shoulder flexion of young men at 45 deg: 68.6 N m ("Dynamic shoulder flexion
    strength for use in occupational risk analysis and clinical assessment", 26 men): the
    model's table at 0.8 rad is 72.1 N m with MoBL-ARMS's forces, 5.1 % above it (3 % below
    with the transcribed forces; at the side it is 52 N m against 89.9: the stated limit of
    the landmark paths)."""
    i = SHOULDER_GRID.index(0.8)
    assert SHOULDER_FLEXION[i] == pytest.approx(68.6, rel=0.06)
    assert SHOULDER_FLEXION[SHOULDER_GRID.index(0.0)] < 0.6 * 89.9


def test_tendon_force_equilibrium() -> None:
    """At the slack reference the fibre is at its optimum: active tendon force = F0 cos(a)
    within the tendon stretch's 1 %; at zero activation and a short muscle it is 0."""
    for m in HOLZBAUR_SHOULDER_MUSCLES:
        lts = slack_length(m)
        l_ref = m.optimal_fiber_length * math.cos(m.pennation_angle) + lts
        f = tendon_force(m, l_ref, 1.0, lts)
        assert f == pytest.approx(m.max_isometric_force * math.cos(m.pennation_angle), rel=0.03)
        assert tendon_force(m, l_ref - 0.02, 0.0, lts) == pytest.approx(0.0, abs=1e-9)


def test_tables_recompute_and_drive_the_wearer() -> None:
    """The stored tables are the model's (recomputed here, pure Python) and S1's four
    lumped shoulder muscles follow them exactly (no per-rig factor): peaks 73.0 flexion,
    43.3 extension, 65.0 abduction, 57.2 adduction N m."""
    t = compute_shoulder_tables()
    for key, stored in (
        ("flexion", SHOULDER_FLEXION),
        ("extension", SHOULDER_EXTENSION),
        ("abduction", SHOULDER_ABDUCTION),
        ("adduction", SHOULDER_ADDUCTION),
    ):
        assert np.allclose(t[key], stored, atol=0.006), key
    limb = arm3_limb(get_subject("S1"))
    mus = {m.name: m for m in limb.muscles}
    for name, table in (
        ("medial_deltoid", SHOULDER_ABDUCTION),
        ("latissimus_dorsi", SHOULDER_ADDUCTION),
        ("anterior_deltoid", SHOULDER_FLEXION),
        ("posterior_deltoid", SHOULDER_EXTENSION),
    ):
        m = mus[name]
        for q, tau in zip(SHOULDER_GRID, table, strict=True):
            assert m.max_torque * force_length(m, q) == pytest.approx(tau, rel=1e-9)
