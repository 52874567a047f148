"""The public base of DBC-described CAN drivers: :class:`DbcDevice` (python-can transport,
cantools frames). Subclass it to write a driver for a CAN device whose frames a DBC describes.

What every CAN driver here does the same way:

* **Transport** -- ``configure`` opens ``can.Bus(interface=..., channel=..., **extra)`` from the
  manifest's transport section (socketcan, pcan, kvaser, virtual, exosim, ...). The driver has
  no "if simulated" branch: the twin sits on the far side of the same interface.
* **Frames** -- a DBC, either a builtin name (``exokit_torque``, ... in ``models/dbc/``) or a
  file path, loaded with cantools; message and signal names come from the parameters, so a
  DBC written by someone else can be used (see each driver's ``Params``).
* **E2E checks** where the frame has them: CRC8 (SAE J1850: polynomial 0x1D, init 0xFF,
  final XOR 0xFF, over every byte of the frame except the byte-aligned CRC byte, in order;
  ``crc: none`` for DBCs whose polynomial is unknown), a rolling counter (a repeated counter
  is a repeated frame; a jump of more than ``max_lost_frames`` + 1 is a loss), and a sample
  counter that must advance from frame to frame (a frame whose counter rolls but whose
  sample counter does not carries a stale value).
* **Validity** -- raw codes the DBC names ``SNA``/``INVALID``/``ERROR``/``NAN`` (``VAL_``),
  NaN, values outside the DBC's [min|max] range, implausible jumps between frames
  (``max_step``) and status bits (``status_signals``) are faults.
* **Timing on tick time** -- the executive's tick time is the only clock: a device must be
  heard within ``connect_timeout`` seconds of its first ``read()`` and then at least every
  ``stale_after`` seconds (default 1.5 device periods, so a silent device is caught within
  two periods). On hardware tick time is real time, in a simulation it is simulated time,
  and the code is the same.
* **Faults** -- every problem raises :class:`exokit.errors.DeviceFault` whose reason names the
  device, the bus (``interface:channel``) and the frame, so the safety stage latches the
  safe state and the user reads one clear line.
* **SI units** -- DBC units are converted to SI (``deg/s`` -> rad/s, ``g`` -> m/s^2, ``mV`` ->
  V, ``kPa`` -> MPa, ...); ``si_scale`` overrides the factor of a signal whose unit is not
  known.
* Nothing is sent while the device is inactive (``self.active``).

The protocol parts live in the model layer (drivers and twins share them), in modules of
one idea each: :mod:`exokit_models.e2e` (CRC8), :mod:`exokit_models.dbc` (loading, units,
signals), :mod:`exokit_models.dbc_frames` (:class:`TxFrame`, :class:`RxFrame`,
:class:`FrameCodec`) and :mod:`exokit_models.dbc_params` (:class:`DbcParams` and each
device's parameters); their names are re-exported here, so ``from
exokit_drivers.can_device import TxFrame`` keeps working. ``CanDevice`` and
``CanParams`` are the former names of :class:`DbcDevice` and :class:`DbcParams`.
"""

from __future__ import annotations

from typing import Any, ClassVar

import can
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage
from cantools.database.can import Signal as DbcSignal
from pydantic import BaseModel

from exokit.device import Device
from exokit.errors import DeviceFault
from exokit.frames import Frame, FrameLog
from exokit.transport import TransportClaim
from exokit_drivers.can_transport import (
    ERROR_KEY,
    EXTENDED_KEY,
    ID_MASK,
    CanEndpoint,
    can_wire,
    frame_message,
    open_can_endpoint,
    raw_frame,
)
from exokit_models.dbc import (
    SI_UNITS,
    builtin_dbc_names,
    builtin_dbc_path,
    dbc_error,
    dbc_message,
    invalid_codes,
    load_dbc,
    raw_limits,
    resolve_signal,
    si_factor,
    to_raw,
    usable_raw_limits,
)
from exokit_models.dbc_frames import FrameCodec, RxFrame, TxFrame
from exokit_models.dbc_params import DbcParams
from exokit_models.e2e import CRC_KINDS, crc8_j1850, crc_over

__all__ = [
    "CRC_KINDS",
    "SI_UNITS",
    "CanDevice",
    "CanParams",
    "DbcDevice",
    "DbcParams",
    "FrameCodec",
    "RxFrame",
    "TxFrame",
    "builtin_dbc_names",
    "builtin_dbc_path",
    "crc8_j1850",
    "crc_over",
    "dbc_error",
    "invalid_codes",
    "load_dbc",
    "raw_limits",
    "resolve_signal",
    "si_factor",
    "to_raw",
    "usable_raw_limits",
]


