"""Twins of the CAN torque sensor (``can_torque_sensor``: ``measure() -> float``, joint
torque, N m; bias, white noise, DBC quantisation, overload bit) and the six-axis F/T
sensor (``can_ft_sensor``: ``measure() -> (6,)``, Fx Fy Fz in N, Tx Ty Tz in N m).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from exokit_models.dbc import si_factor
from exokit_models.dbc_params import FTSensorParams, TorqueSensorParams
from exokit_sim.twin_dbc import SENSOR_FAULTS, DbcTwin, DbcTwinParams

__all__ = ["FTSensorTwin", "FTSensorTwinParams", "TorqueSensorTwin", "TorqueSensorTwinParams"]


class TorqueSensorTwinParams(DbcTwinParams):
    noise: float = Field(0.02, ge=0, description="white noise std, N m")
    bias: float = Field(0.0, description="N m added to the measured torque")
    bias_std: float = Field(0.0, ge=0, description="std of a random turn-on bias, N m")
    temperature: float = Field(30.0, description="reported body temperature, degC")


class TorqueSensorTwin(DbcTwin):
    """Single-axis torque sensor. ``noise_burst`` kw: ``amplitude`` (N m std, default four
    times the rated range: an interference burst that drives the bridge amplifier to its
    limits, caught by the driver's range and max_step checks)."""

    driver = "can_torque_sensor"
    driver_params = TorqueSensorParams
    Params = TorqueSensorTwinParams
    fault_kinds = SENSOR_FAULTS

    def setup(self) -> None:
        msg, sig = self.resolve(self.dp.torque_signal, self.dp.message)
        self.tx = self.frame(msg.name)
        self.sig = sig
        self.k = self.dp.direction * si_factor(
            sig.unit, where=sig.name, override=self.dp.si_scale.get(sig.name)
        )
        self.rated = max(abs(sig.minimum or 0.0), abs(sig.maximum or 0.0)) * abs(self.k)
        names = {s.name for s in msg.signals}
        self.overload = "Overload" if "Overload" in names else None
        self.temp = "Temperature" if "Temperature" in names else None
        #: the reported temperature's raw code (a constant)
        self._temp_code = self.tx.raw(self.temp, self.params.temperature) if self.temp else 0
        self.bias = self.params.bias + self.rng.normal(0.0, self.params.bias_std)
        self._require_nan_codes([(self.tx, sig.name)])

    def sample(self, now: float):
        tau = float(self.measure()) + self.bias + self.rng.normal(0.0, self.params.noise)
        tau += self.burst(None, default=4.0 * (self.rated or 1.0))
        raw = {self.sig.name: self.code(self.tx, self.sig.name, tau / self.k)}
        raw.update(self.seq_raw(self.tx))
        if self.overload and self.rated and abs(tau) > self.rated:
            raw[self.overload] = 1
        if self.temp:
            raw[self.temp] = self._temp_code
        return [(self.tx, raw)]


class FTSensorTwinParams(DbcTwinParams):
    force_noise: float = Field(0.2, ge=0, description="N std")
    torque_noise: float = Field(0.005, ge=0, description="N m std")
    bias: list[float] = Field(default_factory=lambda: [0.0] * 6, min_length=6, max_length=6)


class FTSensorTwin(DbcTwin):
    """Six-axis F/T sensor. ``noise_burst`` kw: ``amplitude`` as a fraction of each axis'
    rated range (default 1.0)."""

    driver = "can_ft_sensor"
    driver_params = FTSensorParams
    Params = FTSensorTwinParams
    fault_kinds = SENSOR_FAULTS

    def setup(self) -> None:
        self.axes = []
        #: per axis: frame name, signal, factor and ``TxFrame.raw_plan`` (inlined raw codes)
        self._codes: list[tuple] = []
        order: list[str] = []
        for i, ref in enumerate(self.dp.signals):
            msg, sig = self.resolve(ref)
            k = self.dp.direction[i] * si_factor(
                sig.unit, where=sig.name, override=self.dp.si_scale.get(sig.name)
            )
            rated = max(abs(sig.minimum or 0.0), abs(sig.maximum or 0.0)) * abs(k)
            tx = self.frame(msg.name)
            self.axes.append((tx, sig.name, k, rated))
            self._codes.append((tx.name, sig.name, k, *tx.raw_plan(sig.name)))
            if msg.name not in order:
                order.append(msg.name)
        self.order = [self.frame(n) for n in order]
        self.noise = np.array([self.params.force_noise] * 3 + [self.params.torque_noise] * 3)
        self.rated = np.array([a[3] for a in self.axes])
        self._require_nan_codes([(a[0], a[1]) for a in self.axes])

    def sample(self, now: float):
        w = np.asarray(self.measure(), dtype=float).reshape(6)
        w = w + np.asarray(self.params.bias) + self.rng.normal(0.0, 1.0, 6) * self.noise
        kw = self.fault("noise_burst")
        if kw is not None:
            w = w + self.rng.normal(0.0, 1.0, 6) * self.rated * float(kw.get("amplitude", 1.0))
        raws: dict[str, dict[str, int]] = {tx.name: self.seq_raw(tx) for tx in self.order}
        if self.nan_active():
            for (tx, s, k, _), v in zip(self.axes, w.tolist(), strict=True):
                raws[tx.name][s] = self.code(tx, s, v / k)
        else:
            for (name, s, k, lo, hi, off, sc), v in zip(self._codes, w.tolist(), strict=True):
                r = round((v / k - off) / sc)  # TxFrame.raw, inlined
                raws[name][s] = lo if r < lo else hi if r > hi else int(r)
        return [(tx, raws[tx.name]) for tx in self.order]
