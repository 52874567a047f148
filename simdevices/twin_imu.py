"""Twin of the CAN IMU (``can_imu``): ``measure() -> (gyro (3,) rad/s, specific force (3,)
m/s^2)``; turn-on bias, white noise, saturation bits, inclination from the accelerometer
(optionally fused with the gyro), mounting orientation.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from exokit_models.dbc import si_factor
from exokit_models.dbc_frames import TxFrame
from exokit_models.dbc_params import QUANTITIES, ImuParams
from exokit_sim.twin_dbc import SENSOR_FAULTS, DbcTwin, DbcTwinParams

__all__ = ["ImuTwin", "ImuTwinParams"]


_AXES = {
    "x": (0, 1.0),
    "y": (1, 1.0),
    "z": (2, 1.0),
    "-x": (0, -1.0),
    "-y": (1, -1.0),
    "-z": (2, -1.0),
}


class ImuTwinParams(DbcTwinParams):
    gyro_noise: float = Field(0.003, ge=0, description="rad/s std per sample")
    accel_noise: float = Field(0.02, ge=0, description="m/s^2 std per sample")
    gyro_bias_std: float = Field(0.005, ge=0, description="rad/s std of the turn-on bias")
    accel_bias_std: float = Field(0.03, ge=0, description="m/s^2 std of the turn-on bias")
    mount: list[Literal["x", "y", "z", "-x", "-y", "-z"]] = Field(
        default_factory=lambda: ["x", "y", "z"],
        min_length=3,
        max_length=3,
        description="the sensor's X, Y, Z axes as axes of the frame the world measures in "
        "(a right-handed permutation, e.g. [z, y, -x])",
    )
    fusion_tau: float | None = Field(
        None,
        gt=0,
        description="s: on-board complementary filter of the inclination (gyro "
        "integrated, accelerometer angle low-passed with this time constant); None: the "
        "inclination is the accelerometer's alone",
    )

    @model_validator(mode="after")
    def _right_handed(self) -> ImuTwinParams:
        idx = [_AXES[a][0] for a in self.mount]
        if sorted(idx) != [0, 1, 2]:
            raise ValueError(f"mount: expected each of x, y, z once, found {self.mount}")
        m = np.zeros((3, 3))
        for row, a in enumerate(self.mount):
            i, s = _AXES[a]
            m[row, i] = s
        if np.linalg.det(m) < 0:
            raise ValueError(f"mount: {self.mount} is a left-handed frame; flip one axis")
        return self


class ImuTwin(DbcTwin):
    """6-axis IMU with on-board inclination. ``noise_burst`` kw: ``amplitude`` (gyro, rad/s
    std, default 8) and ``accel_amplitude`` (m/s^2 std, default 30).

    ``mount`` orients the sensor on its link: ``[z, y, -x]`` on a rig link (x along the
    link, y in the plane of motion, z the joint axis) makes the roll axis the joint axis,
    so ``Roll`` is the link's angle from hanging (seed 003's shank inclinometer). With
    ``fusion_tau`` the inclination is fused as a gyro + accelerometer inclinometer does
    (seed 003 §5.1: L3G4200D gyro + ADXL345): angle = a (angle + ω dt) + (1 - a) angle_acc,
    a = tau / (tau + dt), started at the accelerometer's angle; without it, an accelerometer
    on a swinging segment reads the segment's acceleration as tilt.
    """

    driver = "can_imu"
    driver_params = ImuParams
    Params = ImuTwinParams
    fault_kinds = SENSOR_FAULTS
    fault_keywords = {"noise_burst": frozenset({"amplitude", "accel_amplitude"})}
    _STATUS: ClassVar[dict[str, str]] = {"gyro": "GyroSaturated", "accel": "AccelSaturated"}

    def setup(self) -> None:
        self.map: dict[str, list[tuple[int, TxFrame, str, float, float]]] = {}
        #: ``map`` with each signal's raw-code constants (``TxFrame.raw_plan``), by frame name
        self._codes: dict[str, list[tuple]] = {}
        order: list[str] = []
        pairs = []
        for q in QUANTITIES:
            dirs = self.dp.direction.get(q, [1] * len(getattr(self.dp, q)))
            for i, ref in enumerate(getattr(self.dp, q)):
                if ref is None:
                    continue
                msg, sig = self.resolve(ref)
                k = dirs[i] * si_factor(
                    sig.unit, where=sig.name, override=self.dp.si_scale.get(sig.name)
                )
                rated = (
                    min(abs(sig.minimum), abs(sig.maximum)) * abs(k)
                    if sig.minimum is not None and sig.maximum is not None
                    else math.inf
                )
                tx = self.frame(msg.name)
                self.map.setdefault(q, []).append((i, tx, sig.name, k, rated))
                self._codes.setdefault(q, []).append(
                    (i, tx.name, sig.name, k, rated, *tx.raw_plan(sig.name))
                )
                pairs.append((tx, sig.name))
                if msg.name not in order:
                    order.append(msg.name)
        self.order = [self.frame(n) for n in order]
        p = self.params
        self.gyro_bias = self.rng.normal(0.0, p.gyro_bias_std, 3)
        self.accel_bias = self.rng.normal(0.0, p.accel_bias_std, 3)
        self._require_nan_codes(pairs)
        if p.mount == ["x", "y", "z"]:
            self._axes = None
        else:
            self._axes = ([_AXES[a][0] for a in p.mount], np.array([_AXES[a][1] for a in p.mount]))
            self._axes_list = (self._axes[0], self._axes[1].tolist())
        self._bias_list = (self.gyro_bias.tolist(), self.accel_bias.tolist())
        self._fused: list[float] | None = None
        self._alpha = (
            None if p.fusion_tau is None else p.fusion_tau / (p.fusion_tau + 1.0 / self.rate)
        )

    def sample(self, now: float):
        # Python floats, element by element: the same IEEE operations in the same order as
        # the (3,)-array expressions they replace (bit-identical, several times cheaper)
        gyro, accel = self.measure()
        gyro = np.asarray(gyro, float).tolist()
        accel = np.asarray(accel, float).tolist()
        if self._axes is not None:
            idx, sign = self._axes_list
            gyro = [gyro[i] * k for i, k in zip(idx, sign, strict=True)]
            accel = [accel[i] * k for i, k in zip(idx, sign, strict=True)]
        gb, ab = self._bias_list
        p = self.params
        ng = self.rng.normal(0, p.gyro_noise, 3).tolist()
        na = self.rng.normal(0, p.accel_noise, 3).tolist()
        g = [x + b + n for x, b, n in zip(gyro, gb, ng, strict=True)]
        a = [x + b + n for x, b, n in zip(accel, ab, na, strict=True)]
        if self._active and "noise_burst" in self._active:
            g = (np.array(g) + self.burst(3, "amplitude", 8.0)).tolist()
            a = (np.array(a) + self.burst(3, "accel_amplitude", 30.0)).tolist()
        else:  # burst() is zero: x + 0.0, as the array sum did
            g = [x + 0.0 for x in g]
            a = [x + 0.0 for x in a]
        incl = [math.atan2(a[1], a[2]), math.atan2(-a[0], math.hypot(a[1], a[2]))]
        if self._alpha is not None:
            f = self._fused
            if f is None or not (math.isfinite(f[0]) and math.isfinite(f[1])):
                f = incl
            else:
                k, r, tau, pi = self._alpha, self.rate, 2 * math.pi, math.pi
                # Python's float % is numpy's remainder (fmod, then the divisor's sign)
                pred = [f[0] + g[0] / r, f[1] + g[1] / r]
                # roll is an angle on the circle: blend the accelerometer's value unwrapped
                # to the prediction
                acc = [x + (y - x + pi) % tau - pi for x, y in zip(pred, incl, strict=True)]
                f = [(k * x + (1 - k) * y + pi) % tau - pi for x, y in zip(pred, acc, strict=True)]
            self._fused = f
            incl = list(f)
        values = {"gyro": g, "accel": a, "incl": incl}
        raws: dict[str, dict[str, int]] = {tx.name: self.seq_raw(tx) for tx in self.order}
        sna = bool(self._active) and "nan" in self._active  # DbcTwin.code's SNA codes
        code = self.code
        for q, codes in self._codes.items():
            sat = False
            vq = values[q]
            for i, name, s, k, rated, lo, hi, off, sc in codes:
                v = vq[i]
                sat = sat or abs(v) > rated
                if sna:
                    raws[name][s] = code(self._tx[name], s, v / k)
                else:  # TxFrame.raw, inlined
                    r = round((v / k - off) / sc)
                    raws[name][s] = lo if r < lo else hi if r > hi else int(r)
            status = self._STATUS.get(q)
            if sat and status:
                for tx in self.order:
                    if status in {x.name for x in tx.message.signals}:
                        raws[tx.name][status] = 1
        return [(tx, raws[tx.name]) for tx in self.order]
