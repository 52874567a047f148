"""Multi-channel sEMG ADC on CAN: packed sample frames in, blocks of samples (V) out.

Frame layout (``exokit_emg`` DBC): one frame carries four consecutive 12-bit samples of one
channel, a channel number, an 8-bit block sequence number and the front end's input-range
code; all channels are sampled on one clock, so the frames of one block share their sequence
number. At 1 kHz per channel each channel sends 250 frames/s. The input range
(``input_range``, V full scale; default +-6 mV, ``exokit_models.emg_range``) sets the
samples' scale, 2^k times the DBC factor for range code k; a frame reporting another code
than the manifest's is a fault (its samples would be scaled wrongly).

Per read the driver writes every sample completed since the last read as one block
(``Output.write_block``), shape ``(n, channels)``, in volts referred to the electrode input,
each sample with its own timestamp: sample k is stamped ``t0 + (k - k0) / sample_rate``, anchored
at the first read (its newest sample taken at the tick time it was read, minus ``latency``)
and re-anchored only if the device clock drifts by more than ``max_lag``. ``samples_per_step``
must equal ``sample_rate / rate`` (the port declares it).

Faults (DeviceFault naming device, bus, frame and channel): a lost or repeated block (sequence
gap), the invalid raw code (SNA), an electrode lead-off bit, ADC saturation (at least
``saturation_samples`` of the last ``saturation_window`` samples of a channel at a rail:
electrode lift-off or an interference burst beyond the input range; the real fatigue
recording, clipped at +-1.5 mV, has at most 3 rail hits in any 8 samples), a range code
other than the manifest's, a frozen block
(the same samples repeated ``stuck_blocks`` times: stale data), no frame of a channel for
``stale_after``.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from exokit.errors import ManifestError
from exokit.signals import PortSpec
from exokit_drivers.can_device import DbcDevice, FrameCodec, invalid_codes, raw_limits
from exokit_models.dbc_params import EmgAdcParams
from exokit_models.emg_range import input_range_code


class CanEmgAdc(DbcDevice):
    """sEMG ADC; port ``emg`` (V), shape ``(channels,)`` (a scalar for a single channel, so a
    per-muscle pipeline reads plain values), ``samples_per_step`` per step."""

    plugin_name: ClassVar[str] = "can_emg_adc"
    Params = EmgAdcParams
    output_ports: ClassVar[dict[str, PortSpec]] = {
        "emg": PortSpec(unit="V", shape=(1,), samples_per_step=4, description="raw sEMG"),
    }

    @classmethod
    def ports(cls, params: EmgAdcParams) -> tuple[dict[str, PortSpec], dict[str, PortSpec]]:
        shape = () if len(params.channels) == 1 else (len(params.channels),)
        return {}, {
            "emg": PortSpec(
                unit="V",
                shape=shape,
                samples_per_step=params.samples_per_step,
                description="raw sEMG at the electrodes",
            )
        }

    def setup(self) -> None:
        p = self.params
        key = f"devices.{self.name}.params"
        expect = p.sample_rate / float(self.ctx.rate)
        if abs(expect - p.samples_per_step) > 1e-9 * expect:
            raise ManifestError(
                f"EMG ADC {self.name!r}: samples_per_step must be sample_rate / rate",
                path=f"{key}.samples_per_step",
                expected=f"{p.sample_rate:g} / {self.ctx.rate:g} = {expect:g}",
                found=str(p.samples_per_step),
            )
        if len(set(p.channels)) != len(p.channels):
            raise ManifestError(
                "channels repeat",
                path=f"{key}.channels",
                expected="distinct channel numbers",
                found=str(p.channels),
            )
        if p.gain is not None and len(p.gain) != len(p.channels):
            raise ManifestError(
                "one gain per channel",
                path=f"{key}.gain",
                expected=f"{len(p.channels)} values",
                found=str(len(p.gain)),
            )
        msg = self.message(p.message, f"{key}.message")
        self.msg = msg
        codec = FrameCodec(msg)
        self._codec = codec.fast_decode or codec.decode
        self._ch = self.signal(p.channel_signal, f"{key}.channel_signal", msg.name)[1].name
        self._seq = None
        if p.seq_signal is not None:
            sig = self.signal(p.seq_signal, f"{key}.seq_signal", msg.name)[1]
            self._seq, self._seq_mod = sig.name, 1 << sig.length
        self._lead = None
        if p.lead_off_signal is not None:
            self._lead = self.signal(p.lead_off_signal, f"{key}.lead_off_signal", msg.name)[1].name
        sigs = [
            self.signal(s, f"{key}.sample_signals[{i}]", msg.name)[1]
            for i, s in enumerate(p.sample_signals)
        ]
        self._samples = tuple(s.name for s in sigs)
        s0 = sigs[0]
        if any(
            (s.scale, s.offset, s.length, s.is_signed)
            != (s0.scale, s0.offset, s0.length, s0.is_signed)
            for s in sigs
        ):
            raise ManifestError(
                "sample signals differ in scaling or width",
                path=f"{key}.sample_signals",
                expected="identical samples",
                found=str(p.sample_signals),
            )
        si = self.si(s0, f"{key}.sample_signals")
        rs = None
        if p.range_signal is not None:
            rs = self.signal(p.range_signal, f"{key}.range_signal", msg.name)[1]
        self._range_sig = None if rs is None else rs.name
        self._range = input_range_code(s0, rs, p.input_range, f"{key}.input_range", si)
        self._k = float(s0.scale) * si * (1 << self._range)
        self._o = float(s0.offset) * si
        self._bad = invalid_codes(s0)
        lo, hi = raw_limits(s0)
        while lo in self._bad:
            lo += 1
        while hi in self._bad:
            hi -= 1
        self._rail_lo, self._rail_hi = lo, hi
        self._gain = np.ones(len(p.channels)) if p.gain is None else np.asarray(p.gain, float)
        self._gain1 = float(self._gain[0])
        self._index = {c: i for i, c in enumerate(p.channels)}
        self.frame_id = msg.frame_id + p.id_offset
        self.where = f"frame {msg.name} (0x{self.frame_id:03X})"
        self.listen(self.frame_id, self._on_data, payload=True)
        self._reset()

    def _reset(self) -> None:
        n = len(self.params.channels)
        self._last_block: list[int | None] = [None] * n  # unwrapped block index per channel
        self._last_time = [-math.inf] * n
        self._last_raw: list[tuple | None] = [None] * n
        self._same = [0] * n
        self._rail_hist = [0] * n  # bit history of rail hits
        self._blocks: dict[int, list] = {}  # block -> [filled count, (spb, n) array]
        self._next_block: int | None = None
        self._anchor: tuple[int, float] | None = None  # (sample index, time)
        self.samples_out = 0
        self.resyncs = 0
        self.blocks_out = 0

    def activate(self) -> None:
        super().activate()
        self._reset()

    def expected_frames(self) -> str:
        return f"{self.where} of channel(s) {self.params.channels}"

    def _fault(self, ch: int, what: str):
        return self.fault(f"{self.where} channel {ch}: {what}")

    def _on_data(self, data: bytes | bytearray) -> None:
        """One frame's payload: checks, then its samples into the block they belong to."""
        p = self.params
        if len(data) < self.msg.length:
            raise self.fault(
                f"{self.where}: {len(data)} data bytes, the DBC says {self.msg.length}"
            )
        raw = self._codec(data)
        ch = raw[self._ch]
        i = self._index.get(ch)
        if i is None:
            self.frames_ignored += 1
            return
        if self._lead is not None and raw[self._lead]:
            raise self._fault(ch, "electrode lead-off detected")
        if self._range_sig is not None and raw[self._range_sig] != self._range:
            raise self._fault(
                ch,
                f"input range code {raw[self._range_sig]} reported, the manifest's "
                f"input_range {p.input_range:g} V is code {self._range}: the samples' scaling "
                "would be wrong",
            )
        samples = tuple(raw[s] for s in self._samples)
        for r in samples:
            if r in self._bad:
                raise self._fault(ch, f"invalid raw code {r} (conversion not available)")
        # sequence: unwrap to a session-wide block index
        spb = len(samples)
        if self._seq is not None:
            s = raw[self._seq]
            mod = self._seq_mod
            last = self._last_block[i]
            if last is None:
                ref = max((b for b in self._last_block if b is not None), default=None)
                # a channel first heard later joins at the block nearest the others
                block = s if ref is None else ref + (s - ref + mod // 2) % mod - mod // 2
            else:
                d = (s - last) % mod
                if d == 0:
                    raise self._fault(ch, f"block sequence {s} repeated")
                if d - 1 > p.max_lost_frames:
                    raise self._fault(
                        ch,
                        f"block sequence jumped from {last % mod} to {s}: "
                        f"{d - 1} block(s) ({(d - 1) * spb} samples) lost",
                    )
                block = last + d
        else:
            last = self._last_block[i]
            block = 0 if last is None else last + 1
        self._last_block[i] = block
        # stale data: the same block content repeated
        if p.stuck_blocks:
            if samples == self._last_raw[i]:
                self._same[i] += 1
                if self._same[i] >= p.stuck_blocks:
                    raise self._fault(
                        ch, f"stale data: the same {spb} samples repeated {self._same[i]} times"
                    )
            else:
                self._same[i] = 0
            self._last_raw[i] = samples
        # saturation: rail hits among the last saturation_window samples
        hist = self._rail_hist[i]
        win_mask = (1 << p.saturation_window) - 1
        lo, hi = self._rail_lo, self._rail_hi
        for r in samples:
            hist = ((hist << 1) | (r <= lo or r >= hi)) & win_mask
            if hist.bit_count() >= p.saturation_samples:
                raise self._fault(
                    ch,
                    f"ADC saturated ({hist.bit_count()} of the last "
                    f"{p.saturation_window} samples at a rail): electrode "
                    "lift-off or input beyond range",
                )
        self._rail_hist[i] = hist
        self._last_time[i] = self.now
        # assemble blocks across channels
        entry = self._blocks.get(block)
        if entry is None:  # [filled count, rows of raw codes (spb, channels)]
            nch = len(p.channels)
            entry = self._blocks[block] = [0, [[0] * nch for _ in range(spb)]]
        rows = entry[1]
        for k, r in enumerate(samples):
            rows[k][i] = r
        entry[0] += 1

    def check_timing(self, now: float) -> None:
        p = self.params
        if not self._connected:
            missing = [
                c for c, t in zip(p.channels, self._last_time, strict=True) if t == -math.inf
            ]
            if not missing:
                self._connected = True
            elif self._deadline is not None and now > self._deadline:
                raise self.fault(
                    f"not heard: expected {self.where} of channel(s) {missing} "
                    f"within connect_timeout {p.connect_timeout:g} s"
                )
            return
        limit = self.stale_after
        for c, t in zip(p.channels, self._last_time, strict=True):
            if now - t > limit + 1e-9:
                raise self._fault(
                    c, f"stale: no frame for {now - t:.4g} s (stale_after {limit:.4g} s)"
                )

    def publish(self) -> None:
        n = len(self.params.channels)
        blocks = self._blocks
        if len(blocks) == 1:  # the usual tick: one block, complete or not
            ((b, entry),) = blocks.items()
            if entry[0] < n:
                return
            done = [b]
        else:
            done = sorted(b for b, e in blocks.items() if e[0] >= n)
            if not done:
                return
        if self._next_block is not None and done[0] < self._next_block:
            raise self.fault(
                f"{self.where}: block {done[0]} arrived after block "
                f"{self._next_block - 1} (out of order)"
            )
        fs = self.params.sample_rate
        if len(done) == 1 and len(blocks) == 1 and n == 1:
            # the usual tick of a one-channel ADC, in python floats (the same arithmetic
            # as the array path below, element by element)
            b = done[0]
            rows = blocks.pop(b)[1]
            spb = len(rows)
            i0, i1 = b * spb, (b + 1) * spb - 1
            self._next_block = b + 1
            if self._anchor is None:
                self._anchor = (i1, self.now - self.params.latency)
            k0, t0 = self._anchor
            ref = self.now - self.params.latency
            last = t0 + (i1 - k0) / fs
            if last > ref + 0.5 / fs or last < ref - self.params.max_lag:
                self._anchor = (i1, ref)  # device clock drifted: re-anchor
                self.resyncs += 1
                t0, k0 = ref, i1
            times = [t0 + (i - k0) / fs for i in range(i0, i1 + 1)]
            k, o, g = self._k, self._o, self._gain1
            self.outputs["emg"].write_block(
                np.array([(r * k + o) * g for (r,) in rows]), np.array(times)
            )
            self.samples_out += spb
            self.blocks_out += 1
            return
        blocks = {b: [e[0], np.array(e[1], dtype=float)] for b, e in blocks.items()}
        self._blocks = blocks
        if len(done) == 1 and len(blocks) == 1:
            vals = blocks.pop(done[0])[1]
            spb = vals.shape[0]
            idx = np.arange(done[0] * spb, (done[0] + 1) * spb)
        else:
            older = [b for b in blocks if b < done[-1] and b not in done]
            if older:
                if self._next_block is not None:
                    raise self.fault(
                        f"{self.where}: block(s) {sorted(older)} incomplete: a "
                        "channel's frame is missing"
                    )
                for b in older:  # start-up: channels first heard in different blocks
                    del blocks[b]
            vals = np.concatenate([blocks.pop(b)[1] for b in done])
            spb = vals.shape[0] // len(done)
            idx = np.concatenate([np.arange(b * spb, (b + 1) * spb) for b in done])
        self._next_block = done[-1] + 1
        if self._anchor is None:  # the newest sample of the first read was taken "now"
            self._anchor = (int(idx[-1]), self.now - self.params.latency)
        k0, t0 = self._anchor
        times = t0 + (idx - k0) / fs
        ref = self.now - self.params.latency
        if times[-1] > ref + 0.5 / fs or times[-1] < ref - self.params.max_lag:
            self._anchor = (int(idx[-1]), ref)  # device clock drifted: re-anchor
            self.resyncs += 1
            times = ref + (idx - idx[-1]) / fs
        volts = (vals * self._k + self._o) * self._gain
        if volts.ndim == 2 and len(self.params.channels) == 1:
            volts = volts[:, 0]
        self.outputs["emg"].write_block(volts, times)
        self.samples_out += len(idx)
        self.blocks_out += len(done)

    def summary(self) -> dict[str, Any]:
        out = super().summary()
        out.update(samples_out=self.samples_out, resyncs=self.resyncs)
        return out
