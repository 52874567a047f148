"""DBC frames on the wire: raw encode/decode (:class:`FrameCodec`), packing with the rolling
counter and CRC filled in (:class:`TxFrame`, used by drivers and twins alike, so both agree
on the layout by construction and golden-frame tests pin the bytes), and the receive-side
checks of one expected frame (:class:`RxFrame`).

:class:`RxFrame` checks, in order: length; CRC8 (:mod:`exokit_models.e2e`); the rolling
counter (a repeated counter is a repeated frame; a jump of more than ``max_lost_frames`` + 1
is a loss); the sample counter, which must advance from frame to frame (a frame whose
counter rolls but whose sample counter does not carries a stale value); status bits;
SNA codes, NaN and the DBC's [min|max] range; implausible jumps (``max_step``); frozen raw
values (``stuck_frames``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any, Protocol, cast

import can
from cantools.database.can import Message as DbcMessage
from cantools.database.can import Signal as DbcSignal

from exokit.errors import DeviceFault
from exokit_models.dbc import invalid_codes, raw_limits, usable_raw_limits
from exokit_models.dbc_compiled import compile_accept, compile_decode, compile_pack
from exokit_models.dbc_params import DbcParams
from exokit_models.e2e import crc_byte, crc_over

__all__ = ["FrameCodec", "FrameOwner", "RxFrame", "TxFrame"]


class FrameOwner(Protocol):
    """The device an :class:`RxFrame` checks frames for (a
    :class:`exokit_drivers.can_device.DbcDevice`): its DBC parameters, and the fault that
    names it and its bus."""

    @property
    def params(self) -> DbcParams: ...

    def fault(self, what: str) -> DeviceFault: ...


class FrameCodec:
    """Raw (integer) encode/decode of one DBC message, as cantools' ``encode(scaling=False,
    strict=False)`` / ``decode(scaling=False, decode_choices=False)`` give, ~10x cheaper.

    For messages whose signals are all little-endian integers without multiplexing (every
    exokit DBC) the bit layout is precomputed: a frame is one little-endian integer and each
    signal ``(x >> start) & mask``, sign-extended. Other messages (big-endian, float or
    multiplexed signals, containers) and raw values that do not fit their bits go through
    cantools, so its results and errors are kept exactly.
    """

    __slots__ = ("_fields", "fast", "fast_decode", "length", "message")

    def __init__(self, msg: DbcMessage) -> None:
        self.message = msg
        self.length = msg.length
        self.fast = not (msg.is_container or msg.is_multiplexed()) and all(
            sig.byte_order == "little_endian"
            and not sig.is_float
            and sig.multiplexer_ids is None
            and not sig.is_multiplexer
            for sig in msg.signals
        )
        fields = []
        for sig in msg.signals:
            lo, hi = raw_limits(sig)
            fields.append(
                (
                    sig.name,
                    sig.start,
                    (1 << sig.length) - 1,
                    1 << (sig.length - 1) if sig.is_signed else 0,
                    lo,
                    hi,
                )
            )
        self._fields = tuple(fields)
        #: :meth:`decode` of the integer layout compiled to one expression (None: cantools)
        self.fast_decode = compile_decode(self)

    def encode(self, raw: dict[str, Any]) -> bytes:
        """Frame bytes of a complete ``{signal: raw integer}`` mapping."""
        if self.fast:
            x = 0
            for name, start, mask, _sign, lo, hi in self._fields:
                v = raw[name]
                if type(v) is not int:
                    v = round(v)
                if not lo <= v <= hi:
                    break  # let cantools report it
                x |= (v & mask) << start
            else:
                return x.to_bytes(self.length, "little")
        return self.message.encode(raw, scaling=False, strict=False)

    def decode(self, data: bytes | bytearray) -> dict[str, int]:
        """``{signal: raw integer}`` of the first ``length`` bytes of ``data``: each field
        shifted, masked and sign-extended (compiled, :attr:`fast_decode`), or cantools for
        a layout that is not little-endian integers."""
        if self.fast_decode is not None:
            return self.fast_decode(data)
        decoded = self.message.decode(
            bytes(data[: self.length]), decode_choices=False, scaling=False
        )
        # cantools types decode() for multiplexed and container messages too; a plain
        # message decoded without choices or scaling is {signal: raw number}
        return cast(dict[str, int], decoded)


class TxFrame:
    """Packs one DBC message (raw values) with its rolling counter and CRC filled in.

    ``pack(raw)`` takes raw integer signal values (missing signals are 0) and returns the
    frame bytes; the counter signal advances by one per call.
    """

    def __init__(
        self,
        msg: DbcMessage,
        *,
        id_offset: int = 0,
        crc: str = "j1850",
        crc_signal: str | None = "CRC8",
        counter_signal: str | None = "Counter",
        where: str = "dbc",
    ) -> None:
        self.message = msg
        self.name = msg.name
        self.frame_id = msg.frame_id + id_offset
        self.is_extended = msg.is_extended_frame
        #: the id as the exosim batch keys it (bit 29 set for an extended id)
        self.key = self.frame_id | (1 << 29) if self.is_extended else self.frame_id
        names = {s.name for s in msg.signals}
        self.crc_index = crc_byte(msg, crc_signal, where) if crc == "j1850" else None
        self.crc_signal = crc_signal if crc_signal in names else None
        self.counter_signal = counter_signal if counter_signal in names else None
        self.counter_mod = (
            1 << msg.get_signal_by_name(self.counter_signal).length if self.counter_signal else 0
        )
        self.counter = 0
        self._zero = {s.name: 0 for s in msg.signals}
        self._signals = {s.name: s for s in msg.signals}
        self._limits: dict[str, tuple[int, int, float, float]] = {}  # lo, hi, offset, scale
        self.codec = FrameCodec(msg)
        # pack's fast path: signal -> (start bit, mask, lo, hi) of the little-endian layout
        # (a missing signal is 0, which every layout can hold and which adds no bits)
        self._layout = (
            {f[0]: (f[1], f[2], f[4], f[5]) for f in self.codec._fields}
            if self.codec.fast
            else None
        )
        self._counter_bits: tuple[int, int, int, int] | None = None
        if self._layout is not None and self.counter_signal is not None:
            self._counter_bits = self._layout[self.counter_signal]
        fast = compile_pack(self)
        if fast is not None:  # the same bytes as the method below, in straight-line code
            self.pack = fast  # type: ignore[method-assign]

    def signal(self, name: str) -> DbcSignal:
        return self._signals[name]

    def raw_plan(self, name: str) -> tuple[int, int, float, float]:
        """``(lo, hi, offset, scale)`` of signal ``name``: :meth:`raw` is
        ``round((value - offset) / scale)`` clamped to ``[lo, hi]`` (a twin's sample loop
        inlines it)."""
        c = self._limits.get(name)
        if c is None:
            sig = self._signals[name]
            c = self._limits[name] = (*usable_raw_limits(sig), sig.offset, sig.scale)
        return c

    def raw(self, name: str, value: float) -> int:
        """Physical value (DBC units) of signal ``name`` -> raw code (clamped), as
        :func:`to_raw` with the signal's usable limits."""
        c = self._limits.get(name)
        if c is None:
            c = self.raw_plan(name)
        lo, hi, offset, scale = c
        r = round((value - offset) / scale)
        return lo if r < lo else hi if r > hi else int(r)

    def pack(self, raw: dict[str, int], counter: int | None = None) -> bytes:
        """Frame bytes of ``raw`` with the counter and CRC filled in (an integer layout's
        instance runs this compiled: :func:`exokit_models.dbc_compiled.compile_pack`)."""
        layout = self._layout
        if layout is not None:  # the integer layout, only the signals given (others are 0)
            x = 0
            csig = self.counter_signal
            for name, v in raw.items():
                f = layout.get(name)
                if f is None or name == csig:
                    continue
                if type(v) is not int:
                    v = round(v)
                start, mask, lo, hi = f
                if not lo <= v <= hi:
                    return self._pack_slow(raw, counter)  # let cantools report it
                x |= (v & mask) << start
            if csig is not None and self._counter_bits is not None:
                c = self.counter if counter is None else counter
                start, mask, lo, hi = self._counter_bits
                if type(c) is not int or not lo <= c <= hi:
                    return self._pack_slow(raw, counter)
                x |= (c & mask) << start
                self.counter = (c + 1) % self.counter_mod
            i = self.crc_index
            if i is None:
                return x.to_bytes(self.codec.length, "little")
            data = bytearray(x.to_bytes(self.codec.length, "little"))
            data[i] = crc_over(data, i)
            return bytes(data)
        return self._pack_slow(raw, counter)

    def _pack_slow(self, raw: dict[str, int], counter: int | None = None) -> bytes:
        values = dict(self._zero)
        values.update(raw)
        if self.counter_signal is not None:
            values[self.counter_signal] = self.counter if counter is None else counter
            self.counter = (values[self.counter_signal] + 1) % self.counter_mod
        data = self.codec.encode(values)
        if self.crc_index is not None:
            i = self.crc_index
            framed = bytearray(data)
            framed[i] = crc_over(framed, i)
            return bytes(framed)
        return data


