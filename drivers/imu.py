"""Inertial measurement units on CAN: gyro (rad/s), specific force (m/s^2), inclination (rad).

Each quantity is a list of ``"Message.Signal"`` references, one per axis; ``null`` marks an
axis the device does not measure (published as NaN). The default maps exokit's own DBC
(``exokit_imu``: three frames sharing a sample counter). The Bosch MM5.10 (cantools test
suite, cp1252 with CRLF) reads as::

    params: {dbc: cantools_abs_bosch_mm5_10.dbc, dbc_encoding: cp1252,
             gyro: [MM5_10_TX2.Roll_Rate, null, MM5_10_TX1.Yaw_Rate],
             accel: [MM5_10_TX2.AX1, MM5_10_TX1.AY1, MM5_10_TX3.AZ], incl: [],
             crc: none, status_signals: []}

Its ``deg/s`` and ``g`` are converted to rad/s and m/s^2. Each axis becomes
``direction[i] * si * value + offset[i]`` (bias removal and axis flips).
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from pydantic import BaseModel

from exokit.signals import PortSpec
from exokit_drivers.can_device import DbcDevice, RxFrame
from exokit_models.dbc_params import QUANTITIES, ImuParams


class CanImu(DbcDevice):
    """IMU; ports ``gyro``, ``accel``, ``incl`` with one element per mapped axis (a scalar
    when a quantity maps one axis)."""

    plugin_name: ClassVar[str] = "can_imu"
    Params = ImuParams
    #: Ports of the default mapping; ``ports(params)`` gives the ports of any mapping.
    output_ports: ClassVar[dict[str, PortSpec]] = {
        "gyro": PortSpec(unit="rad/s", shape=(3,)),
        "accel": PortSpec(unit="m/s^2", shape=(3,)),
        "incl": PortSpec(unit="rad", shape=(2,)),
    }

    @classmethod
    def ports(cls, params: BaseModel) -> tuple[dict[str, PortSpec], dict[str, PortSpec]]:
        # one mapped axis gives a scalar (as a one-channel EMG ADC does), so a controller
        # reads a plain angle, e.g. ``incl: [IMU_Incl.Roll]`` for a shank inclinometer
        outs = {
            q: PortSpec(
                unit=u, shape=() if len(getattr(params, q)) == 1 else (len(getattr(params, q)),)
            )
            for q, u in QUANTITIES.items()
            if getattr(params, q)
        }
        return {}, outs

    def setup(self) -> None:
        p = self.params
        key = f"devices.{self.name}.params"
        self._vals: dict[str, list[float]] = {}  # latest DBC values per quantity
        self._k: dict[str, np.ndarray] = {}
        self._off: dict[str, np.ndarray] = {}
        per_msg: dict[str, tuple] = {}
        self._routes: dict[int, list[tuple[str, int, str]]] = {}
        for q in QUANTITIES:
            refs = getattr(p, q)
            if not refs:
                continue
            n = len(refs)
            self._vals[q] = [math.nan] * n
            dirs = np.asarray(p.direction.get(q, [1] * n), dtype=float)
            self._off[q] = np.asarray(p.offset.get(q, [0.0] * n), dtype=float)
            k = np.zeros(n)
            for i, ref in enumerate(refs):
                if ref is None:
                    continue
                msg, sig = self.signal(ref, f"{key}.{q}[{i}]")
                k[i] = dirs[i] * self.si(sig, f"{key}.{q}[{i}]")
                entry = per_msg.setdefault(msg.name, (msg, [], {}))
                entry[1].append((q, i, sig.name))
                if (
                    p.max_step_fraction
                    and sig.maximum is not None
                    and sig.minimum is not None
                    and sig.maximum > sig.minimum
                ):
                    entry[2][sig.name] = p.max_step_fraction * (sig.maximum - sig.minimum)
            self._k[q] = k
        for msg, items, steps in per_msg.values():
            data = list(dict.fromkeys(s for _, _, s in items))
            rx = self.expect(RxFrame(self, msg, data, p.status_signals, max_step=steps))
            self._routes[rx.frame_id] = items
        self._frames = list(self._rx.values())
        # the per-tick path on Python floats, the same IEEE operations as the arrays'
        # ``_k * v + _off``: per quantity (name, latest values, factors, offsets)
        self._axes = [
            (q, v, self._k[q].tolist(), self._off[q].tolist()) for q, v in self._vals.items()
        ]
        self._routes_l = {
            fid: [(self._vals[q], i, s) for q, i, s in items] for fid, items in self._routes.items()
        }

    def on_frame(self, rx: RxFrame, values: dict[str, float]) -> None:
        for vals, i, s in self._routes_l[rx.frame_id]:
            vals[i] = values[s]

    def publish(self) -> None:
        if self.params.same_sample and len(self._frames) > 1:
            seqs = {r.last_seq for r in self._frames if r.seq_signal is not None}
            if len(seqs) > 1:
                return  # wait for every frame of this sample
        outputs = self.outputs
        for q, v, k, off in self._axes:
            out = outputs.get(q)
            if out is not None:
                if len(v) == 1:
                    out.write(k[0] * v[0] + off[0])
                else:
                    out.write(np.array([a * b + c for a, b, c in zip(k, v, off, strict=True)]))
