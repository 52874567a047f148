"""Twin of the CAN sEMG ADC (``can_emg_adc``): ``measure(n) -> (n, channels)``, electrode
voltage (V), quantised to 12 bits over the driver's ``input_range`` (default +-6 mV; the
DBC's range code in every frame, ``exokit_models.emg_range``); rails, lead-off bit.
:class:`RecordingSource` plays a real recording into it.
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from exokit.errors import ManifestError
from exokit_models.dbc import invalid_codes, raw_limits
from exokit_models.dbc_params import EmgAdcParams
from exokit_models.emg_range import input_range_code
from exokit_sim.twin_dbc import DbcTwin, DbcTwinParams

__all__ = ["EmgAdcTwin", "EmgAdcTwinParams", "RecordingSource"]


class EmgAdcTwinParams(DbcTwinParams):
    noise: float = Field(0.0, ge=0, description="input-referred white noise, V RMS")
    lead_off_detection: bool = Field(True, description="report lift-off in the LeadOff bit")


class EmgAdcTwin(DbcTwin):
    """sEMG ADC: quantises ``measure(n)`` (V) to 12 bits over the driver's ``input_range``.

    Samples are acquired a frame at a time (when a frame's worth is due), so a twin
    stepped faster than its frames synthesises sEMG once per frame, not once per step; the
    frame leaves at the step its last sample is due, as before. Faults act on whole frames.

    Faults: ``liftoff`` (kw ``channel``: one channel, default all) drives the input to the
    positive rail; ``noise_burst`` adds ``amplitude`` V std (default 20 mV, far beyond the
    input range as an interference burst is); ``nan`` sends the SNA code; ``stuck`` repeats the last
    block with the sequence number still rolling.
    """

    driver = "can_emg_adc"
    driver_params = EmgAdcParams
    Params = EmgAdcTwinParams
    fault_kinds = frozenset({"dropout", "stuck", "nan", "noise_burst", "liftoff", "bus_off"})
    fault_keywords = {"noise_burst": frozenset({"amplitude"}), "liftoff": frozenset({"channel"})}

    def _check_keywords(self, kind: str, kw: dict[str, Any], where: str) -> None:
        super()._check_keywords(kind, kw, where)
        if "channel" in kw and kw["channel"] not in self.dp.channels:
            raise ManifestError(
                f"liftoff on a channel device {self.name!r} does not sample",
                path=f"{where}.channel",
                expected=f"one of {list(self.dp.channels)}",
                found=repr(kw["channel"]),
            )

    def setup(self) -> None:
        dp = self.dp
        self.tx = self.frame(dp.message)
        self.spb = len(dp.sample_signals)
        s0 = self.tx.signal(dp.sample_signals[0])
        rs = None if dp.range_signal is None else self.resolve(dp.range_signal, dp.message)[1]
        where = f"devices.{self.name}.params.input_range"
        self.range_code = input_range_code(s0, rs, dp.input_range, where)
        self.lsb = float(s0.scale) * (1 << self.range_code)
        self.zero = float(s0.offset)
        lo, hi = raw_limits(s0)
        bad = invalid_codes(s0)
        self.sna = min(bad) if bad else None
        while lo in bad:
            lo += 1
        while hi in bad:
            hi -= 1
        self.rail_lo, self.rail_hi = lo, hi
        self.nch = len(dp.channels)
        self.seq_mod = 1 << self.tx.signal(dp.seq_signal).length if dp.seq_signal else 1
        self.fs = float(dp.sample_rate)
        self.buf: list[list[int]] = []  # codes acquired, not yet sent (a frame's worth)
        self.next_sample: int | None = None  # index of the next sample to acquire
        self.block = 0
        self.last_blocks: list[dict[str, int]] | None = None
        self._nan_ok = self.sna is not None
        for s in self._schedule:
            self._check_kind(s.kind, f"sim.twins.{self.name}.faults")

    def _quantise(self, volts: np.ndarray) -> list[list[int]]:
        """ADC codes (rows of python ints) of ``volts`` (n, channels): round half to even
        as ``np.rint``, NaN -> 0, clipped to the rails (+-inf land on them)."""
        zero, lsb, lo, hi = self.zero, self.lsb, self.rail_lo, self.rail_hi
        nan_code = lo if lo > 0 else hi if hi < 0 else 0  # NaN reads 0, clipped
        out = []
        for row in volts.tolist():
            codes = []
            for x in row:
                c = (x - zero) / lsb
                codes.append(hi if c >= hi else lo if c <= lo else round(c) if c == c else nan_code)
            out.append(codes)
        return out

    def update(self, dt: float, now: float) -> None:
        self.discard_rx()
        fs = self.fs
        last = math.floor(now * fs + 1e-9 * fs)
        if self.next_sample is None:  # the first step: start acquiring from now
            self.next_sample = last + 1
            return
        n = last + 1 - self.next_sample
        if n <= 0 or n < self.spb - len(self.buf):
            return  # acquire a frame's worth at once: the frame goes out when it is full
        self.next_sample += n
        v = np.asarray(self.measure(n), dtype=float).reshape(n, self.nch)
        if self.params.noise:
            v = v + self.rng.normal(0.0, self.params.noise, v.shape)
        active = self._active
        lift = None
        if active:
            kw = active.get("noise_burst")
            if kw is not None:
                v = v + self.rng.normal(0.0, float(kw[1].get("amplitude", 20e-3)), v.shape)
        codes = self._quantise(v)
        if active:
            lift = self.fault("liftoff")
            if lift is not None:
                ch = lift.get("channel")
                cols = range(self.nch) if ch is None else [self.dp.channels.index(ch)]
                for row in codes:
                    for c in cols:
                        row[c] = self.rail_hi
            if "nan" in active and self.sna is not None:
                codes = [[self.sna] * self.nch for _ in codes]
        buf = self.buf
        buf.extend(codes)
        spb = self.spb
        out: list[tuple[int, bytes]] = []
        while len(buf) >= spb:
            block = buf[:spb]
            del buf[:spb]
            self._pack_block(block, lift, out)
        self.send_frames(out)

    def _pack_block(
        self, rows: list[list[int]], lift: dict | None, out: list[tuple[int, bytes]]
    ) -> None:
        """Append the frames of one block (one per channel) to ``out``."""
        dp = self.dp
        if "stuck" in self._active and self.last_blocks is not None:
            frames = [dict(f) for f in self.last_blocks]
        else:
            frames = []
            lead = (
                dp.lead_off_signal
                if dp.lead_off_signal and lift is not None and self.params.lead_off_detection
                else None
            )
            for j, ch in enumerate(dp.channels):
                raw = {dp.channel_signal: ch}
                if dp.range_signal is not None:
                    raw[dp.range_signal] = self.range_code
                for k, s in enumerate(dp.sample_signals):
                    raw[s] = rows[k][j]
                if lead is not None and lift.get("channel") in (None, ch):
                    raw[lead] = 1
                frames.append(raw)
            self.last_blocks = frames
        tx = self.tx
        seq = dp.seq_signal
        for raw in frames:
            if seq:
                raw[seq] = self.block % self.seq_mod
            out.append((tx.key, tx.pack(raw)))
        self.block += 1


#: What a CSV column name looks like (``time_s``, ``emg_mV``, ``EMG [mV]``): a first line
#: that does not is not quoted in an error (it may be any file's text).
_COLUMN_NAME = re.compile(r"[A-Za-z_][\w .\[\]()/%-]{0,63}")


class RecordingSource:
    """Plays a real sEMG recording into :class:`EmgAdcTwin` (its ``TwinIO.measure``).

    ``RecordingSource(path, column="emg_mV", scale=1e-3, channels=1, loop=False, start=0)``
    reads a CSV with a header row (the biosignalsnotebooks files: ``time_s, raw_adc,
    emg_mV``); each call ``source(n)`` returns the next ``n`` samples, shape
    ``(n, channels)``, in V (the column times ``scale``; every channel gets the same
    recording unless ``columns`` names one column per channel); playback begins at row
    ``start``.
    """

    def __init__(
        self,
        path: str | Path,
        column: str = "emg_mV",
        scale: float = 1e-3,
        channels: int = 1,
        loop: bool = False,
        columns: list[str] | None = None,
        start: int = 0,
    ) -> None:
        path = Path(path)
        with path.open() as fh:
            header = [h.strip() for h in fh.readline().split(",")]
        cols = columns or [column]
        missing = [c for c in cols if c not in header]
        if missing:  # the header is listed only if it looks like one: never a file's text
            named = all(_COLUMN_NAME.fullmatch(h) for h in header)
            raise ManifestError(
                f"recording {str(path)!r} has no column(s) {missing}",
                path="column",
                expected=f"one of {header}"
                if named
                else "a CSV file whose first line names its columns",
                found=str(missing)
                if named
                else f"{missing!s}; line 1 is not a row of column names",
            )
        data = np.loadtxt(
            path, delimiter=",", skiprows=1, usecols=[header.index(c) for c in cols], ndmin=2
        )
        self.path = path
        self.values = data * scale if columns else np.repeat(data * scale, channels, axis=1)
        self.times = (
            np.loadtxt(path, delimiter=",", skiprows=1, usecols=[0])
            if header[0] == "time_s"
            else None
        )
        self.loop = loop
        if not 0 <= start < len(self.values):
            raise ManifestError(
                f"recording {str(path)!r}: start row out of range",
                path="start",
                expected=f"0..{len(self.values) - 1}",
                found=str(start),
            )
        self.pos = int(start)

    def __len__(self) -> int:
        return len(self.values)

    def __call__(self, n: int) -> np.ndarray:
        end = self.pos + n
        if end <= len(self.values):
            out = self.values[self.pos : end]
            self.pos = end
            return out
        if not self.loop:
            raise IndexError(
                f"recording {str(self.path)!r} exhausted after "
                f"{len(self.values)} samples (use loop=True)"
            )
        idx = np.arange(self.pos, end) % len(self.values)
        self.pos = end % len(self.values)
        return self.values[idx]
