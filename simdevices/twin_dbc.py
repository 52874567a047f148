"""The public base of DBC twins: :class:`DbcTwin`, a simulated CAN device that speaks the
frames of a DBC driver (:class:`exokit_drivers.can_device.DbcDevice`) from simulated physics.

A DBC twin reads its *driver's* parameters (``binding.params``, validated with the
driver's parameter model from :mod:`exokit_models.dbc_params`, the class the driver's
``Params`` is) so it speaks the DBC, message and signal names, id offset, CRC and counters
the driver expects -- also with a DBC written by someone else -- and packs its frames with
the same :class:`exokit_models.dbc_frames.TxFrame`; golden-frame tests pin the bytes. A twin
imports protocol code and parameter models, never the driver.

Writing one: subclass :class:`DbcTwin`, set ``driver`` (the driver's ``plugin_name``),
``driver_params`` (the driver's ``Params`` model, a :class:`DbcParams` subclass),
``fault_kinds`` and ``Params`` (a :class:`DbcTwinParams`); implement :meth:`DbcTwin.setup`
(resolve frames with :meth:`DbcTwin.frame` and :meth:`DbcTwin.resolve`) and
:meth:`DbcTwin.sample` (the frames of one new sample, from :meth:`DbcTwin.measure`). A device
that takes commands also implements :meth:`DbcTwin.rx_frames` and :meth:`DbcTwin.commands`.
``stuck``, ``nan``, ``dropout``, ``bus_off`` and the sample counter are handled here.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from exokit.errors import ManifestError
from exokit.world import DeviceBinding
from exokit_models.dbc import invalid_codes, load_dbc, resolve_signal
from exokit_models.dbc_frames import TxFrame
from exokit_models.dbc_params import DbcParams
from exokit_sim.twin import CanTwin, TwinIO, _first_error

__all__ = ["SENSOR_FAULTS", "DbcTwin", "DbcTwinParams"]

#: The fault kinds of a sensor twin that takes no commands.
SENSOR_FAULTS = frozenset({"dropout", "stuck", "nan", "noise_burst", "bus_off"})


class DbcTwinParams(BaseModel):
    """Base of a DBC twin's own parameters (``sim.twins.<device>`` without ``attach`` and
    ``faults``): unknown keys are refused."""

    model_config = ConfigDict(extra="forbid")


class DbcTwin(CanTwin):
    """Base of the DBC twins: driver parameters, DBC, frames, sample counter, faults."""

    #: the driver's parameter model (its ``Params``), which ``binding.params`` must satisfy
    driver_params: ClassVar[type[DbcParams]]

    def __init__(self, binding: DeviceBinding, rng: np.random.Generator, io: TwinIO) -> None:
        try:
            self.dp = self.driver_params.model_validate(binding.params)
        except ValidationError as exc:
            raise ManifestError(
                f"twin of device {binding.name!r}: driver parameters invalid: {_first_error(exc)}",
                path=f"devices.{binding.name}.params",
            ) from None
        self.db = load_dbc(
            self.dp.dbc,
            self.dp.dbc_encoding,
            where=f"devices.{binding.name}.params.dbc",
            base_dir=binding.base_dir,
        )
        self.seq = 0
        self._last: list[tuple[TxFrame, dict[str, int]]] | None = None
        self._tx: dict[str, TxFrame] = {}
        self._seq_mods: dict[str, int] = {}
        super().__init__(binding, rng, io)
        self.setup()
        # the frames the device listens to (its commands); a sensor listens to nothing
        self.bus.claim(self.rx_frames())

    def setup(self) -> None:
        """Subclass hook: resolve frames and signals (self.db, self.dp)."""

    def rx_frames(self) -> list[tuple[int, bool]]:
        """Subclass hook: (frame id, extended) of the frames the device receives."""
        return []

    def frame(self, name: str) -> TxFrame:
        """The :class:`TxFrame` of DBC message ``name`` with the driver's id offset, CRC and
        counter (one per message, so its rolling counter persists)."""
        tx = self._tx.get(name)
        if tx is None:
            msg = self.db.get_message_by_name(name)
            tx = self._tx[name] = TxFrame(
                msg,
                id_offset=self.dp.id_offset,
                crc=self.dp.crc,
                crc_signal=self.dp.crc_signal,
                counter_signal=self.dp.counter_signal,
            )
        return tx

    def resolve(self, ref: str, default_message: str | None = None):
        """``(message, signal)`` of ``"Message.Signal"`` (or a signal of ``default_message``)."""
        return resolve_signal(
            self.db, ref, where=f"devices.{self.name}.params", default_message=default_message
        )

    def code(self, tx: TxFrame, sig: str, value: float) -> int:
        """Raw code of ``value`` (DBC units); the SNA code while a ``nan`` fault is active."""
        if self._active and "nan" in self._active:
            bad = invalid_codes(tx.signal(sig))
            if bad:
                return min(bad)
        return tx.raw(sig, value)

    def nan_active(self) -> bool:
        """A ``nan`` fault is active: :meth:`code` sends SNA codes (a sample loop that
        inlines ``TxFrame.raw`` calls :meth:`code` instead while this holds)."""
        return bool(self._active) and "nan" in self._active

    def burst(self, shape: Any = None, key: str = "amplitude", default: float = 0.0):
        """Noise of the active ``noise_burst`` (zero when none is active)."""
        kw = self.fault("noise_burst") if self._active else None
        if kw is None:
            return 0.0 if shape is None else np.zeros(shape)
        return self.rng.normal(0.0, float(kw.get(key, default)), shape)

    def seq_raw(self, tx: TxFrame) -> dict[str, int]:
        """``{sample counter signal: value}`` of ``tx`` (empty if the frame has none)."""
        mod = self._seq_mods.get(tx.name)
        if mod is None:
            s = self.dp.seq_signal
            has = s is not None and s in {x.name for x in tx.message.signals}
            mod = self._seq_mods[tx.name] = 1 << tx.signal(s).length if has else 0
        if not mod:
            return {}
        return {self.dp.seq_signal: self.seq % mod}

    def sample(self, now: float) -> list[tuple[TxFrame, dict[str, int]]]:
        """Subclass hook: the frames (and their raw values) of one new sample."""
        raise NotImplementedError

    def single(self, raw: dict[str, int]) -> list[tuple[TxFrame, dict[str, int]]]:
        """The one frame ``self.tx`` of a sample: ``raw`` plus its sample counter."""
        raw.update(self.seq_raw(self.tx))
        return [(self.tx, raw)]

    def update(self, dt: float, now: float) -> None:
        if type(self).commands is DbcTwin.commands:  # a sensor: it takes no commands
            self.discard_rx()
        else:
            self.commands(self.recv_all(), now)
        self.send_due(now)

    def send_due(self, now: float) -> None:
        """Sample and send the frames due by ``now`` (a ``stuck`` device repeats its last
        payload with a fresh counter and CRC), all of them in one
        :meth:`CanTwin.send_frames` call."""
        n = self.due(now)
        if not n:
            return
        out = []
        for _ in range(n):
            if "stuck" in self._active and self._last is not None:
                frames = self._last
            else:
                frames = self.sample(now)
                self.seq += 1
                self._last = frames
            for tx, raw in frames:
                out.append((tx.key, tx.pack(raw)))
        self.send_frames(out)

    def commands(self, msgs: list, now: float) -> None:
        """Subclass hook: command frames received since the last step."""

    def _check_kind(self, kind: str, where: str) -> None:
        super()._check_kind(kind, where)
        if kind == "nan" and getattr(self, "_nan_ok", True) is False:
            raise ManifestError(
                f"twin of device {self.name!r}: the DBC reserves no SNA code for the "
                "measured signals, so a 'nan' fault cannot be sent",
                path=where,
                expected='a DBC with VAL_ <id> <signal> <code> "SNA"',
                found=self.dp.dbc,
            )

    def _require_nan_codes(self, pairs: list[tuple[TxFrame, str]]) -> None:
        self._nan_ok = all(invalid_codes(tx.signal(s)) for tx, s in pairs)
        for s in self._schedule:
            self._check_kind(s.kind, f"sim.twins.{self.name}.faults")

    def measure(self, *args: Any) -> Any:
        """The physical quantity the world attached (``TwinIO.measure``), SI units."""
        if self.io.measure is None:
            raise ManifestError(
                f"twin of device {self.name!r} ({type(self).__name__}) has "
                "nothing to measure: the world gave it no TwinIO.measure",
                path=f"sim.twins.{self.name}",
            )
        return self.io.measure(*args)
