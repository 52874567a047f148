"""MoBL-ARMS's shoulder as an OpenSim model, built from the numbers in musculoskeletal_mobl.

``write_shoulder_osim`` writes a reduced OpenSim 4 model: the thorax (welded to ground),
clavicle, scapula and humerus with the file's joints (``SHOULDER_JOINTS``), the wrap
objects the muscles use (``SHOULDER_WRAPS``) and those muscles as
Millard2012EquilibriumMuscles with the file's parameters, curves and paths (fixed,
conditional and moving path points; hybrid wrapping). The girdle couplings are applied by
setting the dependent coordinates from ``GIRDLE_COUPLING`` (the file's constraints are
straight lines in shoulder_elv), so the model needs no constraint solve.

``compute_mobl_shoulder_tables`` (needs ``opensim``, the optional extra ``exokit[opensim]``)
runs OpenSim on it over the shoulder model's grid, the way the wearer's tables are defined
(``exokit_sim.musculoskeletal_shoulder``): flexion is elevation in the sagittal plane
(elv_angle 90 deg; below 0 the arm goes back: elv_angle -90 deg, elevation -q), abduction
in the coronal plane (elv_angle 0; below 0 the arm crosses the body: elv_angle 180 deg,
elevation -q), axial rotation 0. Moment arm r = -dL/dq (central difference, 1 mrad, with
the girdle following); max isometric torque = sum over the muscles with r of the action's
sign of r x (tendon force at activation 1 - at activation 0), fibre-tendon equilibrium by
OpenSim (``equilibrateMuscles``); LAT1-3 enter as the three muscles they are in the file.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

from exokit_sim.musculoskeletal_mobl import (
    ELBOW_FLEXION_OF_TABLES,
    GIRDLE_COUPLING,
    MILLARD_CURVES,
    MOBL_ARMS_MUSCLES,
    RIGID_TENDON,
    SHOULDER_JOINTS,
    SHOULDER_MUSCLE_PATHS,
    SHOULDER_WRAPS,
)

__all__ = [
    "ACTION_MUSCLES",
    "compute_mobl_shoulder_tables",
    "mobl_shoulder_moment_arms",
    "write_shoulder_osim",
]

#: The wearer's lumped muscle each file muscle belongs to (LAT1-3 -> LAT).
ACTION_MUSCLES: dict[str, str] = {
    n: ("LAT" if n.startswith("LAT") else n) for n in MOBL_ARMS_MUSCLES
}

_COORD_JOINT = {
    "elv_angle": "shoulder0",
    "shoulder_elv": "shoulder1",
    "shoulder_rot": "shoulder2",
    "elbow_flexion": "elbow",
}


def _v(xs: tuple[float, ...] | list[float]) -> str:
    return " ".join(repr(float(x)) for x in xs)


def _coord_path(name: str) -> str:
    joint = _COORD_JOINT.get(name) or next(
        j[0] for j in SHOULDER_JOINTS if any(a[0] == name for a in j[4])
    )
    return f"/jointset/{joint}/{name}"


def _function(f: tuple) -> str:
    kind, x, y = f
    tag = "PiecewiseLinearFunction" if kind == "linear" else "SimmSpline"
    return f"<{tag}><x>{_v(x)}</x><y>{_v(y)}</y></{tag}>"


def _wrap_xml(name: str) -> str:
    _, kind, rot, trans, quadrant, size = SHOULDER_WRAPS[name]
    head = (
        f"<active>true</active><xyz_body_rotation>{_v(rot)}</xyz_body_rotation>"
        f"<translation>{_v(trans)}</translation><quadrant>{quadrant}</quadrant>"
    )
    if kind == "ellipsoid":
        dims = f"<dimensions>{_v(size)}</dimensions>"
        return f'<WrapEllipsoid name="{name}">{head}{dims}</WrapEllipsoid>'
    if kind == "cylinder":
        return (
            f'<WrapCylinder name="{name}">{head}<radius>{size[0]!r}</radius>'
            f"<length>{size[1]!r}</length></WrapCylinder>"
        )
    if kind == "sphere":
        return f'<WrapSphere name="{name}">{head}<radius>{size[0]!r}</radius></WrapSphere>'
    return (
        f'<WrapTorus name="{name}">{head}<inner_radius>{size[0]!r}</inner_radius>'
        f"<outer_radius>{size[1]!r}</outer_radius></WrapTorus>"
    )


def _body_xml(name: str) -> str:
    wraps = "".join(_wrap_xml(w) for w, spec in SHOULDER_WRAPS.items() if spec[0] == name)
    return (
        f'<Body name="{name}"><mass>0.1</mass><mass_center>0 0 0</mass_center>'
        "<inertia>0.001 0.001 0.001 0 0 0</inertia>"
        f'<WrapObjectSet name="wrapobjectset"><objects>{wraps}</objects></WrapObjectSet></Body>'
    )


def _offset(name: str, parent: str, trans: tuple[float, float, float]) -> str:
    return (
        f'<PhysicalOffsetFrame name="{name}"><socket_parent>{parent}</socket_parent>'
        f"<translation>{_v(trans)}</translation><orientation>0 0 0</orientation>"
        "</PhysicalOffsetFrame>"
    )


def _joint_xml(spec: tuple) -> str:
    name, parent, child, trans, axes = spec
    coords = "".join(
        f'<Coordinate name="{c}"><default_value>0</default_value>'
        "<range>-100 100</range><clamped>false</clamped></Coordinate>"
        for c, _ in axes
        if c
    )
    rot = "".join(
        f'<TransformAxis name="rotation{i + 1}"><coordinates>{c or ""}</coordinates>'
        f"<axis>{_v(ax)}</axis>"
        + (
            '<LinearFunction name="function"><coefficients> 1 0</coefficients></LinearFunction>'
            if c
            else '<Constant name="function"><value>0</value></Constant>'
        )
        + "</TransformAxis>"
        for i, (c, ax) in enumerate(axes)
    )
    tr = "".join(
        f'<TransformAxis name="translation{i + 1}"><coordinates></coordinates>'
        f'<axis>{_v(ax)}</axis><Constant name="function"><value>0</value></Constant>'
        "</TransformAxis>"
        for i, ax in enumerate(((1, 0, 0), (0, 1, 0), (0, 0, 1)))
    )
    return (
        f'<CustomJoint name="{name}"><socket_parent_frame>{parent}_offset</socket_parent_frame>'
        f"<socket_child_frame>{child}_offset</socket_child_frame>"
        f"<coordinates>{coords}</coordinates><frames>"
        + _offset(f"{parent}_offset", f"/bodyset/{parent}", trans)
        + _offset(f"{child}_offset", f"/bodyset/{child}", (0.0, 0.0, 0.0))
        + f"</frames><SpatialTransform>{rot}{tr}</SpatialTransform></CustomJoint>"
    )


def _point_xml(muscle: str, i: int, p: tuple) -> str:
    frame = f"<socket_parent_frame>/bodyset/{p[1]}</socket_parent_frame>"
    name = f"{muscle}-P{i + 1}"
    if p[0] == "fixed":
        return f'<PathPoint name="{name}">{frame}<location>{_v(p[2])}</location></PathPoint>'
    if p[0] == "conditional":
        return (
            f'<ConditionalPathPoint name="{name}">{frame}<location>{_v(p[2])}</location>'
            f"<socket_coordinate>{_coord_path(p[3])}</socket_coordinate>"
            f"<range>{_v(p[4])}</range></ConditionalPathPoint>"
        )
    c = _coord_path(p[2])
    return (
        f'<MovingPathPoint name="{name}">{frame}'
        f"<socket_x_coordinate>{c}</socket_x_coordinate>"
        f"<socket_y_coordinate>{c}</socket_y_coordinate>"
        f"<socket_z_coordinate>{c}</socket_z_coordinate>"
        f"<x_location>{_function(p[3])}</x_location><y_location>{_function(p[4])}</y_location>"
        f"<z_location>{_function(p[5])}</z_location></MovingPathPoint>"
    )


def _muscle_xml(name: str) -> str:
    points, wraps = SHOULDER_MUSCLE_PATHS[name]
    f0, l_opt, l_ts, penn = MOBL_ARMS_MUSCLES[name]
    pp = "".join(_point_xml(name, i, p) for i, p in enumerate(points))
    pw = "".join(
        f'<PathWrap name="pathwrap_{i}"><wrap_object>{w}</wrap_object><method>hybrid</method>'
        f"<range>{a} {b}</range></PathWrap>"
        for i, (w, a, b) in enumerate(wraps)
    )
    a, v, f, t = (MILLARD_CURVES[k] for k in ("active", "velocity", "fiber", "tendon"))
    curves = (
        f'<ActiveForceLengthCurve name="{name}_AFL"><min_norm_active_fiber_length>{a[0]}'
        f"</min_norm_active_fiber_length><transition_norm_fiber_length>{a[1]}"
        f"</transition_norm_fiber_length><max_norm_active_fiber_length>{a[2]}"
        f"</max_norm_active_fiber_length><shallow_ascending_slope>{a[3]}"
        f"</shallow_ascending_slope><minimum_value>{a[4]}</minimum_value>"
        "</ActiveForceLengthCurve>"
        f'<ForceVelocityCurve name="{name}_FV"><concentric_slope_at_vmax>{v[0]}'
        f"</concentric_slope_at_vmax><concentric_slope_near_vmax>{v[1]}"
        f"</concentric_slope_near_vmax><isometric_slope>{v[2]}</isometric_slope>"
        f"<eccentric_slope_at_vmax>{v[3]}</eccentric_slope_at_vmax>"
        f"<eccentric_slope_near_vmax>{v[4]}</eccentric_slope_near_vmax>"
        f"<max_eccentric_velocity_force_multiplier>{v[5]}"
        "</max_eccentric_velocity_force_multiplier></ForceVelocityCurve>"
        f'<FiberForceLengthCurve name="{name}_FFL"><strain_at_zero_force>{f[0]}'
        f"</strain_at_zero_force><strain_at_one_norm_force>{f[1]}</strain_at_one_norm_force>"
        f"<stiffness_at_low_force>{f[2]}</stiffness_at_low_force>"
        f"<stiffness_at_one_norm_force>{f[3]}</stiffness_at_one_norm_force>"
        f"<curviness>{f[4]}</curviness></FiberForceLengthCurve>"
        f'<TendonForceLengthCurve name="{name}_TFL"><strain_at_one_norm_force>{t[0]}'
        f"</strain_at_one_norm_force><stiffness_at_one_norm_force>{t[1]}"
        f"</stiffness_at_one_norm_force><norm_force_at_toe_end>{t[2]}</norm_force_at_toe_end>"
        f"<curviness>{t[3]}</curviness></TendonForceLengthCurve>"
    )
    rigid = "true" if name in RIGID_TENDON else "false"
    return (
        f'<Millard2012EquilibriumMuscle name="{name}"><GeometryPath name="geometrypath">'
        f"<PathPointSet><objects>{pp}</objects></PathPointSet>"
        f"<PathWrapSet><objects>{pw}</objects></PathWrapSet></GeometryPath>"
        f"<max_isometric_force>{f0!r}</max_isometric_force>"
        f"<optimal_fiber_length>{l_opt!r}</optimal_fiber_length>"
        f"<tendon_slack_length>{l_ts!r}</tendon_slack_length>"
        f"<pennation_angle_at_optimal>{penn!r}</pennation_angle_at_optimal>"
        f"<max_contraction_velocity>10</max_contraction_velocity>"
        f"<ignore_tendon_compliance>{rigid}</ignore_tendon_compliance>"
        f"<default_activation>1</default_activation><minimum_activation>0</minimum_activation>"
        f"{curves}</Millard2012EquilibriumMuscle>"
    )


def write_shoulder_osim(path: Path) -> Path:
    """Write the reduced MoBL-ARMS shoulder model (OpenSim 4 XML) to ``path``."""
    bodies = ["thorax"] + [j[2] for j in SHOULDER_JOINTS]
    weld = (
        '<WeldJoint name="groundthorax"><socket_parent_frame>ground_offset'
        "</socket_parent_frame><socket_child_frame>thorax_offset</socket_child_frame><frames>"
        + _offset("ground_offset", "/ground", (0.0, 0.0, 0.0))
        + _offset("thorax_offset", "/bodyset/thorax", (0.0, 0.0, 0.0))
        + "</frames></WeldJoint>"
    )
    xml = (
        '<?xml version="1.0" encoding="UTF-8" ?><OpenSimDocument Version="40000">'
        '<Model name="mobl_arms_41_shoulder_excerpt"><gravity>0 -9.80665 0</gravity>'
        f'<BodySet name="bodyset"><objects>{"".join(_body_xml(b) for b in bodies)}</objects>'
        f'</BodySet><JointSet name="jointset"><objects>{weld}'
        f"{''.join(_joint_xml(j) for j in SHOULDER_JOINTS)}</objects></JointSet>"
        f'<ForceSet name="forceset"><objects>'
        f"{''.join(_muscle_xml(m) for m in SHOULDER_MUSCLE_PATHS)}</objects></ForceSet>"
        "</Model></OpenSimDocument>"
    )
    path.write_text(xml)
    return path


def _posture(plane: str, q: float, dq: float = 0.0) -> tuple[float, float]:
    """(elv_angle, shoulder_elv) for the wearer's flexion / abduction angle q + dq (rad):
    the plane of elevation is chosen by the sign of q alone, so a derivative at q = 0 stays
    in one plane (the conditional path points switch with elv_angle)."""
    forward, back = (math.pi / 2, -math.pi / 2) if plane == "flexion" else (0.0, math.pi)
    return (forward, q + dq) if q >= 0 else (back, -(q + dq))


class _Shoulder:
    """An OpenSim model of the excerpt with a state, posed by (plane, q)."""

    def __init__(self) -> None:
        import opensim as osim  # optional extra: exokit[opensim]

        with tempfile.TemporaryDirectory() as d:
            self.model = osim.Model(str(write_shoulder_osim(Path(d) / "shoulder.osim")))
        self.state = self.model.initSystem()
        cs = self.model.getCoordinateSet()
        self.coords = {cs.get(i).getName(): cs.get(i) for i in range(cs.getSize())}
        ms = self.model.getMuscles()
        self.muscles = [ms.get(i) for i in range(ms.getSize())]

    def pose(self, plane: str, q: float, dq: float = 0.0) -> None:
        elv_angle, elv = _posture(plane, q, dq)
        values = {"elv_angle": elv_angle, "shoulder_elv": elv, "shoulder_rot": 0.0}
        values["elbow_flexion"] = ELBOW_FLEXION_OF_TABLES
        values["shoulder1_r2"] = -elv_angle
        values.update({c: k * elv for c, k in GIRDLE_COUPLING.items()})
        for name, v in values.items():
            self.coords[name].setValue(self.state, v, False)
        self.model.realizePosition(self.state)

    def lengths(self, plane: str, q: float, dq: float = 0.0) -> list[float]:
        self.pose(plane, q, dq)
        return [m.getLength(self.state) for m in self.muscles]

    def moment_arms(self, plane: str, q: float, h: float = 1e-3) -> list[float]:
        up, down = self.lengths(plane, q, h), self.lengths(plane, q, -h)
        return [-(a - b) / (2 * h) for a, b in zip(up, down, strict=True)]

    def tendon_forces(self, plane: str, q: float, activation: float) -> list[float]:
        self.pose(plane, q)
        for m in self.muscles:
            m.setActivation(self.state, activation)
        self.model.equilibrateMuscles(self.state)
        self.model.realizeDynamics(self.state)
        return [m.getTendonForce(self.state) for m in self.muscles]


def mobl_shoulder_moment_arms(grid: tuple[float, ...]) -> dict[str, dict[str, list[float]]]:
    """OpenSim on the excerpt: per file muscle, its moment arm (m) about flexion and
    abduction over ``grid`` (rad). Needs ``opensim``."""
    s = _Shoulder()
    names = [m.getName() for m in s.muscles]
    out: dict[str, dict[str, list[float]]] = {n: {"flexion": [], "abduction": []} for n in names}
    for plane in ("flexion", "abduction"):
        for q in grid:
            for n, r in zip(names, s.moment_arms(plane, q), strict=True):
                out[n][plane].append(r)
    return out


def compute_mobl_shoulder_tables(grid: tuple[float, ...]) -> dict[str, list[float]]:
    """OpenSim on the excerpt, per ``grid`` angle: the max isometric active torque (N m) of
    the muscles flexing / extending (sagittal plane) and abducting / adducting (coronal
    plane), and each group's stiffness-weighted moment arm sum F r^2 / sum F r (m) - the
    keys of ``musculoskeletal_shoulder.compute_shoulder_tables``. Needs ``opensim``."""
    s = _Shoulder()
    keys = ("flexion", "extension", "abduction", "adduction")
    out: dict[str, list[float]] = {k: [] for k in keys}
    out.update({k: [] for k in ("flexor_arm", "extensor_arm", "abductor_arm", "adductor_arm")})
    arm_key = {
        "flexion": "flexor_arm",
        "extension": "extensor_arm",
        "abduction": "abductor_arm",
        "adduction": "adductor_arm",
    }
    for q in grid:
        for plane, (pos, neg) in (
            ("flexion", ("flexion", "extension")),
            ("abduction", ("abduction", "adduction")),
        ):
            arms = s.moment_arms(plane, q)
            on = s.tendon_forces(plane, q, 1.0)
            off = s.tendon_forces(plane, q, 0.0)
            acc = {pos: [0.0, 0.0], neg: [0.0, 0.0]}
            for r, f1, f0 in zip(arms, on, off, strict=True):
                a = acc[pos if r > 0 else neg]
                a[0] += (f1 - f0) * abs(r)
                a[1] += (f1 - f0) * r * r
            for k, (t, st) in acc.items():
                out[k].append(t)
                out[arm_key[k]].append(st / t if t > 0 else 0.0)
    return out


if __name__ == "__main__":
    from exokit_sim.musculoskeletal_shoulder import SHOULDER_GRID

    for k, v in compute_mobl_shoulder_tables(SHOULDER_GRID).items():
        print(k, ", ".join(f"{x:.4g}" for x in v))