class RxFrame:
    """Checks and decodes one expected DBC message for a driver.

    ``accept(msg, now)`` returns the data signals in DBC units (``{name: value}``) after
    every check of the module docstring, or raises :class:`DeviceFault`.
    """

    def __init__(
        self,
        dev: FrameOwner,
        msg: DbcMessage,
        data_signals: list[str],
        status_signals: Iterable[str] = (),
        max_step: dict[str, float] | None = None,
        check_range: bool = True,
    ) -> None:
        p = dev.params
        self.dev = dev
        self.message = msg
        self.name = msg.name
        self.frame_id = msg.frame_id + p.id_offset
        self.where = f"frame {msg.name} (0x{self.frame_id:03X})"
        names = {s.name for s in msg.signals}
        self.crc_index = crc_byte(msg, p.crc_signal, "crc_signal") if p.crc == "j1850" else None
        self.counter_signal = p.counter_signal if p.counter_signal in names else None
        self.counter_mod = (
            1 << msg.get_signal_by_name(self.counter_signal).length if self.counter_signal else 0
        )
        self.seq_signal = p.seq_signal if p.seq_signal in names else None
        self.status_signals = tuple(s for s in status_signals if s in names)
        self.data = tuple(data_signals)
        sigs = {s.name: s for s in msg.signals}
        self.signals = sigs
        self.invalid = {n: invalid_codes(sigs[n]) for n in self.data}
        self.scale = {n: (float(sigs[n].scale), float(sigs[n].offset)) for n in self.data}
        self.limits: dict[str, tuple[float, float]] = {}
        if check_range:
            for n in self.data:
                lo, hi = sigs[n].minimum, sigs[n].maximum
                if lo is not None and hi is not None and hi > lo:
                    tol = 1e-6 * abs(sigs[n].scale)
                    self.limits[n] = (lo - tol, hi + tol)
        self.max_step = dict(max_step or {})
        self.stuck_frames = p.stuck_frames
        self.max_lost = p.max_lost_frames
        self.length = msg.length
        self.codec = FrameCodec(msg)
        self._decode = self.codec.decode
        #: per data signal: name, invalid raw codes, scale, offset, range (None: unchecked),
        #: so accept's per-signal loop makes no dict look-ups
        self._plan = tuple(
            (n, self.invalid[n], *self.scale[n], self.limits.get(n)) for n in self.data
        )
        fast = compile_accept(self)
        if fast is not None:  # the same checks as ``check``, in straight-line code
            self.accept_data = fast  # type: ignore[method-assign,assignment]
        self.reset()

    def reset(self) -> None:
        self.last_counter: int | None = None
        self.last_seq: int | None = None
        self.last_values: dict[str, float] | None = None
        self.last_raw: tuple[int, ...] | None = None
        self.same_count = 0
        self.last_time = -math.inf
        self.frames = 0

    def fault(self, what: str) -> DeviceFault:
        return self.dev.fault(f"{self.where}: {what}")

    def accept(self, msg: can.Message, now: float) -> dict[str, float]:
        """The checks of the module docstring on ``msg``'s payload (``accept_data``)."""
        return self.accept_data(msg.data, now)

    def accept_data(self, data: bytes | bytearray, now: float) -> dict[str, float]:
        """Data signals (DBC units) of one frame's payload ``data`` received at ``now``,
        after every check of the module docstring; a :class:`DeviceFault` otherwise.
        An integer layout's instance runs this compiled
        (:func:`exokit_models.dbc_compiled.compile_accept`), which hands every payload
        that fails a check to :meth:`check`."""
        return self.check(data, now)

    def check(self, data: bytes | bytearray, now: float) -> dict[str, float]:
        """:meth:`accept_data` walking the layout: the reference the compiled code
        follows, and the path of every frame that fails a check (so its fault is this)."""
        if len(data) < self.length:
            raise self.fault(f"{len(data)} data bytes, the DBC says {self.length}")
        if self.crc_index is not None:
            crc = crc_over(data, self.crc_index)
            if crc != data[self.crc_index]:
                raise self.fault(
                    f"CRC8 mismatch (frame 0x{data[self.crc_index]:02X}, computed 0x{crc:02X})"
                )
        raw = self._decode(data)
        if self.counter_signal is not None:
            c = raw[self.counter_signal]
            if self.last_counter is not None:
                d = (c - self.last_counter) % self.counter_mod
                if d == 0:
                    raise self.fault(
                        f"rolling counter {self.counter_signal} repeated ({c}): repeated frame"
                    )
                if d - 1 > self.max_lost:
                    raise self.fault(
                        f"rolling counter {self.counter_signal} jumped from "
                        f"{self.last_counter} to {c}: {d - 1} frame(s) lost"
                    )
            self.last_counter = c
        if self.seq_signal is not None:
            s = raw[self.seq_signal]
            if s == self.last_seq:
                raise self.fault(
                    f"stale value: sample counter {self.seq_signal} stuck at {s}"
                    " while the frame counter rolls"
                )
            self.last_seq = s
        for n in self.status_signals:
            if raw[n]:
                raise self.fault(f"device reports {n} = {raw[n]}")
        values: dict[str, float] = {}
        for n, invalid, k, o, lim in self._plan:
            r = raw[n]
            if r in invalid:
                raise self.fault(f"{n} carries the invalid raw code {r} (signal not available)")
            v = r * k + o
            if v != v:
                raise self.fault(f"{n} is NaN")
            if lim is not None and not lim[0] <= v <= lim[1]:
                raise self.fault(
                    f"{n} = {v:g} outside the DBC range [{self.signals[n].minimum}"
                    f", {self.signals[n].maximum}]"
                )
            values[n] = v
        if self.max_step and self.last_values is not None:
            for n, step in self.max_step.items():
                jump = abs(values[n] - self.last_values[n])
                if jump > step:
                    raise self.fault(
                        f"{n} jumped by {jump:g} in one frame (plausibility "
                        f"limit max_step {step:g})"
                    )
        if self.stuck_frames:
            key = tuple(raw[n] for n in self.data)
            self.same_count = self.same_count + 1 if key == self.last_raw else 0
            self.last_raw = key
            if self.same_count >= self.stuck_frames:
                raise self.fault(
                    f"value frozen for {self.same_count + 1} frames "
                    f"(stuck_frames {self.stuck_frames})"
                )
        self.last_values = values
        self.last_time = now
        self.frames += 1
        return values