class DbcDevice(Device):
    """Base of the DBC-based CAN drivers: bus, DBC, connection and staleness checks.

    Subclasses implement :meth:`setup` (build :class:`RxFrame` / :class:`TxFrame` objects
    from ``self.db``; register receivers with :meth:`expect`), :meth:`on_frame` and
    :meth:`publish`; drivers with commands also implement :meth:`write`.
    """

    Params: ClassVar[type[BaseModel]] = DbcParams
    #: read a tick's frames as one batch on exosim (``CanEndpoint.take``); False: frame by
    #: frame through ``recv`` there too (the path every other interface takes)
    batch_reads: ClassVar[bool] = True

    def __init__(self, name, params, ctx, transport=None) -> None:
        super().__init__(name, params, ctx, transport)
        #: this device's end of the session's bus (a python-can-like endpoint, see
        #: exokit_drivers.can_transport); None before configure and after deactivate
        self.bus: CanEndpoint | None = None
        self.db: Database | None = None
        self._rx: dict[int, RxFrame] = {}
        self._other: dict[int, Any] = {}
        self._other_ext: dict[int, bool] = {}
        self._other_payload: set[int] = set()
        self._tx_frames: list[TxFrame] = []
        self._deadline: float | None = None
        self._connected = False
        self._pending: list[can.Message] = []
        self.activated = False  # activate() ran (the executive clears .active first on stop)
        self.frames_received = 0
        self.frames_ignored = 0
        self.error_frames = 0
        t = self.transport
        self.bus_name = f"{t.interface}:{t.channel}"
        #: the session's raw-frame log (recorders); both directions are logged when enabled
        self.frame_log: FrameLog = getattr(ctx, "frames", None) or FrameLog()

    # -- helpers for subclasses ---------------------------------------------------------------
    def fault(self, what: str) -> DeviceFault:
        """A DeviceFault whose reason names this device and its bus."""
        return DeviceFault(self.name, f"device {self.name!r} on bus {self.bus_name}: {what}")

    def expect(self, rx: RxFrame) -> RxFrame:
        """Register an expected periodic frame (checked for connection and staleness)."""
        self._rx[rx.frame_id] = rx
        return rx

    def expected_frames(self) -> str:
        """The frames this driver expects, for messages ("frame X (0x110), ...")."""
        return ", ".join(r.where for r in self._rx.values()) or "no frame"

    def transmits(self, tx: TxFrame) -> TxFrame:
        """Register a frame this driver sends (its id is claimed on the bus)."""
        self._tx_frames.append(tx)
        return tx

    def transport_claims(self) -> list[TransportClaim]:
        """Every id this driver receives or sends, for the one-owner-per-id check."""
        t = self.transport
        if t.interface in (None, "none"):
            return []
        wire = can_wire(t)
        rate = float(self.ctx.rate) if self.ctx.rate else None
        out = [
            TransportClaim(
                wire,
                (r.frame_id, r.message.is_extended_frame),
                f"id 0x{r.frame_id:03X}",
                f"receives {r.where}",
                rate=rate,
            )
            for r in self._rx.values()
        ]
        out += [
            TransportClaim(wire, (fid, ext), f"id 0x{fid:03X}", f"receives frame 0x{fid:03X}")
            for fid, ext in self._other_ext.items()
        ]
        out += [
            TransportClaim(
                wire,
                (tx.frame_id, tx.is_extended),
                f"id 0x{tx.frame_id:03X}",
                f"sends frame {tx.name} (0x{tx.frame_id:03X})",
            )
            for tx in self._tx_frames
        ]
        return out

    def listen(
        self, frame_id: int, handler: Any, extended: bool = False, *, payload: bool = False
    ) -> None:
        """Register ``handler(msg)`` for a frame id handled outside :class:`RxFrame`
        (``payload``: ``handler(data)``, the frame's bytes, which the exosim fast path
        hands over without building a message)."""
        self._other[frame_id] = handler
        self._other_ext[frame_id] = bool(extended)
        if payload:
            self._other_payload.add(frame_id)
        else:
            self._other_payload.discard(frame_id)

    def acceptance_filters(self) -> list[dict[str, Any]] | None:
        """python-can ``can_filters`` passing exactly the frames this driver handles."""
        ids = [(r.frame_id, r.message.is_extended_frame) for r in self._rx.values()]
        ids += list(self._other_ext.items())
        if not ids:
            return None
        return [
            {"can_id": fid, "can_mask": 0x1FFFFFFF if ext else 0x7FF, "extended": ext}
            for fid, ext in ids
        ]

    def message(self, name: str, where: str) -> DbcMessage:
        """Message ``name`` of the loaded DBC (a ManifestError naming ``where`` if absent)."""
        assert self.db is not None
        return dbc_message(self.db, name, where=where)

    def signal(
        self,
        ref: str,
        where: str,
        default_message: str | None = None,
    ) -> tuple[DbcMessage, DbcSignal]:
        """``"Message.Signal"`` (or a signal of ``default_message``) of the loaded DBC."""
        assert self.db is not None
        return resolve_signal(self.db, ref, where=where, default_message=default_message)

    def si(self, sig: DbcSignal, where: str) -> float:
        """Factor from the signal's DBC unit to SI (``si_scale`` overrides it)."""
        return si_factor(
            sig.unit, where=f"{where} ({sig.name})", override=self.params.si_scale.get(sig.name)
        )

    @property
    def period(self) -> float:
        return 1.0 / float(self.ctx.rate)

    @property
    def stale_after(self) -> float:
        s = self.params.stale_after
        return 1.5 * self.period if s is None else float(s)

    # -- lifecycle ------------------------------------------------------------------------------
    def check(self) -> None:
        """The DBC loaded and the driver's messages and signals resolved: everything
        ``exokit validate`` can know without opening the bus; ``configure`` repeats it."""
        super().check()
        p = self.params
        self.db = load_dbc(
            p.dbc,
            p.dbc_encoding,
            where=f"devices.{self.name}.params.dbc",
            base_dir=self.ctx.base_dir,
        )
        self._tx_frames = []
        self.setup()

    def configure(self) -> None:
        self.check()
        if self.bus is not None:  # configured again: release the endpoint (and its ids)
            self.bus.shutdown()
        self.bus = self.open_bus()

    def setup(self) -> None:
        """Subclass hook: resolve messages and signals, register frames with :meth:`expect`."""
        raise NotImplementedError

    def open_bus(self) -> CanEndpoint:
        """This device's endpoint on the session's bus, owning its frame ids (with
        ``filter_ids: false`` it is handed every frame on the bus instead)."""
        ep = open_can_endpoint(self.ctx.transports, self.name, self.transport)
        try:
            if self.params.filter_ids:
                ids = [(r.frame_id, r.message.is_extended_frame) for r in self._rx.values()]
                ep.claim([*ids, *self._other_ext.items()])
            else:
                ep.claim(None)
        except BaseException:
            ep.shutdown()
            raise
        return ep

    def activate(self) -> None:
        if self.bus is None:  # re-activation after a deactivate released the bus
            self.bus = self.open_bus()
        self.drain()
        for rx in self._rx.values():
            rx.reset()
        self._deadline = None
        self._connected = False
        self.activated = True
        self.active = True

    def deactivate(self) -> None:
        self.active = False
        self.activated = False
        if self.bus is not None:
            self.bus.shutdown()
            self.bus = None

    def drain(self) -> int:
        """Discard frames received before now (at activation)."""
        n = 0
        if self.bus is None:
            return 0
        for _ in range(self.params.max_frames_per_read):
            if self.bus.recv(0.0) is None:
                break
            n += 1
        self._pending.clear()
        return n

    # -- the per-tick path ------------------------------------------------------------------
    def read(self) -> None:
        now = self.now
        if self._deadline is None:
            self._deadline = now + self.params.connect_timeout
        bus = self.bus
        if bus is None:
            raise self.fault("read() before configure() or after deactivate()")
        if bus.state is can.BusState.ERROR:
            raise self.fault(
                f"bus-off (controller in error state): {self.expected_frames()} cannot be received"
            )
        if bus.sim_channel is not None and self.batch_reads:
            self._read_batch(bus, now)
        else:
            self._read_frames(bus, now)

    def _read_batch(self, bus: CanEndpoint, now: float) -> None:
        """The exosim fast path of :meth:`read`: the tick's frames in one ``take``, each
        raw frame checked and decoded in one pass (no message per frame); the same checks,
        order, counters, log and outputs as :meth:`_read_frames`."""
        rx = self._rx
        other = self._other
        payload = self._other_payload
        fresh = False
        items = self._pending
        if items:
            self._pending = []
            frames = [raw_frame(m) for m in items]
            frames += bus.take(self.params.max_frames_per_read)
        else:
            frames = bus.take(self.params.max_frames_per_read)
        log = self.frame_log
        for key, data, _t in frames:
            if key & ERROR_KEY:
                self._error_frame(key & ID_MASK)
                continue
            self.frames_received += 1
            fid = key & ID_MASK
            if log.enabled:
                self._log_rx(now, fid, data, bool(key & EXTENDED_KEY))
            r = rx.get(fid)
            if r is not None:
                self.on_frame(r, r.accept_data(data, now))
                fresh = True
            else:
                h = other.get(fid)
                if h is not None:
                    if fid in payload:
                        h(data)
                    else:
                        h(frame_message((key, data, _t), bus.transport.sim_name))
                    fresh = True
                else:
                    self.frames_ignored += 1
        self.check_timing(now)
        if fresh and self._connected:
            self.publish()

    def _read_frames(self, bus: CanEndpoint, now: float) -> None:
        """:meth:`read` frame by frame through python-can's ``recv``: every interface but
        exosim (a real rig's path)."""
        rx = self._rx
        other = self._other
        fresh = False
        msgs = self._pending
        if msgs:
            self._pending = []
        recv = bus.recv
        log = self.frame_log
        limit = self.params.max_frames_per_read
        i = 0
        msg: can.Message | None
        while True:
            if msgs:
                msg = msgs.pop(0)
            else:
                if i >= limit:
                    break
                i += 1
                try:
                    msg = recv(0.0)
                except can.CanOperationError as exc:
                    raise self.fault(f"receive failed: {exc}") from exc
                if msg is None:
                    break
            if msg.is_error_frame:
                self._error_frame(msg.arbitration_id)
                continue
            self.frames_received += 1
            if log.enabled:
                self._log_rx(now, msg.arbitration_id, msg.data, msg.is_extended_id)
            r = rx.get(msg.arbitration_id)
            if r is not None:
                self.on_frame(r, r.accept_data(msg.data, now))
                fresh = True
            else:
                h = other.get(msg.arbitration_id)
                if h is not None:
                    h(msg.data if msg.arbitration_id in self._other_payload else msg)
                    fresh = True
                else:
                    self.frames_ignored += 1
        self.check_timing(now)
        if fresh and self._connected:
            self.publish()

    def _error_frame(self, error_class: int) -> None:
        """Count an error frame; bus-off (``CAN_ERR_BUSOFF``, SocketCAN's class 0x40) is a
        fault."""
        self.error_frames += 1
        if error_class & 0x40:
            raise self.fault(
                f"bus-off reported by an error frame: {self.expected_frames()} cannot be received"
            )

    def _log_rx(self, now: float, frame_id: int, data: bytes | bytearray, ext: bool) -> None:
        self.frame_log.log(Frame(now, self.name, self.bus_name, "rx", frame_id, bytes(data), ext))

    def check_timing(self, now: float) -> None:
        """Connection check until every expected frame was heard once, then staleness."""
        if not self._connected:
            missing = [r for r in self._rx.values() if r.frames == 0]
            if not missing:
                self._connected = True
            elif self._deadline is not None and now > self._deadline:
                names = ", ".join(r.where for r in missing)
                raise self.fault(
                    f"not heard: expected {names} within connect_timeout "
                    f"{self.params.connect_timeout:g} s"
                )
            return
        limit = self.stale_after
        for r in self._rx.values():
            if now - r.last_time > limit + 1e-9:
                raise self.fault(
                    f"{r.where} stale: none valid for {now - r.last_time:.4g} s "
                    f"(stale_after {limit:.4g} s)"
                )

    def on_frame(self, rx: RxFrame, values: dict[str, float]) -> None:
        """Subclass hook: one accepted frame's data signals (DBC units)."""

    def publish(self) -> None:
        """Subclass hook: write the output signals after new frames were accepted."""

    def pace(self, timeout: float) -> bool:
        """Block until the next frame arrives (hardware-paced clock); False on timeout."""
        if self.bus is None:
            return False
        msg = self.bus.recv(timeout)
        if msg is None:
            return False
        self._pending.append(msg)
        return True

    def send(self, tx: TxFrame, raw: dict[str, int], *, force: bool = False) -> None:
        """Send one packed frame; never while inactive (``force``: the vent frame of a
        deactivating actuator)."""
        if (not self.active and not force) or self.bus is None:
            return
        data = tx.pack(raw)
        if self.frame_log.enabled:
            self.frame_log.log(
                Frame(self.now, self.name, self.bus_name, "tx", tx.frame_id, data, tx.is_extended)
            )
        try:
            self.bus.send_frames([(tx.key, data)], timeout=0.0)
        except can.CanError as exc:
            raise self.fault(
                f"sending frame {tx.name} (0x{tx.frame_id:03X}) failed: {exc}"
            ) from exc

    def summary(self) -> dict[str, Any]:
        return {
            "bus": self.bus_name,
            "frames_received": self.frames_received,
            "frames_ignored": self.frames_ignored,
            "error_frames": self.error_frames,
            "checks": {
                r.name: {
                    "crc": r.crc_index is not None,
                    "counter": r.counter_signal,
                    "sample_counter": r.seq_signal,
                    "frames": r.frames,
                }
                for r in self._rx.values()
            },
        }


#: Former names, kept for drivers written against them.
CanDevice = DbcDevice
CanParams = DbcParams
